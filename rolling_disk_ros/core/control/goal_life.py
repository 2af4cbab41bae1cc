"""
The life of the planner's goals, without ROS: events in, actions out.

:class:`GoalLife` is the planner node's state machine. The node hands it events, each with the
clock's time ``now_ns`` (the node's clock: sim time under ``use_sim_time``) and the steady
clock's ``wall_ns`` [ns]: a goal (:meth:`GoalLife.goal`, or :meth:`GoalLife.reject` for one
the node could not read), odometry (:meth:`GoalLife.odometry`), a plan computed or failed
(:meth:`GoalLife.planned`), a control tick (:meth:`GoalLife.tick`) and the watchdog
(:meth:`GoalLife.watchdog`). Each returns the :data:`~.goal_outcome.Action` values to carry out
in order: commands to send, plans to compute off the executor, plan, status and result
messages, log lines. A goal:

1. waits for the disk at rest (:data:`REST_SAMPLES` odometry messages with rates within the
   rate tolerance, later than the goal, with the real-time factor measured under sim time),
   braking it (at most :data:`MAX_BRAKINGS` times) when it moves and no schedule runs; a new
   goal preempts the active one (CANCELED) and brakes from the state predicted for the
   braking's start;
2. is planned (:class:`RequestPlan`, one at a time; a plan whose goal ended meanwhile is
   dropped), checked against the motion limits and the command horizon (ABORTED
   ``cannot plan: ...`` if it fails), and executed: the schedule sent whole
   (``open_loop``), or period by period with the feedback
   (:class:`~rolling_disk_ros.core.control.feedback_loop.FeedbackLoop`) for the plan and
   ``control_settle_time``, then a braking;
3. is judged at rest by :func:`~.goal_outcome.judge_at_rest`, the one success rule
   (:mod:`~rolling_disk_ros.core.control.goal_outcome` says which metric, and why): SUCCEEDED,
   a correction planned from the rest pose (feedback, at most ``max_corrections``), or
   ABORTED; odometry that stops for ``odom_timeout`` or goes backwards aborts it too.

Commands sent are kept in a :class:`~rolling_disk_ros.core.model.command_timeline.CommandTimeline`
(the replacement rule); a goal that ends ABORTED or CANCELED with commands of its schedule
still to come gets them replaced by a braking, or by a zero command when the state is unknown.
docs/planner.md has the contract this implements.
"""

from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple
import uuid

import numpy as np

from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import check_position
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.feedback_loop import FeedbackLoop
from rolling_disk_ros.core.control.feedback_schedule import FeedbackTick
from rolling_disk_ros.core.control.goal_motion import braking_commands, check_horizon, \
    command_base_ns, OdometryWatch
from rolling_disk_ros.core.control.goal_outcome import Action, AnnounceUntil, FEEDBACK, Goal, \
    GoalSettings, judge_at_rest, Log, OPEN_LOOP, PublishPlan, PublishResult, PublishStatus, \
    PublishTrackingError, RequestPlan, result_errors, SendCommands, Status
from rolling_disk_ros.core.control.goal_planning import ManeuverPlanner, PlanOutcome
from rolling_disk_ros.core.control.schedule import plan_commands
from rolling_disk_ros.core.model.command_timeline import Command, CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.corrections import correction_target
from rolling_disk_ros.core.planning.goal_errors import GoalErrors
from rolling_disk_ros.core.planning.maneuver import Plan, project_pose

#: How many goals goal_status lists (the most recent ones).
STATUS_HISTORY = 10
#: Brakings tried before a disk that does not come to rest aborts the goal.
MAX_BRAKINGS = 3
#: Consecutive odometry messages (distinct stamps) at rest before a goal starts: a single one
#: may be the instant a bang-bang phase of another schedule passes through zero (the dead plan
#: of a killed planner still running in the simulator).
REST_SAMPLES = 2


