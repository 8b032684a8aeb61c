"""Meta-World task sets and the bench's arguments (no metaworld needed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tcidm_core.errors import ConfigError
from tcidm_core.metaworld.bench import episode_specs, parse_seeds
from tcidm_core.metaworld.tasks import DIFFICULTY, MT10, MT50, difficulty, parse_tasks


def test_split_covers_mt50_once() -> None:
    assert [len(v) for v in DIFFICULTY.values()] == [28, 11, 6, 5]
    assert len(set(MT50)) == 50 and set(MT10) <= set(MT50)
    assert difficulty("pick-place-v3") == "hard" and difficulty("stick-pull-v3") == "very hard"


def test_task_and_seed_arguments() -> None:
    assert parse_tasks("mt10") == list(MT10)
    assert parse_tasks("reach, push-v3") == ["reach-v3", "push-v3"]
    assert len(parse_tasks("very-hard")) == 5
    assert parse_seeds("0-2") == [0, 1, 2] and parse_seeds("3,5") == [3, 5]
    with pytest.raises(ConfigError, match="unknown Meta-World task 'juggle-v3'"):
        parse_tasks("reach,juggle")
    with pytest.raises(ConfigError, match="--seeds"):
        parse_seeds("a-b")


def test_episode_specs_reject_unknown_cameras_and_methods(tmp_path: Path) -> None:
    specs = episode_specs(["reach-v3"], [0, 1], ["corner", "corner2"], "f0", tmp_path)
    assert len(specs) == 4 and len({s.out_dir for s in specs}) == 4
    with pytest.raises(ConfigError, match="unknown camera 'side'"):
        episode_specs(["reach-v3"], [0], ["side"], "f0", tmp_path)
    with pytest.raises(ConfigError, match="--methods"):
        episode_specs(["reach-v3"], [0], ["corner"], "f0", tmp_path, ("expert", "magic"))
    with pytest.raises(ConfigError, match="--depth"):
        episode_specs(["reach-v3"], [0], ["corner"], "full", tmp_path)
    rel = episode_specs(["reach-v3"], [0], ["corner"], "rel", tmp_path)
    assert rel[0].depth_model == "affine_depth_1pct" and rel[0].out_dir.endswith(
        "affine_depth_1pct"
    )
    with pytest.raises(ConfigError, match="affine_disparity_2pct"):
        episode_specs(["reach-v3"], [0], ["corner"], "rel", tmp_path, depth_model="flicker")


def test_set_overrides_reach_the_sawyer_and_a_bad_one_fails_before_any_episode(
    tmp_path: Path,
) -> None:
    from tcidm_core.metaworld import available
    from tcidm_core.metaworld.bench import _embodiment, run

    if not available():
        pytest.skip("metaworld is not installed")
    specs = episode_specs(
        ["reach-v3"], [0], ["corner"], "f0", tmp_path, overrides=("perception.arm_first_step_px=8",)
    )
    assert specs[0].overrides == ("perception.arm_first_step_px=8",)
    robot = _embodiment(specs[0].overrides)
    assert robot.config.table("perception")["arm_first_step_px"] == 8
    with pytest.raises(ConfigError, match="arm_first_step_px"):
        run(
            "reach",
            "0",
            "corner",
            "f0",
            "expert",
            1,
            tmp_path,
            overrides=("perception.arm_first_step_px=99",),
        )
    assert not (tmp_path / "results.json").exists()
