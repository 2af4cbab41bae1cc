"""
The planner node's goal life driven offline, as the live graph drives it.

:class:`GoalLoop` runs the planner's own state machine,
:class:`~rolling_disk_ros.core.control.goal_life.GoalLife`, with the rest of the graph played
without ROS:

- the simulator: a plant integrated between event times under the commands the goal life
  sends, each in force from its stamp by the replacement rule of
  :class:`~rolling_disk_ros.core.model.command_timeline.CommandTimeline` (a command stamped
  before the plant's time applies from then), every constant-input piece integrated on its own
  (split at the stamps). Without a plant it is the simulator's own
  :class:`~rolling_disk_ros.core.control.schedule.CommandSchedule`; a
  :data:`~rolling_disk_ros.core.offline.closed_loop.Plant` (``kinematic_plant``,
  ``bridge_plant``) is called piece by piece instead;
- odometry at every ``1 / publish_rate`` (the simulator's), with the joint angles zeroed as
  ``nav_msgs/Odometry`` carries them (the pose and the rates only);
- the planner's control timer every ``1 / control_rate`` (feedback only, as the node creates
  it), after the odometry of the same instant;
- the plan worker: each plan asked for is computed at once and handed back (``planned``) at
  once, or ``plan_delay`` later, as a worker thread would.

The clock is the plant's, from 0, in real time (the real-time factor is 1; the command leads
are those of a planner in real time); steady-clock time is the same clock. Commands reach the
plant the instant they are sent, so the simulator's ``cmd_timeout`` braking (for commands that
stop coming) and the lockstep of sim time (``cmd_accel_until``) never act, and odometry never
stops, so the watchdog never fires. :class:`PlannerSettings` holds the planner's parameters
with the node's defaults, so :func:`run_goal` does what the node does with them.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.limits import DEFAULT_COMMAND_HORIZON, \
    DEFAULT_MAX_ACCELERATION, DEFAULT_MAX_ROLL_RATE, DEFAULT_MAX_STEER_RATE, MotionLimits
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.goal_life import GoalLife
from rolling_disk_ros.core.control.goal_outcome import Action, CONTROLS, FEEDBACK, Goal, \
    GoalSettings, GoalTolerances, PublishResult, RequestPlan, SendCommands, Status
from rolling_disk_ros.core.control.goal_planning import ManeuverPlanner, PlanOutcome
from rolling_disk_ros.core.control.schedule import CommandSchedule
from rolling_disk_ros.core.model.command_timeline import Command, CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.closed_loop import Plant
from rolling_disk_ros.core.planning.goal_errors import goal_errors, GoalErrors
from rolling_disk_ros.core.surfaces import Surface

#: Reason of a goal still under way when the time limit is reached.
TIME_LIMIT = 'time limit reached'
# Order of events at the same instant: odometry, then the plans due, then the control tick.
_ODOMETRY, _PLANNED, _TICK = 0, 1, 2


@dataclass(frozen=True)
class PlannerSettings:
    """
    The planner's parameters (docs/planner.md), with the node's defaults, and the odometry rate.

    Attributes
    ----------
    goal_position_tolerance, goal_heading_tolerance, rest_rate_tolerance : float
        Of SUCCEEDED [m, rad, rad/s].
    surface_tolerance : float
        Largest distance of a goal from M that is projected [m].
    odom_timeout, settle_time, command_lead_time : float
        [s].
    brake_deceleration : float
        [rad/s^2].
    path : str
        ``geodesic`` or ``plane_section``.
    section_segments : int
        With ``plane_section``.
    phase_time : float
        T [s] (the node's ``auto`` needs a robot: not here).
    control_rate : float
        Feedback: the control timer's rate [Hz].
    control_lead_time, control_settle_time : float
        Feedback [s].
    max_corrections : int
        Feedback.
    max_roll_rate, max_steer_rate, max_acceleration : float
        The motion limits [rad/s, rad/s, rad/s^2].
    command_horizon : float
        [s].
    publish_rate : float
        The simulator's odometry rate [Hz].

    """

    goal_position_tolerance: float = 1e-3
    goal_heading_tolerance: float = 1.745e-3
    rest_rate_tolerance: float = 1e-6
    surface_tolerance: float = 0.01
    odom_timeout: float = 1.0
    settle_time: float = 0.1
    command_lead_time: float = 0.5
    brake_deceleration: float = 20.0
    path: str = 'geodesic'
    section_segments: int = 200
    phase_time: float = 2.0
    control_rate: float = 50.0
    control_lead_time: float = 0.05
    control_settle_time: float = 2.0
    max_corrections: int = 2
    max_roll_rate: float = DEFAULT_MAX_ROLL_RATE
    max_steer_rate: float = DEFAULT_MAX_STEER_RATE
    max_acceleration: float = DEFAULT_MAX_ACCELERATION
    command_horizon: float = DEFAULT_COMMAND_HORIZON
    publish_rate: float = 100.0

    def goal_settings(self) -> GoalSettings:
        """Return the goal life's settings, as the planner node makes them."""
        def ns(seconds: float) -> int:
            return round(seconds * NS_PER_S)
        return GoalSettings(
            GoalTolerances(self.goal_position_tolerance, self.goal_heading_tolerance,
                           self.rest_rate_tolerance),
            self.surface_tolerance, self.odom_timeout, ns(self.settle_time),
            ns(self.command_lead_time), self.brake_deceleration,
            MotionLimits(self.max_roll_rate, self.max_steer_rate, self.max_acceleration),
            ns(self.command_horizon), ns(self.control_lead_time), ns(self.control_settle_time),
            self.max_corrections)

    @property
    def control_period_ns(self) -> int:
        """Return the control period [ns], as the node rounds it."""
        return max(1, round(NS_PER_S / self.control_rate))

    @property
    def odometry_period_ns(self) -> int:
        """Return the odometry period [ns], as the simulator rounds it."""
        return max(1, round(NS_PER_S / self.publish_rate))


@dataclass(frozen=True, eq=False)
class GoalRun:
    """
    How one goal went (:meth:`GoalLoop.result`, :func:`run_goal`).

    Attributes
    ----------
    status : Status
        SUCCEEDED, ABORTED, CANCELED, or EXECUTING when the time limit came first.
    reason : str
        The reason of its last goal_result (:data:`TIME_LIMIT` when the time limit came first).
    final : DiskState
        The plant's state at the latest odometry.
    errors : GoalErrors
        ``final`` against the goal (projected onto M; a rejected goal's pose is zero), by the
        planner's success metric.
    corrections : int
        Corrections planned.
    commands : tuple of Command
        Every command sent so far (all goals), in the order sent.
    stamps_ns : tuple of int
        The odometry times so far [ns].
    states : tuple of DiskState
        The plant's state at each of them.

    """

    status: Status
    reason: str
    final: DiskState
    errors: GoalErrors
    corrections: int
    commands: Tuple[Command, ...]
    stamps_ns: Tuple[int, ...]
    states: Tuple[DiskState, ...]


class _Simulator:
    """The disk under timed commands, as the simulator applies them (see the module)."""

    def __init__(self, surface: Surface, radius: float, state: DiskState,
                 plant: Optional[Plant]) -> None:
        self._plant = plant
        self._schedule = CommandSchedule(surface, radius, state, 0) if plant is None else None
        self._timeline = CommandTimeline()
        self._state = state
        self._time_ns = 0

    @property
    def state(self) -> DiskState:
        return self._schedule.state if self._plant is None else self._state

    def push(self, command: Command) -> None:
        """Take a command now (a late one applies from now)."""
        if self._plant is None:
            self._schedule.push(*command)
        else:
            self._timeline.push(*command, self._time_ns)

    def advance(self, time_ns: int) -> None:
        """Integrate to ``time_ns`` [ns], one constant-input piece at a time."""
        if self._plant is None:
            self._schedule.advance(time_ns)
            return
        cuts = [self._time_ns] + [c.stamp_ns for c in self._timeline.after(self._time_ns)
                                  if c.stamp_ns < time_ns] + [time_ns]
        for begin, end in zip(cuts[:-1], cuts[1:]):
            if end > begin:
                u1, u2 = self._timeline.in_force(begin)
                self._state = self._plant(begin / NS_PER_S, self._state, u1, u2,
                                          (end - begin) / NS_PER_S)
        self._time_ns = max(self._time_ns, time_ns)
        self._timeline.forget(self._time_ns)


class GoalLoop:
    """
    The goal life with the graph around it (see the module); goals are sent with :meth:`goal`.

    Parameters
    ----------
    surface, radius
        The surface M and the disk radius r [m] (the planner's and the plant's).
    start_state : DiskState
        The plant's state at time 0.
    settings : PlannerSettings
        The planner's parameters and the odometry rate.
    plant : Plant, optional
        The plant; default the simulator's exact kinematic model.
    control : str
        ``feedback`` or ``open_loop``.
    plan_delay : float
        How long [s] after a plan is asked for it is handed back (0: at once).

    """

    def __init__(self, surface: Surface, radius: float, start_state: DiskState,
                 settings: PlannerSettings = PlannerSettings(), plant: Optional[Plant] = None,
                 control: str = FEEDBACK, plan_delay: float = 0.0) -> None:
        if control not in CONTROLS:
            raise ValueError(f'control {control!r}: one of {", ".join(CONTROLS)}')
        if not (math.isfinite(plan_delay) and plan_delay >= 0.0):
            raise ValueError(f'plan_delay {plan_delay!r} s: a finite number >= 0')
        planner = ManeuverPlanner(surface, radius, settings.path, settings.section_segments,
                                  settings.phase_time)
        self.life = GoalLife(planner, settings.goal_settings(), control,
                             settings.control_period_ns, False)
        self._radius = radius
        self._simulator = _Simulator(surface, radius, start_state, plant)
        self._odometry_ns = settings.odometry_period_ns
        self._period_ns = settings.control_period_ns if control == FEEDBACK else None
        self._delay_ns = round(plan_delay * NS_PER_S)
        self._events: List[Tuple[int, int, int, object]] = []
        self._count = 0  # tie-breaker of events at the same instant and kind
        self.now_ns = 0
        self._commands: List[Command] = []
        self._stamps: List[int] = []
        self._states: List[DiskState] = []
        self._results: Dict[bytes, str] = {}
        self._schedule(0, _ODOMETRY)
        if self._period_ns is not None:
            self._schedule(self._period_ns, _TICK)
        self._next()  # the first odometry, before any goal

    def _schedule(self, time_ns: int, kind: int, payload: object = None) -> None:
        self._count += 1
        heapq.heappush(self._events, (time_ns, kind, self._count, payload))

    def _act(self, actions: Sequence[Action]) -> None:
        """Carry out the goal life's actions, as the planner node does, in order."""
        at_once = []
        for action in actions:
            if isinstance(action, SendCommands):
                for command in action.commands:
                    command = Command(*command)
                    self._commands.append(command)
                    self._simulator.push(command)
            elif isinstance(action, PublishResult):
                self._results[action.goal.uuid] = action.reason
            elif isinstance(action, RequestPlan):
                try:
                    handed = (action.goal, action.compute(), None)
                except Exception as error:  # noqa: B902 - as the node's worker: the reason
                    handed = (action.goal, None, error)
                if self._delay_ns == 0:
                    at_once.append(handed)
                else:
                    self._schedule(self.now_ns + self._delay_ns, _PLANNED, handed)
        for handed in at_once:  # after the actions of this event, as the worker's guard
            self._planned(handed)

    def _planned(self, handed: Tuple[Goal, Optional[PlanOutcome], Optional[Exception]]) -> None:
        goal, outcome, error = handed
        self._act(self.life.planned(goal, outcome, error, self.now_ns, self.now_ns))

    def _next(self) -> None:
        """Carry out the next event: odometry, a plan handed back or a control tick."""
        time_ns, kind, _, payload = heapq.heappop(self._events)
        self.now_ns = max(self.now_ns, time_ns)
        # The simulator catches up to now before it takes in commands.
        self._simulator.advance(self.now_ns)
        if kind == _ODOMETRY:
            state = self._simulator.state
            self._stamps.append(time_ns)
            self._states.append(state)
            seen = DiskState(state.position, state.heading, state.rolling_rate,
                             state.steering_rate)
            self._schedule(time_ns + self._odometry_ns, _ODOMETRY)
            self._act(self.life.odometry(seen, time_ns, self.now_ns, self.now_ns))
        elif kind == _PLANNED:
            self._planned(payload)
        else:
            self._schedule(time_ns + self._period_ns, _TICK)
            self._act(self.life.tick(self.now_ns, self.now_ns))

    def goal(self, position: Sequence[float], heading: Sequence[float]) -> Goal:
        """Send a goal at :attr:`now_ns` (the latest event's time), as on goal_pose; return it."""
        goal = self.life.new_goal(self.now_ns, self.now_ns)
        self._act(self.life.goal(goal, np.asarray(position, dtype=float),
                                 np.asarray(heading, dtype=float), self.now_ns, self.now_ns))
        return goal

    def run_until(self, time_ns: int) -> None:
        """Carry out every event up to ``time_ns`` [ns], included."""
        while self._events[0][0] <= time_ns:
            self._next()

    def run(self, goal: Goal, time_limit: float) -> GoalRun:
        """Run until ``goal`` ends or for ``time_limit`` [s]; return how it went."""
        end_ns = self.now_ns + round(time_limit * NS_PER_S)
        while goal.status == Status.EXECUTING and self._events[0][0] <= end_ns:
            self._next()
        return self.result(goal)

    @property
    def state(self) -> DiskState:
        """Return the plant's state at the latest odometry."""
        return self._states[-1]

    def result(self, goal: Goal) -> GoalRun:
        """Return how ``goal`` went so far (EXECUTING: under way)."""
        final = self._states[-1]
        reason = self._results.get(goal.uuid, '') if goal.status != Status.EXECUTING \
            else TIME_LIMIT
        return GoalRun(Status(goal.status), reason, final,
                       goal_errors(final, goal.position, goal.heading), goal.corrections,
                       tuple(self._commands), tuple(self._stamps), tuple(self._states))


def run_goal(surface: Surface, radius: float, start_state: DiskState,
             goal_position: Sequence[float], goal_heading: Sequence[float],
             settings: PlannerSettings = PlannerSettings(), plant: Optional[Plant] = None,
             control: str = FEEDBACK, plan_delay: float = 0.0,
             time_limit: float = 120.0) -> GoalRun:
    """
    Send one goal to the planner's goal life offline and run until it ends (or ``time_limit``).

    Parameters
    ----------
    surface, radius
        The surface M and the disk radius r [m].
    start_state : DiskState
        The plant's state at time 0 (the goal is sent after the first odometry).
    goal_position, goal_heading : array_like, shape (3,)
        The goal pose, as on goal_pose (projected onto M within ``surface_tolerance``).
    settings : PlannerSettings
        The planner's parameters (default: the node's defaults) and the odometry rate.
    plant : Plant, optional
        Default the simulator's exact kinematic model.
    control : str
        ``feedback`` (the node's default) or ``open_loop``.
    plan_delay : float
        How long [s] each plan takes to come back (0: at once).
    time_limit : float
        Longest run [s] after the goal.

    """
    loop = GoalLoop(surface, radius, start_state, settings, plant, control, plan_delay)
    goal = loop.goal(goal_position, goal_heading)
    return loop.run(goal, time_limit)
