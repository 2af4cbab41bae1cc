"""
Closed-loop tracking (core): errors, nominal exactness, decay rates, disturbances, corrections.

The references are independent of the code under test: exact geodesic distances (the sphere's
central angle, the unrolled cylinder), parallel transport on the sphere read from the angle to
the great circle, the open loop integrated by :func:`simulate` over whole segments, and the
decay rates and step responses of the linearisation written out here from docs/tracking.md, and
for the dynamic model the same robot (stick: the kinematic model again) and a heavier one.
"""

from dataclasses import replace
import math

from hypothesis import given, Phase, settings, strategies as st
import numpy as np
import pytest
from robots import bridge_robot, NO_RESISTANCES
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.control.goal_outcome import GoalTolerances, judge_at_rest
from rolling_disk_ros.core.control.tracking import Tracker, TrackingGains
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.model.dynamics import DiskState, project_state
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.offline.closed_loop import bridge_plant, kinematic_plant, Push, \
    reach_goal, run_tracking
from rolling_disk_ros.core.planning.maneuver import Plan, plan_maneuver
from rolling_disk_ros.core.planning.tracking_errors import log_map, tracking_error
from rolling_disk_ros.core.robot.parameters import MagnetModel
from rolling_disk_ros.core.surfaces import make_surface

R_DISK = 0.2
T = 2.0
SQRT2 = math.sqrt(2.0)
#: Closed loop equals open loop on the nominal model to this [m] ...
NOMINAL_AGREEMENT = 1e-9
#: ... and the corrections vanish to round-off of the plan's inputs (relative).
NOMINAL_CORRECTION = 1e-9
#: Goal tolerances of the disturbed runs, and the open loop's miss that must be exceeded.
GOAL_POSITION = 1e-3
GOAL_HEADING = math.radians(0.1)
OPEN_LOOP_MISS = 5e-3
#: The plane's and the sphere's errors are exact to round-off.
EXACT = 1e-12
#: Control period of the node (50 Hz) and of the decay-rate measurements (near continuous).
PERIOD = 0.02
FINE_PERIOD = 0.005
#: A measured decay rate matches the design value to this (relative; the zero-order hold
#: over FINE_PERIOD shifts it by about rate * period / 2, under 1 %).
RATE_TOLERANCE = 0.02
SETTLE = 3.0
MAX_CORRECTIONS = 3

EXAMPLES = {
    'flat': (('plane', {}), ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
             ([5.0, 10.0, 0.0], [1.0, 0.0, 0.0])),
    'sphere': (('sphere', {'radius': 2.0}), ([0.0, 0.0, 2.0], [1.0, 0.0, 0.0]),
               ([SQRT2, -SQRT2, 0.0], [1.0, 1.0, 0.0])),
    'torus': (('torus', {'major_radius': 2.0, 'minor_radius': 0.5}),
              ([2.5, 0.0, 0.0], [0.0, 1.0, 0.0]),
              ([-2.46201938253052, 0.4341204441673257, 0.0], [0.0, 0.0, 1.0])),
}


@pytest.fixture(scope='module')
def plans():
    """Plans of the examples, made once (the torus' numerical geodesic takes seconds)."""
    cache = {}

    def get(name):
        if name not in cache:
            kind, start, goal = EXAMPLES[name]
            surface = make_surface(*kind)
            cache[name] = surface, plan_maneuver(surface, R_DISK, *start, *goal, phase_time=T)
        return cache[name]
    return get


def cruise_plan(surface, speed=1.0, ramp=1.0, cruise=10.0):
    """Return a straight plan along +x on the plane z = 0: ramp up, roll at ``speed``, stop."""
    accel = speed / R_DISK / ramp
    segments = (Segment(0.0, ramp, accel, 0.0), Segment(ramp, cruise, 0.0, 0.0),
                Segment(ramp + cruise, ramp, -accel, 0.0))
    start = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    length = speed * (ramp + cruise)
    goal = np.array([length, 0.0, 0.0])
    path = shortest_geodesic(surface, start.position, goal, start.heading)
    return Plan(segments, (), start, goal, start.heading, path)


