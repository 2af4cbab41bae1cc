"""
The disk's motion as the goal life sees it: odometry, rest, the clock's pace, brakings.

:class:`OdometryWatch` keeps the latest odometry and what the planner derives from the
stream: how many consecutive messages were at rest and their mean pose
(:class:`~rolling_disk_ros.core.control.rest_average.RestAverage`), and the real-time factor of
sim time (odom seconds per wall second). :func:`braking_commands` brakes the disk to rest from
the state predicted for the braking's start under the commands sent; :func:`command_base_ns`
stamps new commands and :func:`check_horizon` refuses plans that would reach beyond the command
horizon.
"""

from __future__ import annotations

import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import check_plan, PlanLimitError
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.goal_outcome import GoalSettings, Log
from rolling_disk_ros.core.control.rest_average import RestAverage
from rolling_disk_ros.core.control.schedule import predict
from rolling_disk_ros.core.model.braking import braking_accelerations, braking_time
from rolling_disk_ros.core.model.command_timeline import Command
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import Plan, project_pose
from rolling_disk_ros.core.surfaces import Surface

#: Window over which the real-time factor of odom is measured [s, wall clock].
RATE_WINDOW = 0.3
#: The real-time factor estimate is clamped to [1, this].
MAX_REAL_TIME_FACTOR = 1e3
#: Longest span of odometry time [s] over which the disk's motion is predicted for a braking
#: (the prediction integrates (4)-(7); its cost grows with the span times the rates). Past it,
#: or from odometry that is stale, off the surface or faster than the motion limits, the state
#: counts as unknown and a zero command replaces the schedule instead of a braking.
MAX_PREDICTION_TIME = 10.0
#: Wall time [s] a receiver needs per command of a schedule published at once (it takes in a
#: few hundred messages a second on a busy machine): added to command_lead_time per command.
COMMAND_INTAKE_TIME = 0.005


