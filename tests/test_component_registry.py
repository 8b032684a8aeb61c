"""IK backends, hand retargeters and benchmarks are registered through hooks and picked by name
(from the config, or `tcidm bench NAME`): the built-in ones by the in-tree plugins `ik_backends`,
`retargeters` and `benchmarks`, a third-party one by a throwaway distribution on the path."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.errors import ConfigError
from tcidm_core.ik.mink_backend import MinkIK
from tcidm_core.ik.placo_backend import PlacoIK
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import Registry, load_registry
from tcidm_core.tool_plan import ToolPlan

THIRD_PARTY = '''
"""An out-of-tree IK backend that holds the start pose, and a retargeter that always closes."""
from pathlib import Path

import numpy as np

from tcidm_core.hookspecs import hookimpl
from tcidm_core.ik.mink_backend import MinkIK
from tcidm_core.registry import ComponentEntry, IKBackendEntry

CALLS = Path(__file__).with_suffix(".calls")


class HoldIK:
    """Never moves: every waypoint is the start configuration (FK through mink)."""

    def __init__(self, embodiment):
        self.joint_names = embodiment.joint_names
        self._fk = MinkIK(
            embodiment.ik_model,
            embodiment.joint_names,
            [a.tcp_site for a in embodiment.arms],
            embodiment.config.ik,
            embodiment.limits,
            embodiment.home_q,
        )

    def fk(self, q):
        return self._fk.fk(q)

    def solve_raw(self, targets, dt_s, q_start):
        with CALLS.open("a") as f:
            f.write(f"{len(dt_s)}\\n")
        return np.repeat(np.asarray(q_start, dtype=float)[None], len(dt_s), axis=0)


class Fist:
    kind = "fist"

    def __init__(self, hand, weights):
        self.hand = hand

    def __call__(self, kp_wrist, warm_start=True):
        n = np.asarray(kp_wrist).reshape(-1, 21, 3).shape[0]
        return np.repeat(self.hand.ctrl_from_closure(np.ones(6))[None], n, axis=0)


@hookimpl
def tcidm_register_ik_backends(register):
    register(IKBackendEntry("hold", HoldIK, "holds the start pose", frames="site"))


@hookimpl
def tcidm_register_retargeters(register):
    register(ComponentEntry("fist", Fist, "always a closed hand"))


def bench_hold(registry, args):
    """How far the held pose is from a wobble about the embodiment's home TCP (a table)."""
    from tcidm_core.motion import wobble_trajectory
    from tcidm_core.tool_plan import ToolPlan

    robot = registry.create(args.embodiment, overrides=["ik.backend=hold"])
    start = robot.fk(robot.home_q)["gripper"]
    times, poses = wobble_trajectory(start, n=args.waypoints, fps=30.0)
    plan = robot.solve(ToolPlan.single("gripper", times, poses), q0=robot.home_q)
    return f"hold | {args.embodiment} | max residual {1000 * plan.ik_pos_err_m.max():.1f} mm"


@hookimpl
def tcidm_register_benchmarks(register):
    register(ComponentEntry("hold", bench_hold, "the hold backend's residuals"))
