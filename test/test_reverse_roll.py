"""
Rolling backwards: plan_maneuver's ``direction`` and the final corrections that use it.

The expected phases are derived here from the geometry (the chord's direction in the tangent
plane, or the great circle's tangents on a sphere, and signed angles in a tangent basis), every
plan is simulated to check that it reaches the goal at rest, and the tracker is run on a
backward plan through a plant that delivers 80 % of the accelerations.
"""

import math

from geometry_helpers import signed_angle, tangent_unit, unit
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.offline.closed_loop import kinematic_plant, reach_goal
from rolling_disk_ros.core.planning.corrections import plan_correction
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

#: Reached poses and rates at the end of a simulated plan [m, 1, rad/s].
GOAL_TOLERANCE = 1e-9
#: Phase angles derived here agree with the planner's to this [rad].
ANGLE_TOLERANCE = 1e-9
#: The closed-loop acceptance: within 1 mm and 0.1 degree.
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = math.radians(0.1)
RADIUS = 0.05
PHASE_TIME = 3.0

PLANE = make_surface('plane', {'point': (0.0, 0.0, 0.0), 'normal': (0.0, 0.0, 1.0)})
TILTED = make_surface('plane', {'point': (0.5, 1.0, -2.0), 'normal': (0.0, 3.0, 4.0)})
SPHERE = make_surface('sphere', {'radius': 2.0, 'center': (1.0, -1.0, 0.5)})
CYLINDER = make_surface('cylinder', {'radius': 1.0})


def reaches(surface, plan, goal_x, goal_gamma):
    final = simulate(surface, RADIUS, plan.start, plan.segments).final
    assert np.linalg.norm(final.position - goal_x) < GOAL_TOLERANCE
    assert np.linalg.norm(final.heading - goal_gamma) < GOAL_TOLERANCE
    assert abs(final.rolling_rate) < GOAL_TOLERANCE and abs(final.steering_rate) < GOAL_TOLERANCE


def heading(degrees):
    a = math.radians(degrees)
    return np.array([math.cos(a), math.sin(a), 0.0])


def test_a_goal_straight_behind_is_rolled_back_to_without_turning():
    x0, gamma0 = np.zeros(3), heading(30.0)
    goal = x0 - 3e-3 * gamma0
    for direction in ('backward', 'shorter'):
        plan = plan_maneuver(PLANE, RADIUS, x0, gamma0, goal, gamma0, PHASE_TIME,
                             direction=direction)
        assert [p.kind for p in plan.phases] == ['roll']
        assert plan.phases[0].angle == pytest.approx(-3e-3 / RADIUS, rel=1e-12)
        assert plan.duration == PHASE_TIME
        assert all(s.u2 == 0.0 for s in plan.segments)
        reaches(PLANE, plan, goal, gamma0)
    # The paper's forward plan turns about twice (two half turns) for the same 3 mm.
    forward = plan_maneuver(PLANE, RADIUS, x0, gamma0, goal, gamma0, PHASE_TIME)
    assert [p.kind for p in forward.phases] == ['steer', 'roll', 'steer']
    assert [abs(p.angle) for p in forward.phases] == pytest.approx(
        [math.pi, 3e-3 / RADIUS, math.pi], rel=1e-12)
    reaches(PLANE, forward, goal, gamma0)


def test_a_goal_straight_ahead_is_rolled_forward_to_when_shorter():
    x0, gamma0 = np.zeros(3), heading(-70.0)
    goal = x0 + 0.2 * gamma0
    plan = plan_maneuver(PLANE, RADIUS, x0, gamma0, goal, gamma0, PHASE_TIME,
                         direction='shorter')
    assert [(p.kind, p.angle) for p in plan.phases] == [('roll', pytest.approx(0.2 / RADIUS))]
    backward = plan_maneuver(PLANE, RADIUS, x0, gamma0, goal, gamma0, PHASE_TIME,
                             direction='backward')
    assert [abs(p.angle) for p in backward.phases] == pytest.approx(
        [math.pi, 0.2 / RADIUS, math.pi], rel=1e-12)
    assert backward.phases[1].angle < 0.0
    reaches(PLANE, backward, goal, gamma0)


def expected_backward(surface, x0, gamma0, xf, gammaf):
    """Phase angles rolling backwards: the heading against the path's tangents."""
    n0, nf = surface.normal(x0), surface.normal(xf)
    if surface.kind == 'sphere':
        c = surface.center
        u0, uf = unit(x0 - c), unit(xf - c)
        central = math.acos(float(np.clip(u0 @ uf, -1.0, 1.0)))
        start_tangent = tangent_unit(uf - u0, n0)
        end_tangent = -tangent_unit(u0 - uf, nf)
        length = surface.radius * central
    else:
        start_tangent = end_tangent = tangent_unit(xf - x0, n0)
        length = float(np.linalg.norm(xf - x0))
    return (signed_angle(gamma0, -start_tangent, n0), -length / RADIUS,
            signed_angle(-end_tangent, gammaf, nf))


