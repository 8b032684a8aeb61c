"""The MjSpec xylophone, note detection in MuJoCo, melody files and onset scoring."""

from __future__ import annotations

import numpy as np
import pytest

from tcidm_core.demos.melody import Note, parse_melody, score_onsets
from tcidm_core.demos.xylophone import PRESS_M, head_pose, play, strike_plan
from tcidm_core.embodiment import Embodiment
from tcidm_core.errors import ConfigError
from tcidm_core.motion import Keyframe, sample_keyframes
from tcidm_core.registry import load_registry
from tcidm_core.sim.xylophone import load_xylophone
from tcidm_core.tool_plan import ToolPlan, ToolTrack


@pytest.fixture(scope="module")
def ur5s() -> Embodiment:
    return load_registry().create("ur5_dual_mallets")


def test_xylophone_has_a_diatonic_octave_of_distinct_colours_with_one_yellow_bar() -> None:
    xylo = load_xylophone([0.4, 0.0, 0.0])
    assert xylo.notes == ("C5", "D5", "E5", "F5", "G5", "A5", "B5", "C6")
    colours = {b.rgba for b in xylo.bars}
    assert len(colours) == 8
    yellow = [b.note for b in xylo.bars if b.rgba[0] > 0.8 and b.rgba[1] > 0.8 and b.rgba[2] < 0.3]
    assert yellow == ["E5"]
    lengths = np.array([b.length_m for b in xylo.bars])
    assert np.all(np.diff(lengths) < 0) and lengths[0] == pytest.approx(0.30)
    assert lengths[-1] == pytest.approx(0.30 / np.sqrt(2), rel=1e-3)  # an octave: f x 2
    with pytest.raises(ConfigError, match="bars"):
        xylo.bar("C#5")


def test_a_scripted_strike_sounds_exactly_the_intended_bar(ur5s: Embodiment) -> None:
    xylo = ur5s.xylophone  # type: ignore[attr-defined]
    notes = [Note(1.0, "E5", "left_mallet"), Note(1.6, "B5", "right_mallet")]
    plan = strike_plan(ur5s, xylo, notes, ur5s.mallet_head_radius_m)  # type: ignore[attr-defined]
    jp = ur5s.solve(plan, q0=ur5s.home_q)
    assert jp.reachable.all()
    perf = play(ur5s, xylo, jp)
    assert [o.note for o in perf.onsets] == ["E5", "B5"]
    errors = [o.time_s - n.time_s for o, n in zip(perf.onsets, notes)]
    assert np.all(np.abs(errors) < 0.04), errors
    assert perf.contacts["arm_arm_steps"] == 0
    assert perf.violations == {"position": 0, "velocity": 0, "acceleration": 0}


def test_a_mallet_resting_on_a_bar_does_not_repeat_the_note(ur5s: Embodiment) -> None:
    xylo = ur5s.xylophone  # type: ignore[attr-defined]
    r = ur5s.mallet_head_radius_m  # type: ignore[attr-defined]
    T0 = ur5s.fk(ur5s.home_q)
    hover = head_pose(xylo, "D5", r, 0.04)
    rest = head_pose(xylo, "D5", r, -PRESS_M)
    keys = [
        Keyframe(0.0, T0["left_mallet"]),
        Keyframe(0.8, hover),
        Keyframe(1.0, rest),
        Keyframe(2.8, rest),  # resting on the bar for 1.8 s
        Keyframe(3.0, hover),
    ]
    times, left, _ = sample_keyframes(keys, 30.0)
    right = np.repeat(T0["right_mallet"][None], times.size, axis=0)
    ones, zeros = np.ones(times.size, dtype=bool), np.zeros(times.size)
    plan = ToolPlan(
        30.0,
        times,
        (
            ToolTrack("left_mallet", left, ones, zeros),
            ToolTrack("right_mallet", right, ones, zeros),
        ),
    )
    jp = ur5s.solve(plan, q0=ur5s.home_q)
    perf = play(ur5s, xylo, jp)
    assert [o.note for o in perf.onsets] == ["D5"]
    # The mallet really pressed the bar all along: it stayed below its rest height.
    assert perf.onsets[0].time_s < 1.0


def test_melody_file_parses_with_specific_errors() -> None:
    melody = parse_melody("tempo 120\nlead_in 1\n0 L C5  # first\n1 r G5\n", "m.txt", ["C5", "G5"])
    assert [(n.time_s, n.note, n.tool) for n in melody.notes] == [
        (1.0, "C5", "left_mallet"),
        (1.5, "G5", "right_mallet"),
    ]
    with pytest.raises(ConfigError, match="m.txt:2: hand 'X'"):
        parse_melody("tempo 120\n0 X C5\n", "m.txt")
    with pytest.raises(ConfigError, match="no bar 'H5'"):
        parse_melody("tempo 120\n0 L H5\n", "m.txt", ["C5"])
    with pytest.raises(ConfigError, match="tempo"):
        parse_melody("0 L C5\n", "m.txt")


def test_onset_scoring_counts_matches_misses_and_wrong_bars() -> None:
    notes = [Note(1.0, "C5", "left_mallet"), Note(1.5, "E5", "right_mallet")]
    perfect = score_onsets(notes, [(1.01, "C5"), (1.48, "E5")])
    assert perfect["f1"] == 1.0 and perfect["median_abs_onset_error_ms"] == pytest.approx(15.0)
    late = score_onsets(notes, [(1.07, "C5"), (1.5, "D5")])
    assert late["matched"] == 0 and late["f1"] == 0.0 and late["wrong_bar_hits"] == 1
    assert late["wrong_bars"] == [{"time_s": 1.5, "note": "D5"}]