def jumped(surface, state, along=0.0, cross=0.0, turn=0.0):
    """``state`` moved by (along, cross) in its body frame [m] and turned by ``turn`` [rad]."""
    n = surface.normal(state.position)
    sigma = np.cross(n, state.heading)
    x = state.position + along * state.heading + cross * sigma
    gamma = math.cos(turn) * state.heading + math.sin(turn) * sigma
    x, gamma = project_state(surface, x, gamma)
    return DiskState(x, gamma, state.rolling_rate, state.steering_rate)


def pushed_plant(surface, at, **jump):
    """Return the nominal plant with a state jump (a push) at time ``at`` [s]."""
    nominal = kinematic_plant(surface, R_DISK)

    def plant(t, state, u1, u2, dt):
        if t <= at < t + dt:
            first = nominal(t, state, u1, u2, at - t)
            return nominal(at, jumped(surface, first, **jump), u1, u2, t + dt - at)
        return nominal(t, state, u1, u2, dt)
    return plant


def decay_rate(times, values, start, end):
    """Least-squares slope of log |values| over [start, end] [1/s]."""
    window = (times >= start) & (times <= end)
    return float(np.polyfit(times[window], np.log(np.abs(values[window])), 1)[0])


# --- errors on the surface --------------------------------------------------------------------

def test_errors_are_in_the_body_frame_on_the_plane():
    plane = make_surface('plane', {})
    turn = math.radians(30.0)
    err = tracking_error(plane, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0]),
                         np.array([math.cos(turn), math.sin(turn), 0.0]))
    # sigma = n x gamma = +y: the reference 2 m to the left, 1 m ahead, turned 30 deg CCW.
    assert (err.along, err.cross, err.heading) == pytest.approx((1.0, 2.0, turn), abs=EXACT)
    assert err.position == pytest.approx(math.sqrt(5.0), abs=EXACT)
    behind = tracking_error(plane, np.zeros(3), np.array([0.0, 1.0, 0.0]),
                            np.array([0.5, -0.3, 0.0]), np.array([1.0, 0.0, 0.0]))
    # Heading +y: sigma = -x, so the point (0.5, -0.3) is 0.3 behind and 0.5 to the right.
    assert (behind.along, behind.cross, behind.heading) == pytest.approx(
        (-0.3, -0.5, -math.pi / 2), abs=EXACT)


@pytest.mark.parametrize('angle', [1e-4, 1e-2, 0.2])
def test_log_map_on_the_sphere_has_the_geodesic_length_and_direction(angle):
    big = 2.0
    sphere = make_surface('sphere', {'radius': big})
    x = np.array([0.0, 0.0, big])
    direction = np.array([math.cos(0.7), math.sin(0.7), 0.0])
    target = big * (math.cos(angle) * np.array([0.0, 0.0, 1.0]) + math.sin(angle) * direction)
    e = log_map(sphere, x, target)
    length = big * angle
    # Exact direction; length short by 3 theta^4 / 40 (relative), the documented order.
    np.testing.assert_allclose(e / np.linalg.norm(e), direction, atol=EXACT)
    assert np.linalg.norm(e) == pytest.approx(length, rel=3 * angle ** 4 / 40 * 1.01 + EXACT)
    assert abs(np.linalg.norm(e) - length) <= 3 * angle ** 4 / 40 * length * 1.01 + EXACT


def test_log_map_on_the_cylinder_is_fourth_order():
    cylinder = make_surface('cylinder', {'radius': 1.0})
    x = np.array([1.0, 0.0, 0.0])
    errors = []
    for s in (0.04, 0.02, 0.01):
        beta = 0.6  # angle of the geodesic to the axis
        theta, z = s * math.sin(beta), s * math.cos(beta)
        target = np.array([math.cos(theta), math.sin(theta), z])
        # Unrolled (a theta, z) plane: the geodesic is the segment of length s, direction beta.
        exact = s * np.array([0.0, math.sin(beta), math.cos(beta)])
        errors.append(np.linalg.norm(log_map(cylinder, x, target) - exact))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.8), (errors, orders)
    assert errors[-1] < 1e-8