@pytest.mark.parametrize('surface', [TILTED, SPHERE], ids=['plane', 'sphere'])
def test_backward_plans_roll_the_same_path_with_the_heading_flipped(surface):
    rng = np.random.default_rng(7)
    for _ in range(20):
        x0 = surface.project(rng.normal(size=3) * 2.0 + np.array([1.0, -1.0, 0.5]))
        xf = surface.project(x0 + rng.normal(size=3) * 0.8)
        gamma0 = tangent_unit(rng.normal(size=3), surface.normal(x0))
        gammaf = tangent_unit(rng.normal(size=3), surface.normal(xf))
        plan = plan_maneuver(surface, RADIUS, x0, gamma0, xf, gammaf, PHASE_TIME,
                             direction='backward')
        forward = plan_maneuver(surface, RADIUS, x0, gamma0, xf, gammaf, PHASE_TIME)
        assert [p.kind for p in plan.phases] == ['steer', 'roll', 'steer']
        np.testing.assert_allclose([p.angle for p in plan.phases],
                                   expected_backward(surface, x0, gamma0, xf, gammaf),
                                   rtol=1e-9, atol=ANGLE_TOLERANCE)
        assert plan.phases[1].angle == pytest.approx(-forward.phases[1].angle, rel=1e-12)
        reaches(surface, plan, xf, gammaf)
        shorter = plan_maneuver(surface, RADIUS, x0, gamma0, xf, gammaf, PHASE_TIME,
                                direction='shorter')
        turns = [abs(p.phases[0].angle) + abs(p.phases[2].angle) for p in (forward, plan)]
        assert abs(shorter.phases[0].angle) + abs(shorter.phases[2].angle) == \
            pytest.approx(min(turns), abs=ANGLE_TOLERANCE)


def test_unknown_direction_and_backward_along_a_plane_section_are_refused():
    x0, gamma0 = np.zeros(3), heading(0.0)
    with pytest.raises(InvalidParameterError, match='direction'):
        plan_maneuver(PLANE, RADIUS, x0, gamma0, [1.0, 0.0, 0.0], gamma0, direction='reverse')
    x0 = np.array([1.0, 0.0, 0.0])
    gamma0 = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    goal = np.array([0.0, 1.0, 0.5])
    with pytest.raises(InvalidParameterError, match='plane section'):
        plan_maneuver(CYLINDER, RADIUS, x0, gamma0, goal, gamma0, path='plane_section',
                      direction='backward')
    # 'shorter' along a plane section is the forward plan.
    forward, shorter = (plan_maneuver(CYLINDER, RADIUS, x0, -gamma0, goal, gamma0,
                                      path='plane_section', direction=d)
                        for d in ('forward', 'shorter'))
    assert [p.angle for p in shorter.phases] == [p.angle for p in forward.phases]


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(distance=st.floats(1e-4, 0.02), bearing=st.floats(-180.0, 180.0),
       start=st.floats(-180.0, 180.0), heading_error=st.floats(-5.0, 5.0))
def test_a_correction_never_turns_more_than_a_quarter_turn_before_rolling(
        distance, bearing, start, heading_error):
    # A residual anywhere around the disk (bearing from its heading), a goal heading a few
    # degrees off: rolling forwards or backwards, whichever turns less, the first turn is at
    # most 90 degrees plus half the heading error (|a1| + |a1'| = 180 degrees for the two
    # directions and a1 + a3 = the heading error, so the smaller total has |a1| <= 90 + |e| / 2).
    gamma0 = heading(start)
    goal = distance * heading(start + bearing)
    gammaf = heading(start + heading_error)
    plan = plan_correction(PLANE, RADIUS, DiskState(np.zeros(3), gamma0), goal, gammaf,
                           PHASE_TIME)
    first = plan.phases[0]
    if first.kind == 'steer':
        assert abs(first.angle) <= math.radians(90.0 + abs(heading_error) / 2.0) + 1e-9
    assert any(p.kind == 'roll' for p in plan.phases)
    reaches(PLANE, plan, goal, gammaf)


