"""Perception on a randomized scene with a realistic video-depth stand-in (1 % correlated error)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from randomized_clip import render_randomized_clip

from tcidm_core.bench.perception import pose_errors
from tcidm_core.bench.randomized import CONDITIONS, format_table
from tcidm_core.perception.bundle import load_bundle
from tcidm_core.perception.pipeline import perceive
from tcidm_core.registry import load_registry
from tcidm_core.render import GroundTruth


@pytest.fixture(scope="module")
def bundle_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("randomized") / "bundle"
    return render_randomized_clip(folder, seed=7, size=(320, 240), start_s=1.5)


def test_a_randomized_clip_with_correlated_depth_error_stays_within_bounds(
    bundle_dir: Path,
) -> None:
    franka = load_registry().create("franka_2f85")
    bundle = load_bundle(bundle_dir)
    truth = GroundTruth.load(bundle_dir / "ground_truth.npz")
    assert bundle.relative_depth is not None and bundle.relative_kind == "depth"
    result = perceive(bundle, franka)
    track = result.plan.tools[0]
    dp, dr = pose_errors(track.T_base_tcp, truth.T_base_tcp)
    moved = np.linalg.norm(truth.T_base_tcp[-1, :3, 3] - truth.T_base_tcp[0, :3, 3]) * 100
    assert moved > 3.0, "the clip must move the tool for this test to mean anything"
    assert dp.mean() < 2.0 and dr.mean() < 5.0, (dp.mean(), dr.mean())
    assert track.valid.mean() >= 0.9, track.status


def test_the_suite_covers_the_issue_conditions_and_tables_rows() -> None:
    assert {"exact depth", "frame-0 depth", "rel. depth 1%", "rel. disparity 2%"} <= set(CONDITIONS)
    assert CONDITIONS["320x240"].size == (320, 240)
    row = {
        "condition": "exact depth",
        "method": "default",
        "seed": 1,
        "pos_mean": 0.5,
        "pos_final": 0.2,
        "rot_mean": 1.0,
        "rot_final": 0.5,
        "not_measured": 0.1,
        "aperture_mae_mm": 2.0,
        "events_ok": 0.5,
        "events": 2,
        "spurious": 1,
        "ms": 100.0,
    }
    table = format_table([row, {**row, "seed": 2, "pos_mean": 1.5}], ["exact depth"], 1, 2)
    line = next(x for x in table.splitlines() if x.startswith("exact depth"))
    assert line.split()[3:6] == ["1.00", "1.50", "0.20"], line  # mean, worst scene, final
    assert " 2/4    2 " in line  # events within +-2 frames over both scenes' events, spurious