def test_heading_error_on_the_sphere_is_parallel_transport():
    big = 2.0
    sphere = make_surface('sphere', {'radius': big})
    x = np.array([0.0, 0.0, big])
    gamma = np.array([1.0, 0.0, 0.0])
    angle = 0.3
    x_r = big * np.array([math.sin(angle), 0.0, math.cos(angle)])
    # Transport along a great circle keeps the angle to it: at x_r the great circle's tangent
    # (away from x) is t_r; the reference heading makes 25 deg with it, so the transported one
    # makes 25 deg with the tangent at x (+x): the heading error is 25 deg.
    t_r = np.array([math.cos(angle), 0.0, -math.sin(angle)])
    sigma_r = np.cross(x_r / big, t_r)
    phi = math.radians(25.0)
    gamma_r = math.cos(phi) * t_r + math.sin(phi) * sigma_r
    err = tracking_error(sphere, x, gamma, x_r, gamma_r)
    assert err.heading == pytest.approx(phi, abs=EXACT)
    assert err.along == pytest.approx(big * angle * (1 - 3 * angle ** 4 / 40), rel=1e-3)
    assert abs(err.cross) < EXACT


# --- the nominal model ------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['flat', 'sphere', 'torus'])
def test_nominal_closed_loop_is_the_open_loop(plans, name):
    surface, plan = plans(name)
    open_loop = simulate(surface, R_DISK, plan.start, plan.segments).final
    tracker = Tracker(surface, R_DISK, plan)
    run = run_tracking(tracker, kinematic_plant(surface, R_DISK), plan.start, PERIOD,
                       plan.duration)
    assert np.linalg.norm(run.final.position - open_loop.position) < NOMINAL_AGREEMENT
    assert np.linalg.norm(run.final.heading - open_loop.heading) < NOMINAL_AGREEMENT
    planned = np.array([plan.input_at(t) for t in run.times[:-1]])
    scale = np.abs(planned).max()
    assert np.abs(run.commands - planned).max() <= NOMINAL_CORRECTION * scale
    assert np.abs(run.errors[:, :2]).max() < NOMINAL_AGREEMENT
    # Every switch of the plan is a control time.
    assert set(tracker.switch_times) <= set(run.times.tolist())


@pytest.mark.parametrize('name', ['flat', 'sphere'])
def test_reference_is_the_plans_motion(plans, name):
    surface, plan = plans(name)
    tracker = Tracker(surface, R_DISK, plan)
    for t in (0.0, 0.337, 1.0, 2.5, 3.999, 5.25, plan.duration, plan.duration + 1.0):
        head = [s for s in plan.segments if s.start < t]
        cut = [Segment(s.start, min(s.duration, t - s.start), s.u1, s.u2) for s in head]
        expected = simulate(surface, R_DISK, plan.start, cut).final
        ref = tracker.reference(t)
        np.testing.assert_allclose(ref.position, expected.position, atol=1e-10)
        np.testing.assert_allclose(ref.heading, expected.heading, atol=1e-10)
        if t < plan.duration:
            assert (ref.rolling_rate, ref.steering_rate) == pytest.approx(
                (expected.rolling_rate, expected.steering_rate), abs=1e-9)
            assert (ref.u1, ref.u2) == plan.input_at(t)
        else:
            assert (ref.rolling_rate, ref.steering_rate, ref.u1, ref.u2) == (0, 0, 0, 0)


# --- local convergence on the plane -----------------------------------------------------------

def test_decay_rates_on_a_straight_path_match_the_linearisation():
    plane = make_surface('plane', {})
    gains = TrackingGains(along_rate=1.0, cross_frequency=2.0, damping=1.25, blend_speed=0.05)
    speed = 1.0
    plan = cruise_plan(plane, speed)
    push_time = 1.5
    tracker = Tracker(plane, R_DISK, plan, gains)
    plant = pushed_plant(plane, push_time, along=0.01, cross=0.01)
    run = run_tracking(tracker, plant, plan.start, FINE_PERIOD, 11.0)
    # Linearisation (docs/tracking.md): x_e' = -k_x x_e; y_e'' + k_th y_e' + g(v) v y_e = 0.
    k_th = 2 * gains.damping * gains.cross_frequency
    stiffness = gains.cross_frequency ** 2 * speed ** 2 / (speed ** 2 + gains.blend_speed ** 2)
    slow = max(np.roots([1.0, k_th, stiffness]).real)
    times, along, cross = run.times - push_time, run.errors[:, 0], run.errors[:, 1]
    measured = decay_rate(times, along, 2.0, 8.0)
    assert measured == pytest.approx(-gains.along_rate, rel=RATE_TOLERANCE)
    assert decay_rate(times, cross, 3.0, 9.0) == pytest.approx(slow, rel=RATE_TOLERANCE)


