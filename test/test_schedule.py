"""The timed command queue (core.schedule): exact switches, replacement rule, late commands."""

import math

import numpy as np
import pytest

from rolling_disk_ros.core.base.errors import StateDomainError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE, MAX_RATE
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.control.schedule import CommandSchedule, NS_PER_S, plan_commands, \
    plan_path, predict
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

PLANE = make_surface('plane', {})
SPHERE = make_surface('sphere', {'radius': 2.0})
RADIUS = 0.2
START = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]))
ON_TOP = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]))
S = NS_PER_S


def _steer_schedule():
    schedule = CommandSchedule(PLANE, RADIUS, START, 0)
    schedule.push(1 * S, 0.0, 2.0)
    schedule.push(2 * S, 0.0, -2.0)
    schedule.push(3 * S, 0.0, 0.0)
    return schedule


@pytest.mark.parametrize('ticks', [1, 7, 1000])
def test_switches_are_exact_whatever_the_ticks(ticks):
    # Steer +2 rad/s^2 for 1 s, -2 for 1 s: the heading turns by exactly 2 rad (triangle
    # of height 2 rad/s over 2 s), whatever the advance() steps, which rarely hit a switch.
    schedule = _steer_schedule()
    for k in range(1, ticks + 1):
        schedule.advance(round(4 * S * k / ticks))
    state = schedule.state
    np.testing.assert_allclose(state.heading, [math.cos(2.0), math.sin(2.0), 0.0], atol=1e-12)
    # Rates are exact polynomials from each switch: exactly zero after the phase, so the next
    # phase gets the closed forms, and the joint angle is exact too.
    assert state.steering_rate == 0.0
    assert state.steer_angle == 2.0
    assert schedule.pending == ()


def test_a_command_replaces_every_pending_one_from_its_stamp():
    schedule = _steer_schedule()
    schedule.push(int(1.5 * S), 0.0, 0.0)
    assert schedule.pending == ((1 * S, 0.0, 2.0), (int(1.5 * S), 0.0, 0.0))
    schedule.advance(4 * S)
    # Only half a second of +2 rad/s^2: rate 1 rad/s kept, angle 0.25 + 1 * 2.5.
    assert schedule.state.steering_rate == pytest.approx(1.0)
    assert schedule.state.steer_angle == pytest.approx(0.25 + 2.5)


def test_late_command_applies_now_and_reports_lateness():
    schedule = CommandSchedule(PLANE, RADIUS, START, 0)
    schedule.advance(2 * S)
    assert schedule.push(int(1.5 * S), 1.0, 0.0) == int(0.5 * S)
    assert schedule.command == (1.0, 0.0)
    schedule.advance(3 * S)
    # From t = 2 s, not 1.5 s: x = r * (1/2) u1 t^2 with t = 1 s.
    np.testing.assert_allclose(schedule.state.position, [0.5 * RADIUS, 0.0, 0.0], atol=1e-15)


