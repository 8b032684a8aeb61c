"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before any test module imports MuJoCo (offscreen)

import pytest  # noqa: E402
from ik_robots import ArmIKRobot, build_bare_panda  # noqa: E402


def build_panda_ik_robot(tmp_dir: Path) -> ArmIKRobot:
    """The one robot the IK tests run on: a Panda with a TCP frame `tcp` (MJCF site + URDF link).

    Point this at another arm (e.g. the Franka + 2F-85 plugin model) to run the IK tests on it;
    the tests only use the fields of `ArmIKRobot`.
    """
    return build_bare_panda(tmp_dir)


@pytest.fixture(scope="session")
def panda_ik(tmp_path_factory: pytest.TempPathFactory) -> ArmIKRobot:
    return build_panda_ik_robot(tmp_path_factory.mktemp("panda_ik"))