def test_heading_error_decays_while_turning_in_place():
    plane = make_surface('plane', {})
    start = DiskState(np.zeros(3), np.array([0.0, 1.0, 0.0]))
    plan = plan_maneuver(plane, R_DISK, start.position, start.heading, start.position,
                         [1.0, 0.0, 0.0], phase_time=T)
    theta0 = math.radians(2.0)
    perturbed = jumped(plane, start, turn=-theta0)  # turned clockwise: error +theta0
    gains = TrackingGains()
    run = run_tracking(Tracker(plane, R_DISK, plan, gains), kinematic_plant(plane, R_DISK),
                       perturbed, FINE_PERIOD, T)
    # th' = -k_th th + e_w, e_w' = -k_w e_w with e_w(0) = k_th th0: the step response.
    k_th, k_w = gains.heading_rate, gains.steering_rate
    t = run.times
    expected = theta0 * (np.exp(-k_th * t) + k_th * (np.exp(-k_th * t) - np.exp(-k_w * t))
                         / (k_w - k_th))
    np.testing.assert_allclose(run.errors[:, 2], expected, atol=0.02 * theta0)
    # Turning in place moves nothing sideways: the position error stays zero.
    assert np.abs(run.errors[:, :2]).max() < EXACT


# Not shrunk: each example is a 9 s closed loop.
@pytest.mark.slow
@settings(max_examples=12, deadline=None, phases=(Phase.explicit, Phase.generate))
@given(along=st.floats(-0.02, 0.02, allow_subnormal=False),
       cross=st.floats(-0.02, 0.02, allow_subnormal=False),
       turn=st.floats(-math.radians(3.0), math.radians(3.0), allow_subnormal=False))
def test_small_perturbations_on_the_plane_decay(along, cross, turn):
    plane = make_surface('plane', {})
    plan = cruise_plan(plane, speed=0.5, cruise=8.0)
    tracker = Tracker(plane, R_DISK, plan)
    start = jumped(plane, plan.start, along, cross, turn)
    initial = tracker.error(0.0, start)
    run = run_tracking(tracker, kinematic_plant(plane, R_DISK), start, PERIOD, 9.0)
    final = run.errors[-1]
    # A heading error alone turns into cross-track error on the way: 1 m per rad of scale.
    assert math.hypot(*final[:2]) <= 1e-3 * (initial.position + abs(initial.heading)) + 1e-9
    assert abs(final[2]) <= 1e-3 * abs(initial.heading) + 1e-9 + 1e-3 * initial.position


# --- disturbances -----------------------------------------------------------------------------

@pytest.mark.parametrize('name', ['flat', 'sphere'])
def test_weak_motors_feedback_reaches_the_goal_open_loop_misses(plans, name):
    surface, plan = plans(name)
    plant = kinematic_plant(surface, R_DISK, input_scale=0.8)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    closed = reach_goal(surface, R_DISK, plan, plant, PERIOD, SETTLE, tolerances,
                        MAX_CORRECTIONS)
    final = closed[-1].goal_error
    assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING
    assert not correction_needed(closed[-1].run.final, plan.goal_position, plan.goal_heading,
                                 *tolerances)
    opened = reach_goal(surface, R_DISK, plan, plant, PERIOD, SETTLE, tolerances,
                        MAX_CORRECTIONS, open_loop=True)
    assert len(opened) == 1
    miss = np.linalg.norm(opened[0].run.final.position - plan.goal_position)
    assert miss > OPEN_LOOP_MISS


def test_inside_a_pipe_weak_motors_reach_the_goal():
    pipe = make_surface('cylinder', {'radius': 1.0, 'side': 'inside'})
    plan = plan_maneuver(pipe, R_DISK, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 1.5],
                         [1.0, 0.0, 0.0], phase_time=T)
    open_loop = simulate(pipe, R_DISK, plan.start, plan.segments).final
    nominal = run_tracking(Tracker(pipe, R_DISK, plan), kinematic_plant(pipe, R_DISK),
                           plan.start, PERIOD, plan.duration)
    assert np.linalg.norm(nominal.final.position - open_loop.position) < NOMINAL_AGREEMENT
    plant = kinematic_plant(pipe, R_DISK, input_scale=0.8)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    closed = reach_goal(pipe, R_DISK, plan, plant, PERIOD, SETTLE, tolerances, MAX_CORRECTIONS)
    final = closed[-1].goal_error
    assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING
    opened = reach_goal(pipe, R_DISK, plan, plant, PERIOD, 0.0, tolerances, 0, open_loop=True)
    assert opened[0].goal_error.position > OPEN_LOOP_MISS


