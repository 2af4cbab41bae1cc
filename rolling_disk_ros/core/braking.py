"""
Bringing the disk to rest: constant decelerations that take both rates to zero together.

Used by the planner when a new goal preempts a running one and by the simulator when commands
stop arriving. Both channels decelerate uniformly over the same time D, so the disk stops
rolling and steering at the same instant; D is the shortest time that keeps each deceleration
within its bound.
"""

from __future__ import annotations

import math
from typing import Tuple

from rolling_disk_ros.core.errors import InvalidParameterError


def braking_time(rolling_rate: float, steering_rate: float, max_rolling_deceleration: float,
                 max_steering_deceleration: float) -> float:
    """
    Shortest time [s] bringing both rates to zero within the deceleration bounds.

    Parameters
    ----------
    rolling_rate, steering_rate : float
        Current w_r and w_s [rad/s].
    max_rolling_deceleration, max_steering_deceleration : float
        Bounds on |u1| and |u2| [rad/s^2], > 0.

    Returns
    -------
    float
        max(|w_r| / a1, |w_s| / a2) [s]; 0 when already at rest.

    """
    for name, value in (('max_rolling_deceleration', max_rolling_deceleration),
                        ('max_steering_deceleration', max_steering_deceleration)):
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidParameterError(name, value, 'a finite number > 0')
    return max(abs(rolling_rate) / max_rolling_deceleration,
               abs(steering_rate) / max_steering_deceleration)


def braking_accelerations(rolling_rate: float, steering_rate: float,
                          duration: float) -> Tuple[float, float]:
    """Constant (u1, u2) [rad/s^2] that bring (w_r, w_s) to zero in ``duration`` [s] > 0."""
    if not (math.isfinite(duration) and duration > 0.0):
        raise InvalidParameterError('braking duration', duration, 'a finite number > 0')
    return -rolling_rate / duration, -steering_rate / duration
