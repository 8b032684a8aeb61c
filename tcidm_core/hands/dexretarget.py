"""dex-retargeting (PyPI `dex_retargeting`, optional extra `dexretarget`) on a tcidm hand.

Its `vector` and `dexpilot` optimisers (nlopt SLSQP on pinocchio kinematics) run on the hand's
URDF written from the same MJCF (`urdf.py`), couplings as `<mimic>` joints. Both get the same
fingertip targets as the project's retargeters (`targets.tip_targets`, base frame), so their
fingertip errors compare: `vector` the finger root -> tip vectors of those targets, `dexpilot` the
base -> tip and tip -> tip vectors (its thumb-pinch projection included). The low-pass filter is
off (the other retargeters have none); each frame warm-starts from the previous one.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tcidm_core.errors import ConfigError, MissingDependencyError
from tcidm_core.hands import human
from tcidm_core.hands.robot_hand import FINGERS, RobotHand
from tcidm_core.hands.targets import tip_targets
from tcidm_core.hands.urdf import write_hand_urdf

OPTIMISERS = ("vector", "dexpilot")
INSTALL = "pip install 'tcidm[dexretarget]'"  # dex_retargeting from PyPI


def dex_retargeting_available() -> bool:
    try:
        import dex_retargeting  # noqa: F401
    except ImportError:
        return False
    return True


class DexRetargeter:
    """Keypoints (wrist frame) -> actuator ctrl (rad) through one dex-retargeting optimiser."""

    def __init__(
        self,
        hand: RobotHand,
        optimiser: Literal["vector", "dexpilot"],
        urdf_dir: Path | None = None,
    ) -> None:
        if optimiser not in OPTIMISERS:
            raise ConfigError(f"dex-retargeting optimiser {optimiser!r}; valid: {list(OPTIMISERS)}")
        try:
            from dex_retargeting.optimizer import DexPilotOptimizer
            from dex_retargeting.retargeting_config import RetargetingConfig
        except ImportError:
            raise MissingDependencyError(f"dex-retargeting is not installed: {INSTALL}") from None
        self.hand = hand
        self.kind = f"dex-{optimiser}"
        with tempfile.TemporaryDirectory(suffix="-tcidm-urdf") as tmp:  # read once, by build()
            folder = Path(urdf_dir) if urdf_dir is not None else Path(tmp)
            urdf = write_hand_urdf(hand, folder / f"{hand.name}.urdf")
            spec = hand.spec
            cfg: dict[str, Any] = {
                "type": optimiser,
                "urdf_path": str(urdf),
                "target_joint_names": list(hand.driving_joints),
                "low_pass_alpha": -1.0,  # no filter
            }
            if optimiser == "vector":
                cfg |= {
                    "target_origin_link_names": list(spec.root_bodies),
                    "target_task_link_names": list(spec.tip_sites),
                    "target_link_human_indices": np.stack([human.ROOT_IDS, human.TIP_IDS]),
                }
            else:
                cfg |= {
                    "wrist_link_name": spec.base_body,
                    "finger_tip_link_names": list(spec.tip_sites),
                }
            # build() copies the URDF into a folder of its own that it never removes: ours.
            saved, tempfile.tempdir = tempfile.tempdir, tmp
            try:
                self._seq = RetargetingConfig.from_dict(cfg).build()
            finally:
                tempfile.tempdir = saved
        names = self._seq.joint_names
        self._idx = np.array([names.index(j) for j in hand.driving_joints])
        # DexPilot's vectors: origin / task indices into [wrist, tips in FINGERS order].
        origin, task = DexPilotOptimizer.generate_link_indices(len(FINGERS))
        self._pairs = (np.array(origin), np.array(task))

    def _reset(self) -> None:
        self._seq.reset()
        if self.kind == "dex-dexpilot":
            self._seq.optimizer.projected[:] = False  # its pinch hysteresis

    def reference(self, kp_wrist: np.ndarray) -> np.ndarray:
        """(N, 21, 3) keypoints -> (N, V, 3) the optimiser's target vectors (base frame, m)."""
        tips = tip_targets(self.hand, kp_wrist)
        if self.kind == "dex-vector":
            return tips - self.hand.root_positions[None]
        points = np.concatenate([np.zeros((tips.shape[0], 1, 3)), tips], axis=1)
        origin, task = self._pairs
        return points[:, task] - points[:, origin]

    def __call__(self, kp_wrist: np.ndarray, warm_start: bool = True) -> np.ndarray:
        """(N, 21, 3) -> (N, 6) ctrl (rad), clipped to the actuator ranges; a sequence
        warm-starts each frame from the previous one (else each starts mid-range)."""
        ref = self.reference(np.asarray(kp_wrist, dtype=np.float64).reshape(-1, 21, 3))
        out = np.empty((ref.shape[0], self.hand.n_actuators))
        for k, r in enumerate(ref):
            if k == 0 or not warm_start:
                self._reset()
            out[k] = self._seq.retarget(r)[self._idx]
        return np.clip(out, self.hand.ctrl_range[:, 0], self.hand.ctrl_range[:, 1])
