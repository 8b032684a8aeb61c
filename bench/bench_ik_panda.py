"""IK benchmark on the bare Panda (example-robot-data, TCP 0.15 m past the flange).

    .venv/bin/python bench/bench_ik_panda.py                    # 600 waypoints, 1-3 iterations
    .venv/bin/python bench/bench_ik_panda.py --waypoints 150 --iterations 2

The trajectory is `wobble_trajectory` from the home pose at 30 Hz: one Lissajous cycle with rolling
orientation over the whole trajectory, so fewer waypoints mean faster motion per waypoint.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from tcidm_core.bench.ik import bench_ik, format_table
from tcidm_core.ik.base import IKBackend, IKSettings
from tcidm_core.ik.mink_backend import MinkIK
from tcidm_core.ik.placo_backend import PlacoIK
from tcidm_core.motion import wobble_trajectory

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test fixtures' robots
from ik_robots import build_bare_panda  # noqa: E402

FPS = 30.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--waypoints", type=int, default=600)
    parser.add_argument("--iterations", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        robot = build_bare_panda(Path(tmp))
        base = IKSettings()
        T_start = MinkIK(
            robot.model, robot.joint_names, [robot.tcp_frame], base, robot.limits, robot.q_home
        ).fk(robot.q_home)[robot.tcp_frame]
        times, T = wobble_trajectory(T_start, n=args.waypoints, fps=FPS)
        speed = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) * FPS
        print(
            f"bare Panda, wobble_trajectory: {args.waypoints} waypoints at {FPS:g} Hz, "
            f"peak TCP speed {speed.max():.3f} m/s; tolerance {base.pos_tol_m * 1e3:g} mm / "
            f"{np.rad2deg(base.rot_tol_rad):g} deg; best of {args.repeats}"
        )
        rows = []
        for iterations in args.iterations:
            settings = replace(base, iterations=iterations)
            backends: dict[str, IKBackend] = {
                f"mink ({settings.solver})": MinkIK(
                    robot.model,
                    robot.joint_names,
                    [robot.tcp_frame],
                    settings,
                    robot.limits,
                    robot.q_home,
                ),
                "placo": PlacoIK(
                    robot.urdf_path,
                    robot.joint_names,
                    [robot.tcp_frame],
                    settings,
                    robot.limits,
                    robot.q_home,
                ),
            }
            targets = {robot.tcp_frame: T}
            rows += bench_ik(
                backends, robot.limits, base, times, targets, robot.q_home, args.repeats
            )
        print(format_table(rows))


if __name__ == "__main__":
    main()
