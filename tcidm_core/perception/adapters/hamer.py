"""HaMeR adapter (hand mesh recovery): the user's installed code and local checkpoint.

Calls `load_hamer(checkpoint)` of the user's copy (module `hamer.models` by default), crops the
hand box to the model's square input, normalises with the model config's mean/std, and reads
`pred_keypoints_3d` (B, 21, 3). HaMeR predicts every hand as a right hand (left crops are
flipped), so a left hand's keypoints are mirrored back. `joint_order="mano"` remaps raw MANO
joints (16 joints + 5 tips) to the MediaPipe/OpenPose order with `MANO_TO_OPENPOSE`. The result
is in the wrist frame (`tcidm_core.hands.human`), metres, as `HandState` carries it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np

from tcidm_core.errors import ConfigError, ShapeError
from tcidm_core.hands import human
from tcidm_core.perception.adapters._common import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    checkpoint_file,
    import_external,
)

HAMER_REPO = "https://github.com/geopavlakos/hamer"
MANO_TO_OPENPOSE = np.array(
    [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]
)
"""OpenPose keypoint i is MANO joint MANO_TO_OPENPOSE[i] (the published joint orders of both)."""
JOINT_ORDERS = ("openpose", "mano")


def _cfg(cfg: Any, *keys: str, default: Any) -> Any:
    node = cfg
    for k in keys:
        node = getattr(node, k, None) if not isinstance(node, dict) else node.get(k)
        if node is None:
            return default
    return node


class HamerAdapter:
    """`predict(rgb, box_xyxy, handedness)` -> (21, 3) keypoints in the wrist frame (m)."""

    def __init__(
        self,
        checkpoint: str | Path,
        module: str = "hamer.models",
        joint_order: Literal["openpose", "mano"] = "openpose",
        device: str = "cpu",
    ) -> None:
        if joint_order not in JOINT_ORDERS:
            raise ConfigError(f"HaMeR joint_order: {joint_order!r}; valid: {list(JOINT_ORDERS)}")
        import torch

        models = import_external(module, "HaMeR", "hamer", HAMER_REPO)
        path = checkpoint_file(checkpoint, "HaMeR")
        self.model, cfg = models.load_hamer(str(path))
        self.model = self.model.to(device).eval()
        self.size = int(_cfg(cfg, "MODEL", "IMAGE_SIZE", default=256))
        mean = np.asarray(_cfg(cfg, "MODEL", "IMAGE_MEAN", default=np.array(IMAGENET_MEAN) * 255))
        std = np.asarray(_cfg(cfg, "MODEL", "IMAGE_STD", default=np.array(IMAGENET_STD) * 255))
        self.mean, self.std = mean.astype(np.float32), std.astype(np.float32)
        self.joint_order = joint_order
        self.device = device
        self._torch = torch

    def crop(self, rgb: np.ndarray, box_xyxy: np.ndarray, flip: bool) -> np.ndarray:
        """Square crop around the box (1.25x its size), resized to the model input, (3, S, S)."""
        x0, y0, x1, y1 = np.asarray(box_xyxy, dtype=np.float64)
        if not (x1 > x0 and y1 > y0):
            raise ShapeError(f"hand box: expected x0 < x1 and y0 < y1 pixels, got {box_xyxy}")
        c = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        half = 0.625 * max(x1 - x0, y1 - y0)
        src = np.array([c + [-half, -half], c + [half, -half], c + [-half, half]], np.float32)
        s = self.size
        dst = np.array([[0, 0], [s - 1, 0], [0, s - 1]], np.float32)
        patch = cv2.warpAffine(rgb, cv2.getAffineTransform(src, dst), (s, s))
        if flip:
            patch = patch[:, ::-1]
        return ((patch.astype(np.float32) - self.mean) / self.std).transpose(2, 0, 1)

    def predict(self, rgb: np.ndarray, box_xyxy: np.ndarray, handedness: str) -> np.ndarray:
        frame = np.asarray(rgb)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ShapeError(f"frame: expected (H, W, 3) RGB, got {frame.shape}")
        right = handedness == "right"
        torch = self._torch
        img = torch.from_numpy(np.ascontiguousarray(self.crop(frame, box_xyxy, not right)))
        batch = {"img": img[None].to(self.device), "right": torch.tensor([float(right)])}
        with torch.inference_mode():
            out = self.model(batch)
        kp = out["pred_keypoints_3d"][0].detach().cpu().numpy().astype(np.float64)
        if kp.shape != (21, 3):
            raise ShapeError(f"HaMeR pred_keypoints_3d: expected (21, 3), got {kp.shape}")
        if self.joint_order == "mano":
            kp = kp[MANO_TO_OPENPOSE]
        if not right:
            kp = human.mirror(kp)
        T = human.wrist_frame(kp, handedness)
        return (kp - T[:3, 3]) @ T[:3, :3]
