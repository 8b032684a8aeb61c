"""Property-based fuzzing of every input loader (issue 22 item 1).

Each loader gets inputs made by mutating a valid one (tests/fuzz_inputs.py) or made from
nothing, and must either load it or raise a `TcidmError` with a one-line message, never another
exception. The CLI tests also check that a refused input leaves no output folder behind.

The default run draws a few examples per loader (`EXAMPLES`); `-m slow` draws `SLOW_EXAMPLES`
(10,000) per loader and prints the outcome counts:

    ./run test -m slow tests/test_fuzz_inputs.py -s
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import time
import tomllib
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from fuzz_inputs import (
    Scratch,
    dumps,
    json_values,
    mutated_bytes,
    mutated_tree,
    npz_bytes,
    outcome,
    run_fuzz,
    set_literals,
    toml_dumps,
    toml_value,
    toml_values,
    weird,
)
from hypothesis import strategies as st

from tcidm_core import ToolPlan
from tcidm_core.cli import main
from tcidm_core.demos.melody import load_melody, parse_melody
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.joint_plan import JointPlan
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import initial_poses
from tcidm_core.registry import Registry, load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.resources import package_file

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # garbled videos: no decoder chatter
os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")

EXAMPLES = int(os.environ.get("TCIDM_FUZZ_EXAMPLES", "25"))
SLOW_EXAMPLES = int(os.environ.get("TCIDM_FUZZ_SLOW_EXAMPLES", "10000"))
CLI_EXAMPLES = int(os.environ.get("TCIDM_FUZZ_CLI_EXAMPLES", "6"))
SLOW_CLI_EXAMPLES = {"tool_plan": 1000, "joint_plan": 1000, "bundle": 300}
BARS = ("C5", "D5", "E5", "F5", "G5", "A5", "B5", "C6")
"""The xylophone's bars (`tcidm_core.demos.xylophone`), the notes a melody may name."""
TWINKLE = Path(__file__).parents[1] / "examples" / "melodies" / "twinkle.txt"


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def registry() -> Registry:
    return load_registry()


@pytest.fixture(scope="module")
def franka(registry: Registry) -> Embodiment:
    return registry.create("franka_2f85")