def test_push_mid_roll_is_corrected(plans):
    surface, plan = plans('flat')
    roll = plan.phases[1]
    plant = pushed_plant(surface, roll.start + 0.5 * roll.duration, cross=0.05, turn=0.05)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    closed = reach_goal(surface, R_DISK, plan, plant, PERIOD, SETTLE, tolerances,
                        MAX_CORRECTIONS)
    final = closed[-1].goal_error
    assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING
    # The push shows in the tracking error of the first attempt.
    assert np.abs(closed[0].run.errors[:, 1]).max() > 0.04
    opened = reach_goal(surface, R_DISK, plan, plant, PERIOD, SETTLE, tolerances,
                        MAX_CORRECTIONS, open_loop=True)
    assert np.linalg.norm(opened[0].run.final.position - plan.goal_position) > OPEN_LOOP_MISS


def test_commands_stay_within_the_motion_limits(plans):
    surface, plan = plans('sphere')
    limits = MotionLimits(max_roll_rate=18.0, max_steer_rate=2.0, max_acceleration=25.0)
    roll = plan.phases[1]
    plant = pushed_plant(surface, roll.start + 0.5 * roll.duration, along=-0.5, cross=0.3,
                         turn=0.5)
    tracker = Tracker(surface, R_DISK, plan, limits=limits)
    run = run_tracking(tracker, plant, plan.start, PERIOD, plan.duration + SETTLE)
    assert np.abs(run.commands).max() <= limits.max_acceleration
    # The push made the law ask for more than the limits: it saturated.
    assert np.abs(run.commands).max() == pytest.approx(limits.max_acceleration)
    rates = []
    state = plan.start
    for (u1, u2), t, t_next in zip(run.commands, run.times[:-1], run.times[1:]):
        state = plant(t, state, u1, u2, t_next - t)
        rates.append((state.rolling_rate, state.steering_rate))
    rates = np.abs(np.array(rates))
    # Rates settle onto the limits from below at the rate loop's speed: within one tick's
    # worth of the largest acceleration.
    step = limits.max_acceleration * PERIOD
    assert rates[:, 0].max() <= limits.max_roll_rate + step
    assert rates[:, 1].max() <= limits.max_steer_rate + step


# --- final correction -------------------------------------------------------------------------

def correction_needed(state, goal_position, goal_heading, position_tolerance,
                      heading_tolerance):
    """Whether the goal life's rule plans a correction from ``state`` (rates not judged)."""
    tolerances = GoalTolerances(position_tolerance, heading_tolerance, math.inf)
    return judge_at_rest(state, goal_position, goal_heading, tolerances, 0, 1).status is None


def test_correction_needed_uses_both_tolerances():
    plane = make_surface('plane', {})
    goal_x, goal_h = np.array([1.0, 2.0, 0.0]), np.array([1.0, 0.0, 0.0])
    at_goal = DiskState(goal_x, goal_h)
    assert not correction_needed(at_goal, goal_x, goal_h, 1e-3, 1e-3)
    off = jumped(plane, at_goal, cross=2e-3)
    assert correction_needed(off, goal_x, goal_h, 1e-3, 1e-3)
    assert not correction_needed(off, goal_x, goal_h, 3e-3, 1e-3)
    turned = jumped(plane, at_goal, turn=2e-3)
    assert correction_needed(turned, goal_x, goal_h, 1e-3, 1e-3)
    assert not correction_needed(turned, goal_x, goal_h, 1e-3, 3e-3)
    with pytest.raises(InvalidParameterError, match='position_tolerance'):
        correction_needed(at_goal, goal_x, goal_h, -1.0, 1e-3)


def test_corrections_stop_at_max_corrections(plans):
    surface, plan = plans('flat')
    plant = kinematic_plant(surface, R_DISK, input_scale=0.8)
    # Tolerances no run can meet: the first maneuver and exactly two corrections.
    attempts = reach_goal(surface, R_DISK, plan, plant, PERIOD, 0.5, (0.0, 0.0), 2)
    assert len(attempts) == 3
    assert attempts[1].start_time == pytest.approx(plan.duration + 0.5)
    for previous, attempt in zip(attempts, attempts[1:]):
        np.testing.assert_allclose(attempt.plan.start.position, previous.run.final.position)
        assert attempt.plan.goal_position == pytest.approx(plan.goal_position)


