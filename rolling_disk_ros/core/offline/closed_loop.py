"""
Offline closed loop: a plant model driven by the tracker at a fixed control rate.

This is the loop the planner node runs through the ROS graph, without the graph: at each
control time t_k (:meth:`Tracker.control_times`) the command is computed from the state and
held constant until t_k+1 (zero-order hold, as the bridge holds a timed command). A plant is
any callable advancing a state under such a held command; :func:`kinematic_plant` is (4)-(7)
with an optional scale on the inputs (a motor weaker or stronger than believed),
:func:`bridge_plant` the command bridge's torque law on the dynamic model (possibly of another
robot than the bridge believes), and tests wrap them with pushes. :func:`reach_goal` adds the
final corrections of :mod:`rolling_disk_ros.core.planning.corrections`, decided at rest by the
planner node's own rule
(:func:`rolling_disk_ros.core.control.goal_outcome.judge_at_rest`: succeed within the goal
tolerances, else correct while corrections are left), with the same metric.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.control.goal_outcome import GoalTolerances, judge_at_rest
from rolling_disk_ros.core.control.tracking import Tracker, TrackingGains
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.planning.corrections import plan_correction
from rolling_disk_ros.core.planning.goal_errors import GoalErrors
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.planning.tracking_errors import TrackingError
from rolling_disk_ros.core.robot.actuation import actuate_ahead
from rolling_disk_ros.core.robot.contact_dynamics import dynamic_state_from, DynamicInputs, \
    DynamicModel, DynamicState, kinematic_state
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface

#: plant(t, state, u1, u2, dt) -> state at t + dt under (u1, u2) held from t [s, rad/s^2].
Plant = Callable[[float, DiskState, float, float, float], DiskState]


def kinematic_plant(surface: Surface, radius: float, input_scale: float = 1.0) -> Plant:
    """
    Model (4)-(7) whose accelerations are ``input_scale`` times the commanded ones.

    ``input_scale = 1`` is the nominal model; 0.8 a disk whose motors deliver 80 % of what the
    command asks for (a heavier robot than the bridge believes, in the kinematic picture).
    """
    def plant(t: float, state: DiskState, u1: float, u2: float, dt: float) -> DiskState:
        return integrate_segment(surface, radius, state, input_scale * u1, input_scale * u2, dt)
    return plant


@dataclass(frozen=True)
class Push:
    """
    A constant force on the robot at the contact point over a time interval.

    Attributes
    ----------
    start, duration : float
        When it starts on the plant's clock, and how long it lasts [s].
    force : tuple of float
        The force in the odom frame [N], shape (3,).

    """

    start: float
    duration: float
    force: Tuple[float, float, float]


def bridge_plant(surface: Surface, believed: RobotParameters,
                 actual: Optional[RobotParameters] = None,
                 pushes: Sequence[Push] = (),
                 events: Optional[List[Tuple[float, str]]] = None) -> Plant:
    """
    Return the command bridge's torque law driving the dynamic model (stick, slip, lift-off).

    At each call the bridge's law (:func:`actuate_ahead`) turns (u1, u2) and the state into
    wheel and steering torques and a magnet current for the robot it ``believed`` in; the
    ``actual`` robot's magnet turns the current into a pull, and
    :class:`DynamicModel` integrates the actual robot under those inputs, held for ``dt``
    (the live bridge recomputes the torques at its own rate in between; here they are held over
    the control period). The dynamic state (slip velocity, contact mode) is kept between calls
    and continued as long as the caller passes back the state it was given; any other state is
    taken as sticking. ``pushes`` are disturbance forces; a held step is split where one
    starts or ends. The contact's mode switches are appended to ``events``, if given, as
    (time on the plant's clock [s], new mode: stick, slip or detached).
    """
    actual = actual or believed
    model = DynamicModel(surface, actual)
    held: List[DynamicState] = []
    edges = sorted({p.start for p in pushes} | {p.start + p.duration for p in pushes})

    def disturbance(t: float) -> np.ndarray:
        total = np.zeros(3)
        for p in pushes:
            if p.start <= t < p.start + p.duration:
                total += np.asarray(p.force, dtype=float)
        return total

    def plant(t: float, state: DiskState, u1: float, u2: float, dt: float) -> DiskState:
        if held and np.array_equal(held[0].position, state.position) \
                and np.array_equal(held[0].heading, state.heading):
            current = held.pop()
        else:
            held.clear()
            current = dynamic_state_from(state)
        out = actuate_ahead(believed, surface, kinematic_state(current), (u1, u2))
        pull = actual.magnet.force(out.magnet_current)
        cuts = [t] + [e for e in edges if t < e < t + dt] + [t + dt]
        for begin, end in zip(cuts[:-1], cuts[1:]):
            inputs = DynamicInputs(out.wheel_torque, out.steer_torque, pull,
                                   disturbance(begin))
            current, switched = model.advance(current, inputs, end - begin)
            if events is not None:
                events.extend((begin + at, mode) for at, mode in switched)
        held.append(current)
        return kinematic_state(current)
    return plant


@dataclass(frozen=True, eq=False)
class TrackingRun:
    """
    One tracked (or open-loop) run of a plan.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Control times [s] since the plan's start; the last one has no command.
    positions, headings : ndarray, shape (k, 3)
        The plant's contact point [m] and heading at those times.
    errors : ndarray, shape (k, 3)
        (along [m], cross [m], heading [rad]) at those times.
    commands : ndarray, shape (k - 1, 2)
        (u1, u2) sent at each time but the last [rad/s^2].
    final : DiskState
        The plant's state at the last time.

    """

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    errors: np.ndarray
    commands: np.ndarray
    final: DiskState


def run_tracking(tracker: Tracker, plant: Plant, state: DiskState, period: float,
                 until: float, open_loop: bool = False, start_time: float = 0.0) -> TrackingRun:
    """
    Drive ``plant`` from ``state`` with the tracker's commands every ``period`` up to ``until``.

    Parameters
    ----------
    tracker : Tracker
        The plan's tracker.
    plant : Plant
        The model; it is called with the absolute time ``start_time + t``.
    state : DiskState
        The plant's state at the plan's start.
    period : float
        Control period [s].
    until : float
        End of the run [s] since the plan's start (the plan's duration plus a settling time).
    open_loop : bool
        Send the plan's inputs unchanged (the paper's open loop) instead of the corrected ones.
    start_time : float
        Time of the plan's start on the plant's clock [s].

    """
    times = tracker.control_times(period, until)
    positions, headings, errors, commands = [], [], [], []

    def record(t: float, current: DiskState, error: TrackingError) -> None:
        positions.append(current.position)
        headings.append(current.heading)
        errors.append((error.along, error.cross, error.heading))

    for t, t_next in zip(times[:-1], times[1:]):
        u1, u2, error = tracker.command(t, state)
        if open_loop:
            reference = tracker.reference(t)
            u1, u2 = reference.u1, reference.u2
        record(t, state, error)
        commands.append((u1, u2))
        state = plant(start_time + t, state, u1, u2, t_next - t)
    record(times[-1], state, tracker.error(times[-1], state))
    return TrackingRun(times, np.array(positions), np.array(headings), np.array(errors),
                       np.array(commands).reshape(-1, 2), state)


@dataclass(frozen=True, eq=False)
class Attempt:
    """
    One maneuver towards the goal: the first plan or a correction.

    Attributes
    ----------
    plan : Plan
        The maneuver.
    run : TrackingRun
        How it went.
    goal_error : GoalErrors
        The disk's errors with respect to the goal at the end of the run (the planner's
        success metric).
    start_time : float
        When the maneuver started on the plant's clock [s].

    """

    plan: Plan
    run: TrackingRun
    goal_error: GoalErrors
    start_time: float


def reach_goal(surface: Surface, radius: float, plan: Plan, plant: Plant, period: float,
               settle_time: float, tolerances: Tuple[float, float], max_corrections: int,
               gains: TrackingGains = TrackingGains(), limits: MotionLimits = MotionLimits(),
               phase_time: float = 2.0, open_loop: bool = False) -> List[Attempt]:
    """
    Track ``plan``, then correct from where the disk rests, up to ``max_corrections`` times.

    Parameters
    ----------
    surface, radius
        The surface M and the disk radius r [m].
    plan : Plan
        The first maneuver; its goal is the goal of every correction.
    plant : Plant
        The model driven.
    period : float
        Control period [s].
    settle_time : float
        How long each run goes on after its plan's end [s], with the reference at rest.
    tolerances : (float, float)
        Goal position [m] and heading [rad] tolerances (the rates at the end of a run are not
        judged: the plant is not brought to rest as the node brakes it).
    max_corrections : int
        Most corrections planned after the first maneuver (0: none).
    gains, limits
        For every tracker and correction plan.
    phase_time : float
        T of the correction maneuvers [s].
    open_loop : bool
        The paper's open loop: the plan's inputs, no corrections.

    Returns
    -------
    list of Attempt
        The first maneuver and every correction, in order.

    Raises
    ------
    PlanningError
        A correction cannot be planned (the disk fell off, or the way back needs more than
        ``limits``).

    """
    attempts: List[Attempt] = []
    state = plan.start
    clock = 0.0
    # A correction that only turns ends at its own position: the goal stays the first plan's.
    goal_position, goal_heading = plan.goal_position, plan.goal_heading
    accepted = GoalTolerances(tolerances[0], tolerances[1], math.inf)
    most = 0 if open_loop else max_corrections
    while True:
        tracker = Tracker(surface, radius, plan, gains, limits)
        run = run_tracking(tracker, plant, state, period, plan.duration + settle_time,
                           open_loop, clock)
        state = run.final
        verdict = judge_at_rest(state, goal_position, goal_heading, accepted, len(attempts),
                                most)
        attempts.append(Attempt(plan, run, verdict.errors, clock))
        clock += float(run.times[-1])
        if verdict.status is not None:
            return attempts
        plan = plan_correction(surface, radius, state, goal_position, goal_heading,
                               phase_time, limits, position_tolerance=tolerances[0])
