"""The out-of-tree example plugin `examples/tcidm-ur3-plugin` (distribution `tcidm-ur3`).

It is pip-installed (offline, as a wheel, from a copy) into a fresh virtual environment that sees
this project's packages through a `.pth` file, and driven through the CLI of that environment's
python: the core discovers it with no change, and nothing leaks into the project's environment.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import cv2
import numpy as np
import pytest

from tcidm_core.joint_plan import JointPlan
from tcidm_core.urdf import example_robot_data_dir, load_urdf

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tcidm-ur3-plugin"
UR3_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
UR3_HOME_Q = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])

MAKE_PLAN = """
import sys
from tcidm_core import ToolPlan
from tcidm_core.motion import wobble_trajectory
from tcidm_core.registry import load_registry

ur3 = load_registry(strict=True).create("ur3")
T_base_tcp = ur3.fk(ur3.home_q)["tool"]
times, poses = wobble_trajectory(T_base_tcp, n=60, fps=30.0)
ToolPlan.single("tool", times, poses).save(sys.argv[1])
"""

FRAMES = """
import json
import mujoco
import numpy as np
import tcidm_ur3
from tcidm_core.registry import load_registry

registry = load_registry(strict=True)
mink, placo = registry.create("ur3"), registry.create("ur3", overrides=["ik.backend=placo"])
qs = np.random.default_rng(0).uniform(-3.0, 3.0, (20, 6))
fk_diff = max(float(np.abs(mink.fk(q)["tool"] - placo.fk(q)["tool"]).max()) for q in qs)
model = mink.ik_model
data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
mujoco.mj_forward(model, data)
R_tool0 = data.body("tool0").xmat.reshape(3, 3)
p_tool0_tcp = R_tool0.T @ (data.site("tcp").xpos - data.body("tool0").xpos)
R_tool0_tcp = R_tool0.T @ data.site("tcp").xmat.reshape(3, 3)
print(json.dumps({
    "module": tcidm_ur3.__file__,
    "fk_diff": fk_diff,
    "p_tool0_tcp": p_tool0_tcp.tolist(),
    "R_tool0_tcp": R_tool0_tcp.tolist(),
    "actuators": [model.actuator(i).name for i in range(model.nu)],
    "home_qpos": data.qpos.tolist(),
}))
"""

MOUNTED = """
import json
import mujoco
import numpy as np
from tcidm_core.errors import ConfigError
from tcidm_core.registry import load_registry

registry = load_registry(strict=True)
mount = ["mount.pos_m=[0.3, -0.2, 0.05]", "mount.yaw_deg=30"]
qs = np.random.default_rng(1).uniform(-3.0, 3.0, (10, 6))
fk_moved = {}
for backend in ("mink", "placo"):
    set_backend = f"ik.backend={backend}"
    at_origin = registry.create("ur3", overrides=[set_backend])
    moved = registry.create("ur3", overrides=[set_backend, *mount])
    fk_moved[backend] = [moved.fk(q)["tool"].tolist() for q in qs]
    fk_moved[backend + "_origin"] = [at_origin.fk(q)["tool"].tolist() for q in qs]
model = moved.robot_spec().compile()
data = mujoco.MjData(model)
mujoco.mj_kinematics(model, data)
try:
    registry.create("ur3", overrides=["mount.yaw=30"])
    error = None
except ConfigError as exc:
    error = str(exc)
print(json.dumps({
    "fk": fk_moved,
    "base_pos": data.body("base_link").xpos.tolist(),
    "base_mat": data.body("base_link").xmat.reshape(3, 3).tolist(),
    "error": error,
}))
"""


def _env(**extra: str) -> dict[str, str]:
    """The caller's environment without anything that would change which plugins load."""
    drop = {"TCIDM_PLUGINS", "TCIDM_STRICT_PLUGINS", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV"}
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1", **extra)
    return env


def _run(python: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(python), *args], cwd=cwd, env=_env(), capture_output=True, text=True, timeout=180
    )


