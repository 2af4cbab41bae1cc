"""
``phase_time: auto`` within the planner's motion limits (core/feasibility).

The shortest feasible T must also keep the plan's peak rates and accelerations within
MotionLimits, which the planner checks (check_plan) after the search. Checked against the closed
form of profile (9) for turns in place (w* = 2 |a| / T, |u2| = 4 |a| / T^2), the scalar search
against the array search, and for random goals and limits (hypothesis) that the plan at the auto
T passes check_plan and that a slightly shorter T does not, where the motion limits bind.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from robots import bridge_robot
from rolling_disk_ros.core.base.errors import InfeasiblePlanError
from rolling_disk_ros.core.base.limits import check_plan, MotionLimits, PlanLimitError
from rolling_disk_ros.core.feasibility.maneuver_layout import plan_maneuvers
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN, \
    PHASE_TIME_TOLERANCE, plan_load, shortest_feasible_phase_time
from rolling_disk_ros.core.feasibility.reachability import reach
from rolling_disk_ros.core.planning.maneuver import PHASE_TIME_RANGE, plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

#: Both searches stop within PHASE_TIME_TOLERANCE above the true shortest T (and take T_min
#: itself where the motion limits bind), so they agree to twice that (relative).
SAME_PHASE_TIME = 2.0 * PHASE_TIME_TOLERANCE
#: Relative shortening of a motion-limited T after which check_plan must refuse the plan (well
#: above the 1e-9 slack the search adds, well below any real change).
SHORTER = 1e-6
START = np.zeros(3)
START_HEADING = np.array([0.0, 1.0, 0.0])


def both_searches(surface, bot, goal, heading, limits):
    """Return (scalar T, its plan, array T) of one maneuver from START."""
    phase_time, plan, load = shortest_feasible_phase_time(
        bot, surface, START, START_HEADING, goal, heading, DEFAULT_PLAN_MARGIN, limits=limits)
    assert load.min_margin >= DEFAULT_PLAN_MARGIN
    maneuvers = plan_maneuvers(surface, START, START_HEADING, np.array([goal]), heading)
    result = reach(bot, surface, maneuvers, limits=limits)
    assert result.reachable[0], result.reasons[0]
    return phase_time, plan, float(result.phase_time[0])


@pytest.mark.parametrize('max_steer_rate, max_acceleration', [(20.0, 1000.0), (1000.0, 10.0),
                                                              (5.0, 2.0)])
@pytest.mark.parametrize('angle', [math.pi / 2, -3.0])
def test_a_turn_in_place_takes_the_closed_form_phase_time(angle, max_steer_rate,
                                                          max_acceleration):
    # Turning in place by a on a floor with a 50 N m steering motor (I_s |u2| <= 0.01 x 1000 N m)
    # needs little of the torque and magnet limits, so the torque search alone would go to a
    # shorter T than the motion limits allow; profile (9) peaks at
    # w_s = 2 |a| / T with |u2| = 4 |a| / T^2, so the limits ask for
    # T = max(2 |a| / max_steer_rate, 2 sqrt(|a| / max_acceleration)).
    surface = make_surface('plane', {})
    heading = np.array([-math.sin(angle), math.cos(angle), 0.0])
    limits = MotionLimits(max_steer_rate=max_steer_rate, max_acceleration=max_acceleration)
    expected = max(2.0 * abs(angle) / max_steer_rate,
                   2.0 * math.sqrt(abs(angle) / max_acceleration))
    bot = bridge_robot(max_steer_torque=50.0)
    phase_time, plan, array_time = both_searches(surface, bot, START, heading, limits)
    assert len(plan.phases) == 1 and plan.phases[0].kind == 'steer'
    assert plan.phases[0].angle == pytest.approx(angle, abs=1e-12)
    assert phase_time == pytest.approx(expected, rel=1e-8)
    assert array_time == pytest.approx(expected, rel=1e-8)
    check_plan(plan.segments, limits)
    with pytest.raises(PlanLimitError):
        check_plan(plan_maneuver(surface, 0.2, START, START_HEADING, START, heading,
                                 phase_time * (1.0 - SHORTER)).segments, limits)


def test_a_long_roll_takes_the_roll_rate_bound():
    # 10 m straight ahead: w_r = 2 (L / r) / T <= max_roll_rate binds before the torques do.
    surface = make_surface('plane', {})
    goal, heading = np.array([0.0, 10.0, 0.0]), START_HEADING
    limits = MotionLimits(max_roll_rate=20.0)
    expected = 2.0 * (10.0 / 0.2) / 20.0
    bot = bridge_robot(max_wheel_torque=100.0)
    phase_time, plan, array_time = both_searches(surface, bot, goal, heading, limits)
    assert phase_time == pytest.approx(expected, rel=1e-8)
    assert array_time == pytest.approx(expected, rel=1e-8)
    check_plan(plan.segments, limits)


def test_where_the_torques_bind_the_limits_change_nothing():
    # The pure roll of test_reachability's closed form: its T is set by the wheel torque, above
    # what the default motion limits ask, so it is the same with and without them.
    surface = make_surface('plane', {})
    goal = np.array([0.0, 5.0, 0.0])
    loose = MotionLimits(1e3, 1e3, 1e6)
    tight_t = both_searches(surface, bridge_robot(), goal, START_HEADING, MotionLimits())
    loose_t = both_searches(surface, bridge_robot(), goal, START_HEADING, loose)
    assert tight_t[0] == pytest.approx(loose_t[0], rel=1e-12)
    assert tight_t[2] == pytest.approx(loose_t[2], rel=1e-12)


def test_limits_no_phase_time_can_meet_say_so():
    # A half turn at most 1e-3 rad/s: T >= 2 pi / 1e-3 s, beyond the planner's range.
    surface = make_surface('plane', {})
    heading = -START_HEADING
    limits = MotionLimits(max_steer_rate=1e-3)
    assert 2.0 * math.pi / 1e-3 > PHASE_TIME_RANGE[1]
    with pytest.raises(InfeasiblePlanError, match='max_steer_rate needs a phase time'):
        shortest_feasible_phase_time(bridge_robot(), surface, START, START_HEADING, START, heading,
                                     limits=limits)
    maneuvers = plan_maneuvers(surface, START, START_HEADING, np.array([START]), heading)
    result = reach(bridge_robot(), surface, maneuvers, limits=limits)
    assert not result.reachable[0]
    assert 'max_steer_rate needs a phase time' in result.reasons[0]


@settings(max_examples=25, deadline=None)
@given(x=st.floats(-8.0, 8.0), y=st.floats(-8.0, 8.0), yaw=st.floats(-math.pi, math.pi),
       roll_rate=st.floats(5.0, 200.0), steer_rate=st.floats(0.5, 40.0),
       acceleration=st.floats(1.0, 2000.0), surface_kind=st.sampled_from(['plane', 'sphere']))
def test_the_auto_plan_passes_check_plan(x, y, yaw, roll_rate, steer_rate, acceleration,
                                         surface_kind):
    # Random goals and limits on the floor and the paper's sphere: the plan at auto T keeps the
    # margin and passes the planner's check, the array search agrees, and where a motion limit
    # binds (the torque margin is above the one kept) a slightly shorter T is refused.
    if surface_kind == 'plane':
        surface, start = make_surface('plane', {}), START
        goal = np.array([x, y, 0.0])
    else:
        surface, start = make_surface('sphere', {'radius': 2.0}), np.array([0.0, 0.0, 2.0])
        # Polar angle up to 1.2 rad: the horizontal goal heading is never along the normal.
        polar, azimuth = (x + 8.0) / 16.0 * 1.2, y / 8.0 * math.pi
        goal = 2.0 * np.array([math.sin(polar) * math.cos(azimuth),
                               math.sin(polar) * math.sin(azimuth), math.cos(polar)])
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    limits = MotionLimits(roll_rate, steer_rate, acceleration)
    bot = bridge_robot()
    phase_time, plan, load = shortest_feasible_phase_time(
        bot, surface, start, START_HEADING, goal, heading, DEFAULT_PLAN_MARGIN, limits=limits)
    if not plan.phases:
        return
    check_plan(plan.segments, limits)
    assert load.min_margin >= DEFAULT_PLAN_MARGIN
    maneuvers = plan_maneuvers(surface, start, START_HEADING, np.array([goal]), heading)
    result = reach(bot, surface, maneuvers, limits=limits)
    assert result.reachable[0], result.reasons[0]
    assert result.phase_time[0] == pytest.approx(phase_time, rel=SAME_PHASE_TIME)
    shorter = phase_time * (1.0 - SHORTER)
    if shorter < PHASE_TIME_RANGE[0]:
        return
    # The search stops within PHASE_TIME_TOLERANCE above the shortest T the margin allows: if
    # a T shorter by that much still keeps the margin, the margin did not stop it, a motion
    # limit did, and a slightly shorter plan must be refused.
    tighter = plan_maneuver(surface, bot.disk_radius, start, START_HEADING, goal, heading,
                            phase_time * (1.0 - PHASE_TIME_TOLERANCE))
    if plan_load(bot, surface, tighter).min_margin >= DEFAULT_PLAN_MARGIN:
        quicker = plan_maneuver(surface, bot.disk_radius, start, START_HEADING, goal, heading,
                                shorter)
        with pytest.raises(PlanLimitError):
            check_plan(quicker.segments, limits)