def test_gains_are_validated():
    with pytest.raises(InvalidParameterError, match='damping'):
        TrackingGains(damping=0.0)
    with pytest.raises(InvalidParameterError, match='along_rate'):
        TrackingGains(along_rate=float('nan'))


def test_non_finite_state_is_refused(plans):
    surface, plan = plans('flat')
    tracker = Tracker(surface, R_DISK, plan)
    bad = DiskState(np.array([0.0, float('nan'), 0.0]), plan.start.heading)
    with pytest.raises(ValueError, match='not finite'):
        tracker.command(1.0, bad)
    with pytest.raises(ValueError, match='not finite'):
        tracker.command(float('inf'), plan.start)


def test_heading_far_away_is_projected():
    sphere = make_surface('sphere', {'radius': 1.0})
    # Normals 143 degrees apart: the heading +y is tangent at both points, kept as it is.
    x = np.array([0.0, 0.0, 1.0])
    x_r = np.array([math.sin(2.5), 0.0, math.cos(2.5)])
    err = tracking_error(sphere, x, np.array([1.0, 0.0, 0.0]), x_r, np.array([0.0, 1.0, 0.0]))
    assert err.heading == pytest.approx(math.pi / 2, abs=EXACT)


DYNAMIC_RADIUS = 0.05
DYNAMIC_PHASE_TIME = 3.0


def robot(mass):
    """Return a robot of ``mass`` [kg], r = 5 cm, with the bridge's limits, no resistances."""
    return bridge_robot(mass, DYNAMIC_RADIUS, **NO_RESISTANCES)


def dynamic_plan(plane):
    """Return a 1.1 m maneuver on the floor for the r = 5 cm robot."""
    return plan_maneuver(plane, DYNAMIC_RADIUS, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                         [1.0, 0.5, 0.0], [1.0, 0.0, 0.0], phase_time=DYNAMIC_PHASE_TIME)


@pytest.mark.slow
def test_dynamic_model_with_a_heavier_robot_than_the_bridge_believes():
    plane = make_surface('plane', {})
    radius, phase_time = DYNAMIC_RADIUS, DYNAMIC_PHASE_TIME
    plan = dynamic_plan(plane)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    # The right robot: the bridge's law read backwards is the kinematic model (sticking).
    nominal = reach_goal(plane, radius, plan, bridge_plant(plane, robot(2.0)), PERIOD, 0.0,
                         tolerances, 0, open_loop=True)
    assert nominal[0].goal_error.position < NOMINAL_AGREEMENT
    heavy = bridge_plant(plane, robot(2.0), robot(2.5))
    opened = reach_goal(plane, radius, plan, heavy, PERIOD, 0.0, tolerances, 0,
                        open_loop=True)
    assert opened[0].goal_error.position > OPEN_LOOP_MISS
    closed = reach_goal(plane, radius, plan, bridge_plant(plane, robot(2.0), robot(2.5)),
                        PERIOD, SETTLE, tolerances, MAX_CORRECTIONS, phase_time=phase_time)
    final = closed[-1].goal_error
    assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING


@pytest.mark.parametrize('name', ['flat', 'sphere'])
def test_ticks_off_the_switches_still_switch_on_time(plans, name):
    surface, plan = plans(name)
    tracker = Tracker(surface, R_DISK, plan)
    plant = kinematic_plant(surface, R_DISK)
    offset = 0.0137  # a timer started at an arbitrary moment after the plan's start
    ticks = np.concatenate(([0.0], np.arange(offset, plan.duration, PERIOD), [plan.duration]))
    state = plan.start
    sent = []
    for t, t_next in zip(ticks[:-1], ticks[1:]):
        commands, _ = tracker.timed_commands(t, state, t_next - t)
        ends = [c[0] for c in commands[1:]] + [t_next]
        for (start, u1, u2), end in zip(commands, ends):
            sent.append((start, u1, u2))
            state = plant(start, state, u1, u2, end - start)
    open_loop = simulate(surface, R_DISK, plan.start, plan.segments).final
    assert np.linalg.norm(state.position - open_loop.position) < NOMINAL_AGREEMENT
    times = [c[0] for c in sent]
    assert {s.start for s in plan.segments} <= set(times)
    for start, u1, u2 in sent:
        assert (u1, u2) == pytest.approx(plan.input_at(start), abs=NOMINAL_CORRECTION * 60)


