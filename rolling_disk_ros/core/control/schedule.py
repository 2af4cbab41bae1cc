"""
Timed commands: a time-ordered queue of (u1, u2) switches integrated exactly.

A command says from when it applies. The schedule keeps the command in force and those still to
come in a :class:`~rolling_disk_ros.core.model.command_timeline.CommandTimeline` and integrates
(4)-(7) exactly up to each switch time with :func:`integrate_segment`, never across one, so
transport delay and the executor's tick do not move the switches.

Replacement rule: the timeline's (a command stamped t replaces every pending command stamped t
or later; one stamped before the schedule's current time applies from the current time, and
its lateness is returned so the caller can report it). Publishing a plan in time order
therefore queues all of it, and one command stamped t cancels whatever was planned from t on
(the planner's preemption). Times are integer nanoseconds, as in ROS stamps.

Domain: the schedule integrates finite inputs only, and only while both rates stay within
:data:`~rolling_disk_ros.core.base.limits.MAX_RATE` and the contact point within
:data:`~rolling_disk_ros.core.base.limits.MAX_COORDINATE`; a segment that would leave that domain
raises :class:`~rolling_disk_ros.core.base.errors.StateDomainError` before anything changes, so
that absurd but finite commands can neither overflow nor make the integrator crawl.
"""

from __future__ import annotations

import math
from typing import List, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import StateDomainError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE, MAX_RATE
from rolling_disk_ros.core.base.profiles import ROLL, Segment
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.command_timeline import Command, CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.surfaces import Surface


class CommandSchedule:
    """
    The disk's state under a queue of timed acceleration commands.

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    state : DiskState
        State at ``time_ns``.
    time_ns : int
        Current time [ns].
    command : (float, float)
        (u1, u2) [rad/s^2] in force at ``time_ns``.

    """

    def __init__(self, surface: Surface, radius: float, state: DiskState, time_ns: int,
                 command: Tuple[float, float] = (0.0, 0.0)) -> None:
        self._surface = surface
        self._radius = radius
        self._state = state
        self._time_ns = int(time_ns)
        # The command in force now (stamped at or before it) and those still to come.
        self._timeline = CommandTimeline()
        self._timeline.push(self._time_ns, command[0], command[1])
        self._origin = (self._time_ns, state)

    @property
    def state(self) -> DiskState:
        """Return the state at :attr:`time_ns`."""
        return self._state

    @property
    def time_ns(self) -> int:
        """Time [ns] the state is integrated to."""
        return self._time_ns

    @property
    def command(self) -> Tuple[float, float]:
        """(u1, u2) [rad/s^2] in force now."""
        return self._timeline.in_force(self._time_ns)

    @property
    def pending(self) -> Tuple[Command, ...]:
        """Commands still to come, as (time_ns, u1, u2), in time order (all after now)."""
        return self._timeline.after(self._time_ns)

    def push(self, time_ns: int, u1: float, u2: float) -> int:
        """
        Queue (u1, u2) from ``time_ns``, replacing every pending command from then on.

        Returns
        -------
        int
            How late the command is [ns]: ``time_ns`` before now means it applies now; 0 if
            it is on time.

        Raises
        ------
        StateDomainError
            A non-finite u1 or u2 (nothing is queued).

        """
        if not (math.isfinite(u1) and math.isfinite(u2)):
            raise StateDomainError(f'command u1 = {u1!r}, u2 = {u2!r} rad/s^2 is not finite')
        late_ns = self._timeline.push(time_ns, u1, u2, self._time_ns)
        if late_ns or int(time_ns) == self._time_ns:
            self._switch()
        return late_ns

    def reset(self, state: DiskState) -> None:
        """Replace the state (now), drop every pending command and set the input to zero."""
        self._state = state
        self._timeline.clear()
        self._timeline.push(self._time_ns, 0.0, 0.0)
        self._switch()

    def advance(self, time_ns: int) -> None:
        """
        Integrate to ``time_ns``, applying each pending command at its time; no-op if past.

        Raises
        ------
        StateDomainError
            The next piece would take a rate beyond ``MAX_RATE`` or the contact point beyond
            ``MAX_COORDINATE``; the state, the time and the queue are those at the start of that
            piece.

        """
        for switch_ns, _, _ in self._timeline.after(self._time_ns):
            if switch_ns > time_ns:
                break
            self._integrate_to(switch_ns)
            self._switch()
        self._timeline.forget(self._time_ns)
        self._integrate_to(int(time_ns))

    def _switch(self) -> None:
        """Restart the rates and angles from now, where the input changed (exact polynomials)."""
        self._origin = (self._time_ns, self._state)

    def _integrate_to(self, time_ns: int) -> None:
        """
        Integrate (x, gamma) from the current time, and set the rates and angles exactly.

        The contact point and heading are integrated piece by piece (exact between switches);
        the rates and joint angles are evaluated from the last switch, w = w0 + u t, so that
        they do not collect round-off over the pieces: a bang-bang phase then ends with a rate
        of exactly zero, and the next phase gets the integrator's closed forms.
        """
        if time_ns <= self._time_ns:
            return
        duration = (time_ns - self._time_ns) / NS_PER_S
        u1, u2 = self.command
        origin_ns, origin = self._origin
        t = (time_ns - origin_ns) / NS_PER_S
        rates = (origin.rolling_rate + u1 * t, origin.steering_rate + u2 * t)
        start = (self._state.rolling_rate, self._state.steering_rate)
        # The rates are linear in time: within the bound at both ends, within it throughout.
        if not max(abs(start[0]), abs(start[1]), abs(rates[0]), abs(rates[1])) <= MAX_RATE:
            raise StateDomainError(
                f'the rates would go from w_r = {start[0]:.6g}, w_s = {start[1]:.6g} to '
                f'{rates[0]:.6g}, {rates[1]:.6g} rad/s, beyond the {MAX_RATE:g} rad/s the '
                'simulation supports')
        if (u1, u2, self._state.rolling_rate, self._state.steering_rate) == (0.0, 0.0, 0.0, 0.0):
            self._time_ns = time_ns  # at rest with no input: the state stays exactly as it is
            return
        moved = integrate_segment(self._surface, self._radius, self._state, u1, u2, duration)
        if not all(abs(c) <= MAX_COORDINATE for c in moved.position.tolist()):
            raise StateDomainError(
                f'the contact point would reach {moved.position.tolist()}, beyond the '
                f'+-{MAX_COORDINATE:g} m working range')
        self._state = DiskState(
            moved.position, moved.heading, rates[0], rates[1],
            origin.roll_angle + origin.rolling_rate * t + 0.5 * u1 * t * t,
            origin.steer_angle + origin.steering_rate * t + 0.5 * u2 * t * t)
        self._time_ns = time_ns