class GoalLife:
    """
    The planner's goals, one active at a time, and the commands sent for them.

    Parameters
    ----------
    planner : ManeuverPlanner
        What the maneuvers are planned with (its surface and radius are the model's).
    settings : GoalSettings
        The settings; :attr:`settings` may be replaced at any time (parameter changes).
    control : str
        ``feedback`` or ``open_loop``.
    control_period_ns : int
        Feedback: the control period [ns], > 0.
    sim_time : bool
        Whether the clock is sim time (the real-time factor is measured on odometry; in real
        time it is 1).

    """

    def __init__(self, planner: ManeuverPlanner, settings: GoalSettings, control: str,
                 control_period_ns: int, sim_time: bool) -> None:
        self.planner = planner
        self.settings = settings
        self._surface = planner.surface
        self._radius = planner.radius
        self._feedback = control == FEEDBACK
        self._control = FEEDBACK if self._feedback else OPEN_LOOP
        self._period_ns = control_period_ns
        self._odometry = OdometryWatch(sim_time)
        self._computing = 0  # plans requested whose outcome has not come back
        self._active: Optional[Goal] = None
        self._sent = CommandTimeline()  # the schedule last sent (it may outlive its goal)
        self._history: Dict[bytes, Goal] = {}
        self._out: List[Action] = []
        self._now_ns = 0
        self._wall_ns = 0

    # -- what the node reads ----------------------------------------------------------------

    @property
    def active(self) -> Optional[Goal]:
        """Return the goal under way, if any."""
        return self._active

    def latest_odometry(self, wall_ns: int) -> Tuple[np.ndarray, np.ndarray]:
        """Return the latest odometry's pose (get_plan's empty start; ValueError: none)."""
        return self._odometry.latest_pose(wall_ns, self.settings.odom_timeout)

    def command_base_ns(self, now_ns: int, count: int = 1) -> int:
        """Return the stamp [ns] for ``count`` new commands (:func:`command_base_ns`)."""
        return command_base_ns(self.settings, self._odometry, now_ns, count)

    def check_plan(self, plan: Plan) -> None:
        """Refuse a plan beyond the limits or the command horizon (:func:`check_horizon`)."""
        check_horizon(plan, self.settings, self._odometry.real_time_factor)

    # -- events -----------------------------------------------------------------------------

    def _begin(self, now_ns: int, wall_ns: int) -> None:
        self._now_ns, self._wall_ns = now_ns, wall_ns
        self._out = []

    def _end(self) -> List[Action]:
        out, self._out = self._out, []
        return out

    def new_goal(self, stamp_ns: int, wall_ns: int) -> Goal:
        """Return a goal received at ``wall_ns`` [ns], stamped ``stamp_ns`` [ns]; no pose yet."""
        return Goal(uuid.uuid4().bytes, stamp_ns, np.zeros(3), np.zeros(3), wall_ns)

    def reject(self, goal: Goal, reason: str, now_ns: int, wall_ns: int) -> List[Action]:
        """End ``goal`` ABORTED as ``rejected: reason`` (a goal the node could not read)."""
        self._begin(now_ns, wall_ns)
        self._reject(goal, reason)
        return self._end()

    def goal(self, goal: Goal, position: np.ndarray, heading: np.ndarray, now_ns: int,
             wall_ns: int) -> List[Action]:
        """
        Take a new goal pose (odom frame): projected onto M, it preempts the active goal.

        A pose farther than ``surface_tolerance`` from M (or not finite) is rejected.
        """
        self._begin(now_ns, wall_ns)
        try:
            check_position('goal position', position)
            goal.position, goal.heading = project_pose(
                self._surface, position, heading, 'goal', self.settings.surface_tolerance)
        except (ValueError, PlanningError) as error:
            self._reject(goal, str(error))
            return self._end()
        previous = self._active
        braking = previous is not None and (previous.commands or self._pending(previous))
        if previous is not None:
            # The new goal's braking replaces what is pending of the old one's schedule.
            self._finish(previous, Status.CANCELED, f'preempted by goal {goal.id_hex}',
                         replace=False)
            goal.rest_after_ns = previous.rest_after_ns  # a braking under way goes on
        self._active = goal
        self._history[goal.uuid] = goal
        self._log('info', f'goal {goal.id_hex}: {goal.position.round(6).tolist()} heading '
                          f'{goal.heading.round(6).tolist()}')
        if braking:
            self._brake(goal, self._loop_brake_ns(previous))
        self._publish_status()
        self._update()
        return self._end()

    def odometry(self, state: DiskState, stamp_ns: int, now_ns: int,
                 wall_ns: int) -> List[Action]:
        """Take odometry ``state`` stamped ``stamp_ns`` [ns]; start, tick or judge the goal."""
        self._begin(now_ns, wall_ns)
        settings = self.settings
        if now_ns > 0 and stamp_ns - now_ns > settings.horizon_ns:
            self._log('error', f'odom ignored: stamped {(stamp_ns - now_ns) / NS_PER_S:.6g} s '
                               'ahead of the clock of this node, more than command_horizon',
                      'odom stamp')
            return self._end()
        if self._odometry.take(state, stamp_ns, wall_ns, settings.tolerances.rate):
            self._log('warning', 'odom time went backwards: the simulator restarted')
            # The new simulator does not run the schedule sent (an executor still running it,
            # a command bridge, gets the replacement when the goal is aborted).
            self._sent.clear()
            if self._active is not None and self._active.commands:
                self._finish(self._active, Status.ABORTED,
                             'odometry time went backwards during the maneuver (the '
                             'simulator restarted)')
        self._update()
        if self._feedback:
            # Each odometry sends the periods it brings within reach: under sim time the
            # simulator waits for them (cmd_accel_until), and its clock, on which the timer
            # runs, may stand still meanwhile.
            self._control_tick()
        return self._end()

    def tick(self, now_ns: int, wall_ns: int) -> List[Action]:
        """Feedback control tick: send the corrected commands of every period within reach."""
        self._begin(now_ns, wall_ns)
        self._control_tick()
        return self._end()

    def planned(self, goal: Goal, outcome: Optional[PlanOutcome], error: Optional[Exception],
                now_ns: int, wall_ns: int) -> List[Action]:
        """Take a plan computed (``outcome``) or failed (``error``): execute, abort or drop."""
        self._begin(now_ns, wall_ns)
        self._computing -= 1
        goal.planning = False
        if goal is not self._active:
            self._log('info', f'plan of goal {goal.id_hex} dropped: the goal ended while it '
                              'was computed')
        else:
            if outcome is not None and outcome.note:
                self._log('info', outcome.note)
            try:
                if error is not None:
                    raise error
                self.check_plan(outcome.plan)
            except (ValueError, PlanningError) as failure:
                self._finish(goal, Status.ABORTED, f'cannot plan: {failure}')
            except Exception as failure:  # noqa: B902 - a bug in the core: say it, go on
                self._finish(goal, Status.ABORTED, f'cannot plan: internal error '
                                                   f'{type(failure).__name__}: {failure}')
            else:
                goal.plan, goal.tracker = outcome.plan, outcome.tracker
                self._execute(goal)
        self._update()  # a goal that waited for the worker starts now
        return self._end()

    def watchdog(self, now_ns: int, wall_ns: int) -> List[Action]:
        """Abort the active goal when odometry stopped for odom_timeout (steady clock)."""
        self._begin(now_ns, wall_ns)
        goal = self._active
        timeout = self.settings.odom_timeout
        if goal is not None and (wall_ns - max(self._odometry.wall_ns or 0,
                                               goal.received_wall_ns)) / NS_PER_S > timeout:
            what = 'during the maneuver' if goal.plan is not None else 'before the start'
            # The state is unknown: a zero command replaces what is pending of the schedule
            # (an executor still running it, a command bridge, must not carry it out).
            self._finish(goal, Status.ABORTED, f'no odometry on odom for {timeout:g} s {what} '
                                               '(simulator or robot stopped?)')
        return self._end()

    # -- the goal's life --------------------------------------------------------------------

    def _log(self, level: str, text: str, throttle: str = '') -> None:
        self._out.append(Log(level, text, throttle))

    def _at_rest(self, state: DiskState) -> bool:
        return max(abs(state.rolling_rate), abs(state.steering_rate)) <= \
            self.settings.tolerances.rate

    def _update(self) -> None:
        """Start the active goal once the disk is at rest; check it after its last phase."""
        goal, odometry = self._active, self._odometry
        if goal is None or odometry.latest is None:
            return
        state, stamp_ns = odometry.latest
        if goal.plan is None:
            if stamp_ns < goal.rest_after_ns or odometry.real_time_factor is None:
                return  # braking, or sim time whose pace is not measured yet
            if odometry.wall_ns < goal.received_wall_ns:
                return  # odometry from before the goal may be stale (a stopped simulator)
            if goal.planning:
                return  # its plan is being computed
            if self._at_rest(state):
                if odometry.rest_samples < REST_SAMPLES:
                    return  # at rest for a moment only, maybe
                if self._computing == 0:
                    self._plan(goal, self._rest_state(state))
                # else: the plan of an ended goal is still computing; this one starts after
            elif goal.brakings >= MAX_BRAKINGS:
                self._not_at_rest(goal, state)
            else:
                self._brake(goal)
        elif goal.loop is not None:
            self._update_feedback(goal, state, stamp_ns)
        elif stamp_ns >= goal.end_ns + self.settings.settle_ns:
            self._judge(goal, state, 0)

    def _not_at_rest(self, goal: Goal, state: DiskState) -> None:
        self._finish(goal, Status.ABORTED,
                     f'the disk does not come to rest after {goal.brakings} brakings '
                     f'(rates {state.rolling_rate:.3g}, {state.steering_rate:.3g} rad/s)')

    def _judge(self, goal: Goal, state: DiskState, max_corrections: int) -> None:
        """At rest: succeed, abort, or (feedback) plan a correction from the next odometry."""
        verdict = judge_at_rest(state, goal.position, goal.heading, self.settings.tolerances,
                                goal.corrections, max_corrections)
        errors = verdict.errors
        if verdict.status is not None:
            self._finish(goal, verdict.status, verdict.reason, errors, state)
            return
        goal.corrections += 1
        self._out.append(PublishResult(
            goal, f'correction {goal.corrections} of at most {max_corrections}: '
                  f'{verdict.reason}', result_errors(goal, self._feedback, errors, state)))
        self._log('info', f'goal {goal.id_hex}: correction {goal.corrections}, position '
                          f'error {errors.position:.3e} m, heading error '
                          f'{errors.heading:.3e} rad')
        # The next odometry at rest plans it (_update), from where the disk is.
        goal.plan, goal.tracker, goal.loop, goal.commands, goal.brakings = \
            None, None, None, [], 0

    def _update_feedback(self, goal: Goal, state: DiskState, stamp_ns: int) -> None:
        """Feedback: after the loop's end and a braking, succeed, correct or abort at rest."""
        if goal.loop.running:
            return  # the loop still runs (_control_tick)
        if stamp_ns < goal.rest_after_ns:
            return  # braking
        settle_ns = self.settings.settle_ns
        if not self._at_rest(state) or self._odometry.rest_samples < REST_SAMPLES:
            if stamp_ns <= goal.rest_after_ns + settle_ns:
                return  # settle_time after a braking to come to rest, before another one
            if goal.brakings < MAX_BRAKINGS:
                self._brake(goal)
            else:
                self._not_at_rest(goal, state)
            return
        if stamp_ns < goal.rest_after_ns + settle_ns:
            return  # at rest: the odometry of settle_time is averaged (_rest_state)
        self._judge(goal, self._rest_state(state), self.settings.max_corrections)

    def _rest_state(self, state: DiskState) -> DiskState:
        """
        Return the pose at rest to plan and check from: ``state`` (the latest odometry).

        In feedback, the mean of the odometry since the disk came to rest
        (:mod:`rolling_disk_ros.core.control.rest_average`: noise averaged out), when there is
        one.
        """
        mean = self._odometry.rest_average.mean() if self._feedback else None
        return state if mean is None else mean

    def _plan(self, goal: Goal, state: DiskState) -> None:
        """
        Ask for the goal's plan from ``state`` (at rest); :meth:`planned` goes on.

        Planning can take seconds (a numerical geodesic on a torus). A goal that ends meanwhile
        (preempted by a new goal, or aborted) has its plan dropped when it arrives; the
        computation cannot be stopped, so the next goal's planning starts after it.
        """
        goal.planning = True
        self._computing += 1
        target, direction = goal.position, 'forward'
        settings = self.settings
        if goal.corrections:  # roll whichever way turns less, or only turn (docs/tracking.md)
            target = correction_target(state, goal.position, goal.heading,
                                       settings.tolerances.position)
            direction = 'shorter'
        compute = self.planner.planning(state.position, state.heading, target, goal.heading,
                                        settings.surface_tolerance, settings.limits,
                                        direction, track=self._feedback)
        self._out.append(RequestPlan(goal, compute))

    def _execute(self, goal: Goal) -> None:
        """Send the planned schedule, the plan messages and EXECUTING."""
        plan = goal.plan
        goal.start_ns = self.command_base_ns(self._now_ns, 1 if goal.tracker is not None
                                             else len(plan.segments) + 1)
        goal.end_ns = goal.start_ns + round(plan.duration * NS_PER_S)
        goal.commands = plan_commands(plan.segments, goal.start_ns)
        if goal.tracker is not None:
            # Feedback: the commands go out period by period (_control_tick), from the start.
            control_end_ns = goal.end_ns + self.settings.control_settle_ns
            goal.loop = FeedbackLoop(goal.tracker, self._surface, self._radius, goal.start_ns,
                                     control_end_ns, self._period_ns)
            goal.rest_after_ns = control_end_ns
        elif goal.commands:
            self._send(goal.commands)
        self._out.append(PublishPlan(goal, plan, goal.start_ns))
        phases = ', '.join(f'{p.kind} {p.angle:.6g} rad' for p in plan.phases) or 'none'
        self._log('info', f'goal {goal.id_hex}: {len(plan.phases)} phases ({phases}), '
                          f'{plan.duration:g} s from t = {goal.start_ns / NS_PER_S:.3f} s')
        self._out.append(PublishResult(goal, 'executing', {
            'control': self._control, 'corrections': goal.corrections,
            'plan_start': goal.start_ns / NS_PER_S, 'plan_duration': plan.duration,
            'phases': [{'kind': p.kind, 'start': p.start, 'duration': p.duration,
                        'angle': p.angle, 'peak_rate': p.peak_rate} for p in plan.phases]}))

    def _send(self, commands: List[Command]) -> None:
        """Send timed commands in time order; the first replaces what was sent from then."""
        if self._odometry.latest is not None:
            # Of the commands before the latest odometry only the one in force matters.
            self._sent.forget(self._odometry.stamp_ns)
        self._sent.replace(commands)
        self._out.append(SendCommands(tuple(commands)))

    def _control_tick(self) -> None:
        """Feedback: send the commands of every period now within reach; brake at the end."""
        goal = self._active
        odom = self._odometry.latest
        if goal is None or goal.loop is None or odom is None or not goal.loop.running:
            return
        loop = goal.loop
        state, state_ns = odom
        first_tick_ns = loop.next_tick_ns

        def on_tick(tick_ns: int, tick: FeedbackTick) -> None:
            self._send(tick.commands)
            self._record_error(goal, tick, tick_ns)

        error = loop.advance(state, state_ns, self._now_ns, self.settings.control_lead_ns,
                             self._sent, on_tick)
        if error is not None:
            self._finish(goal, Status.ABORTED, f'feedback failed: {error}')
            return
        if not loop.running:
            # The loop ends: brake from where its commands end, rest, then the end check
            # (_update_feedback); cmd_accel_until then announces the braking's last command.
            self._brake(goal, self._loop_brake_ns(goal, ended=True))
        elif loop.next_tick_ns != first_tick_ns:
            # More commands follow, up to the loop's end: later than each of them and than
            # the start of its braking (at most one period after the last tick).
            self._announce(loop.control_end_ns + 2 * self._period_ns)

    def _record_error(self, goal: Goal, tick: FeedbackTick, stamp_ns: int) -> None:
        """Publish the tracking error and keep its peak and latest for goal_result."""
        error = tick.error
        goal.last_error = error
        goal.peak_position_error = max(goal.peak_position_error, error.position)
        goal.peak_heading_error = max(goal.peak_heading_error, abs(error.heading))
        self._out.append(PublishTrackingError(error, stamp_ns))

    def _loop_brake_ns(self, goal: Optional[Goal], ended: bool = False) -> Optional[int]:
        """
        Return when to brake a feedback loop that is running (or, ``ended``, ends now).

        Its last command holds from its stamp until a braking replaces it, so the braking
        starts where the commands sent end (the next tick; after the control lead if that is
        later), not after the command lead of a whole schedule (which would hold the last
        correction for seconds under sim time). None: no loop runs (the default braking time).
        """
        loop = goal.loop if goal is not None else None
        if loop is None or not loop.started or (not loop.running and not ended):
            return None
        lead_ns = self.settings.control_lead_ns
        return max(loop.next_tick_ns, self._now_ns + lead_ns, self._odometry.stamp_ns + lead_ns)

    def _announce(self, stamp_ns: int) -> None:
        """
        Announce how far the commands go on (feedback: ``cmd_accel_until``).

        Sim time does not pass the latest command received while a later time is announced
        (:mod:`rolling_disk_ros.core.control.command_pacing`): while the loop runs, its end;
        when it ends (or a braking replaces it), the stamp of the last command sent, so that
        sim time runs freely once that command has arrived.
        """
        if self._feedback:
            self._out.append(AnnounceUntil(max(stamp_ns, 0)))

    def _pending(self, goal: Goal) -> bool:
        """Whether commands of the goal's schedule (or of the last sent) are still to come."""
        now_ns = self._now_ns
        return any(c[0] > now_ns for c in goal.commands) or bool(self._sent.after(now_ns))

    def _brake(self, goal: Goal, brake_ns: Optional[int] = None) -> None:
        """Bring the disk to rest before ``goal`` (see :meth:`_replace_schedule`)."""
        goal.brakings += 1
        rest_ns = self._replace_schedule(f'before goal {goal.id_hex}', brake_ns)
        if rest_ns is not None:
            goal.rest_after_ns = rest_ns

    def _replace_schedule(self, why: str, brake_ns: Optional[int] = None) -> Optional[int]:
        """
        Replace whatever is pending of the schedule sent, by the replacement rule.

        From a known state: brake to rest from the state predicted at t_b (``brake_ns``, by
        default now + lead; one command stamped t_b cancels everything sent from t_b on, then a
        zero command). From an unknown state: one zero command stamped now, which cancels every
        pending command. In feedback, cmd_accel_until then announces the last command.

        Returns
        -------
        int or None
            The stamp [ns] from which the disk is at rest; None when the state is unknown.

        """
        if brake_ns is None:
            brake_ns = self.command_base_ns(self._now_ns)
        braking = braking_commands(self._surface, self._radius, self.settings, self._odometry,
                                   list(self._sent), brake_ns, self._now_ns, self._wall_ns,
                                   self._period_ns / NS_PER_S if self._feedback else 0.0)
        self._out.extend(braking.logs)
        commands = braking.commands
        if commands is None:
            now_ns = self._now_ns
            self._send([Command(now_ns, 0.0, 0.0)])
            self._announce(now_ns)
            self._sent.clear()  # nothing to predict from: the state is unknown
            self._log('warning', f'zero command from t = {now_ns / NS_PER_S:.3f} s {why}: '
                                 f'{braking.unknown}')
            return None
        self._send(commands)
        self._announce(commands[-1][0])
        return commands[-1][0]

    # -- endings ----------------------------------------------------------------------------

    def _reject(self, goal: Goal, reason: str) -> None:
        self._history[goal.uuid] = goal
        self._finish(goal, Status.ABORTED, f'rejected: {reason}')

    def _finish(self, goal: Goal, status: Status, reason: str,
                errors: Optional[GoalErrors] = None, state: Optional[DiskState] = None,
                replace: bool = True) -> None:
        """
        End a goal: status, result, log; replace its pending schedule unless it succeeded.

        A goal that ends ABORTED or CANCELED while commands of its schedule are still to come
        (a dead plan) gets them replaced (:meth:`_replace_schedule`), so that neither the
        simulator nor a command bridge carries them out; ``replace=False`` when the caller
        brakes instead (preemption).
        """
        goal.status = status
        active = self._active is goal
        if active:
            self._active = None
        if active and replace and status != Status.SUCCEEDED and self._pending(goal):
            self._replace_schedule(f'for the dead plan of goal {goal.id_hex}',
                                   self._loop_brake_ns(goal))
        detail = ''
        if errors is not None:
            detail = (f': position error {errors.position:.3e} m, heading error '
                      f'{errors.heading:.3e} rad ({math.degrees(errors.heading):.3e} deg), '
                      f'rates {errors.rolling_rate:.1e}, {errors.steering_rate:.1e} rad/s')
        self._log('info' if status == Status.SUCCEEDED else 'warning',
                  f'goal {goal.id_hex} {Status(status).name}: {reason}{detail}')
        self._out.append(PublishResult(goal, reason,
                                       result_errors(goal, self._feedback, errors, state)))
        self._publish_status()

    def _publish_status(self) -> None:
        recent = list(self._history.values())[-STATUS_HISTORY:]
        self._history = {g.uuid: g for g in recent}
        self._out.append(PublishStatus(tuple((g.uuid, g.stamp_ns, int(g.status))
                                             for g in recent)))
