"""Grip timing from the tool's rests: a late close is moved into the rest before it."""

from __future__ import annotations

import numpy as np
import pytest

from tcidm_core.demos.pick_place import PickPlaceTask, pick_place_plan, run_pick_place
from tcidm_core.heads.metrics import events
from tcidm_core.heads.timing import MARGIN_S, OPEN_MARGIN_S, align_to_rest, rest_mask
from tcidm_core.registry import load_registry
from tcidm_core.tool_plan import ToolPlan


@pytest.fixture(scope="module")
def scripted() -> tuple[ToolPlan, float]:
    franka = load_registry().create("franka_2f85")
    return pick_place_plan(franka, PickPlaceTask()), 0.775


def _late(aperture: np.ndarray, frames: int) -> np.ndarray:
    """The aperture read `frames` late (the first value repeated at the start)."""
    return np.concatenate([np.full(frames, aperture[0]), aperture[:-frames]])


def test_rests_are_where_the_scripted_tool_waits(scripted: tuple[ToolPlan, float]) -> None:
    plan, _ = scripted
    tool = plan.tools[0]
    rest = rest_mask(tool.T_base_tcp, plan.fps)
    t = plan.times
    # The scripted grasp waits at the cube from 3.2 s to 4.2 s, then lifts until 5.4 s.
    assert rest[(t > 3.35) & (t < 4.05)].all()
    assert not rest[(t > 4.5) & (t < 5.1)].any()


@pytest.mark.parametrize("late_s", [0.4, 0.8])
def test_late_close_and_open_are_moved_into_the_rests_before_them(
    scripted: tuple[ToolPlan, float], late_s: float
) -> None:
    plan, threshold = scripted
    tool = plan.tools[0]
    truth = tool.effector.aperture
    late = _late(truth, int(round(late_s * plan.fps)))
    aligned, moves = align_to_rest(late, tool.T_base_tcp, plan.fps, max_lag_s=1.0)
    rest = rest_mask(tool.T_base_tcp, plan.fps)
    true_events = events(truth, threshold)
    moved_events = events(aligned, threshold)
    assert [e.kind for e in moved_events] == [e.kind for e in true_events]
    for true, moved in zip(true_events, moved_events, strict=True):
        assert rest[moved.frame], f"{moved} is not at rest"
        assert moved.frame <= true.frame + late_s * plan.fps  # never later than the late read
    for _, to in moves:  # a moved close completes MARGIN_S before the tool moves again
        kind = min(moved_events, key=lambda e: abs(e.frame - to)).kind
        margin_s = MARGIN_S if kind == "close" else OPEN_MARGIN_S
        assert np.argmin(rest[to:]) >= margin_s * plan.fps - 1
    # Only the transitions read while moving were moved; the levels are kept.
    assert 1 <= len(moves) <= len(true_events)
    assert aligned.min() == pytest.approx(late.min()) and aligned.max() == pytest.approx(late.max())


def test_transitions_at_rest_or_far_from_a_rest_stay_where_they_are(
    scripted: tuple[ToolPlan, float],
) -> None:
    plan, _ = scripted
    tool = plan.tools[0]
    truth = tool.effector.aperture
    same, moves = align_to_rest(truth, tool.T_base_tcp, plan.fps, max_lag_s=1.0)
    assert moves == [] and np.array_equal(same, truth)
    # 1.6 s late: past the 1 s window behind the grasp's rest, so the close stays late.
    late = _late(truth, int(1.6 * plan.fps))
    kept, _ = align_to_rest(late, tool.T_base_tcp, plan.fps, max_lag_s=1.0)
    assert events(kept, 0.775)[0] == events(late, 0.775)[0]
    off, moves = align_to_rest(late, tool.T_base_tcp, plan.fps, max_lag_s=0.0)
    assert moves == [] and np.array_equal(off, late)


def test_a_late_close_drops_the_cube_in_sim_and_the_moved_one_places_it(
    scripted: tuple[ToolPlan, float],
) -> None:
    franka = load_registry().create("franka_2f85")
    plan, _ = scripted
    tool = plan.tools[0]
    stroke = float(franka.gripper_stroke_m("gripper") or 0.0)
    late = _late(tool.effector.aperture, int(0.8 * plan.fps))  # 24 frames; 18 still grips
    aligned, _ = align_to_rest(late, tool.T_base_tcp, plan.fps, max_lag_s=1.0)

    def run(aperture: np.ndarray) -> bool:
        from tcidm_core.bench.pick_place import with_aperture

        return run_pick_place(franka, plan=with_aperture(plan, aperture, stroke)).success

    assert not run(late)
    assert run(aligned)