def _ok(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _plugins(python: Path, cwd: Path) -> dict[str, dict]:
    out = _ok(_run(python, "-m", "tcidm_core.cli", "plugins", "--json", cwd=cwd))
    return {p["name"]: p for p in json.loads(out)["plugins"]}


@pytest.fixture(scope="module")
def ur3_venv(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(python, working dir) of a fresh venv with tcidm-ur3 installed on top of this project's."""
    root = tmp_path_factory.mktemp("ur3_plugin")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = _ok(
        _run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=root)
    )
    # addsitedir (not a plain path line) also runs the project's .pth files: its editable install.
    project_site = sysconfig.get_path("purelib")
    Path(purelib.strip(), "tcidm_project.pth").write_text(
        f"import site; site.addsitedir({project_site!r})\n"
    )
    src = root / "src"
    shutil.copytree(
        EXAMPLE, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__")
    )
    pip = ("-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index")
    _ok(_run(python, *pip, str(src), cwd=root))
    work = root / "work"
    work.mkdir()
    return python, work


@pytest.fixture(scope="module")
def wobble_plan(ur3_venv: tuple[Path, Path]) -> Path:
    """A 2 s wobble ToolPlan around the UR3's home TCP pose, computed in the plugin's venv."""
    python, work = ur3_venv
    path = work / "wobble_tool_plan.json"
    _ok(_run(python, "-c", MAKE_PLAN, str(path), cwd=work))
    return path


def test_ur3_plugin_is_discovered_from_its_own_distribution(ur3_venv: tuple[Path, Path]) -> None:
    plugins = _plugins(*ur3_venv)
    ur3 = plugins["ur3"]
    assert ur3["error"] is None
    assert (ur3["distribution"], ur3["version"]) == ("tcidm-ur3", "0.1.0")
    assert (ur3["module"], ur3["registered"]) == ("tcidm_ur3", ["embodiment:ur3"])
    assert plugins["franka_2f85"]["error"] is None
    assert plugins["franka_2f85"]["registered"] == ["embodiment:franka_2f85"]


def test_project_environment_does_not_see_the_ur3_plugin(ur3_venv: tuple[Path, Path]) -> None:
    plugins = _plugins(Path(sys.executable), ur3_venv[1])
    assert "ur3" not in plugins and "franka_2f85" in plugins
    assert importlib.util.find_spec("tcidm_ur3") is None


def test_ur3_models_share_one_tcp_frame_with_servos_and_home(ur3_venv: tuple[Path, Path]) -> None:
    python, work = ur3_venv
    info = json.loads(_ok(_run(python, "-c", FRAMES, cwd=work)))
    assert Path(info["module"]).is_relative_to(python.parents[1])  # the installed copy
    assert info["fk_diff"] < 1e-9  # MJCF site (mink) == URDF link (placo)
    np.testing.assert_allclose(info["p_tool0_tcp"], [0.0, 0.0, 0.1], atol=1e-9)
    np.testing.assert_allclose(info["R_tool0_tcp"], np.eye(3), atol=1e-9)
    assert tuple(info["actuators"]) == UR3_JOINTS
    np.testing.assert_allclose(info["home_qpos"], UR3_HOME_Q, atol=1e-12)


def test_ur3_at_a_mount_has_its_tcp_moved_by_exactly_that_transform(
    ur3_venv: tuple[Path, Path],
) -> None:
    """`[mount]` (`tcidm_core.mount.BaseMount`) places the base in both models: every TCP pose
    of mink (MJCF site) and placo (URDF link) is `T_world_base @` the pose at the origin."""
    python, work = ur3_venv
    info = json.loads(_ok(_run(python, "-c", MOUNTED, cwd=work)))
    yaw = np.deg2rad(30.0)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    T[:3, 3] = [0.3, -0.2, 0.05]
    for backend in ("mink", "placo"):
        moved, origin = np.array(info["fk"][backend]), np.array(info["fk"][backend + "_origin"])
        np.testing.assert_allclose(moved, T @ origin, atol=1e-9)
    np.testing.assert_allclose(info["fk"]["mink"], info["fk"]["placo"], atol=1e-9)
    np.testing.assert_allclose(info["base_pos"], T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(info["base_mat"], T[:3, :3], atol=1e-12)
    assert info["error"] == "[mount]: unknown key(s) ['yaw']; valid keys: ['pos_m', 'yaw_deg']"


@pytest.mark.parametrize("backend", ["mink", "placo"])
def test_ur3_runs_a_tool_plan_within_1mm_and_velocity_limits(
    ur3_venv: tuple[Path, Path], wobble_plan: Path, backend: str
) -> None:
    python, work = ur3_venv
    out = work / f"run_{backend}"
    cli = ("-m", "tcidm_core.cli", "--strict", "run", str(wobble_plan), "--embodiment", "ur3")
    _ok(_run(python, *cli, "--out", str(out), "--set", f"ik.backend={backend}", cwd=work))
    plan = JointPlan.load(out / "joint_plan.npz")
    assert plan.joint_names == UR3_JOINTS
    assert plan.n_waypoints == 60 and bool(plan.reachable.all())
    assert float(plan.ik_pos_err_m.max()) < 1e-3
    np.testing.assert_allclose(plan.q[0], UR3_HOME_Q, atol=1e-6)
    urdf = load_urdf(example_robot_data_dir() / "ur_description" / "urdf" / "ur3_robot.urdf")
    limits = {j.name: j.limit for j in urdf.robot.joints}
    velocity = np.array([limits[name].velocity for name in UR3_JOINTS])
    qdot = np.abs(np.diff(plan.q, axis=0)) / np.diff(plan.times)[:, None]
    assert np.all(qdot <= velocity * (1 + 1e-6))


def _frame_count(video: Path) -> int:
    capture = cv2.VideoCapture(str(video))
    count = 0
    while capture.read()[0]:
        count += 1
    return count


def test_ur3_servos_track_the_joint_plan_in_simulation(
    ur3_venv: tuple[Path, Path], wobble_plan: Path
) -> None:
    """`run --sim` and `replay --video` film the plugin's robot from the core's camera: the
    plugin provides no camera."""
    python, work = ur3_venv
    out = work / "run_sim"
    cli = ("-m", "tcidm_core.cli", "run", str(wobble_plan), "--embodiment", "ur3", "--sim")
    _ok(_run(python, *cli, "--out", str(out), cwd=work))
    assert _frame_count(out / "execution.mp4") == 60
    metrics, video = work / "replay.json", work / "replay.mp4"
    replay = ("-m", "tcidm_core.cli", "replay", str(out / "joint_plan.npz"), "--embodiment", "ur3")
    _ok(_run(python, *replay, "--out", str(metrics), "--video", str(video), cwd=work))
    assert _frame_count(video) == 60
    tracking = json.loads(metrics.read_text())["tracking_pos_err_mm"]
    assert tracking["max"] < 10.0  # a stiff, gravity-compensated servo lags a few mm at most
