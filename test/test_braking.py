"""Braking to rest (core.braking): both rates reach zero together within the bounds."""

import math

import numpy as np
import pytest

from rolling_disk_ros.core.base.errors import InvalidParameterError, StateDomainError
from rolling_disk_ros.core.base.limits import MAX_RATE
from rolling_disk_ros.core.model.braking import braking_accelerations, braking_commands, \
    braking_time, MAX_BRAKING_TIME
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.surfaces import make_surface


@pytest.mark.parametrize('rates, bounds', [
    ((55.9, 0.0), (20.0, 20.0)),
    ((-3.0, 1.5), (2.0, 0.5)),
    ((0.0, -2.0), (1.0, 4.0)),
])
def test_braking_stops_both_rates_within_bounds(rates, bounds):
    w_r, w_s = rates
    duration = braking_time(w_r, w_s, *bounds)
    # The slower channel sets the time: w / a for that channel.
    assert duration == pytest.approx(max(abs(w_r) / bounds[0], abs(w_s) / bounds[1]))
    u1, u2 = braking_accelerations(w_r, w_s, duration)
    assert abs(u1) <= bounds[0] * (1 + 1e-12) and abs(u2) <= bounds[1] * (1 + 1e-12)
    sphere = make_surface('sphere', {'radius': 2.0})
    start = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]), w_r, w_s)
    end = integrate_segment(sphere, 0.2, start, u1, u2, duration)
    assert end.rolling_rate == pytest.approx(0.0, abs=1e-12)
    assert end.steering_rate == pytest.approx(0.0, abs=1e-12)
    # Uniform deceleration: the angles moved are half the initial rate times the time.
    assert end.roll_angle == pytest.approx(0.5 * w_r * duration, abs=1e-12)
    assert end.steer_angle == pytest.approx(0.5 * w_s * duration, abs=1e-12)


def test_at_rest_needs_no_time():
    assert braking_time(0.0, 0.0, 1.0, 1.0) == 0.0


@pytest.mark.parametrize('bound', [0.0, -1.0, math.inf, math.nan])
def test_bad_bounds_are_refused(bound):
    with pytest.raises(InvalidParameterError):
        braking_time(1.0, 1.0, bound, 1.0)


@pytest.mark.parametrize('duration', [0.0, -1.0, math.nan])
def test_bad_duration_is_refused(duration):
    with pytest.raises(InvalidParameterError):
        braking_accelerations(1.0, 1.0, duration)


@pytest.mark.parametrize('rates', [(1e308, 0.0), (0.0, -1e20), (math.nan, 0.0),
                                   (0.0, math.inf), (2.0 * MAX_RATE, 0.0)])
def test_rates_outside_the_domain_are_refused(rates):
    # 1e308 was an OverflowError in the simulator's braking; 1e20 "braking in 2.5e+18 s".
    with pytest.raises(StateDomainError, match='rad/s'):
        braking_time(*rates, 20.0, 20.0)
    with pytest.raises(StateDomainError, match='rad/s'):
        braking_accelerations(*rates, 1.0)


def test_no_braking_longer_than_the_bound_and_no_overflow():
    assert braking_time(MAX_RATE, 0.0, MAX_RATE / MAX_BRAKING_TIME, 1.0) == MAX_BRAKING_TIME
    with pytest.raises(StateDomainError, match='would take'):
        braking_time(MAX_RATE, 0.0, 1e-300, 1.0)
    with pytest.raises(StateDomainError, match='overflows'):
        braking_accelerations(MAX_RATE, 0.0, 5e-324)


@pytest.mark.parametrize('rates', [(55.9, -1.1), (-MAX_RATE, MAX_RATE), (1e-9, 0.0)])
def test_braking_commands_stop_at_a_whole_nanosecond_within_the_bounds(rates):
    start_ns = 123_456_789_012
    (t0, u1, u2), (t1, z1, z2) = braking_commands(*rates, 20.0, 5.0, start_ns)
    assert t0 == start_ns and (z1, z2) == (0.0, 0.0)
    assert isinstance(t1, int) and t1 > t0
    duration = (t1 - t0) / 1e9
    # Rounded up to whole nanoseconds: at most 1 ns longer than the shortest time.
    shortest = max(abs(rates[0]) / 20.0, abs(rates[1]) / 5.0)
    assert shortest <= duration <= shortest + 1e-9 + 1e-15 * shortest
    assert abs(u1) <= 20.0 and abs(u2) <= 5.0
    assert rates[0] + u1 * duration == pytest.approx(0.0, abs=1e-12 * MAX_RATE)
    assert rates[1] + u2 * duration == pytest.approx(0.0, abs=1e-12 * MAX_RATE)


def test_braking_commands_at_rest_are_one_zero_command():
    assert braking_commands(0.0, 0.0, 1.0, 1.0, 5) == [(5, 0.0, 0.0)]
