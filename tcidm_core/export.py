"""`tcidm export`: a JointPlan streamed at a controller's rate, as a ROS 2 trajectory or a CSV.

Both formats hold the jerk-limited stream of `tcidm_core.ik.stream` (sample i at i / rate s,
starting and ending at rest, through every waypoint, within every joint limit of the embodiment):

- `ros2`: a `trajectory_msgs/msg/JointTrajectory` as YAML (what `ros2 topic pub` or a test
  fixture reads): `header` (`stamp` {sec, nanosec} = 0: start on receipt, `frame_id` ''),
  `joint_names` (the arm joints, the plan's order) and one `points` entry per sample with
  `positions` (rad), `velocities` (rad/s), `accelerations` (rad/s^2), `effort` [] and
  `time_from_start` {sec, nanosec}. Effector commands (a gripper, hand fingers) are not joints of
  the arm's trajectory controller: they go to their own controller and are in the CSV.
- `csv`: a header row, then one row per sample: `time_s`, each joint's position (column named
  like the joint, rad), each joint's velocity (`<joint>.velocity`, rad/s) and acceleration
  (`<joint>.acceleration`, rad/s^2), and each effector actuator's command (`<actuator>.ctrl`,
  the actuator's unit), interpolated between waypoints.

A plan with unreachable waypoints (IK residual over tolerance) is refused unless
`allow_unreachable`: the robot would follow joint positions that miss the planned TCP pose.
Every check runs before anything is written, and the file appears complete or not at all.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tcidm_core.errors import ExportError, StreamError
from tcidm_core.execute.limits import command_ratios, limit_refusals
from tcidm_core.ik.base import ArmLimits
from tcidm_core.ik.stream import Stream, stream_plan
from tcidm_core.joint_plan import JointPlan

FORMATS = ("ros2", "csv")


@dataclass(frozen=True)
class ExportResult:
    """What was written: the file, the stream, its worst rate / limit ratios (at the rate), and
    the number of unreachable waypoints let through."""

    path: Path
    stream: Stream
    ratios: dict[str, float]
    unreachable: int


SUFFIXES = {".yaml": "ros2", ".yml": "ros2", ".csv": "csv"}


def check_format(fmt: str | None, out: Path | None = None) -> str:
    """`fmt` if it is one of `FORMATS`; when None, the one `out`'s suffix names (`SUFFIXES`)."""
    if fmt is None and out is not None and out.suffix.lower() in SUFFIXES:
        return SUFFIXES[out.suffix.lower()]
    if fmt is None:
        raise ExportError(
            f"--format: not given, and the suffix of {out} names none ({sorted(SUFFIXES)}); "
            f"valid: {list(FORMATS)}"
        )
    if fmt not in FORMATS:
        raise ExportError(f"--format: {fmt!r} is not a format; valid: {list(FORMATS)}")
    return fmt


def check_out(out: Path) -> Path:
    """`out` unless it is an existing folder (the export is one file)."""
    out = Path(out)
    if out.is_dir():
        raise ExportError(f"--out: {out} is a folder; expected a file path (e.g. plan.yaml)")
    return out


def unreachable_refusal(plan: JointPlan) -> str | None:
    """One line naming the unreachable waypoints of `plan`, or None when every one is reached."""
    bad = plan.unreachable_waypoints
    if not bad.size:
        return None
    first = ", ".join(
        f"{k} ({plan.ik_pos_err_m[k] * 1e3:.1f} mm / {np.rad2deg(plan.ik_rot_err_rad[k]):.2f} deg)"
        for k in bad[:3]
    )
    more = f" and {bad.size - 3} more" if bad.size > 3 else ""
    return f"{bad.size} of {plan.n_waypoints} waypoints are unreachable: {first}{more}"


def export_plan(
    plan: JointPlan,
    limits: ArmLimits,
    fmt: str,
    rate_hz: float,
    out: Path,
    allow_unreachable: bool = False,
    source: str = "",
) -> ExportResult:
    """Stream `plan` at `rate_hz` within `limits` and write it to `out` as `fmt` (`FORMATS`)."""
    out = check_out(out)
    check_format(fmt)
    unreachable = unreachable_refusal(plan)
    if unreachable and not allow_unreachable:
        raise ExportError(
            f"{unreachable}; expected every waypoint reached (--allow-unreachable exports anyway)"
        )
    stream = stream_plan(plan, limits, rate_hz)
    refused = limit_refusals(stream.q, stream.rate_hz, stream.limits)
    if refused:  # the stream is built within the limits: this would be a bug, never written
        raise StreamError(f"stream of {source or 'the plan'} over a limit: {refused[0]}")
    writer: Callable[[Stream, JointPlan, str], str] = _ros2_yaml if fmt == "ros2" else _csv
    _write_atomically(out, writer(stream, plan, source))
    return ExportResult(
        out,
        stream,
        command_ratios(stream.q, stream.rate_hz, stream.limits),
        int(plan.unreachable_waypoints.size),
    )


def _write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _floats(values: np.ndarray) -> str:
    return json.dumps([float(x) for x in values])


def _ros2_yaml(stream: Stream, plan: JointPlan, source: str) -> str:
    s = stream.summary()
    lines = [
        f"# trajectory_msgs/msg/JointTrajectory from {source or 'a tcidm JointPlan'}: "
        f"{s['samples']} points at {stream.rate_hz:g} Hz, {s['duration_s']:.3f} s (plan "
        f"{s['plan_duration_s']:.3f} s), within every joint limit; largest deviation from the "
        f"piecewise-linear plan {stream.deviation_rad:.4g} rad ({stream.deviation_joint})",
        "header:",
        "  stamp: {sec: 0, nanosec: 0}",
        "  frame_id: ''",
        f"joint_names: {json.dumps(list(stream.joint_names))}",
        "points:",
    ]
    rate = stream.rate_hz
    for i in range(stream.n_samples):
        sec, nanosec = divmod(round(i * 1e9 / rate), 1_000_000_000)
        lines += [
            f"- positions: {_floats(stream.q[i])}",
            f"  velocities: {_floats(stream.qd[i])}",
            f"  accelerations: {_floats(stream.qdd[i])}",
            "  effort: []",
            f"  time_from_start: {{sec: {sec}, nanosec: {nanosec}}}",
        ]
    return "\n".join(lines) + "\n"


def _csv(stream: Stream, plan: JointPlan, source: str) -> str:
    names, effector = stream.effector_ctrl(plan)
    joints = list(stream.joint_names)
    header = [
        "time_s",
        *joints,
        *(f"{j}.velocity" for j in joints),
        *(f"{j}.acceleration" for j in joints),
        *(f"{a}.ctrl" for a in names),
    ]
    table = np.column_stack([stream.times, stream.q, stream.qd, stream.qdd, effector])
    rows = [",".join(header)]
    rows += [",".join(map(repr, row)) for row in table.tolist()]
    return "\n".join(rows) + "\n"
