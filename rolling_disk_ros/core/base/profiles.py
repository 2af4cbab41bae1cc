"""
Piecewise-constant acceleration inputs and the paper's bang-bang profile (9).

A profile is a tuple of :class:`Segment` s, each holding (u1, u2) constant on
[start, start + duration). Integrating a profile segment by segment never steps across a
switch, which keeps the integrator's full order.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Sequence, Tuple

ROLL = 'roll'
STEER = 'steer'


@dataclass(frozen=True)
class Segment:
    """
    Constant rolling and steering accelerations over [start, start + duration).

    Attributes
    ----------
    start, duration : float
        Start time and length [s], relative to the start of the plan.
    u1, u2 : float
        Rolling and steering accelerations [rad/s^2].

    """

    start: float
    duration: float
    u1: float
    u2: float

    @property
    def end(self) -> float:
        """End time [s]."""
        return self.start + self.duration


def bang_bang(start: float, phase_time: float, angle: float, channel: str) -> Tuple[Segment, ...]:
    """
    Profile (9): +2 w*/T on the first half of the phase, -2 w*/T on the second.

    The rate is a triangle peaking at w* = 2 angle / T, so the phase moves exactly ``angle``
    [rad] (rolling angle for ``channel='roll'``, heading angle for ``'steer'``) and ends at rest.
    """
    peak = 2.0 * angle / phase_time
    accel = 2.0 * peak / phase_time
    half = 0.5 * phase_time
    if channel == ROLL:
        return (Segment(start, half, accel, 0.0), Segment(start + half, half, -accel, 0.0))
    return (Segment(start, half, 0.0, accel), Segment(start + half, half, 0.0, -accel))


def input_at(segments: Sequence[Segment], t: float) -> Tuple[float, float]:
    """(u1, u2) of the segment containing time ``t``; zero outside all segments."""
    starts = [s.start for s in segments]
    i = bisect.bisect_right(starts, t) - 1
    if i >= 0 and t < segments[i].end:
        return segments[i].u1, segments[i].u2
    return 0.0, 0.0
