"""Pinhole cameras in the OpenCV optical convention (x right, y down, z forward).

`T_base_camera` maps camera coordinates to the robot base frame (metres). MuJoCo cameras look along
their -z axis with +y up: R_mujoco = R_opencv @ diag(1, -1, -1). A MuJoCo render of a camera with
vertical field of view `fovy` has fx = fy = (H / 2) / tan(fovy / 2) and principal point
(W / 2 - 0.5, H / 2 - 0.5) in pixel-centre coordinates.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from tcidm_core.errors import PlanValidationError
from tcidm_core.validate import as_array, check_poses

CV_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class PinholeCamera:
    width: int
    height: int
    K: np.ndarray
    T_base_camera: np.ndarray

    def __post_init__(self) -> None:
        K = as_array(self.K, (3, 3), "camera.K")
        if not (K[0, 0] > 0 and K[1, 1] > 0) or abs(K[2, 2] - 1) > 1e-9 or np.any(K[2, :2] != 0):
            raise PlanValidationError(
                f"camera.K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got "
                f"{K.tolist()}"
            )
        T = as_array(self.T_base_camera, (4, 4), "camera.T_base_camera")
        check_poses(T[None], "camera.T_base_camera", tol=1e-5)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "T_base_camera", T)

    @classmethod
    def from_fovy(
        cls, width: int, height: int, fovy_deg: float, T_base_camera: np.ndarray
    ) -> PinholeCamera:
        """The camera MuJoCo renders for a vertical field of view `fovy_deg`."""
        f = 0.5 * height / np.tan(0.5 * np.deg2rad(fovy_deg))
        K = np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1.0]])
        return cls(width, height, K, T_base_camera)

    @classmethod
    def look_at(
        cls,
        width: int,
        height: int,
        fovy_deg: float,
        eye_base: np.ndarray,
        target_base: np.ndarray,
        up_base: tuple[float, float, float] = (0.0, 0.0, 1.0),
    ) -> PinholeCamera:
        """A camera at `eye_base` whose optical axis passes through `target_base`."""
        z = np.asarray(target_base, float) - np.asarray(eye_base, float)
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up_base, float))
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, y, z])
        T[:3, 3] = eye_base
        return cls.from_fovy(width, height, fovy_deg, T)

    @property
    def fovy_deg(self) -> float:
        return float(np.rad2deg(2 * np.arctan(0.5 * self.height / self.K[1, 1])))

    @property
    def T_camera_base(self) -> np.ndarray:
        return self._T_camera_base.copy()

    @functools.cached_property
    def _T_camera_base(self) -> np.ndarray:
        T = np.eye(4)
        R = self.T_base_camera[:3, :3]
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ self.T_base_camera[:3, 3]
        return T

    def project(self, p_base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and camera z-depth (N,) of base-frame points (N, 3)."""
        T = self._T_camera_base
        p_cam = p_base @ T[:3, :3].T + T[:3, 3]
        z = p_cam[:, 2]
        uv = (p_cam[:, :2] / np.maximum(z, 1e-9)[:, None]) * [self.K[0, 0], self.K[1, 1]]
        uv += [self.K[0, 2], self.K[1, 2]]
        return uv, z

    def backproject(self, uv: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) of pixels `uv` (N, 2) at z-depths `z` (N,)."""
        x = (uv[:, 0] - self.K[0, 2]) / self.K[0, 0] * z
        y = (uv[:, 1] - self.K[1, 2]) / self.K[1, 1] * z
        return np.column_stack([x, y, z])

    def to_base(self, p_camera: np.ndarray) -> np.ndarray:
        return p_camera @ self.T_base_camera[:3, :3].T + self.T_base_camera[:3, 3]

    def mujoco_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and wxyz quaternion of the equivalent MuJoCo camera in the base frame."""
        quat = np.zeros(4)
        R = self.T_base_camera[:3, :3] @ CV_FROM_MUJOCO
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).reshape(-1))
        return self.T_base_camera[:3, 3].copy(), quat

    def add_to_spec(self, spec: mujoco.MjSpec, name: str) -> None:
        """Add this camera to `spec` (square pixels, centred principal point as MuJoCo renders)."""
        pos, quat = self.mujoco_pose()
        spec.worldbody.add_camera(name=name, pos=pos, quat=quat, fovy=self.fovy_deg)