def test_the_tracker_follows_a_backward_plan_and_the_correction_reaches_the_goal():
    # A goal 0.3 m behind and 2 cm to the side: the plan rolls backwards. On the nominal model
    # the tracker's commands are the plan's own; with motors delivering 80 % of the
    # accelerations the feedback plus corrections (rolling backwards as well) end within 1 mm
    # and 0.1 degree.
    x0, gamma0 = np.zeros(3), heading(0.0)
    goal, gammaf = np.array([-0.3, 0.02, 0.0]), heading(2.0)
    plan = plan_correction(PLANE, RADIUS, DiskState(x0, gamma0), goal, gammaf, PHASE_TIME)
    roll = next(p for p in plan.phases if p.kind == 'roll')
    assert roll.angle < 0.0
    tracker = Tracker(PLANE, RADIUS, plan)
    for t in np.linspace(0.0, plan.duration, 37):
        ref = tracker.reference(float(t))
        u1, u2, err = tracker.command(float(t), DiskState(ref.position, ref.heading,
                                                          ref.rolling_rate, ref.steering_rate))
        assert (u1, u2) == pytest.approx((ref.u1, ref.u2), abs=1e-9)
        assert err.position < 1e-12
    attempts = reach_goal(PLANE, RADIUS, plan, kinematic_plant(PLANE, RADIUS, 0.8), 0.02,
                          3.0, (POSITION_TOLERANCE, HEADING_TOLERANCE), 3,
                          phase_time=PHASE_TIME)
    final = attempts[-1].goal_error
    assert final.position <= POSITION_TOLERANCE
    assert abs(final.heading) <= HEADING_TOLERANCE
    for attempt in attempts[1:]:
        assert all(abs(p.angle) <= math.radians(91.0) for p in attempt.plan.phases
                   if p.kind == 'steer')


def test_within_the_position_tolerance_a_correction_only_turns_in_place():
    # 0.4 mm off and 0.3 degree: with a 1 mm tolerance one steering phase of exactly the
    # heading error (pure u2, the contact point stays); without it, the paper's three phases
    # to a goal 0.4 mm away sideways turn by about 90 degrees and back.
    x0, gamma0 = np.zeros(3), heading(10.0)
    goal, gammaf = x0 + 4e-4 * heading(100.0), heading(10.3)
    state = DiskState(x0, gamma0)
    plan = plan_correction(PLANE, RADIUS, state, goal, gammaf, PHASE_TIME,
                           position_tolerance=POSITION_TOLERANCE)
    assert [p.kind for p in plan.phases] == ['steer']
    assert plan.phases[0].angle == pytest.approx(math.radians(0.3), rel=1e-9)
    assert all(s.u1 == 0.0 for s in plan.segments)
    reaches(PLANE, plan, x0, gammaf)
    np.testing.assert_array_equal(plan.goal_position, x0)
    full = plan_correction(PLANE, RADIUS, state, goal, gammaf, PHASE_TIME)
    assert [p.kind for p in full.phases] == ['steer', 'roll', 'steer']
    assert abs(full.phases[0].angle) == pytest.approx(math.radians(90.0), abs=math.radians(0.2))
    # Just beyond the tolerance the correction goes to the goal again.
    far = plan_correction(PLANE, RADIUS, state, x0 + 1.001e-3 * heading(100.0), gammaf,
                          PHASE_TIME, position_tolerance=POSITION_TOLERANCE)
    assert [p.kind for p in far.phases] == ['steer', 'roll', 'steer']


def test_reach_goal_keeps_the_goal_across_heading_only_corrections():
    # Motors delivering 80 % of the accelerations and 0.1 s of settling: the first plan (half
    # a millimetre sideways, turning by 30 degrees) ends short in heading; the corrections turn
    # in place and their errors are measured against the first plan's goal, not against where
    # the previous correction ended.
    x0, gamma0 = np.zeros(3), heading(0.0)
    plan = plan_maneuver(PLANE, RADIUS, x0, gamma0, x0 + 5e-4 * heading(90.0), heading(30.0),
                         PHASE_TIME)
    attempts = reach_goal(PLANE, RADIUS, plan, kinematic_plant(PLANE, RADIUS, 0.8), 0.02,
                          0.1, (POSITION_TOLERANCE, HEADING_TOLERANCE), 5,
                          phase_time=PHASE_TIME)
    assert len(attempts) >= 2
    assert all([p.kind for p in a.plan.phases] == ['steer'] for a in attempts[1:])
    for attempt in attempts[1:]:
        np.testing.assert_allclose(attempt.goal_error.position, np.linalg.norm(
            attempt.run.final.position - 5e-4 * heading(90.0)), rtol=1e-9, atol=1e-12)
    final = attempts[-1].goal_error
    assert final.position <= POSITION_TOLERANCE
    assert abs(final.heading) <= HEADING_TOLERANCE
