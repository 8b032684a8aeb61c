"""Every catalogued kind of bad input (tests/bad_input_catalogue.py) through the CLI: exit code 2,
one line on stderr, the message docs/bad_input.md lists for it, and nothing written.

docs/bad_input.md is generated from this test's run, so that its messages cannot drift:

    TCIDM_WRITE_BAD_INPUT_DOCS=1 ./run test tests/test_bad_input_catalogue.py
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bad_input_catalogue import CASES, Case, Ctx

from tcidm_core import ToolPlan
from tcidm_core.cli import main
from tcidm_core.effector import GripperState
from tcidm_core.embodiment import Embodiment
from tcidm_core.registry import load_registry
from tcidm_core.render import RenderOptions, render_bundle
from tcidm_core.resources import package_file

DOC = Path(__file__).parents[1] / "docs" / "bad_input.md"
WRITE = os.environ.get("TCIDM_WRITE_BAD_INPUT_DOCS") == "1"
LOADERS = {
    "bundle": ("plan bundle", "tcidm run BUNDLE --embodiment franka_2f85 --out DIR"),
    "tool_plan": ("ToolPlan JSON", "tcidm run tool_plan.json --embodiment franka_2f85 --out DIR"),
    "joint_plan": (
        "JointPlan NPZ",
        "tcidm replay joint_plan.npz --embodiment franka_2f85 --out M.json",
    ),
    "toml": ("embodiment TOML", "tcidm run tool_plan.json ... --config robot.toml"),
    "set": ("--set KEY=VALUE", "tcidm run tool_plan.json ... --set KEY=VALUE"),
    "melody": ("melody file", "tcidm demo xylophone --melody FILE --out DIR"),
}
_messages: dict[str, str] = {}


@pytest.fixture(scope="module")
def franka() -> Embodiment:
    return load_registry().create("franka_2f85")


@pytest.fixture(scope="module")
def valid(franka: Embodiment, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The valid inputs each case damages a copy of: a tiny rendered bundle, a ToolPlan, the
    JointPlan the Panda makes of it, and the Panda's own TOML."""
    root = tmp_path_factory.mktemp("catalogue")
    options = RenderOptions(
        seed=0, width=128, height=96, max_frames=3, relative_depth=True, flicker=0.005
    )
    bundle = render_bundle(franka, root / "bundle", options)
    (bundle / "ground_truth.npz").unlink()
    n = 4
    T = np.repeat(franka.fk(franka.home_q)["gripper"][None], n, axis=0)
    T[:, 0, 3] += np.linspace(0.0, 0.02, n)
    plan = ToolPlan.single(
        "gripper", np.arange(n) / 30.0, T, GripperState(np.linspace(1, 0.5, n), np.full(n, 0.06))
    )
    jp = franka.solve(plan)
    arrays = {
        "times": jp.times,
        "q": jp.q,
        "joint_names": np.array(jp.joint_names),
        "ctrl": jp.ctrl,
        "actuator_names": np.array(jp.actuator_names),
        "ik_pos_err_m": jp.ik_pos_err_m,
        "ik_rot_err_rad": jp.ik_rot_err_rad,
        "reachable": jp.reachable,
        "tool_plan_times": jp.tool_plan_times,
    }
    toml = package_file("tcidm_plugins.franka_2f85", "franka_2f85.toml").read_text()
    return {"bundle": bundle, "plan": plan.to_json(), "joint_plan": arrays, "toml": toml}


def _tree(folder: Path) -> list[tuple[str, int, int]]:
    return sorted(
        (str(p.relative_to(folder)), p.stat().st_size if p.is_file() else -1, p.stat().st_mtime_ns)
        for p in folder.rglob("*")
    )


def test_the_catalogue_has_at_least_30_kinds_with_distinct_names() -> None:
    ids = [c.id for c in CASES]
    assert len(ids) >= 30 and len(set(ids)) == len(ids)
    assert {c.loader for c in CASES} == set(LOADERS)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_catalogued_bad_input_exits_2_with_its_one_line_message_and_writes_nothing(
    case: Case, valid: dict[str, Any], tmp_path: Path
) -> None:
    work = tmp_path / "work"
    inputs = work / "inputs"
    inputs.mkdir(parents=True)
    ctx = Ctx(
        inputs, work / "out", valid["bundle"], valid["plan"], valid["joint_plan"], valid["toml"]
    )
    argv = case.make(ctx)
    before = _tree(work)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    text = err.getvalue()
    assert code == 2, (code, text, out.getvalue()[-500:])
    lines = text.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcidm: error: "), text
    assert "Traceback" not in text
    assert not ctx.out.exists(), "output written for a refused input"
    assert _tree(work) == before, "files were written or changed (a staging folder left?)"
    message = lines[0].replace(str(work), "DIR")
    _messages[case.id] = message
    if WRITE:
        return
    documented = _documented()
    assert case.id in documented, f"{case.id} is not in {DOC.name}; regenerate it (see above)"
    assert message == documented[case.id], "message differs from docs/bad_input.md"