@pytest.fixture(scope="module")
def bundle_dir(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 frames of 128x96 with relative depth: small, so that a load takes milliseconds."""
    options = RenderOptions(
        seed=0, width=128, height=96, max_frames=3, relative_depth=True, flicker=0.005
    )
    out = render_bundle(franka, tmp_path_factory.mktemp("fuzz") / "bundle", options)
    (out / "ground_truth.npz").unlink()
    return out


@pytest.fixture(scope="module")
def tool_plan_json(franka: Embodiment) -> dict[str, Any]:
    """A valid 4-frame gripper plan near the Panda's home pose, with statuses."""
    T0 = franka.fk(franka.home_q)["gripper"]
    n = 4
    T = np.repeat(T0[None], n, axis=0)
    T[:, 0, 3] += np.linspace(0.0, 0.02, n)
    plan = ToolPlan.single(
        "gripper", np.arange(n) / 30.0, T, GripperState(np.linspace(1, 0.5, n), np.full(n, 0.06))
    )
    return plan.to_json()


@pytest.fixture(scope="module")
def joint_plan_arrays(franka: Embodiment, tool_plan_json: dict[str, Any]) -> dict[str, Any]:
    plan = franka.solve(ToolPlan.from_json(tool_plan_json))
    return {
        "times": plan.times,
        "q": plan.q,
        "joint_names": np.array(plan.joint_names, dtype=str),
        "ctrl": plan.ctrl,
        "actuator_names": np.array(plan.actuator_names, dtype=str),
        "ik_pos_err_m": plan.ik_pos_err_m,
        "ik_rot_err_rad": plan.ik_rot_err_rad,
        "reachable": plan.reachable,
        "tool_plan_times": plan.tool_plan_times,
    }


@pytest.fixture(scope="module")
def franka_toml() -> dict[str, Any]:
    return tomllib.loads(package_file("tcidm_plugins.franka_2f85", "franka_2f85.toml").read_text())


@pytest.fixture()
def scratch() -> Iterator[Scratch]:
    s = Scratch()
    yield s
    s.close()


def _report(name: str, counts: Counter[str], seconds: float) -> None:
    total = sum(counts.values())
    detail = ", ".join(f"{k} {v}" for k, v in counts.most_common())
    print(f"\nfuzz {name}: {total} inputs in {seconds:.1f} s ({detail})")


def _fuzz(name: str, driver: Callable[[Any], str], strategy: Any, examples: int) -> None:
    start = time.perf_counter()
    counts = run_fuzz(driver, strategy, examples)
    _report(name, counts, time.perf_counter() - start)
    assert sum(counts.values()) >= min(examples, 10) * 0.9, counts
    if examples >= 20:
        assert len(counts) > 1, f"{name}: every input gave the same outcome {counts}"


# ------------------------------------------------------------------------------ plan bundle
def bundle_inputs(bundle_dir: Path) -> st.SearchStrategy[tuple[str, Any]]:
    meta = json.loads((bundle_dir / "meta.json").read_text())
    meta_text = (bundle_dir / "meta.json").read_bytes()
    depth0 = np.load(bundle_dir / "depth0.npy")
    video = (bundle_dir / "video.mp4").read_bytes()
    depth_k = (bundle_dir / "depth" / "000001.npy").read_bytes()
    frame_png = cv2.imencode(".png", load_bundle(bundle_dir).frames[0][..., ::-1])[1].tobytes()
    depth_png = cv2.imencode(".png", (depth0 * 1000).astype(np.uint16))[1].tobytes()
    arrays = st.one_of(
        st.just(depth0.astype(np.float16)),
        st.just(depth0 * 1000.0),
        st.just(np.full_like(depth0, np.nan)),
        st.just(-depth0),
        st.just(depth0[:, :-1]),
        st.just(depth0[None]),
        st.just(depth0.astype(np.int32)),
        st.just(np.zeros(0, np.float32)),
        st.just(np.array("text")),
        st.builds(_speckled, st.just(depth0), st.floats(allow_nan=True, allow_infinity=True)),
    )
    return st.one_of(
        st.tuples(st.just("meta"), mutated_tree(meta, max_mutations=3)),
        st.tuples(st.just("meta_numbers"), mutated_tree(meta, max_mutations=2, numbers_only=True)),
        st.tuples(st.just("meta_bytes"), mutated_bytes(meta_text)),
        st.tuples(st.just("meta_random"), json_values),
        st.tuples(st.just("depth0"), arrays),
        st.tuples(st.just("depth0_bytes"), mutated_bytes(depth0.tobytes()[:512])),
        st.tuples(st.just("depth_k"), arrays),
        st.tuples(st.just("depth_k_bytes"), mutated_bytes(depth_k)),
        st.tuples(st.just("video_bytes"), mutated_bytes(video)),
        st.tuples(st.just("frames_png"), mutated_bytes(frame_png)),
        st.tuples(st.just("depth0_png"), mutated_bytes(depth_png)),
        st.tuples(
            st.just("remove"),
            st.sampled_from(["meta.json", "video.mp4", "depth0.npy", "depth/000000.npy"]),
        ),
    )


def _speckled(depth: np.ndarray, value: float) -> np.ndarray:
    """`depth` with every 7th pixel set to `value` (float32: a huge value becomes inf)."""
    with np.errstate(over="ignore"):
        return np.where(np.arange(depth.size).reshape(depth.shape) % 7 == 0, value, depth).astype(
            np.float32
        )


def apply_bundle_input(folder: Path, case: tuple[str, Any]) -> None:
    kind, value = case
    if kind in ("meta", "meta_numbers", "meta_random"):
        (folder / "meta.json").write_text(dumps(value))
    elif kind == "meta_bytes":
        (folder / "meta.json").write_bytes(value)
    elif kind == "depth0":
        np.save(folder / "depth0.npy", value)
    elif kind == "depth0_bytes":
        (folder / "depth0.npy").write_bytes(value)
    elif kind == "depth_k":
        np.save(folder / "depth" / "000001.npy", value)
    elif kind == "depth_k_bytes":
        (folder / "depth" / "000001.npy").write_bytes(value)
    elif kind == "video_bytes":
        (folder / "video.mp4").write_bytes(value)
    elif kind == "frames_png":  # frames/ instead of the video, the middle one damaged
        png = cv2.imencode(".png", cv2.VideoCapture(str(folder / "video.mp4")).read()[1])[1]
        (folder / "video.mp4").unlink()
        (folder / "frames").mkdir()
        for k in range(3):
            (folder / "frames" / f"{k:06d}.png").write_bytes(value if k == 1 else png.tobytes())
    elif kind == "depth0_png":  # depth0.png (uint16 mm) instead of depth0.npy, damaged
        (folder / "depth0.npy").unlink()
        (folder / "depth0.png").write_bytes(value)
    elif kind == "remove":
        (folder / value).unlink()


def bundle_driver(bundle_dir: Path, registry: Registry) -> tuple[Callable[[Any], str], Scratch]:
    scratch = Scratch(bundle_dir)
    robots: dict[str, Embodiment] = {}

    def load(folder: Path) -> None:
        bundle = load_bundle(folder)
        if bundle.embodiment == "human_hand":
            return
        if bundle.embodiment not in robots:
            robots[bundle.embodiment] = registry.create(bundle.embodiment)
        initial_poses(bundle, robots[bundle.embodiment])  # q0 range, FK, tools: before perception

    def driver(case: tuple[str, Any]) -> str:
        folder = scratch.fresh()
        apply_bundle_input(folder, case)
        return outcome(lambda: load(folder))

    return driver, scratch


def _bundle_fuzz(bundle_dir: Path, registry: Registry, examples: int) -> None:
    driver, scratch = bundle_driver(bundle_dir, registry)
    try:
        assert driver(("meta", json.loads((bundle_dir / "meta.json").read_text()))) == "ok"
        _fuzz("plan bundle", driver, bundle_inputs(bundle_dir), examples)
    finally:
        scratch.close()


def test_fuzz_plan_bundle(bundle_dir: Path, registry: Registry) -> None:
    _bundle_fuzz(bundle_dir, registry, EXAMPLES)


@pytest.mark.slow
def test_fuzz_plan_bundle_slow(bundle_dir: Path, registry: Registry) -> None:
    _bundle_fuzz(bundle_dir, registry, SLOW_EXAMPLES)


# ------------------------------------------------------------------------------ ToolPlan JSON
def tool_plan_inputs(base: dict[str, Any]) -> st.SearchStrategy[bytes]:
    text = dumps(base).encode()
    return st.one_of(
        mutated_tree(base, max_mutations=3).map(lambda t: dumps(t).encode()),
        mutated_tree(base, max_mutations=2, numbers_only=True).map(lambda t: dumps(t).encode()),
        st.permutations(base["times"]).map(lambda ts: dumps({**base, "times": ts}).encode()),
        mutated_bytes(text),
        json_values.map(lambda v: dumps(v).encode()),
    )


def _tool_plan_fuzz(base: dict[str, Any], scratch: Scratch, examples: int) -> None:
    path = scratch.root / "tool_plan.json"

    def driver(data: bytes) -> str:
        path.write_bytes(data)
        return outcome(lambda: ToolPlan.load(path))

    assert driver(dumps(base).encode()) == "ok"
    _fuzz("ToolPlan JSON", driver, tool_plan_inputs(base), examples)


def test_fuzz_tool_plan(tool_plan_json: dict[str, Any], scratch: Scratch) -> None:
    _tool_plan_fuzz(tool_plan_json, scratch, EXAMPLES)


@pytest.mark.slow
def test_fuzz_tool_plan_slow(tool_plan_json: dict[str, Any], scratch: Scratch) -> None:
    _tool_plan_fuzz(tool_plan_json, scratch, SLOW_EXAMPLES)


# ------------------------------------------------------------------------------ JointPlan NPZ
@st.composite
def _mutated_arrays(draw: st.DrawFn, base: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    arrays = dict(base)
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(sorted(base)))
        value = arrays.get(key, base[key])
        op = draw(
            st.sampled_from(
                ["delete", "nan", "reverse", "shape", "dtype", "scalar", "2d", "random", "offset"]
            )
        )
        if op == "delete":
            arrays.pop(key, None)
        elif op == "nan" and value.dtype.kind == "f" and value.size:
            value = value.copy()
            value.reshape(-1)[draw(st.integers(0, value.size - 1))] = draw(
                st.sampled_from([np.nan, np.inf, -np.inf])
            )
            arrays[key] = value
        elif op == "reverse" and value.ndim:
            arrays[key] = value[::-1].copy()
        elif op == "shape" and value.ndim:
            arrays[key] = value[: draw(st.integers(0, max(len(value) - 1, 0)))]
        elif op == "dtype":
            dtype = draw(st.sampled_from([np.int8, np.float16, np.complex64, np.bool_, "U4", "S4"]))
            with np.errstate(all="ignore"):
                try:
                    arrays[key] = value.astype(dtype)
                except (ValueError, TypeError):
                    arrays[key] = np.zeros(value.shape, dtype)
        elif op == "scalar":
            arrays[key] = np.array(value.reshape(-1)[0] if value.size else 0)
        elif op == "2d":
            arrays[key] = value.reshape(1, *value.shape)
        elif op == "offset" and value.dtype.kind == "f":
            arrays[key] = value + draw(st.sampled_from([-10.0, -1.0, 0.5, 3.0, 1e300]))
        else:
            shape = draw(st.lists(st.integers(0, 4), max_size=3))
            arrays[key] = np.asarray(draw(st.floats(allow_nan=True))) * np.ones(shape)
    return arrays


def joint_plan_inputs(base: dict[str, np.ndarray]) -> st.SearchStrategy[bytes]:
    raw = npz_bytes(base)
    npy = io.BytesIO()
    np.save(npy, base["q"])
    return st.one_of(
        _mutated_arrays(base).map(npz_bytes),
        _mutated_arrays(base).map(npz_bytes),
        mutated_bytes(raw),
        st.just(npy.getvalue()),
        st.binary(max_size=300),
    )


def _joint_plan_fuzz(
    base: dict[str, np.ndarray], franka: Embodiment, scratch: Scratch, examples: int
) -> None:
    path = scratch.root / "joint_plan.npz"

    def load() -> None:
        franka.check_joint_plan(JointPlan.load(path))

    def driver(data: bytes) -> str:
        path.write_bytes(data)
        return outcome(load)

    assert driver(npz_bytes(base)) == "ok"
    _fuzz("JointPlan NPZ", driver, joint_plan_inputs(base), examples)


def test_fuzz_joint_plan(
    joint_plan_arrays: dict[str, np.ndarray], franka: Embodiment, scratch: Scratch
) -> None:
    _joint_plan_fuzz(joint_plan_arrays, franka, scratch, EXAMPLES)


@pytest.mark.slow
def test_fuzz_joint_plan_slow(
    joint_plan_arrays: dict[str, np.ndarray], franka: Embodiment, scratch: Scratch
) -> None:
    _joint_plan_fuzz(joint_plan_arrays, franka, scratch, SLOW_EXAMPLES)


# ------------------------------------------------------------------------------ TOML, --set
def _build(registry: Registry, config: Path | None, overrides: list[str]) -> None:
    """What a command does with a config: create the robot, its limits, its kinematics."""
    robot = registry.create("franka_2f85", config, overrides)
    robot.check_q(robot.home_q)
    robot.fk(robot.home_q)


def toml_inputs(base: dict[str, Any]) -> st.SearchStrategy[bytes]:
    text = toml_dumps(base).encode()
    random_table = st.dictionaries(st.text(min_size=1, max_size=8), toml_values, max_size=4)
    return st.one_of(
        mutated_tree(base, max_mutations=3).map(lambda t: toml_dumps(t).encode()),
        mutated_tree(base, max_mutations=2, numbers_only=True).map(
            lambda t: toml_dumps(t).encode()
        ),
        st.tuples(st.sampled_from(sorted(base) + ["extra"]), random_table).map(
            lambda kv: toml_dumps({**base, kv[0]: {**base.get(kv[0], {}), **kv[1]}}).encode()
        ),
        mutated_bytes(text),
        st.dictionaries(st.text(max_size=8), random_table, max_size=3).map(
            lambda t: toml_dumps(t).encode()
        ),
    )


def _toml_fuzz(base: dict[str, Any], registry: Registry, scratch: Scratch, examples: int) -> None:
    path = scratch.root / "robot.toml"

    def driver(data: bytes) -> str:
        path.write_bytes(data)
        return outcome(lambda: _build(registry, path, []))

    assert driver(toml_dumps(base).encode()) == "ok"
    _fuzz("embodiment TOML", driver, toml_inputs(base), examples)


def test_fuzz_embodiment_toml(
    franka_toml: dict[str, Any], registry: Registry, scratch: Scratch
) -> None:
    _toml_fuzz(franka_toml, registry, scratch, EXAMPLES)


@pytest.mark.slow
def test_fuzz_embodiment_toml_slow(
    franka_toml: dict[str, Any], registry: Registry, scratch: Scratch
) -> None:
    _toml_fuzz(franka_toml, registry, scratch, SLOW_EXAMPLES)


def set_inputs(base: dict[str, Any]) -> st.SearchStrategy[list[str]]:
    keys = sorted(
        f"{table}.{key}" if not isinstance(value, dict) else f"{table}.{key}.acceleration_rad_s2"
        for table, body in base.items()
        for key, value in body.items()
    )
    key = st.one_of(
        st.sampled_from(keys),
        st.sampled_from(keys).map(lambda k: k + ".x"),
        st.sampled_from(["ik", "sim", "mount", "limits.arm", "perception", "collision"]).flatmap(
            lambda t: st.text(max_size=10).map(lambda k: f"{t}.{k}")
        ),
        st.text(max_size=16),
    )
    flat = [
        (f"{table}.{key}", value)
        for table, body in base.items()
        for key, value in body.items()
        if not isinstance(value, dict)
    ]
    plausible = st.sampled_from(flat).flatmap(  # a known key with its value, or one nearby
        lambda kv: mutated_tree({"v": kv[1]}, numbers_only=True).map(
            lambda t: f"{kv[0]}={toml_value(t['v'])}"
        )
    )
    item = st.one_of(
        plausible,
        plausible,
        st.tuples(key, set_literals).map(lambda kv: f"{kv[0]}={kv[1]}"),
        st.text(max_size=20),
    )
    return st.lists(item, min_size=1, max_size=2)


def _set_fuzz(base: dict[str, Any], registry: Registry, examples: int) -> None:
    def driver(items: list[str]) -> str:
        return outcome(lambda: _build(registry, None, items))

    assert driver(["ik.backend=placo"]) == "ok"
    _fuzz("--set overrides", driver, set_inputs(base), examples)


def test_fuzz_set_overrides(franka_toml: dict[str, Any], registry: Registry) -> None:
    _set_fuzz(franka_toml, registry, EXAMPLES)


@pytest.mark.slow
def test_fuzz_set_overrides_slow(franka_toml: dict[str, Any], registry: Registry) -> None:
    _set_fuzz(franka_toml, registry, SLOW_EXAMPLES)


# ------------------------------------------------------------------------------ melody files
def melody_inputs() -> st.SearchStrategy[bytes]:
    lines = TWINKLE.read_text().splitlines()
    token = st.one_of(
        st.sampled_from(
            ["tempo", "lead_in", "L", "R", "l", "X", *BARS, "H9", "nan", "inf", "-inf", "1e400"]
        ),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-5, 30).map(str),
        st.text(max_size=6),
    )
    line = st.lists(token, min_size=0, max_size=4).map(" ".join)

    @st.composite
    def edited(draw: st.DrawFn) -> str:
        out = list(lines)
        for _ in range(draw(st.integers(1, 4))):
            op = draw(st.sampled_from(["delete", "swap", "replace", "insert"]))
            i = draw(st.integers(0, len(out) - 1)) if out else 0
            if op == "delete" and out:
                del out[i]
            elif op == "swap" and len(out) > 1:
                j = draw(st.integers(0, len(out) - 1))
                out[i], out[j] = out[j], out[i]
            elif op == "replace" and out:
                out[i] = draw(line)
            else:
                out.insert(i, draw(line))
        return "\n".join(out)

    return st.one_of(
        edited().map(str.encode),
        edited().map(str.encode),
        st.lists(line, max_size=6).map(lambda ls: "\n".join(ls).encode()),
        mutated_bytes(TWINKLE.read_bytes()),
        st.text(max_size=80).map(str.encode),
    )


