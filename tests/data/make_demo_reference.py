"""Write `demo_reference.npz`: a demo-scene bundle of the code before the randomized family.

    PYTHONPATH=<checkout of commit 6381a61> MUJOCO_GL=egl .venv/bin/python \
        tests/data/make_demo_reference.py tests/data/demo_reference.npz

`test_scenes.test_demo_scene_is_the_one_before_the_randomized_family` renders the same options
with the current code and compares: the scene JSON, camera, frame-0 depth and RGB, joints.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth, RenderOptions, render_bundle

OPTIONS = {"seed": 7, "width": 160, "height": 120, "start_s": 3.0, "max_frames": 4}


def main(out: Path) -> None:
    franka = load_registry().create("franka_2f85")
    with tempfile.TemporaryDirectory() as tmp:
        bundle = render_bundle(franka, Path(tmp) / "b", RenderOptions(**OPTIONS, occluder=True))
        gt = GroundTruth.load(bundle)
        meta = json.loads((bundle / "meta.json").read_text())
        cap = cv2.VideoCapture(str(bundle / "video.mp4"))
        ok, frame0 = cap.read()
        cap.release()
        assert ok
        np.savez_compressed(
            out,
            options=json.dumps(OPTIONS),
            scene=json.dumps(gt.scene, sort_keys=True),
            meta=json.dumps(meta, sort_keys=True),
            depth0=np.load(bundle / "depth0.npy", allow_pickle=False),
            frame0_bgr=frame0,
            q=gt.q,
            T_base_tcp=gt.T_base_tcp,
        )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