class OdometryWatch:
    """
    The latest odometry, the rest before it, and the real-time factor.

    Parameters
    ----------
    sim_time : bool
        Whether odometry runs on sim time (the real-time factor is measured; in real time it is
        1 by definition).

    """

    def __init__(self, sim_time: bool) -> None:
        self._sim_time = sim_time
        #: (state, stamp [ns]) of the latest odometry, None before the first.
        self.latest: Optional[Tuple[DiskState, int]] = None
        #: Steady-clock time [ns] it arrived at.
        self.wall_ns: Optional[int] = None
        #: Consecutive messages (distinct stamps) at rest, up to the latest.
        self.rest_samples = 0
        self.rest_average = RestAverage()  # their mean pose
        # (wall time, stamp) [ns] of the reference message of the real-time factor's estimate.
        self._rate_reference: Optional[Tuple[int, int]] = None
        #: Odom seconds per wall second (None until measured under sim time).
        self.real_time_factor: Optional[float] = None if sim_time else 1.0

    @property
    def stamp_ns(self) -> int:
        """Return the latest odometry's stamp [ns] (0 before the first)."""
        return self.latest[1] if self.latest is not None else 0

    def take(self, state: DiskState, stamp_ns: int, wall_ns: int,
             rest_tolerance: float) -> bool:
        """
        Take odometry ``state`` stamped ``stamp_ns`` that arrived at ``wall_ns`` [ns].

        A message with rates beyond ``rest_tolerance`` [rad/s] restarts the count of messages
        at rest; one at rest with a new stamp adds to it and to their mean. Returns whether
        odometry time went backwards (the simulator restarted).
        """
        latest = self.latest
        restarted = latest is not None and stamp_ns < latest[1]
        if max(abs(state.rolling_rate), abs(state.steering_rate)) > rest_tolerance:
            self.rest_samples = 0
            self.rest_average.reset()
        elif latest is None or stamp_ns != latest[1]:
            self.rest_samples += 1
            self.rest_average.add(state)
        self.latest = (state, stamp_ns)
        self.wall_ns = wall_ns
        self._estimate_real_time_factor(wall_ns, stamp_ns)
        return restarted

    def _estimate_real_time_factor(self, wall_ns: int, stamp_ns: int) -> None:
        """Track odom seconds per wall second over windows of RATE_WINDOW s (at least 1)."""
        reference = self._rate_reference
        if reference is None or stamp_ns < reference[1]:
            self._rate_reference = (wall_ns, stamp_ns)
        elif (wall_ns - reference[0]) / NS_PER_S >= RATE_WINDOW:
            if self._sim_time:
                rate = (stamp_ns - reference[1]) / (wall_ns - reference[0])
                self.real_time_factor = min(max(rate, 1.0), MAX_REAL_TIME_FACTOR)
            self._rate_reference = (wall_ns, stamp_ns)

    def age(self, wall_ns: int) -> Optional[float]:
        """Return how long ago [s, steady clock] the latest odometry arrived; None: never."""
        return None if self.wall_ns is None else (wall_ns - self.wall_ns) / NS_PER_S

    def latest_pose(self, wall_ns: int, timeout: float) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the pose of the latest odometry (get_plan's empty start).

        Raises
        ------
        ValueError
            None has arrived, or none for ``timeout`` [s] (odom_timeout).

        """
        odom, age = self.latest, self.age(wall_ns)
        if odom is None or age is None:
            raise ValueError('an empty start is the latest odometry, and none has arrived')
        if age > timeout:
            raise ValueError(f'an empty start is the latest odometry, and none has arrived '
                             f'for {timeout:g} s (odom_timeout)')
        return odom[0].position, odom[0].heading


def command_base_ns(settings: GoalSettings, odometry: OdometryWatch, now_ns: int,
                    count: int = 1) -> int:
    """
    Return the stamp [ns] for ``count`` new commands: now (or the latest odom) + the lead.

    The lead (command_lead_time, scaled by the real-time factor) grows by COMMAND_INTAKE_TIME
    per command beyond the first: a receiver takes in a few hundred messages a second, so a
    long schedule (a plane section has hundreds of commands) must start late enough for its
    last commands to arrive before their stamps.
    """
    lead_ns = settings.lead_ns + round(max(count - 1, 0) * COMMAND_INTAKE_TIME * NS_PER_S)
    return max(now_ns, odometry.stamp_ns) + round(
        lead_ns * (odometry.real_time_factor or 1.0))


def check_horizon(plan: Plan, settings: GoalSettings,
                  real_time_factor: Optional[float]) -> None:
    """
    Refuse a plan beyond the motion limits, or the command horizon with the command lead.

    Raises
    ------
    PlanLimitError
        With the limit and the plan's value.

    """
    check_plan(plan.segments, settings.limits)
    lead = settings.lead_ns * (real_time_factor or 1.0) / NS_PER_S
    if plan.duration + lead > settings.horizon_ns / NS_PER_S:
        raise PlanLimitError(
            f'the plan lasts {plan.duration:.6g} s, which with the command lead '
            f'({lead:.3g} s) is more than command_horizon = '
            f'{settings.horizon_ns / NS_PER_S:g} s')


class Braking(NamedTuple):
    """
    A braking to rest, or why there is none.

    Attributes
    ----------
    commands : list of Command or None
        The braking's commands (the last one zero); None when the state is unknown.
    unknown : str
        Why the state is unknown ('' with commands).
    logs : tuple of Log
        The log lines of the braking.

    """

    commands: Optional[List[Command]]
    unknown: str
    logs: Tuple[Log, ...] = ()


def braking_commands(surface: Surface, radius: float, settings: GoalSettings,
                     odometry: OdometryWatch, sent: Sequence[Command], brake_ns: int,
                     now_ns: int, wall_ns: int, min_duration: float) -> Braking:
    """
    Commands braking the disk to rest from its state predicted at ``brake_ns`` [ns].

    Both rates decelerate uniformly to zero together (:mod:`rolling_disk_ros.core.model.braking`),
    at most ``brake_deceleration`` (and ``max_acceleration``), slower if needed so that the
    braking ends within ``command_horizon`` of ``now_ns``, and lasting at least
    ``min_duration`` [s] unless the disk is already at rest (feedback: a braking shorter than a
    control period could fall between two ticks of a command bridge, which samples the
    commands, and its torques would never brake). The state is unknown without odometry, with
    odometry older than ``odom_timeout`` at ``wall_ns``, more than
    :data:`MAX_PREDICTION_TIME` before the braking, faster than the motion limits, off the
    surface, or predicted beyond the model's domain.
    """
    age = odometry.age(wall_ns)
    if odometry.latest is None or age is None:
        return Braking(None, 'no odometry')
    if age > settings.odom_timeout:
        return Braking(None, f'no odometry for more than {settings.odom_timeout:g} s')
    state, stamp_ns = odometry.latest
    span = (brake_ns - stamp_ns) / NS_PER_S
    if not 0.0 <= span <= MAX_PREDICTION_TIME:
        return Braking(None, f'the latest odometry is {span:.6g} s from the braking time, more '
                             f'than {MAX_PREDICTION_TIME:g} s of prediction')
    limits = settings.limits
    if abs(state.rolling_rate) > limits.max_roll_rate or \
            abs(state.steering_rate) > limits.max_steer_rate:
        return Braking(None, f'odometry rates {state.rolling_rate:.6g}, '
                             f'{state.steering_rate:.6g} rad/s exceed max_roll_rate / '
                             'max_steer_rate')
    try:
        project_pose(surface, state.position, state.heading, 'odometry',
                     settings.surface_tolerance)
        # StateDomainError (a ValueError): the commands sent would drive the rates beyond
        # the simulation's domain (a feedback loop gone unstable); not a crash.
        predicted = predict(surface, radius, state, stamp_ns, sent, brake_ns)
    except (ValueError, PlanningError) as error:
        return Braking(None, str(error))
    if not (math.isfinite(predicted.rolling_rate) and math.isfinite(predicted.steering_rate)):
        return Braking(None, 'the predicted rates are not finite')
    logs = []
    deceleration = min(settings.brake_deceleration, limits.max_acceleration)
    duration = braking_time(predicted.rolling_rate, predicted.steering_rate, deceleration,
                            deceleration)
    room = max((settings.horizon_ns - (brake_ns - now_ns)) / NS_PER_S, 1e-3)
    if duration > room:
        logs.append(Log('warning', f'braking in {room:.6g} s (faster than brake_deceleration) '
                                   'to end within command_horizon'))
        duration = room
    if duration > 0.0:
        duration = max(duration, min_duration)
    if duration == 0.0:
        commands = [Command(brake_ns, 0.0, 0.0)]
    else:
        duration_ns = max(1, math.ceil(duration * NS_PER_S))
        u1, u2 = braking_accelerations(predicted.rolling_rate, predicted.steering_rate,
                                       duration_ns / NS_PER_S)
        commands = [Command(brake_ns, u1, u2), Command(brake_ns + duration_ns, 0.0, 0.0)]
    logs.append(Log('info', f'braking from {predicted.rolling_rate:.6g}, '
                            f'{predicted.steering_rate:.6g} rad/s in {duration:.3g} s'))
    return Braking(commands, '', tuple(logs))