def plan_commands(segments: Sequence[Segment], start_ns: int) -> List[Command]:
    """
    Return timed commands carrying out ``segments`` from ``start_ns``, then a zero one.

    Segment times are relative to the plan start [s]; each becomes
    ``(start_ns + round(start * 1e9), u1, u2)``, gaps get a zero command, and a final zero
    command at the plan's end leaves the disk at rest.
    """
    commands: List[Command] = []
    end = None
    for segment in segments:
        if end is not None and segment.start > end:
            commands.append((start_ns + round(end * NS_PER_S), 0.0, 0.0))
        commands.append((start_ns + round(segment.start * NS_PER_S), segment.u1, segment.u2))
        end = segment.end
    if end is not None:
        commands.append((start_ns + round(end * NS_PER_S), 0.0, 0.0))
    return commands


def predict(surface: Surface, radius: float, state: DiskState, time_ns: int,
            commands: Sequence[Command], until_ns: int) -> DiskState:
    """
    State at ``until_ns`` from ``state`` at ``time_ns`` under a list of timed commands.

    The input in force at ``time_ns`` is the last command stamped at or before it (zero if
    none); later ones switch in at their times.
    """
    ordered = sorted(commands)
    current = (0.0, 0.0)
    for stamp, u1, u2 in ordered:
        if stamp <= time_ns:
            current = (u1, u2)
    schedule = CommandSchedule(surface, radius, state, time_ns, current)
    for stamp, u1, u2 in ordered:
        if stamp > time_ns:
            schedule.push(stamp, u1, u2)
    schedule.advance(until_ns)
    return schedule.state


def plan_path(plan: Plan) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the contact path of a plan with the time the disk passes each point.

    The points are the start pose, the samples of the rolling phase's geodesic
    (``plan.path``) and the goal pose. In the rolling phase (bang-bang over T, length L) the
    arc length is s = 2 L (tau / T)^2 for the first half and L - 2 L ((T - tau) / T)^2 for the
    second, inverted here for tau; no integration is needed.

    Returns
    -------
    points, headings : ndarray, shape (k, 3)
        Contact points [m] and unit headings.
    times : ndarray, shape (k,)
        Time since the plan's start [s], non-decreasing.

    """
    points = [plan.start.position]
    headings = [plan.start.heading]
    times = [0.0]
    roll = next((p for p in plan.phases if p.kind == ROLL), None)
    if roll is not None:
        s = np.linspace(0.0, 1.0, len(plan.path.points))
        tau = np.where(s <= 0.5, np.sqrt(s / 2.0), 1.0 - np.sqrt(np.maximum(1.0 - s, 0.0) / 2.0))
        points.extend(plan.path.points)
        headings.extend(plan.path.tangents)
        times.extend(roll.start + roll.duration * tau)
    points.append(plan.goal_position)
    headings.append(plan.goal_heading)
    times.append(plan.duration)
    return np.array(points), np.array(headings), np.array(times)
