"""`tcidm bench hands`: one small scene end to end, and its refusals of bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tcidm_core.cli import main


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--hands", "inspire_rh56,shadow"], "--hands shadow: unknown; valid: brainco_revo2,inspire_rh56"),
        (["--tasks", "pour"], "--tasks pour: unknown; valid: ball,cloth"),
        (["--keypoints", "vitpose"], "--keypoints vitpose: unknown; valid: mediapipe,oracle"),
        (["--first-seed", "99"], "--first-seed 99: seeds [100, 101, 102] were tuned on"),
        (["--scenes", "0"], "--scenes 0: give at least 1"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_naming_the_valid_choices(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "hands", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err


def test_one_scene_one_hand_gives_the_tables_and_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("mediapipe", exc_type=ImportError)
    from tcidm_core.perception.hands.pipeline import mediapipe_available

    if not mediapipe_available():
        pytest.skip("the MediaPipe hand landmarker is not built (./run setup-hand)")
    argv = ["bench", "hands", "--hands", "brainco_revo2", "--tasks", "ball", "--scenes", "1",
            "--first-seed", "4242", "--keypoints", "mediapipe", "--size", "320x240",
            "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert (
        "| hand | task | scenes | detected | kp err wrist mm | kp err camera mm | wrist mm | "
        in out
    )
    row = next(line for line in out.splitlines() if line.startswith("| brainco_revo2 | ball | 1 |"))
    assert row.split("|")[-2].strip() == "-"  # no oracle column without the oracle source
    for name in ("learned", "optimisation", "dex-vector", "dex-dexpilot"):
        assert f"| brainco_revo2 | mediapipe | {name} |" in out
        assert f"| brainco_revo2 | open/close | {name} |" in out
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["seeds"] == [4242] and results["hands"] == ["brainco_revo2"]
    scene = results["scenes"][0]
    assert scene["frames"] > 60 and 0.0 <= scene["detection_rate"] <= 1.0
    assert 0.0 < scene["kp_wrist_mm"] < 60.0  # MediaPipe's hand shape, wrist frame
    assert scene["kp_camera_mm"] >= 0.0 and scene["wrist_deg"] >= 0.0
    assert set(scene["runs"]["brainco_revo2"]) == {"mediapipe"}
    tips = {(r["source"], r["retargeter"]): r for r in results["retargeters"]}
    for name in ("learned", "optimisation"):
        assert tips["open/close", name]["tip_mm"] < 20.0
        assert tips["open/close", name]["ms_per_frame"] > 0.0


def test_without_dex_retargeting_its_rows_say_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import tcidm_core.hands.dexretarget as dex
    from tcidm_core.hands.bench import open_close_sequences
    from tcidm_core.hands.bench_hands import retarget_table, retargeter_rows
    from tcidm_core.hands.commands import hand_embodiment
    from tcidm_core.registry import load_registry

    monkeypatch.setattr(dex, "dex_retargeting_available", lambda: False)
    emb = hand_embodiment(load_registry(), "inspire_rh56")
    rows = retargeter_rows(emb, {"open/close": list(open_close_sequences(1, frames=20))})
    by = {r["retargeter"]: r for r in rows}
    assert by["dex-vector"]["error"] == by["dex-dexpilot"]["error"]
    assert by["dex-vector"]["error"] == "not installed (pip install 'tcidm[dexretarget]')"
    assert by["learned"]["frames"] == by["optimisation"]["frames"] == 20
    lines, checks = retarget_table(rows, ["inspire_rh56"])
    assert "| inspire_rh56 | open/close | dex-vector | not installed (pip install" in lines[4]
    assert checks == []  # nothing to compare the learned one with
