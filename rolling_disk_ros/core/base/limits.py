"""
Physical input domains and motion limits, checked once at every boundary of the package.

Everything a user, a parameter file or a message can hand the package is a finite number inside
a documented physical range: coordinates within :data:`MAX_COORDINATE` of the origin, plans whose
rates stay within ``max_roll_rate`` and ``max_steer_rate``, commands whose accelerations stay
within ``max_acceleration``. Past these ranges nothing physical is being asked for (a rolling
robot does not travel 1000 km in one maneuver, nor spin its wheel at 1e20 rad/s), and the
arithmetic that follows would overflow, lose every digit or take forever; so such inputs are
refused with a reason instead.

The defaults are generous: the paper's flat example peaks at w_r = 55.9 rad/s (11.2 m/s with
r = 0.2 m), u1 = 55.9 rad/s^2 and w_s = 1.11 rad/s, well inside them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.profiles import Segment

#: Largest absolute value of a position coordinate [m] accepted anywhere (1000 km).
MAX_COORDINATE = 1e6
#: Largest |w_r|, |w_s| [rad/s] any state may reach (and the top of the max_roll_rate and
#: max_steer_rate ranges): the timed schedule and the braking refuse states beyond it. 200 m/s
#: at r = 0.2 m; faster, the body frame turns over a radian per millisecond and the simulator's
#: integration falls behind real time.
MAX_RATE = 1e3
#: Default largest |w_r| a plan may reach [rad/s] (20 m/s at r = 0.2 m).
DEFAULT_MAX_ROLL_RATE = 100.0
#: Default largest |w_s| a plan may reach [rad/s].
DEFAULT_MAX_STEER_RATE = 20.0
#: Default largest |u1|, |u2| of a plan or a command [rad/s^2].
DEFAULT_MAX_ACCELERATION = 1000.0
#: Default largest time [s] a command may be stamped ahead of now (longer plans are refused).
DEFAULT_COMMAND_HORIZON = 600.0


class PlanLimitError(PlanningError):
    """A plan needs a rate or an acceleration beyond the motion limits."""


def _positive(name: str, value: float, unit: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, f'a finite number > 0 {unit}') from None
    if not (math.isfinite(number) and number > 0.0):
        raise InvalidParameterError(name, value, f'a finite number > 0 {unit}')
    return number


@dataclass(frozen=True)
class MotionLimits:
    """
    Largest rates and accelerations the disk may be asked for.

    Attributes
    ----------
    max_roll_rate : float
        Largest |w_r| of a plan [rad/s], > 0.
    max_steer_rate : float
        Largest |w_s| of a plan [rad/s], > 0.
    max_acceleration : float
        Largest |u1| and |u2| of a plan or of a command [rad/s^2], > 0.

    """

    max_roll_rate: float = DEFAULT_MAX_ROLL_RATE
    max_steer_rate: float = DEFAULT_MAX_STEER_RATE
    max_acceleration: float = DEFAULT_MAX_ACCELERATION

    def __post_init__(self) -> None:
        """Validate the three limits."""
        for name, unit in (('max_roll_rate', 'rad/s'), ('max_steer_rate', 'rad/s'),
                           ('max_acceleration', 'rad/s^2')):
            object.__setattr__(self, name, _positive(name, getattr(self, name), unit))


def check_command(u1: float, u2: float, limits: MotionLimits) -> Tuple[float, float]:
    """
    Return (u1, u2) [rad/s^2] as floats if both are finite and within ``max_acceleration``.

    Raises
    ------
    ValueError
        A non-finite input, or one beyond the limit; the message names it, its value and the
        limit.

    """
    values = []
    for name, value in (('u1', u1), ('u2', u2)):
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f'{name} = {number!r} rad/s^2 is not a finite number')
        if abs(number) > limits.max_acceleration:
            raise ValueError(f'|{name}| = {abs(number):.6g} rad/s^2 exceeds max_acceleration = '
                             f'{limits.max_acceleration:g} rad/s^2')
        values.append(number)
    return values[0], values[1]


def check_position(what: str, position: np.ndarray) -> np.ndarray:
    """
    Return ``position`` (shape (3,)) if every coordinate is within :data:`MAX_COORDINATE`.

    Raises
    ------
    PlanningError
        A coordinate beyond the range (non-finite ones are refused by the caller's own checks,
        and here too).

    """
    p = np.asarray(position, dtype=float)
    if not all(abs(c) <= MAX_COORDINATE for c in p.ravel().tolist()):
        raise PlanningError(f'{what} {p.tolist()} is outside the working range: every '
                            f'coordinate must be a finite number within +-{MAX_COORDINATE:g} m')
    return p


def peak_rates(segments: Sequence[Segment]) -> Tuple[float, float]:
    """
    Largest |w_r| and |w_s| [rad/s] of a profile started at rest.

    The rates are piecewise linear (constant accelerations), so their extremes lie at segment
    boundaries; they are accumulated there exactly.
    """
    w_r = w_s = peak_r = peak_s = 0.0
    for segment in segments:
        w_r += segment.u1 * segment.duration
        w_s += segment.u2 * segment.duration
        peak_r = max(peak_r, abs(w_r))
        peak_s = max(peak_s, abs(w_s))
    return peak_r, peak_s


def check_plan(segments: Sequence[Segment], limits: MotionLimits) -> None:
    """
    Refuse a profile (started at rest) that needs more than ``limits`` allow.

    Raises
    ------
    PlanLimitError
        The message names the quantity, the value the plan needs and the limit.

    """
    peak_u = max((max(abs(s.u1), abs(s.u2)) for s in segments), default=0.0)
    peak_r, peak_s = peak_rates(segments)
    for name, value, limit, unit in (
            ('rolling rate', peak_r, limits.max_roll_rate, 'rad/s (max_roll_rate)'),
            ('steering rate', peak_s, limits.max_steer_rate, 'rad/s (max_steer_rate)'),
            ('acceleration', peak_u, limits.max_acceleration, 'rad/s^2 (max_acceleration)')):
        if not value <= limit:
            raise PlanLimitError(f'the plan needs a peak {name} of {value:.6g}, more than the '
                                 f'limit {limit:g} {unit}; a longer phase_time or a nearer '
                                 'goal is needed')
