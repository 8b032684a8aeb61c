"""Optimisation retargeter: QP IK through mink on the hand's own MJCF.

Per pose: position-only `FrameTask`s pull each fingertip site to its target (`targets.py`), the
hand's joint couplings are hard equality constraints (`EqualityConstraintTask` passed as
`constraints`), joint ranges are `ConfigurationLimit`s. Iterates until the step is small. This is
the reference retargeter and the labeller of the learned one's training data.
"""

from __future__ import annotations

import mink
import numpy as np

from tcidm_core.hands.robot_hand import RobotHand
from tcidm_core.hands.targets import tip_targets


class OptimisationRetargeter:
    """Keypoints (wrist frame) -> actuator ctrl (rad) of one robot hand."""

    kind = "optimisation"

    def __init__(
        self,
        hand: RobotHand,
        max_iterations: int = 40,
        step_tol_rad: float = 1e-4,
        damping: float = 1e-3,
        solver: str = "daqp",
    ) -> None:
        self.hand = hand
        self.max_iterations = max_iterations
        self.step_tol_rad = step_tol_rad
        self.damping = damping
        self.solver = solver
        model = hand.model
        self.configuration = mink.Configuration(model)
        self.tasks = [
            mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=0.0, lm_damping=1e-3)
            for site in hand.spec.tip_sites
        ]
        self.constraints = [mink.EqualityConstraintTask(model, cost=1.0)] if model.neq else []
        self.limits = [mink.ConfigurationLimit(model)]
        self._q_open = hand.qpos_from_ctrl(hand.ctrl_range[:, 0])
        self._qadr = np.array([model.joint(j).qposadr[0] for j in hand.driving_joints])

    def solve_one(self, kp_wrist: np.ndarray, q_init: np.ndarray | None = None) -> np.ndarray:
        """One pose (21, 3) -> (6,) ctrl; starts from `q_init` (full qpos) or the open hand."""
        targets = tip_targets(self.hand, kp_wrist)[0]
        cfg = self.configuration
        cfg.update(self._q_open if q_init is None else q_init)
        for task, p in zip(self.tasks, targets):
            task.set_target(mink.SE3.from_translation(p))
        for _ in range(self.max_iterations):
            v = mink.solve_ik(
                cfg,
                self.tasks,
                dt=1.0,
                solver=self.solver,
                damping=self.damping,
                limits=self.limits,
                constraints=self.constraints,
            )
            cfg.integrate_inplace(v, 1.0)
            if np.max(np.abs(v)) < self.step_tol_rad:
                break
        lo, hi = self.hand.ctrl_range[:, 0], self.hand.ctrl_range[:, 1]
        return np.clip(cfg.q[self._qadr], lo, hi)

    def __call__(self, kp_wrist: np.ndarray, warm_start: bool = True) -> np.ndarray:
        """(N, 21, 3) -> (N, 6) ctrl; a sequence warm-starts each pose from the previous one."""
        kp = np.asarray(kp_wrist, dtype=np.float64).reshape(-1, 21, 3)
        out = np.empty((kp.shape[0], self.hand.n_actuators))
        q: np.ndarray | None = None
        for k in range(kp.shape[0]):
            out[k] = self.solve_one(kp[k], q)
            q = self.configuration.q.copy() if warm_start else None
        return out
