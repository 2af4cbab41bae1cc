"""
Bringing the disk to rest: constant decelerations that take both rates to zero together.

Used by the planner when a new goal preempts a running one and by the simulator when commands
stop arriving. Both channels decelerate uniformly over the same time D, so the disk stops
rolling and steering at the same instant; D is the shortest time that keeps each deceleration
within its bound.

Domain: rates are finite and within :data:`~rolling_disk_ros.core.base.limits.MAX_RATE`, and D is
at most :data:`MAX_BRAKING_TIME`; anything else raises
:class:`~rolling_disk_ros.core.base.errors.StateDomainError` (nothing here can overflow, and no
braking is planned for longer than the nodes' parameter ranges allow).
"""

from __future__ import annotations

import math
from typing import List, Tuple

from rolling_disk_ros.core.base.errors import InvalidParameterError, StateDomainError
from rolling_disk_ros.core.base.limits import MAX_RATE
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.command_timeline import Command

#: Longest braking [s]: MAX_RATE at the smallest brake_deceleration the nodes accept
#: (1e-3 rad/s^2); in integer nanoseconds it is far from any overflow.
MAX_BRAKING_TIME = 1e6


def _check_rates(rolling_rate: float, steering_rate: float) -> None:
    for name, value in (('w_r', rolling_rate), ('w_s', steering_rate)):
        if not abs(value) <= MAX_RATE:
            raise StateDomainError(f'cannot brake from {name} = {value!r} rad/s: rates must be '
                                   f'finite and within {MAX_RATE:g} rad/s')


def braking_time(rolling_rate: float, steering_rate: float, max_rolling_deceleration: float,
                 max_steering_deceleration: float) -> float:
    """
    Shortest time [s] bringing both rates to zero within the deceleration bounds.

    Parameters
    ----------
    rolling_rate, steering_rate : float
        Current w_r and w_s [rad/s], finite, within ``MAX_RATE``.
    max_rolling_deceleration, max_steering_deceleration : float
        Bounds on |u1| and |u2| [rad/s^2], > 0.

    Returns
    -------
    float
        max(|w_r| / a1, |w_s| / a2) [s]; 0 when already at rest.

    Raises
    ------
    InvalidParameterError
        A bound that is not a finite number > 0.
    StateDomainError
        A rate outside the domain, or a braking longer than ``MAX_BRAKING_TIME``.

    """
    for name, value in (('max_rolling_deceleration', max_rolling_deceleration),
                        ('max_steering_deceleration', max_steering_deceleration)):
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidParameterError(name, value, 'a finite number > 0')
    _check_rates(rolling_rate, steering_rate)
    duration = max(abs(rolling_rate) / max_rolling_deceleration,
                   abs(steering_rate) / max_steering_deceleration)
    if not duration <= MAX_BRAKING_TIME:
        raise StateDomainError(f'braking from w_r = {rolling_rate:.6g}, w_s = '
                               f'{steering_rate:.6g} rad/s would take {duration:.3g} s, more '
                               f'than {MAX_BRAKING_TIME:g} s')
    return duration


def braking_accelerations(rolling_rate: float, steering_rate: float,
                          duration: float) -> Tuple[float, float]:
    """
    Constant (u1, u2) [rad/s^2] that bring (w_r, w_s) to zero in ``duration`` [s] > 0.

    Raises
    ------
    InvalidParameterError
        A duration that is not a finite number > 0.
    StateDomainError
        A rate outside the domain, or a duration so short that the accelerations overflow.

    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise InvalidParameterError('braking duration', duration, 'a finite number > 0')
    _check_rates(rolling_rate, steering_rate)
    u1, u2 = -rolling_rate / duration, -steering_rate / duration
    if not (math.isfinite(u1) and math.isfinite(u2)):
        raise StateDomainError(f'braking from w_r = {rolling_rate:.6g}, w_s = '
                               f'{steering_rate:.6g} rad/s in {duration!r} s overflows')
    return u1, u2


def braking_commands(rolling_rate: float, steering_rate: float, max_rolling_deceleration: float,
                     max_steering_deceleration: float, start_ns: int) -> List[Command]:
    """
    Return timed commands (stamp [ns], u1, u2) braking to rest from ``start_ns``, then zero.

    The braking time is :func:`braking_time` rounded up to whole nanoseconds (so the bounds
    still hold); at rest the result is the zero command at ``start_ns`` alone.

    Raises
    ------
    InvalidParameterError, StateDomainError
        As :func:`braking_time`.

    """
    duration = braking_time(rolling_rate, steering_rate, max_rolling_deceleration,
                            max_steering_deceleration)
    if duration == 0.0:
        return [(int(start_ns), 0.0, 0.0)]
    duration_ns = max(1, math.ceil(duration * NS_PER_S))
    u1, u2 = braking_accelerations(rolling_rate, steering_rate, duration_ns / NS_PER_S)
    return [(int(start_ns), u1, u2), (int(start_ns) + duration_ns, 0.0, 0.0)]