'''


@pytest.fixture
def third_party(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Registry]:
    """A throwaway distribution `hold-ik` (entry point `hold_ik`) on the path, and the registry
    that finds it through the `tcidm` entry-point group."""
    site = tmp_path / "site"
    info = site / "hold_ik-0.0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hold-ik\nVersion: 0.0.1\n")
    (info / "entry_points.txt").write_text("[tcidm]\nhold_ik = hold_ik_plugin\n")
    (site / "hold_ik_plugin.py").write_text(THIRD_PARTY)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "hold_ik_plugin", raising=False)  # this test's copy
    for var in ("TCIDM_PLUGINS", "TCIDM_STRICT_PLUGINS"):
        monkeypatch.delenv(var, raising=False)
    return site, load_registry(strict=True)


def test_the_built_in_backends_and_retargeters_load_through_their_hooks() -> None:
    registry = load_registry()
    records = {p.name: p for p in registry.plugins}
    assert records["ik_backends"].error is None
    assert records["ik_backends"].registered == ["ik_backend:mink", "ik_backend:placo"]
    assert records["ik_backends"].target == "tcidm_core.ik.plugin"
    assert records["retargeters"].registered == ["retargeter:learned", "retargeter:optimisation"]
    assert records["benchmarks"].target == "tcidm_core.bench.plugin"
    assert sorted(registry.benchmarks) == [
        "gripper-head",
        "hands",
        "ik",
        "metaworld",
        "parallel",
        "perception",
        "pick-place",
        "retarget",
    ]
    assert registry.ik_backend("mink").frames == "site"
    assert registry.ik_backend("placo").frames == "link"
    mink = registry.create("franka_2f85")
    placo = registry.create("franka_2f85", overrides=["ik.backend=placo"])
    assert isinstance(mink.ik_backend, MinkIK) and isinstance(placo.ik_backend, PlacoIK)
    assert mink.tcp_frame("gripper") == "tcp" and placo.tcp_frame("gripper") == "tcp"
    np.testing.assert_allclose(
        mink.fk(mink.home_q)["gripper"], placo.fk(placo.home_q)["gripper"], atol=1e-6
    )


def test_an_unknown_backend_or_retargeter_is_one_line_listing_the_registered_names() -> None:
    registry = load_registry()
    with pytest.raises(ConfigError) as info:
        registry.create("franka_2f85", overrides=["ik.backend=ikfast"])
    assert (
        str(info.value) == "[ik].backend: 'ikfast' is not an IK backend; valid: ['mink', 'placo']"
    )
    with pytest.raises(ConfigError) as info:
        registry.create("inspire_rh56", overrides=["effector.retargeter=dex"])
    message = str(info.value)
    assert "\n" not in message and "'dex'" in message
    assert message.endswith("valid: ['learned', 'optimisation']")


def test_a_registry_without_the_ik_plugin_says_so() -> None:
    registry = load_registry(only=["franka_2f85"])
    with pytest.raises(ConfigError, match=r"'mink' is not an IK backend; valid: \['\(none loaded"):
        registry.create("franka_2f85")


def test_a_third_party_ik_backend_is_used_by_name(third_party: tuple[Path, Registry]) -> None:
    site, registry = third_party
    record = next(p for p in registry.plugins if p.name == "hold_ik")
    assert (record.distribution, record.error) == ("hold-ik", None)
    assert record.registered == ["ik_backend:hold", "retargeter:fist", "benchmark:hold"]
    robot = registry.create("franka_2f85", overrides=["ik.backend=hold"])
    assert type(robot.ik_backend).__name__ == "HoldIK"
    start = robot.fk(robot.home_q)["gripper"]
    times, poses = wobble_trajectory(start, n=30, fps=30.0)
    plan = robot.solve(ToolPlan.single("gripper", times, poses), q0=robot.home_q)
    assert (site / "hold_ik_plugin.calls").read_text().split() == ["29"]
    np.testing.assert_allclose(plan.q, np.repeat(robot.home_q[None], 30, axis=0))
    # The residuals are the core's, from the backend's FK of what it returned: the wobble moves
    # away from the held pose, so those waypoints are flagged, never hidden.
    moved = np.array([np.linalg.norm(T[:3, 3] - start[:3, 3]) for T in poses])
    np.testing.assert_allclose(plan.ik_pos_err_m, moved, atol=1e-9)
    assert not plan.reachable[moved > 2e-3].any() and plan.reachable[0]
    with pytest.raises(ConfigError, match=r"valid: \['hold', 'mink', 'placo'\]"):
        registry.create("franka_2f85", overrides=["ik.backend=Hold"])


def test_a_third_party_retargeter_is_used_by_name(third_party: tuple[Path, Registry]) -> None:
    _, registry = third_party
    hand = registry.create(
        "inspire_rh56", overrides=["mount.base=float", "effector.retargeter=fist"]
    )
    kp = np.zeros((4, 21, 3))
    ctrl = hand.hand_ctrl(kp)
    assert hand.retargeter.kind == "fist" and ctrl.shape == (4, hand.hand.n_actuators)
    np.testing.assert_allclose(hand.hand.closure_from_ctrl(ctrl), 1.0, atol=1e-9)
    with pytest.raises(ConfigError, match=r"valid: \['fist', 'learned', 'optimisation'\]"):
        registry.create("inspire_rh56", overrides=["effector.retargeter=fists"])


def test_tcidm_plugins_lists_the_third_party_components(
    third_party: tuple[Path, Registry],
) -> None:
    site, _ = third_party
    env = {k: v for k, v in os.environ.items() if not k.startswith("TCIDM_")}
    env["PYTHONPATH"] = str(site)
    proc = subprocess.run(
        [sys.executable, "-m", "tcidm_core.cli", "plugins", "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    records = {p["name"]: p for p in json.loads(proc.stdout)["plugins"]}
    assert records["hold_ik"]["registered"] == [
        "ik_backend:hold",
        "retargeter:fist",
        "benchmark:hold",
    ]
    assert records["ik_backends"]["registered"] == ["ik_backend:mink", "ik_backend:placo"]


def test_tcidm_bench_runs_a_third_party_benchmark_by_name(
    third_party: tuple[Path, Registry], capsys: pytest.CaptureFixture[str]
) -> None:
    from tcidm_core.cli import main

    assert main(["bench", "hold", "--embodiment", "franka_2f85", "--waypoints", "20"]) == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("hold | franka_2f85 | max residual") and out.endswith(" mm")
    assert float(out.split()[-2]) > 2.0  # the wobble moves away from the held pose


def test_an_unknown_benchmark_is_one_line_listing_the_registered_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from tcidm_core.cli import main

    assert main(["bench", "pick_place"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "tcidm bench: 'pick_place' is not a benchmark" in err
    assert "'pick-place'" in err and "'metaworld'" in err
