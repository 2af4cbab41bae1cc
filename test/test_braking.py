"""Braking to rest (core.braking): both rates reach zero together within the bounds."""

import math

import numpy as np
import pytest

from rolling_disk_ros.core.braking import braking_accelerations, braking_time
from rolling_disk_ros.core.dynamics import DiskState
from rolling_disk_ros.core.errors import InvalidParameterError
from rolling_disk_ros.core.integrator import integrate_segment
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
