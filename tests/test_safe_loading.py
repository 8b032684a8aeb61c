"""Safe loading (issue 22 item 5): no pickles, weights only as safetensors, plugins only through
entry points. Each rule is checked in the source and by a bad input that must be refused."""

from __future__ import annotations

import ast
import functools
import pickle
from pathlib import Path

import numpy as np
import pytest

from tcidm_core.errors import (
    CheckpointError,
    ConfigError,
    DepthError,
    PlanFormatError,
    PluginLoadError,
    UnknownEmbodimentError,
)
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted(p for d in ("tcidm_core", "plugins") for p in (ROOT / d).rglob("*.py"))


@functools.cache
def trees() -> list[tuple[Path, ast.Module]]:
    return [(path, ast.parse(path.read_text())) for path in SOURCES]


def calls(name: str) -> list[tuple[Path, ast.Call]]:
    """Every call of `<module>.<name>(...)` in the package sources."""
    found = []
    for path, tree in trees():
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                if f"{getattr(node.func.value, 'id', '')}.{node.func.attr}" == name:
                    found.append((path, node))
    return found


def keyword(call: ast.Call, key: str) -> object:
    for kw in call.keywords:
        if kw.arg == key and isinstance(kw.value, ast.Constant):
            return kw.value.value
    return None


def test_every_np_load_refuses_pickles_and_every_torch_load_takes_weights_only() -> None:
    loads = calls("np.load")
    assert len(loads) > 5
    bad = [
        f"{p.relative_to(ROOT)}:{c.lineno}"
        for p, c in loads
        if keyword(c, "allow_pickle") is not False
    ]
    assert not bad, f"np.load without allow_pickle=False: {bad}"
    bad = [
        f"{p.relative_to(ROOT)}:{c.lineno}"
        for p, c in calls("torch.load")
        if keyword(c, "weights_only") is not True
    ]
    assert not bad, f"torch.load without weights_only=True: {bad}"
    imported = {
        alias.name
        for _, tree in trees()
        for node in ast.walk(tree)
        if isinstance(node, (ast.Import, ast.ImportFrom))
        for alias in node.names
    }
    assert not imported & {"pickle", "cloudpickle", "dill", "joblib", "shelve", "marshal"}


def test_a_joint_plan_holding_an_object_array_is_refused_on_one_line(tmp_path: Path) -> None:
    n = 3
    path = tmp_path / "joint_plan.npz"
    np.savez(
        path,
        times=np.arange(n) / 30.0,
        q=np.array([{"payload": "pickled"}] * n, dtype=object),
        joint_names=np.array(["j1"]),
        ctrl=np.zeros((n, 1)),
        actuator_names=np.array(["j1"]),
        ik_pos_err_m=np.zeros(n),
        ik_rot_err_rad=np.zeros(n),
        reachable=np.ones(n, dtype=bool),
    )
    with pytest.raises(
        PlanFormatError, match="not a readable .npz joint plan.*allow_pickle=False"
    ) as exc:
        JointPlan.load(path)
    assert "\n" not in str(exc.value)


def test_a_pickled_depth0_is_refused(tmp_path: Path) -> None:
    from tcidm_core.perception.bundle import _read_depth0

    np.save(tmp_path / "depth0.npy", np.array([object()] * 4, dtype=object), allow_pickle=True)
    with pytest.raises(DepthError, match="depth0.npy: not a readable .npy array"):
        _read_depth0(tmp_path, 2, 2)


def test_weights_that_are_a_pickle_are_refused(tmp_path: Path) -> None:
    from tcidm_core.heads.gripper_head import GripperHead

    weights = tmp_path / "head.safetensors"
    weights.write_bytes(pickle.dumps({"w": [1.0, 2.0]}))
    with pytest.raises(CheckpointError, match="unreadable safetensors file"):
        GripperHead.load(weights)


@pytest.mark.parametrize(
    "override",
    [
        "embodiment.plugin=evil_package.module",
        "embodiment.module=/tmp/evil.py",
        "perception.cotracker3.module=os",
        "effector.entry_point=evil:main",
    ],
)
def test_a_config_naming_code_to_import_is_refused(override: str) -> None:
    key = override.split("=")[0].split(".")[-1]
    with pytest.raises(ConfigError, match=rf"\.{key} = .*cannot name code to import.*entry-point"):
        load_registry().create("franka_2f85", overrides=[override])


def test_plugins_and_embodiments_come_only_from_entry_points() -> None:
    registry = load_registry()
    with pytest.raises(UnknownEmbodimentError, match="unknown embodiment 'os:system'"):
        registry.create("os:system")  # e.g. meta.json "embodiment" naming code
    with pytest.raises(PluginLoadError, match=r"names plugins that are not installed: \['json'\]"):
        load_registry(strict=True, only=["json"])  # a module name is not an entry point
    for entry in registry.perception_backends.values():  # no option names a module to import
        import inspect

        assert not [p for p in inspect.signature(entry.factory).parameters if "module" in p]