def _melody_fuzz(scratch: Scratch, examples: int) -> None:
    path = scratch.root / "melody.txt"

    def driver(data: bytes) -> str:
        path.write_bytes(data)
        result = outcome(lambda: load_melody(path, BARS))
        if result == "ok":
            times = [n.time_s for n in load_melody(path, BARS).notes]
            assert times == sorted(times) and all(np.isfinite(times)), times
        return result

    assert driver(TWINKLE.read_bytes()) == "ok"
    _fuzz("melody file", driver, melody_inputs(), examples)


def test_fuzz_melody(scratch: Scratch) -> None:
    _melody_fuzz(scratch, EXAMPLES)


@pytest.mark.slow
def test_fuzz_melody_slow(scratch: Scratch) -> None:
    _melody_fuzz(scratch, SLOW_EXAMPLES)


def test_parse_melody_refuses_times_out_of_order_and_non_finite_numbers() -> None:
    with pytest.raises(Exception, match="comes before the previous note's beat 2"):
        parse_melody("tempo 120\n2 L C5\n1 R G5\n", "m.txt", BARS)
    with pytest.raises(Exception, match="strikes twice at beat 1"):
        parse_melody("tempo 120\n1 L C5\n1 L D5\n", "m.txt", BARS)
    for text in (
        "tempo nan\n0 L C5\n",
        "tempo 120\nlead_in inf\n0 L C5\n",
        "tempo 120\nnan L C5\n",
    ):
        with pytest.raises(Exception, match="finite"):
            parse_melody(text, "m.txt", BARS)
    # Both hands on one beat is a chord, not a time-order error.
    assert len(parse_melody("tempo 120\n0 L C5\n0 R G5\n", "m.txt", BARS).notes) == 2