def test_a_short_misread_while_carrying_is_removed_and_a_change_at_rest_is_kept(
    scripted: tuple[ToolPlan, float],
) -> None:
    plan, threshold = scripted
    tool = plan.tools[0]
    truth = tool.effector.aperture
    t = plan.times
    carried = (t > 5.6) & (t < 6.2)  # 0.6 s read open while the cube is carried
    blip = np.where(carried, 1.0, truth)
    cleaned, _ = align_to_rest(blip, tool.T_base_tcp, plan.fps, max_lag_s=1.0)
    assert [e.kind for e in events(cleaned, threshold)] == ["close", "open"]
    assert np.allclose(cleaned[carried], truth[carried], atol=0.02)
    # A change that reaches into a rest (closed 3.0-3.3 s; the grasp rests from 3.2 s) is kept.
    at_rest = (t > 3.0) & (t < 3.3)
    early = np.where(at_rest, 0.0, truth)
    kept, _ = align_to_rest(early, tool.T_base_tcp, plan.fps, max_lag_s=1.0)
    assert len(events(kept, threshold)) == len(events(early, threshold))


def test_a_release_while_moving_survives_a_misread_last_frame() -> None:
    """A reading in the last frames of a clip is not seen to hold: it is no grip change. On
    the randomized scene 11011306 the release, read while the tool rose from the place, was
    removed as a misread because the clip's last frame read closed again (the cube was carried
    off); the same shape here: closed 10-61, open from 62 while the tool moves, the last frame
    read closed."""
    fps, n = 30.0, 90
    x = np.cumsum([0.1 / fps if 20 <= k < 89 else 0.0 for k in range(n)])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3] = x
    aperture = np.full(n, 0.6)
    aperture[:10] = 1.0
    aperture[62:] = 1.0
    aperture[-1] = 0.75
    cleaned, _ = align_to_rest(aperture, T, fps, max_lag_s=1.0)
    assert [(e.frame, e.kind) for e in events(cleaned, 0.8)] == [(10, "close"), (62, "open")]
    assert [e.kind for e in events(np.r_[np.ones(5), 0.0, 0.0], 0.5)] == []


def test_a_two_frame_jitter_does_not_split_a_rest() -> None:
    # The tool waits 0-70 but for a 2-frame twitch of the perceived pose at 40-42, then moves.
    fps = 30.0
    T = np.repeat(np.eye(4)[None], 100, axis=0)
    T[40:42, 0, 3] = 0.015  # 15 mm and back
    T[70:, 0, 3] = 0.1 * (np.arange(30) / fps)  # 10 cm/s from frame 70
    rest = rest_mask(T, fps)
    assert rest[5:65].all()  # one rest, the twitch inside it
    assert not rest[80:].any()
    T[40:46, 0, 3] = 0.02  # a real motion of 6 frames (0.2 s) does split it
    assert not rest_mask(T, fps)[40:46].all()


def test_a_release_read_late_survives_a_sag_in_the_last_frames() -> None:
    """Randomized scene 12019800's shape: the release happens in the rest at the place (frames
    50-75), the head reads it 15 frames late and weakly, then sags back across the mid-level in
    the clip's last 4 frames. That sag is no grip change (not seen to hold 0.3 s): the release
    stays, moves into the rest and holds to the end. A reversion that holds is still a blip."""
    fps, n = 30.0, 105
    x = np.cumsum([0.1 / fps if k < 50 or k >= 75 else 0.0 for k in range(n)])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3] = x
    aperture = np.full(n, 0.65)
    aperture[90:101] = 0.9
    aperture[101:] = 0.7
    timed, _ = align_to_rest(aperture, T, fps, max_lag_s=1.0)
    found = events(timed, 0.78)
    assert len(found) == 1 and found[0].kind == "open", found
    assert 50 <= found[0].frame <= 75  # moved into the rest
    held = np.r_[aperture, np.full(20, 0.7)]  # the same reversion, held 24 frames
    T_long = np.tile(np.eye(4), (held.size, 1, 1))
    T_long[:, 0, 3] = np.r_[x, x[-1] + 0.1 / fps * np.arange(1, 21)]
    cleaned, _ = align_to_rest(held, T_long, fps, max_lag_s=1.0)
    assert events(cleaned, 0.78) == []


