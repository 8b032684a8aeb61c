"""Ray tasks: a local Ray run equals the serial run, a failed task is reported and the others
finish, `tcidm batch` over rendered bundles on 2 workers writes what `--serial` writes.

One local Ray (2 CPUs) serves the whole module; `map_tasks` and `tcidm batch` reuse it.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.cli import main
from tcidm_core.errors import (
    ClusterError,
    MissingDependencyError,
    TaskFailedError,
    TcidmError,
    UnknownToolError,
)
from tcidm_core.parallel import RAY_INSTALL, map_tasks, ray_available, ray_session
from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.tool_plan import ToolPlan

needs_ray = pytest.mark.skipif(not ray_available(), reason=f"Ray is not installed: {RAY_INSTALL}")
# Two tiny clips of the pick (4 frames at 160x120): seeds whose tool covers enough pixels.
CLIPS = [RenderOptions(seed=s, width=160, height=120, start_s=2.5, max_frames=4) for s in (2, 3)]


def tcp_of_fk(q_offset_rad: float) -> dict[str, object]:
    """A tiny deterministic task: Franka forward kinematics at home + an offset, and the process."""
    robot = load_registry().create("franka_2f85")
    T_base_tcp = robot.fk(robot.home_q + q_offset_rad)["gripper"]
    return {"T_base_tcp": T_base_tcp, "pid": os.getpid(), "gl": os.environ.get("MUJOCO_GL")}


def fails_on_negative(q_offset_rad: float) -> dict[str, object]:
    if q_offset_rad < 0:
        raise UnknownToolError(f"offset {q_offset_rad} rad is negative; expected >= 0")
    return tcp_of_fk(q_offset_rad)


def sleep_interval(seconds: float) -> tuple[float, float, int]:
    """Sleep; the wall-clock interval (s since the epoch) and the process that slept."""
    start = time.time()
    time.sleep(seconds)
    return start, time.time(), os.getpid()


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    if not ray_available():
        pytest.skip(f"Ray is not installed: {RAY_INSTALL}")
    with ray_session(workers=2, env_vars={"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}):
        yield


@pytest.fixture(scope="module")
def bundles(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of 2 good bundles and one whose video is missing (`tcidm run` fails on it)."""
    folder = tmp_path_factory.mktemp("batch") / "bundles"
    franka = load_registry().create("franka_2f85")
    for options in CLIPS:
        render_bundle(franka, folder / f"seed{options.seed}", options)
    broken = folder / "seed3_no_video"
    shutil.copytree(folder / "seed3", broken)
    (broken / "video.mp4").unlink()
    return folder


@needs_ray
def test_local_ray_run_equals_the_serial_run(local_ray: None) -> None:
    offsets = [0.0, 0.1]
    on_ray = map_tasks(tcp_of_fk, offsets, workers=2, progress=None)
    serial = map_tasks(tcp_of_fk, offsets, serial=True, progress=None)
    assert [r.label for r in on_ray] == ["0.0", "0.1"]
    for a, b in zip(on_ray, serial):
        assert a.ok and b.ok
        np.testing.assert_array_equal(a.unwrap()["T_base_tcp"], b.unwrap()["T_base_tcp"])
        assert a.unwrap()["pid"] != os.getpid(), "the Ray task ran in this process"
        assert a.unwrap()["gl"] == os.environ.get("MUJOCO_GL", "egl")
    moved = serial[1].unwrap()["T_base_tcp"][:3, 3] - serial[0].unwrap()["T_base_tcp"][:3, 3]  # type: ignore[index]
    assert np.linalg.norm(moved) > 0.01, (
        "the offset must move the TCP for the test to mean anything"
    )


@needs_ray
def test_a_failed_task_is_reported_and_the_others_finish(local_ray: None) -> None:
    results = map_tasks(fails_on_negative, [-0.1, 0.0], labels=["bad", "good"], progress=None)
    bad, good = results
    assert not bad.ok and bad.error is not None and bad.label == "bad"
    assert bad.error.type == "UnknownToolError" and bad.error.bad_input
    assert "offset -0.1 rad is negative" in bad.error.message
    assert "fails_on_negative" in bad.error.traceback
    with pytest.raises(TaskFailedError, match="task bad: UnknownToolError: offset -0.1"):
        bad.unwrap()
    assert good.ok and good.unwrap()["T_base_tcp"].shape == (4, 4)  # type: ignore[union-attr]


@needs_ray
@pytest.mark.parametrize("workers", [1, 2])
def test_workers_bound_the_tasks_running_at_once(local_ray: None, workers: int) -> None:
    results = map_tasks(sleep_interval, [0.4] * 4, workers=workers, progress=None)
    intervals = [r.unwrap()[:2] for r in results]
    at_once = max(sum(s <= t < e for s, e in intervals) for t, _ in intervals)
    assert at_once == workers, intervals
    if workers == 2:
        assert len({r.unwrap()[2] for r in results}) == 2, "2 workers ran in 2 processes"


