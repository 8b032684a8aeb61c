"""MuJoCo's errors from the CLI are one line with exit code 2: a plugin whose MJCF is broken, a
scene that does not compile, an engine error (`tcidm_core/mujoco_errors.py`)."""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import pytest

from tcidm_core import cli
from tcidm_core.cli import plugins as cli_plugins
from tcidm_core.errors import ModelError
from tcidm_core.motion import wobble_trajectory
from tcidm_core.mujoco_errors import compile_spec, one_line
from tcidm_core.registry import Registry, load_registry
from tcidm_core.tool_plan import ToolPlan

BAD_XML = """<mujoco model="bad gripper">
  <worldbody>
    <body name="finger">
      <geom type="sphere" size="oops"/>
    </body>
  </worldbody>
</mujoco>
"""

BAD_PLUGIN = '''
"""A Franka + 2F-85 whose gripper MJCF is broken (its IK model is the Franka's, which is fine)."""
import dataclasses
from pathlib import Path

import mujoco

from tcidm_core.hookspecs import hookimpl
from tcidm_plugins import franka_2f85
from tcidm_plugins.franka_2f85.robot import FrankaRobotiq

HERE = Path(__file__).parent


class BadGripperArm(FrankaRobotiq):
    def robot_spec(self):
        return mujoco.MjSpec.from_file(str(HERE / "bad_gripper.xml"))


@hookimpl
def tcidm_register_embodiments(register):
    entries = []
    franka_2f85.tcidm_register_embodiments(register=entries.append)
    register(
        dataclasses.replace(
            entries[0],
            name="bad_mjcf",
            factory=BadGripperArm,
            config_path=HERE / "bad_mjcf.toml",
            description="a broken MJCF",
        )
    )
'''


@pytest.fixture
def bad_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Registry:
    """A throwaway distribution on the path registering embodiment `bad_mjcf`."""
    site = tmp_path / "site"
    info = site / "bad_mjcf-0.0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-mjcf\nVersion: 0.0.1\n")
    (info / "entry_points.txt").write_text("[tcidm]\nbad_mjcf = bad_mjcf_plugin\n")
    (site / "bad_mjcf_plugin.py").write_text(BAD_PLUGIN)
    (site / "bad_gripper.xml").write_text(BAD_XML)
    franka = load_registry(only=["franka_2f85"]).embodiment("franka_2f85").config_path
    toml = franka.read_text().replace('name = "franka_2f85"', 'name = "bad_mjcf"')
    assert 'name = "bad_mjcf"' in toml
    (site / "bad_mjcf.toml").write_text(toml)
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delitem(sys.modules, "bad_mjcf_plugin", raising=False)
    for var in ("TCIDM_PLUGINS", "TCIDM_STRICT_PLUGINS"):
        monkeypatch.delenv(var, raising=False)
    return load_registry(strict=True)


def test_a_plugin_mjcf_that_does_not_load_is_a_one_line_model_error(bad_plugin: Registry) -> None:
    robot = bad_plugin.create("bad_mjcf")
    with pytest.raises(ModelError) as info:
        robot.robot_spec()
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("bad_mjcf: robot_spec(): MuJoCo: XML Error")
    assert "'size'" in message and "Element 'geom'" in message
    assert isinstance(info.value.__cause__, ValueError)  # MuJoCo's own error, kept as the cause


def test_replaying_on_a_plugin_with_a_bad_mjcf_exits_2_with_one_line(
    bad_plugin: Registry, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    robot = bad_plugin.create("bad_mjcf")  # IK is the Franka's: only the simulated model is bad
    times, poses = wobble_trajectory(robot.fk(robot.home_q)["gripper"], n=10, fps=30.0)
    plan = robot.solve(ToolPlan.single("gripper", times, poses), q0=robot.home_q)
    path = plan.save(tmp_path / "joint_plan.npz")
    capsys.readouterr()  # toppra's warnings on the wobble's retime
    code = cli.main(["replay", str(path), "--embodiment", "bad_mjcf"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("tcidm: error: bad_mjcf: robot_spec(): MuJoCo: XML Error")


def test_a_scene_that_does_not_compile_names_what_was_built() -> None:
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="box")
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="no_such_mesh")
    with pytest.raises(ModelError, match=r"^the test scene: MuJoCo: .*no_such_mesh") as info:
        compile_spec(spec, "the test scene")
    assert "\n" not in str(info.value)
    assert compile_spec(mujoco.MjSpec(), "an empty scene").nbody == 1


def test_a_mujoco_fatal_error_from_a_command_is_one_line_with_exit_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def fatal(args: object) -> int:
        raise mujoco.FatalError("mj_stackAlloc: out of memory\nincrease the memory size")

    monkeypatch.setattr(cli_plugins, "cmd_plugins", fatal)
    assert cli.main(["plugins"]) == 2
    err = capsys.readouterr().err
    assert err == "tcidm: error: MuJoCo: mj_stackAlloc: out of memory; increase the memory size\n"


def test_other_exceptions_are_not_swallowed(monkeypatch: pytest.MonkeyPatch) -> None:
    def bug(args: object) -> int:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli_plugins, "cmd_plugins", bug)
    with pytest.raises(ZeroDivisionError):
        cli.main(["plugins"])
    assert one_line(ValueError("a\n  b  c\n\n")) == "a; b c"