def test_a_close_crossing_at_the_end_of_the_rest_is_moved_into_it_whole() -> None:
    """Randomized scene 12212008's shape: the grasp's rest is frames 30-80; the head's reading
    falls slowly from 1.0 at 64 to the closed level at 84, crossing the mid-level at 74, just
    before the lift: the 2F-85 closed on the cube while lifting. The crossing moves to 0.25 s
    before the rest ends, and the whole slow fall with it: closed before the lift."""
    fps, n = 30.0, 130
    x = np.cumsum([0.1 / fps if k < 30 or k >= 80 else 0.0 for k in range(n)])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 2, 3] = x
    aperture = np.clip(1.0 - (np.arange(n) - 64) * (0.4 / 20), 0.6, 1.0)
    rest = rest_mask(T, fps)
    (crossing,) = events(aperture, 0.8)
    assert rest[crossing.frame] and not rest[crossing.frame + round(MARGIN_S * fps)]
    timed, moves = align_to_rest(aperture, T, fps, max_lag_s=1.0)
    (moved,) = events(timed, 0.8)
    end = int(np.flatnonzero(rest[:100])[-1]) + 1  # where the rest ends, as perceived
    assert abs(moved.frame - (end - round(MARGIN_S * fps))) <= 2, moves
    assert timed[end] < 0.65  # the fall moved too: closed when the lift starts
    assert np.allclose(timed[-20:], 0.6)  # the closed level repeats to the end


def test_an_open_read_at_the_end_of_the_rest_stays() -> None:
    """A release the head reads on time, 3 frames before the tool retreats (the fingers leaving
    the cube show at once), is not moved 0.25 s earlier as a close read there would be."""
    fps, n = 30.0, 130
    x = np.cumsum([0.1 / fps if k < 30 or k >= 80 else 0.0 for k in range(n)])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 2, 3] = x
    opening = np.clip(0.6 + (np.arange(n) - 70) * (0.4 / 8), 0.6, 1.0)
    (crossing,) = events(opening, 0.8)
    assert rest_mask(T, fps)[crossing.frame] and crossing.frame >= 72
    timed, moves = align_to_rest(opening, T, fps, max_lag_s=1.0)
    assert moves == [] and np.array_equal(timed, opening)
    closing = 1.6 - opening  # the same shape falling: a close read late in the rest, moved
    _, moves = align_to_rest(closing, T, fps, max_lag_s=1.0)
    assert len(moves) == 1 and moves[0][1] < crossing.frame - 3


def test_a_small_step_of_the_perceived_pose_does_not_split_a_rest() -> None:
    """Like randomized scene 13028409: the perceived TCP steps 8 mm over 8 frames in the middle
    of the grasp's rest (faster than 2 cm/s, longer than 0.15 s), then rests again. The close
    read there, on time, stays; a step of 2 cm is a motion and splits the rest."""
    fps, n = 30.0, 75
    T = np.tile(np.eye(4), (n, 1, 1))
    T[12:20, 0, 3] = np.linspace(0.0, 0.008, 8)
    T[20:, 0, 3] = 0.008
    T[40:, 2, 3] = 0.1 / fps * np.arange(1, n - 39)  # the lift
    assert rest_mask(T, fps)[:36].all()
    closing = np.where(np.arange(n) < 17, 1.0, 0.6)
    timed, moves = align_to_rest(closing, T, fps, max_lag_s=1.0)
    assert moves == [] and events(timed, 0.8) == events(closing, 0.8)
    T[12:20, 0, 3] = np.linspace(0.0, 0.02, 8)
    T[20:, 0, 3] = 0.02
    assert not rest_mask(T, fps)[12:20].all()


def test_a_clip_s_only_change_read_late_at_its_end_is_timed_not_dropped() -> None:
    """Randomized scene 13028436's shape: the grasp rests 26-60 and the clip ends at 75 in the
    lift; the head reads the close only at frame 68, in the clip's last 0.3 s. That is the
    clip's only grip change (nothing it reverts): it is moved into the rest, not undone."""
    fps, n = 30.0, 75
    x = np.cumsum([0.1 / fps if k < 26 or k >= 60 else 0.0 for k in range(n)])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 2, 3] = x
    closing = np.where(np.arange(n) < 68, 0.95, 0.6)
    timed, moves = align_to_rest(closing, T, fps, max_lag_s=1.0)
    (moved,) = events(timed, 0.8)
    assert len(moves) == 1 and moved.kind == "close" and 40 <= moved.frame < 60