@pytest.mark.slow
def test_dynamic_model_pushed_against_the_motion_mid_roll():
    plane = make_surface('plane', {})
    plan = dynamic_plan(plane)
    roll = plan.phases[1]
    direction = plan.path.start_tangent
    # 3 N against the motion and 3 N sideways for 1 s; sticking, friction takes the sideways
    # part, the backward part slows the wheel down.
    force = tuple(-3.0 * direction + 3.0 * np.cross([0.0, 0.0, 1.0], direction))
    push = Push(roll.start + 0.5 * roll.duration - 0.5, 1.0, force)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    opened = reach_goal(plane, DYNAMIC_RADIUS, plan,
                        bridge_plant(plane, robot(2.0), pushes=[push]), PERIOD, 0.0,
                        tolerances, 0, open_loop=True)
    assert opened[0].goal_error.position > OPEN_LOOP_MISS
    closed = reach_goal(plane, DYNAMIC_RADIUS, plan,
                        bridge_plant(plane, robot(2.0), pushes=[push]), PERIOD, SETTLE,
                        tolerances, MAX_CORRECTIONS, phase_time=DYNAMIC_PHASE_TIME)
    final = closed[-1].goal_error
    assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING
    assert np.abs(closed[0].run.errors[:, 0]).max() > 0.01  # the push shows along the track


@pytest.mark.slow
def test_on_a_wall_with_a_weaker_magnet_feedback_reaches_the_goal():
    wall = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
    plan = plan_maneuver(wall, DYNAMIC_RADIUS, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.8, 0.6],
                         [0.0, 1.0, 0.0], phase_time=DYNAMIC_PHASE_TIME)
    # The plant's magnet gives 80 % of the pull the bridge counts on, and its tread would slip
    # at a kinetic friction 20 % below the static one. Open loop, the bridge's torques held over
    # each 20 ms period do not quite hold the robot against gravity as its heading turns: it
    # drifts down the wall.
    weak = replace(robot(2.0), magnet=MagnetModel(16.0, 100.0),
                   kinetic_friction_coefficient=0.4)
    tolerances = (GOAL_POSITION, GOAL_HEADING)
    for open_loop in (True, False):
        events = []
        plant = bridge_plant(wall, robot(2.0), weak, events=events)
        attempts = reach_goal(wall, DYNAMIC_RADIUS, plan, plant, PERIOD, SETTLE, tolerances,
                              MAX_CORRECTIONS, phase_time=DYNAMIC_PHASE_TIME,
                              open_loop=open_loop)
        assert events == []  # it sticks throughout
        final = attempts[-1].goal_error
        if open_loop:
            assert final.position > OPEN_LOOP_MISS
        else:
            assert final.position < GOAL_POSITION and abs(final.heading) < GOAL_HEADING


#: Trackers shared by the examples of a property test (building one takes 0.1 s).
TRACKERS = {}


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(direction=st.tuples(*[st.floats(-1.0, 1.0)] * 3), angle=st.floats(-math.pi, math.pi),
       w_r=st.floats(-100.0, 100.0), w_s=st.floats(-20.0, 20.0), t=st.floats(-1.0, 8.0))
def test_any_finite_state_gives_commands_within_the_limits(plans, direction, angle, w_r, w_s,
                                                           t):
    surface, plan = plans('sphere')
    d = np.array(direction)
    if np.linalg.norm(d) < 1e-3:
        d = np.array([0.0, 0.0, 1.0])
    x = surface.project(2.0 * d / np.linalg.norm(d))
    n = surface.normal(x)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    gamma = math.cos(angle) * e1 + math.sin(angle) * np.cross(n, e1)
    limits = MotionLimits()
    u1, u2, err = TRACKERS.setdefault('sphere', Tracker(surface, R_DISK, plan)).command(
        t, DiskState(x, gamma, w_r, w_s))
    assert math.isfinite(u1) and math.isfinite(u2)
    assert max(abs(u1), abs(u2)) <= limits.max_acceleration
    assert all(math.isfinite(v) for v in (err.along, err.cross, err.heading))