def test_serial_failure_of_a_bug_is_not_bad_input() -> None:
    (result,) = map_tasks(np.linalg.inv, [np.zeros((3, 3))], labels=["singular"], serial=True)
    assert result.error is not None and result.error.type == "LinAlgError"
    assert not result.error.bad_input


def test_without_ray_the_error_names_the_install_command(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(MissingDependencyError, match=r'pip install -e "\.\[ray\]"'):
        map_tasks(tcp_of_fk, [0.0], progress=None)
    assert map_tasks(tcp_of_fk, [0.0], serial=True, progress=None)[0].ok


@needs_ray
def test_an_address_without_a_cluster_is_a_one_line_error(
    bundles: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as probe:  # a loopback port that nothing listens on
        probe.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{probe.getsockname()[1]}"
    with pytest.raises(ClusterError, match=f"--address {address}: nothing accepts connections"):
        with ray_session(address=address):
            pass
    out = tmp_path / "out"
    argv = ["batch", str(bundles), "--embodiment", "franka_2f85", "--out", str(out)]
    assert main([*argv, "--address", address]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcidm: error: --address") and "\n" not in err, err
    assert not out.exists(), "nothing written when the cluster cannot be joined"


def test_bad_worker_count_is_an_error() -> None:
    with pytest.raises(TcidmError, match="workers=0: expected an integer >= 1"):
        map_tasks(tcp_of_fk, [0.0], workers=0)


@needs_ray
def test_batch_on_two_workers_writes_what_serial_writes(
    local_ray: None, bundles: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    outs = {mode: tmp_path / mode for mode in ("ray", "serial")}
    base = ["batch", str(bundles), "--embodiment", "franka_2f85"]
    assert main([*base, "--out", str(outs["ray"]), "--workers", "2"]) == 2
    assert main([*base, "--out", str(outs["serial"]), "--serial"]) == 2
    printed = capsys.readouterr().out
    assert "seed3_no_video" in printed and "FAILED" in printed
    for out in outs.values():
        rows = {r["name"]: r for r in json.loads((out / "batch.json").read_text())["bundles"]}
        assert list(rows) == ["seed2", "seed3", "seed3_no_video"]
        broken = rows["seed3_no_video"]
        assert not broken["ok"] and broken["bad_input"] and "video" in broken["error"]
        assert not (out / "seed3_no_video").exists() or not any((out / "seed3_no_video").iterdir())
        for name in ("seed2", "seed3"):
            assert rows[name]["ok"] and rows[name]["frames"] == 4 and rows[name]["ms_per_frame"] > 0
            for f in ("tool_plan.json", "joint_plan.npz", "report.json", "overlay.mp4"):
                assert (out / name / f).is_file(), out / name / f
    for name in ("seed2", "seed3"):
        on_ray = ToolPlan.load(outs["ray"] / name / "tool_plan.json").tools[0]
        serial = ToolPlan.load(outs["serial"] / name / "tool_plan.json").tools[0]
        # Worker processes may run other BLAS / torch thread counts: equal to rounding.
        np.testing.assert_allclose(on_ray.T_base_tcp, serial.T_base_tcp, atol=1e-9)
        np.testing.assert_allclose(
            on_ray.effector.aperture_m, serial.effector.aperture_m, atol=1e-7
        )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "no bundles given"),
        (["/nonexistent/bundle"], "bundle /nonexistent/bundle: no such folder"),
    ],
)
def test_batch_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["batch", *argv, "--embodiment", "franka_2f85", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("tcidm: error: ") and "\n" not in err, err
    assert message in err, err


def test_batch_rejects_a_folder_without_bundles(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "empty").mkdir()
    code = main(
        [
            "batch",
            str(tmp_path / "empty"),
            "--embodiment",
            "franka_2f85",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2 and "neither a plan bundle" in capsys.readouterr().err


@needs_ray
def test_meta_world_episodes_on_ray_equal_the_serial_run(local_ray: None, tmp_path: Path) -> None:
    from tcidm_core.metaworld import INSTALL, available

    if not available():
        pytest.skip(f"metaworld is not installed; install it with: {INSTALL}")
    from tcidm_core.metaworld.bench import EpisodeSpec, run_episodes

    def specs(folder: str) -> list[EpisodeSpec]:
        return [
            EpisodeSpec(
                "reach-v3",
                seed,
                "corner",
                "f0",
                str(tmp_path / folder / str(seed)),
                ("expert", "oracle"),
                64,
                64,
            )
            for seed in (0, 1)
        ]

    serial = run_episodes(specs("serial"), workers=1)
    on_ray = run_episodes(specs("ray"), workers=2)
    keys = ("task", "seed", "expert", "expert_step", "oracle", "oracle_step", "oracle_track_mm")
    assert all("error" not in row for row in serial + on_ray)
    assert [[r[k] for k in keys] for r in on_ray] == [[r[k] for k in keys] for r in serial]
    assert all(r["oracle"] for r in serial)
