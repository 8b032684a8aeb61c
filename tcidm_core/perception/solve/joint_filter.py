"""Constant-velocity Kalman filter on an arm's joint positions (rad) and velocities (rad/s).

The silhouette fit observes some joint directions well (the shoulder swings the whole arm) and
others hardly at all (the wrist's roll when the tool looks alike from both sides, motion along the
line of sight). A fixed prior about an extrapolated pose either holds the well-observed directions
back or lets the poorly observed ones wander. The filter carries each direction's own uncertainty
from frame to frame: the Gauss-Newton fit is weighed against the predicted joints' information,
and the fit's information (its normal matrix) updates the state's covariance.

The whole video is at hand, so `smoothed` runs the Rauch-Tung-Striebel pass backwards over the
filtered states: each frame's joints then also draw on the frames after it.
"""

from __future__ import annotations

import numpy as np


class JointFilter:
    """State: joint positions q (n,) rad and velocities v (n,) rad/s, covariance P (2n, 2n).

    `accel_rad_s2`: standard deviation of each joint's acceleration (white noise, rad/s^2);
    `dt_s`: time between frames (s); `velocity0_rad_s`: standard deviation of the velocities at
    the start (the positions start known to `position0_rad`)."""

    def __init__(
        self,
        q0: np.ndarray,
        dt_s: float,
        accel_rad_s2: float,
        velocity0_rad_s: float,
        position0_rad: float = 1e-4,
    ) -> None:
        n = q0.size
        self.q = np.asarray(q0, float).copy()
        self.v = np.zeros(n)
        self.P = np.diag(np.r_[np.full(n, position0_rad**2), np.full(n, velocity0_rad_s**2)])
        self.dt_s = dt_s
        self.F = np.eye(2 * n)
        self.F[:n, n:] = dt_s * np.eye(n)
        g = np.r_[np.full(n, 0.5 * dt_s**2), np.full(n, dt_s)]
        self.Q = accel_rad_s2**2 * np.outer(g, g) * np.tile(np.eye(n), (2, 2))
        self._P_pred = self.P
        self._x_pred = np.r_[self.q, self.v]
        self.history: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        """Per update: the predicted state (2n,) and covariance, then the filtered ones."""

    def reset(self, q: np.ndarray, position_rad: float, velocity_rad_s: float) -> None:
        """Restart at joints `q` (rad), at rest, with these standard deviations."""
        n = self.q.size
        self.q, self.v = np.asarray(q, float).copy(), np.zeros(n)
        self.P = np.diag(np.r_[np.full(n, position_rad**2), np.full(n, velocity_rad_s**2)])
        self.history = []

    def stop(self, velocity_rad_s: float) -> None:
        """The joints' velocities back to rest with this standard deviation, their correlation
        with the positions dropped (after a re-acquisition jump that the velocities must not
        take for motion); replaces the last record."""
        n = self.q.size
        self.v = np.zeros(n)
        self.P[n:, :] = 0.0
        self.P[:, n:] = 0.0
        self.P[n:, n:] = np.eye(n) * velocity_rad_s**2
        self.record()

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """The next frame's predicted joints (n,) rad and their information matrix (n, n)
        rad^-2 (the inverse of their predicted covariance)."""
        n = self.q.size
        self._P_pred = self.F @ self.P @ self.F.T + self.Q
        self._x_pred = self.F @ np.r_[self.q, self.v]
        q_pred = self.q + self.dt_s * self.v
        return q_pred, np.linalg.inv(self._P_pred[:n, :n])

    def update(self, q_pred: np.ndarray, q: np.ndarray, info_meas: np.ndarray | None) -> None:
        """Take the fitted joints `q` (n,) rad, fitted from `q_pred` with measurement
        information `info_meas` (n, n) rad^-2 (None: nothing was seen, the prediction stands)."""
        n = self.q.size
        P = self._P_pred
        info_pred = np.linalg.inv(P[:n, :n])
        gain = P[:, :n] @ info_pred  # (2n, n): how the whole state moves with q
        x = np.r_[q_pred, self.v] + gain @ (np.asarray(q, float) - q_pred)
        if info_meas is not None:
            P_qq = np.linalg.inv(info_pred + info_meas)
            P = P - gain @ (P[:n, :n] - P_qq) @ gain.T
        self.P = 0.5 * (P + P.T)
        self.q, self.v = x[:n], x[n:]
        self.record()

    def record(self) -> None:
        """Store this step's prediction and the filtered state for `smoothed` (again after a
        change to the state, such as damping the velocity: the last record is replaced)."""
        entry = (self._x_pred, self._P_pred, np.r_[self.q, self.v], self.P.copy())
        if self.history and self.history[-1][0] is self._x_pred:
            self.history[-1] = entry
        else:
            self.history.append(entry)

    def smoothed(self) -> np.ndarray:
        """The joints (updates, n) rad of every recorded update, smoothed backwards
        (Rauch-Tung-Striebel) over the whole sequence."""
        if not self.history:
            return np.zeros((0, self.q.size))
        n = self.q.size
        x_s, P_s = self.history[-1][2], self.history[-1][3]
        out = [x_s[:n]]
        for k in range(len(self.history) - 2, -1, -1):
            _, _, x_f, P_f = self.history[k]
            x_p, P_p = self.history[k + 1][0], self.history[k + 1][1]
            C = np.linalg.solve(P_p, self.F @ P_f).T  # P_f F^T P_p^-1 (P_p symmetric)
            x_s = x_f + C @ (x_s - x_p)
            P_s = P_f + C @ (P_s - P_p) @ C.T
            out.append(x_s[:n])
        return np.array(out[::-1])