def _documented() -> dict[str, str]:
    rows: dict[str, str] = {}
    for line in DOC.read_text().splitlines():
        m = re.match(r"\| (\d+) \| `([a-z0-9_]+)` \| .* \| `(.*)` \|$", line)
        if m:
            rows[m.group(2)] = m.group(3).replace("\\|", "|")
    return rows


def test_the_docs_list_exactly_the_catalogue() -> None:
    if WRITE:
        pytest.skip("docs/bad_input.md is being written")
    assert sorted(_documented()) == sorted(c.id for c in CASES)


@pytest.fixture(scope="module", autouse=True)
def _write_docs() -> Any:
    yield
    if WRITE and len(_messages) == len(CASES):
        DOC.write_text(_render(_messages))


def _render(messages: dict[str, str]) -> str:
    out = [
        "# Bad input: the catalogue",
        "",
        "Every loader refuses bad input with one line that names the field, the value and what",
        "was expected; the CLI prints it after `tcidm: error: ` and exits with code 2, and a refused",
        "command writes nothing (outputs are staged and moved into place only on success, and the",
        "parent folders made for them are removed again, `tcidm_core/outdir.py`). Errors are",
        "`TcidmError` subclasses (`tcidm_core/errors.py`).",
        "",
        "Each kind below is made by `tests/bad_input_catalogue.py` from a valid input and run through",
        "the command of its loader by `tests/test_bad_input_catalogue.py`, which checks the exit code,",
        "the single line, that nothing was written, and that the message is the one listed here.",
        "This file is generated by that test (`TCIDM_WRITE_BAD_INPUT_DOCS=1 ./run test",
        "tests/test_bad_input_catalogue.py`); `DIR` stands for the folder the inputs were in.",
        "",
        "Beyond the catalogue, `tests/test_fuzz_inputs.py` drives each loader with inputs made by",
        "random mutation (hypothesis): every one either loads or raises a `TcidmError` with a one-line",
        "message, and a refused CLI command leaves no output folder. The default run draws 25 inputs",
        "per loader; `./run test -m slow tests/test_fuzz_inputs.py` draws 10,000 per loader.",
        "",
        "Checks that need the robot run before perception: `q0` within the joint ranges (1 mrad of",
        "slack), `T_base_tcp0` within 5 mm / 3 deg of the forward kinematics of `q0`",
        "(`perception/pipeline.py` `FK_TOLERANCE`, tested at 4 / 6 mm and 2.5 / 3.5 deg by",
        "`tests/test_input_checks.py`; the bundles the project renders agree far inside it: the",
        "Franka + 2F-85, the dual UR5 xylophone and the Meta-World Sawyer bundles within 1e-6 mm /",
        "1e-5 deg, as pose and joints come from one simulated state), `joint_names` the robot's,",
        "`T_base_tcp0` / `effector0` keyed by its",
        "tools. Times must be strictly increasing in a ToolPlan and a JointPlan, and non-decreasing",
        "in a melody file (two hands may strike on one beat, one hand not twice).",
        "",
    ]
    number = 0
    for loader, (title, command) in LOADERS.items():
        out += [f"## {title}", "", f"`{command}`", "", "| # | kind | input | message |"]
        out.append("|---|---|---|---|")
        for case in (c for c in CASES if c.loader == loader):
            number += 1
            message = messages[case.id].replace("|", "\\|")
            out.append(f"| {number} | `{case.id}` | {case.what} | `{message}` |")
        out.append("")
    out.append(f"{number} catalogued kinds.")
    return "\n".join(out) + "\n"


def test_staged_output_leaves_no_folder_when_the_command_fails(tmp_path: Path) -> None:
    """The mechanism the catalogue relies on, on its own: a failure inside the stage."""
    from tcidm_core.outdir import staged_output

    for out in (tmp_path / "out", tmp_path / "new" / "deeper" / "out"):
        with pytest.raises(RuntimeError), staged_output(out) as stage:
            (stage / "tool_plan.json").write_text("{}")
            raise RuntimeError("failed half way")
        assert list(tmp_path.iterdir()) == [], "a folder was left behind"
    with staged_output(tmp_path / "new" / "out") as stage:
        (stage / "report.json").write_text("{}")
    assert [p.name for p in (tmp_path / "new" / "out").iterdir()] == ["report.json"]
