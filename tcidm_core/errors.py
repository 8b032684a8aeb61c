"""Error hierarchy. Every error the project raises on bad input derives from `TcidmError`.

Messages say what was wrong and what was expected; the CLI prints them as one line and exits 2.
"""

from __future__ import annotations


class TcidmError(Exception):
    """Base class of every tcidm error."""


class MissingFileError(TcidmError):
    """A file the command needs does not exist or cannot be read."""


class PlanFormatError(TcidmError):
    """A plan file is malformed: bad JSON, missing keys, wrong types."""


class PlanValidationError(TcidmError):
    """A plan's content is inconsistent (shapes, rotations, times, finite values)."""


class ShapeError(PlanValidationError):
    """An array has the wrong shape."""


class NonFiniteError(PlanValidationError):
    """An array holds NaN or inf."""


class RotationError(PlanValidationError):
    """A rotation block is not orthonormal with determinant +1."""


class TimeOrderError(PlanValidationError):
    """Times are not strictly increasing."""


class UnknownToolError(TcidmError):
    """A tool name does not match any tool of the plan or embodiment."""


class UnknownEmbodimentError(TcidmError):
    """No loaded plugin registers an embodiment of that name."""


class JointMismatchError(TcidmError):
    """Joint names or counts do not match the embodiment."""


class ConfigError(TcidmError):
    """An embodiment config key or value is invalid."""


class PluginLoadError(TcidmError):
    """A plugin failed to import or to register (fatal only in strict mode)."""


class CollisionError(TcidmError):
    """An emitted plan collides (raised only when the collision check is set to fail)."""


class IKError(TcidmError):
    """Inverse kinematics could not be set up (not raised for unreachable targets: those are flagged)."""


class BundleError(TcidmError):
    """A plan bundle (video, depth, meta.json) is missing a part or is inconsistent."""


class VideoError(BundleError):
    """The plan video is missing, unreadable, empty, or of the wrong size."""


class CameraError(BundleError):
    """Camera intrinsics or extrinsics are invalid."""


class DepthError(BundleError):
    """A depth map has the wrong shape, units or dtype, or no valid pixel."""


class ToolNotVisibleError(BundleError):
    """The tool cannot be seen in frame 0 of the plan video."""


class CheckpointError(TcidmError):
    """A model checkpoint (a local folder or file) is missing, incomplete or of the wrong kind."""


class MissingDependencyError(TcidmError):
    """An optional package that a backend needs is not installed (the message says what and from where)."""


class ClusterError(TcidmError):
    """A Ray cluster could not be joined (nothing at the address, or Ray refused it)."""


class TaskFailedError(TcidmError):
    """The value of a parallel task was asked for, but the task raised."""


class StreamError(TcidmError):
    """A JointPlan cannot be streamed as asked (a bad rate, limits that do not fit the plan)."""


class ExportError(TcidmError):
    """An export or dry run was asked for with a bad option (format, executor, output path), or
    for a plan it refuses (unreachable waypoints)."""


class ModelError(TcidmError):
    """A MuJoCo model (a plugin's MJCF, a composed scene) fails to load or compile, or MuJoCo
    stops with a fatal error (`tcidm_core.mujoco_errors`)."""
