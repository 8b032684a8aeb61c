"""Streaming JointPlans at a controller's rate, checked independently of ruckig's own claims.

Every check here differentiates the streamed positions itself, the way a controller does at its
rate (numpy differences of the samples, the robot at rest before and after), against the
embodiment's published limits: joint ranges and velocities (URDF), accelerations and jerks
(`[limits.ARM]`). Nothing reads ruckig's velocities, accelerations or its limit settings.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from demo_plans import DEMOS, DemoPlan

from tcidm_core.cli import main
from tcidm_core.errors import StreamError
from tcidm_core.execute.limits import limit_refusals
from tcidm_core.ik.base import ArmLimits
from tcidm_core.ik.retime import finite_difference_rates
from tcidm_core.ik.stream import JERK_RAMP_S, stream_plan
from tcidm_core.joint_plan import JointPlan
from tcidm_core.registry import load_registry

RATE_HZ = 1000.0


@pytest.fixture(scope="module")
def demo_plans() -> dict[str, DemoPlan]:
    registry = load_registry()
    return {name: make(registry) for name, make in DEMOS.items()}


def published_jerk(limits: ArmLimits) -> np.ndarray:
    """The declared jerks, or for an arm without any, acceleration / JERK_RAMP_S."""
    assert limits.acceleration is not None
    return limits.jerk if limits.jerk is not None else limits.acceleration / JERK_RAMP_S


def controller_ratios(q: np.ndarray, rate_hz: float, limits: ArmLimits) -> dict[str, float]:
    """Worst |difference| / limit of positions `q` sampled at `rate_hz`, at rest around them."""
    assert limits.acceleration is not None
    held = np.concatenate([q[:1], q[:1], q[:1], q, q[-1:], q[-1:], q[-1:]])
    v = np.diff(held, axis=0) * rate_hz
    a = np.diff(v, axis=0) * rate_hz
    j = np.diff(a, axis=0) * rate_hz
    below = np.max((limits.lower - q) / (limits.upper - limits.lower))
    above = np.max((q - limits.upper) / (limits.upper - limits.lower))
    return {
        "outside_range": float(max(below, above)),
        "velocity": float(np.max(np.abs(v) / limits.velocity)),
        "acceleration": float(np.max(np.abs(a) / limits.acceleration)),
        "jerk": float(np.max(np.abs(j) / published_jerk(limits))),
    }


def assert_within_limits(q: np.ndarray, rate_hz: float, limits: ArmLimits) -> dict[str, float]:
    ratios = controller_ratios(q, rate_hz, limits)
    assert ratios["outside_range"] <= 0.0, ratios
    for name in ("velocity", "acceleration", "jerk"):
        assert ratios[name] <= 1.0, (name, ratios)
    return ratios


def assert_through_waypoints(plan: JointPlan, q: np.ndarray, rate_hz: float, limits: ArmLimits):
    """Each waypoint lies within one sample's travel of the stream (passes through it)."""
    step = limits.velocity / rate_hz  # the most a joint moves between two samples
    for k in range(plan.n_waypoints):
        gap = np.min(np.max(np.abs(q - plan.q[k]) / step, axis=1))
        assert gap <= 1.0, (k, gap)


@pytest.mark.parametrize("demo", sorted(DEMOS))
def test_every_demo_plan_streams_at_1khz_within_every_published_limit(
    demo: str, demo_plans: dict[str, DemoPlan]
) -> None:
    robot, plan = demo_plans[demo]
    stream = stream_plan(plan, robot.limits, RATE_HZ)
    assert np.allclose(np.diff(stream.times), 1.0 / RATE_HZ)
    assert_within_limits(stream.q, RATE_HZ, robot.limits)
    assert_through_waypoints(plan, stream.q, RATE_HZ, robot.limits)
    assert np.array_equal(stream.q[0], plan.q[0]) and np.allclose(stream.q[-1], plan.q[-1])
    plan_s = plan.times[-1] - plan.times[0]
    assert plan_s <= stream.duration_s <= 1.05 * plan_s + 0.2  # never faster; starts at rest
    # The velocities it also publishes (ROS 2 `velocities`) are those of its positions.
    central = (stream.q[2:] - stream.q[:-2]) * RATE_HZ / 2.0
    assert robot.limits.acceleration is not None
    assert np.all(np.abs(stream.qd[1:-1] - central) <= robot.limits.acceleration / RATE_HZ)
    assert stream.deviation_rad < 0.05


def test_a_plan_faster_than_its_limits_is_streamed_within_them_and_takes_longer(
    demo_plans: dict[str, DemoPlan],
) -> None:
    robot, plan = demo_plans["pick_place_scripted"]
    fast = replace(plan, times=plan.times / 3.0, tool_plan_times=plan.tool_plan_times / 3.0)
    limits = robot.limits
    assert limits.acceleration is not None
    waypoint_acc = finite_difference_rates(fast.q, fast.times).acceleration
    assert np.max(np.abs(waypoint_acc) / limits.acceleration) > 3.0  # the plan is too fast
    stream = stream_plan(fast, limits, RATE_HZ)
    ratios = assert_within_limits(stream.q, RATE_HZ, limits)
    assert ratios["acceleration"] > 0.95  # it uses what the limits allow
    fast_s = fast.times[-1] - fast.times[0]
    assert stream.duration_s > 1.5 * fast_s
    assert np.all(np.diff(stream.waypoint_times) >= np.diff(fast.times) - 1e-9)
    assert_through_waypoints(fast, stream.q, RATE_HZ, limits)