# ------------------------------------------------------------------------------ CLI: exit 2, nothing written
def _cli(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


def _check_cli(argv: list[str], out: Path, parent: Path) -> str:
    """Run the CLI; exit 0 with outputs, or exit 2 with one line and nothing written."""
    before = sorted(p.name for p in parent.iterdir())
    code, err = _cli(argv)
    if code == 0:
        assert out.exists() and (out.is_file() or any(out.iterdir())), argv
        shutil.rmtree(out) if out.is_dir() else out.unlink()
        return "exit 0"
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcidm: error: "), err
    assert not out.exists(), f"partial output {out} after {err!r}"
    assert sorted(p.name for p in parent.iterdir()) == before, "a staging folder was left"
    return "exit 2"


def _cli_fuzz(kind: str, inputs: Any, run: Callable[[Any, Path], list[str]], n: int) -> None:
    root = Path(tempfile.mkdtemp(prefix="tcidm-cli-fuzz-"))
    try:

        def driver(case: Any) -> str:
            work = root / "work"
            if work.exists():
                shutil.rmtree(work)
            work.mkdir()
            argv = run(case, work)
            return _check_cli(argv, work / "out", work)

        _fuzz(f"CLI {kind}", driver, inputs, n)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _cli_tool_plan(base: dict[str, Any], n: int) -> None:
    q0 = st.one_of(
        st.none(),
        st.just("[0, -0.785, 0, -2.356, 0, 1.571, 0.785]"),
        set_literals,
        json_values.map(dumps),
    )
    extra = st.one_of(
        st.just([]), st.lists(set_literals.map(lambda v: f"ik.pos_tol_m={v}"), max_size=1)
    )

    def run(case: tuple[bytes, str | None, list[str]], work: Path) -> list[str]:
        data, q, sets = case
        (work / "plan.json").write_bytes(data)
        argv = ["run", str(work / "plan.json"), "--embodiment", "franka_2f85"]
        argv += ["--out", str(work / "out")]
        argv += [] if q is None else [f"--q0={q}"]
        for s in sets:
            argv.append(f"--set={s}")
        return argv

    _cli_fuzz("run TOOL_PLAN", st.tuples(tool_plan_inputs(base), q0, extra), run, n)


def test_fuzz_cli_run_tool_plan(tool_plan_json: dict[str, Any]) -> None:
    _cli_tool_plan(tool_plan_json, CLI_EXAMPLES)


@pytest.mark.slow
def test_fuzz_cli_run_tool_plan_slow(tool_plan_json: dict[str, Any]) -> None:
    _cli_tool_plan(tool_plan_json, SLOW_CLI_EXAMPLES["tool_plan"])


def _cli_joint_plan(base: dict[str, np.ndarray], n: int) -> None:
    def run(data: bytes, work: Path) -> list[str]:
        (work / "plan.npz").write_bytes(data)
        return [
            "replay",
            str(work / "plan.npz"),
            "--embodiment",
            "franka_2f85",
            "--out",
            str(work / "out"),
        ]

    _cli_fuzz("replay JOINT_PLAN", joint_plan_inputs(base), run, n)


def test_fuzz_cli_replay_joint_plan(joint_plan_arrays: dict[str, np.ndarray]) -> None:
    _cli_joint_plan(joint_plan_arrays, CLI_EXAMPLES)


@pytest.mark.slow
def test_fuzz_cli_replay_joint_plan_slow(joint_plan_arrays: dict[str, np.ndarray]) -> None:
    _cli_joint_plan(joint_plan_arrays, SLOW_CLI_EXAMPLES["joint_plan"])


def _cli_bundle(bundle_dir: Path, n: int) -> None:
    def run(case: tuple[str, Any], work: Path) -> list[str]:
        folder = work / "bundle"
        shutil.copytree(bundle_dir, folder)
        apply_bundle_input(folder, case)
        return ["run", str(folder), "--embodiment", "franka_2f85", "--out", str(work / "out")]

    _cli_fuzz("run BUNDLE", bundle_inputs(bundle_dir), run, n)


def test_fuzz_cli_run_bundle(bundle_dir: Path) -> None:
    _cli_bundle(bundle_dir, CLI_EXAMPLES)


@pytest.mark.slow
def test_fuzz_cli_run_bundle_slow(bundle_dir: Path) -> None:
    _cli_bundle(bundle_dir, SLOW_CLI_EXAMPLES["bundle"])


# ------------------------------------------------------------------------------ the mutators
def test_the_mutators_really_change_their_input(tool_plan_json: dict[str, Any]) -> None:
    """A fuzz suite whose mutations were no-ops would pass on any loader."""
    seen: list[bool] = []
    run_fuzz(lambda t: seen.append(t != tool_plan_json) or "ok", mutated_tree(tool_plan_json), 50)
    assert sum(seen) >= 45, sum(seen)
    values: list[Any] = []
    run_fuzz(lambda v: values.append(v) or "ok", weird, 200)
    assert any(isinstance(v, float) and np.isnan(v) for v in values)
    assert any(isinstance(v, str) for v in values) and any(v is None for v in values)