def test_reset_clears_everything():
    schedule = _steer_schedule()
    schedule.advance(int(1.5 * S))
    moved = DiskState(np.array([1.0, 2.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    schedule.reset(moved)
    schedule.advance(5 * S)
    np.testing.assert_allclose(schedule.state.heading, [0.0, 1.0, 0.0])
    assert schedule.command == (0.0, 0.0) and schedule.pending == ()


def test_plan_commands_and_predict():
    segments = (Segment(0.0, 1.0, 0.0, 2.0), Segment(1.0, 1.0, 0.0, -2.0),
                Segment(3.0, 0.5, 4.0, 0.0))
    commands = plan_commands(segments, 10 * S)
    assert commands == [(10 * S, 0.0, 2.0), (11 * S, 0.0, -2.0), (12 * S, 0.0, 0.0),
                        (13 * S, 4.0, 0.0), (int(13.5 * S), 0.0, 0.0)]
    # Predicting from the middle of the first segment with the state there.
    middle = DiskState(np.zeros(3), np.array([math.cos(0.25), math.sin(0.25), 0.0]), 0.0, 1.0)
    end = predict(PLANE, RADIUS, middle, int(10.5 * S), commands, 12 * S)
    np.testing.assert_allclose(end.heading, [math.cos(2.0), math.sin(2.0), 0.0], atol=1e-12)
    assert end.steering_rate == pytest.approx(0.0, abs=1e-12)


def test_plan_path_times_follow_the_bang_bang_roll():
    # Flat example from (0,0,0) heading +x straight to (4, 0, 0): one roll phase of T = 2 s.
    # Distance after t of a triangle velocity profile peaking at 2 L / T: 2 L (t / T)^2 in the
    # first half, so the path's midpoint (s = L / 2) is passed at t = T / 2 exactly.
    plan = plan_maneuver(PLANE, RADIUS, np.zeros(3), np.array([1.0, 0.0, 0.0]),
                         np.array([4.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 2.0)
    points, headings, times = plan_path(plan)
    assert times[0] == 0.0 and times[-1] == pytest.approx(2.0)
    assert np.all(np.diff(times) >= 0.0)
    for x, t in zip(points[:, 0], times):
        expected = 8.0 * (t / 2.0) ** 2 if t <= 1.0 else 4.0 - 8.0 * ((2.0 - t) / 2.0) ** 2
        assert x == pytest.approx(expected, abs=1e-12)
    np.testing.assert_allclose(headings, np.tile([1.0, 0.0, 0.0], (len(times), 1)), atol=1e-15)


def test_non_finite_commands_are_refused_and_nothing_is_queued():
    schedule = _steer_schedule()
    before = schedule.pending
    for u1, u2 in ((math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)):
        with pytest.raises(StateDomainError):
            schedule.push(int(0.5 * S), u1, u2)
    assert schedule.pending == before


@pytest.mark.parametrize('u1, u2', [(1e308, 0.0), (1e20, 1e20), (-1e308, 30.0),
                                    (0.0, 2.0 * MAX_RATE)])
def test_rates_beyond_the_domain_raise_before_integrating(u1, u2):
    # The reported freezes and overflows: one second of these inputs would take a rate far
    # beyond MAX_RATE. The schedule refuses the piece and keeps the state, time and queue.
    schedule = CommandSchedule(SPHERE, RADIUS, ON_TOP, 0)
    schedule.push(0, u1, u2)
    schedule.push(S, 0.0, 0.0)
    with pytest.raises(StateDomainError, match='rad/s'):
        schedule.advance(2 * S)
    assert schedule.time_ns == 0 and schedule.state is ON_TOP
    assert schedule.pending == ((S, 0.0, 0.0),)


def test_rates_up_to_the_bound_are_integrated():
    # u1 = MAX_RATE for 1 s on the plane (closed form): w_r ends at exactly MAX_RATE, and the
    # contact point has moved r u1 t^2 / 2 along the heading.
    schedule = CommandSchedule(PLANE, RADIUS, START, 0)
    schedule.push(0, MAX_RATE, 0.0)
    schedule.advance(S)
    assert schedule.state.rolling_rate == MAX_RATE
    np.testing.assert_allclose(schedule.state.position, [RADIUS * MAX_RATE / 2.0, 0.0, 0.0],
                               rtol=1e-12)
    with pytest.raises(StateDomainError):
        schedule.advance(S + 1)


def test_a_start_state_beyond_the_domain_is_refused():
    fast = DiskState(START.position, START.heading, 1e20, 0.0)
    schedule = CommandSchedule(PLANE, RADIUS, fast, 0)
    with pytest.raises(StateDomainError):
        schedule.advance(1)


def test_the_contact_point_stays_in_the_working_range():
    # Coasting at 100 rad/s (20 m/s) from 10 m short of the edge: 0.4 s is fine, 1 s is not.
    edge = DiskState(np.array([MAX_COORDINATE - 10.0, 0.0, 0.0]), START.heading, 100.0, 0.0)
    schedule = CommandSchedule(PLANE, RADIUS, edge, 0)
    schedule.advance(int(0.4 * S))
    with pytest.raises(StateDomainError, match='working range'):
        schedule.advance(S)
    assert schedule.state.position[0] == pytest.approx(MAX_COORDINATE - 2.0)