@pytest.mark.parametrize("rate_hz", [250.0, 500.0])
def test_other_controller_rates_keep_the_limits_at_their_own_differences(
    rate_hz: float, demo_plans: dict[str, DemoPlan]
) -> None:
    robot, plan = demo_plans["xylophone_twinkle"]
    stream = stream_plan(plan, robot.limits, rate_hz)
    assert np.allclose(np.diff(stream.times), 1.0 / rate_hz)
    assert_within_limits(stream.q, rate_hz, robot.limits)


def test_an_arm_without_a_published_jerk_gets_a_derived_one(
    demo_plans: dict[str, DemoPlan],
) -> None:
    robot, plan = demo_plans["xylophone_yellow"]
    assert robot.limits.jerk is None and robot.limits.acceleration is not None
    stream = stream_plan(plan, robot.limits, RATE_HZ)
    assert stream.jerk_derived
    assert stream.limits.jerk is not None
    assert np.allclose(stream.limits.jerk, robot.limits.acceleration / JERK_RAMP_S)
    assert "derived" in str(stream.summary()["jerk"])


def test_a_waypoint_on_a_joint_limit_is_not_overshot(demo_plans: dict[str, DemoPlan]) -> None:
    robot, plan = demo_plans["pick_place_scripted"]
    j = 0  # panda_joint1 swings from the cube to the target: cap its range inside that swing
    cap = float(np.quantile(plan.q[:, j], 0.8))
    limits = replace(robot.limits, upper=robot.limits.upper.copy())
    limits.upper[j] = cap
    q = plan.q.copy()
    q[:, j] = np.minimum(q[:, j], cap)
    stream = stream_plan(replace(plan, q=q, ctrl=plan.ctrl), limits, RATE_HZ)
    assert np.sum(np.isclose(q[:, j], cap)) > 10  # the plan rests on the limit
    assert stream.q[:, j].max() <= cap
    assert_within_limits(stream.q, RATE_HZ, limits)


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), float("inf"), 1e6, "abc"])
def test_a_bad_rate_is_an_error_naming_it(rate: object, demo_plans: dict[str, DemoPlan]) -> None:
    robot, plan = demo_plans["xylophone_yellow"]
    with pytest.raises(StreamError, match="--rate: .* Hz is not valid; expected a number > 0"):
        stream_plan(plan, robot.limits, rate)  # type: ignore[arg-type]


def test_a_waypoint_outside_the_ranges_cannot_be_streamed(
    demo_plans: dict[str, DemoPlan],
) -> None:
    robot, plan = demo_plans["xylophone_yellow"]
    q = plan.q.copy()
    q[40, 2] = robot.limits.upper[2] + 0.1
    with pytest.raises(StreamError, match=r"waypoint\(s\) \[40\] outside the joint ranges"):
        stream_plan(replace(plan, q=q), robot.limits, RATE_HZ)


def test_the_controller_check_catches_a_seeded_jerk_spike(
    demo_plans: dict[str, DemoPlan],
) -> None:
    robot, plan = demo_plans["pick_place_scripted"]
    stream = stream_plan(plan, robot.limits, RATE_HZ)
    assert limit_refusals(stream.q, RATE_HZ, stream.limits) == []
    quiet = np.abs(stream.qdd[:, 0]) + np.abs(stream.qd[:, 0])
    i = 1000 + int(np.argmin(quiet[1000:-1000]))  # a sample where joint 1 is (nearly) at rest
    q = stream.q.copy()
    q[i, 0] += 5e-6  # 5 urad on one sample: 15,000 rad/s^3 of jerk, 10 rad/s^2, 0.005 rad/s
    refusals = limit_refusals(q, RATE_HZ, stream.limits)
    assert [(r.kind, r.joint) for r in refusals] == [("jerk", "panda_joint1")]
    assert refusals[0].value == pytest.approx(15000.0, rel=0.05)
    assert abs(refusals[0].time_s - i / RATE_HZ) <= 0.003 and refusals[0].count == 2
    assert controller_ratios(q, RATE_HZ, robot.limits)["jerk"] > 1.9  # the same, independently


TWINKLE = str(Path(__file__).parent.parent / "examples" / "melodies" / "twinkle.txt")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "embodiment"),
    [
        (["demo", "--scripted"], "franka_2f85"),
        (["demo", "--size", "320x240"], "franka_2f85"),
        (["demo", "xylophone", "--size", "480x360"], "ur5_dual_mallets"),
        (["demo", "xylophone", "--size", "480x360", "--melody", TWINKLE], "ur5_dual_mallets"),
        (
            ["demo", "xylophone", "--size", "480x360", "--plan-embodiment", "franka_mallet"],
            "ur5_dual_mallets",
        ),
    ],
)
def test_the_plans_the_demo_commands_write_stream_within_every_limit(
    args: list[str], embodiment: str, tmp_path: Path
) -> None:
    out = tmp_path / "demo"
    assert main([*args, "--no-video", "--out", str(out)]) in (0, 1)  # 1: the task failed in sim
    plan = JointPlan.load(out / "joint_plan.npz")
    robot = load_registry().create(embodiment)
    stream = stream_plan(plan, robot.limits, RATE_HZ)
    assert_within_limits(stream.q, RATE_HZ, robot.limits)
    assert_through_waypoints(plan, stream.q, RATE_HZ, robot.limits)
