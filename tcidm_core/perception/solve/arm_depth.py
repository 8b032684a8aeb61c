"""The whole arm fitted to per-frame depth in joint space, for frames where the tool is hidden.

A gripper seen only in part (behind an occluder, its fingers lost in a learned depth map's blur)
leaves its approach axis free: its model can slide up onto the wrist, whose surface continues
the hand's, and the depth still confirms it. The arm's links are large, rarely hidden, and hang
from a base whose pose in the camera is known, so their depth fixes the wrist through the
kinematic chain. `ArmDepthFit` follows the tool's confirmed poses by damped least squares and,
when the tool's tracks are gone, fits the joints (rad) to the depth of everything the arm moves
(projective point-to-plane ICP, each point's Jacobian from MuJoCo).

Frames: points in the base frame (m); the camera is OpenCV optical.
"""

from __future__ import annotations

import cv2
import numpy as np

from tcidm_core.camera import PinholeCamera
from tcidm_core.embodiment import Embodiment
from tcidm_core.perception.depth.imaging import erode
from tcidm_core.perception.solve.arm_chain import ArmModel
from tcidm_core.perception.solve.tool_model import ToolModel


class ArmDepthFit:
    """One arm's joints (rad) through a video with per-frame metric depth.

    `pixels`: depth samples per fit; `iterations`: Gauss-Newton steps; `prior_rad`: standard
    deviation of each joint about where the fit starts; `margin_px`: mask erosion (learned depth
    smears at the links' edges; for 640 px wide frames)."""

    def __init__(
        self,
        embodiment: Embodiment,
        tool: str,
        tool_models: list[ToolModel],
        camera: PinholeCamera,
        q0: np.ndarray,
        pixels: int = 300,
        iterations: int = 6,
        prior_rad: float = 0.05,
        margin_px: float = 4.0,
        seed: int = 0,
    ) -> None:
        self.arm = ArmModel(embodiment, tool, tool_models)
        self.camera = camera
        self.q = np.asarray(q0, float)[self.arm.joint_index].copy()
        self.pixels = pixels
        self.iterations = iterations
        self.prior_rad = prior_rad
        self.margin_px = margin_px * camera.width / 640.0
        self.support = 0.0
        """Share of the arm's unoccluded sampled pixels that the depth confirmed in the last fit."""
        self.rng = np.random.default_rng(seed + 7)

    def follow(self, T_base_tcp: np.ndarray, level: int, steps: int = 3) -> None:
        """Move the joints towards a TCP pose (damped least squares from the current joints: the
        redundant ones stay where they were)."""
        arm = self.arm
        q = self.q
        for _ in range(steps):
            arm.set(q, level)
            T = arm.T_base_tcp()
            rvec, _ = cv2.Rodrigues(T_base_tcp[:3, :3] @ T[:3, :3].T)
            err = np.concatenate([T_base_tcp[:3, 3] - T[:3, 3], rvec.ravel()])
            if np.linalg.norm(err) < 1e-5:
                break
            J = arm.tcp_jacobian()
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
            q = np.clip(q + dq, arm.lower, arm.upper)
        self.q = q

    def fit(self, depth_m: np.ndarray, level: int) -> np.ndarray:
        """The TCP pose (4x4, base frame) of the joints fitted to this frame's depth (H, W, m)
        from the current joints, with a prior about them; sets `support`."""
        arm, cam = self.arm, self.camera
        q_start = self.q.copy()
        q = q_start.copy()
        arm.set(q, level)
        self.support = 0.0
        box = arm.box(cam, 4.0)
        if box is None:
            return arm.T_base_tcp()
        x0, y0, _, _ = box
        ys, xs = np.nonzero(erode(arm.mask(cam, box) > 0, self.margin_px))
        if ys.size < 50:
            return arm.T_base_tcp()
        pick = self.rng.choice(ys.size, min(self.pixels, ys.size), replace=False)
        uv = np.column_stack([xs[pick] + x0, ys[pick] + y0]).astype(np.float64)
        z = depth_m[ys[pick] + y0, xs[pick] + x0].astype(np.float64)
        x_obs = cam.to_base(cam.backproject(uv, z))
        # A joint's prior weighs as many 1 mm residuals per prior_rad as samples are drawn.
        w_prior = 1e-6 * self.pixels / self.prior_rad**2
        view = cam.T_base_camera[:3, 2]
        for it in range(self.iterations):
            arm.set(q, level)
            X, body, normals = arm.raycast(cam, uv)
            z_mod = np.where(body >= 0, (X - cam.T_base_camera[:3, 3]) @ view, 0.0)
            gate = max(0.006, 0.03 * 0.6**it)  # coarse to fine: shed held objects and occluders
            ok = (body >= 0) & (z > 0) & (np.abs(z - z_mod) < gate)
            seen = (body >= 0) & (z > 0) & (z > z_mod - gate)
            self.support = float(ok.sum() / max(1, seen.sum()))
            if ok.sum() < 30:
                break
            n = normals[ok]
            r = np.sum(n * (x_obs[ok] - X[ok]), axis=1)
            w = np.minimum(1.0, 0.003 / np.maximum(np.abs(r), 1e-9))
            J = np.einsum("ni,nij->nj", n, arm.point_jacobians(X[ok], body[ok]))
            A = (J * w[:, None]).T @ J + w_prior * np.eye(q.size)
            b = (J * w[:, None]).T @ r + w_prior * (q_start - q)
            dq = np.clip(np.linalg.solve(A, b), -0.05, 0.05)
            q = np.clip(q + dq, arm.lower, arm.upper)
            if np.abs(dq).max() < 1e-5:
                break
        arm.set(q, level)
        self.q = q
        return arm.T_base_tcp()
