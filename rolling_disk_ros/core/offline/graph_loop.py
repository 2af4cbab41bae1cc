"""
The live graph's feedback loop offline: planner ticks, a sampling bridge, the dynamic model.

What runs through ROS with ``control: feedback`` and ``model: dynamic`` (simulator in lockstep
with the bridge), with the same timing and without ROS:

- at each odometry message (every bridge period, the simulator's lockstep) the planner
  computes, from it, the commands of every control tick up to ``lead`` ahead, as the planner
  node's goal life does, with the same
  :class:`~rolling_disk_ros.core.control.feedback_loop.FeedbackLoop`
  (:func:`rolling_disk_ros.core.control.feedback_schedule.feedback_commands`: the state predicted
  under the commands already sent, the tracker's law), and sends them (the replacement rule of
  :class:`~rolling_disk_ros.core.model.command_timeline.CommandTimeline`: a command replaces
  every one sent for its stamp or later);
- the bridge ticks every bridge period: the command in force then and the odometry of that
  instant go through its torque law (:func:`rolling_disk_ros.core.robot.actuation.actuate_ahead`,
  with its ``command_lead``, and its integral action on the wheel:
  :class:`rolling_disk_ros.core.control.wheel_integral.WheelIntegral`), and the torques and the
  magnet current are held until the next tick;
- the dynamic model (:class:`rolling_disk_ros.core.robot.contact_dynamics.DynamicModel`) of the
robot
  as it really is integrates under them, with the disturbance forces.

In open loop the plan's commands are sent once, at the start. The tests compare a live run
with it; the bench and the tests use it for the open-loop baselines that need not be live.
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.feedback_loop import FeedbackLoop
from rolling_disk_ros.core.control.feedback_schedule import FeedbackTick
from rolling_disk_ros.core.control.schedule import plan_commands
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.control.wheel_integral import WheelIntegral
from rolling_disk_ros.core.model.command_timeline import CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.closed_loop import Push
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.robot.actuation import actuate_ahead
from rolling_disk_ros.core.robot.contact_dynamics import dynamic_state_from, DynamicInputs, \
    DynamicModel, kinematic_state
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface


@dataclass(frozen=True)
class GraphTiming:
    """
    The periods and leads of the live graph [s].

    Attributes
    ----------
    control_period : float
        The planner's 1 / control_rate.
    control_lead : float
        How far ahead of the latest odometry the planner's commands start (its
        control_lead_time, in sim time).
    bridge_period : float
        The bridge's 1 / publish_rate (= the simulator's lockstep period and odometry period).
    bridge_lead : float
        The bridge's command_lead.
    magnet_lookahead : float
        The bridge's magnet_lookahead.
    wheel_integral_gain : float
        The bridge's wheel_integral_gain [1] (0: none).
    brake_deceleration : float
        The bridge's brake_deceleration [rad/s^2] (its hold, with wheel_integral_gain > 0).

    """

    control_period: float = 0.02
    control_lead: float = 0.05
    bridge_period: float = 0.01
    bridge_lead: float = 0.0
    magnet_lookahead: float = 0.05
    wheel_integral_gain: float = 0.0
    brake_deceleration: float = 20.0


@dataclass(frozen=True, eq=False)
class GraphRun:
    """
    Result of :func:`run_graph`.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Bridge ticks since the plan's start [s].
    positions, headings : ndarray, shape (k, 3)
        The robot's contact point [m] and heading at those times.
    errors : ndarray, shape (j, 4)
        (time since the plan's start [s], along [m], cross [m], heading [rad]): in feedback
        those of every tick (of the state predicted for it), in open loop those of the
        odometry at every control period.
    modes : tuple of str
        The contact mode at each of ``times``.
    final : DiskState
        The state at the end.
    control_cpu : float
        CPU time [s] of the planner's part (observer, prediction, law) over the run.

    """

    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    errors: np.ndarray
    modes: Tuple[str, ...]
    final: DiskState
    control_cpu: float


def run_graph(surface: Surface, believed: RobotParameters, plan: Plan, until: float,
              timing: GraphTiming = GraphTiming(), actual: Optional[RobotParameters] = None,
              pushes: Sequence[Push] = (), open_loop: bool = False,
              tracker: Optional[Tracker] = None) -> GraphRun:
    """
    Carry out ``plan`` through the graph's timing, from its start at rest, for ``until`` s.

    Parameters
    ----------
    surface : Surface
        The surface M.
    believed : RobotParameters
        The robot the bridge computes with (its ``disk_radius`` the plan's r).
    plan : Plan
        The maneuver; time 0 is its start.
    until : float
        End of the run [s] since the plan's start; the feedback stops at the last control tick
        before it (the node's plan duration plus control_settle_time) and the last command
        stays in force.
    timing : GraphTiming
        Periods and leads.
    actual : RobotParameters, optional
        The robot simulated (default ``believed``).
    pushes : sequence of Push
        Disturbance forces (times since the plan's start).
    open_loop : bool
        Send the plan's commands once instead of the feedback's.
    tracker : Tracker, optional
        The plan's tracker (built with default gains and limits if not given).

    """
    actual = actual or believed
    model = DynamicModel(surface, actual)
    radius = believed.disk_radius
    bridge_ns = round(timing.bridge_period * NS_PER_S)
    control_ns = round(timing.control_period * NS_PER_S)
    lead_ns = round(timing.control_lead * NS_PER_S)
    lookahead_ns = round(timing.magnet_lookahead * NS_PER_S)
    end_ns = round(until * NS_PER_S)
    if tracker is None:
        tracker = Tracker(surface, radius, plan)
    sent = CommandTimeline()
    if open_loop:
        sent.replace(plan_commands(plan.segments, 0))
    # The node's loop for a plan started at 0 whose last tick is the last before ``until``.
    loop = FeedbackLoop(tracker, surface, radius, 0, end_ns - control_ns, control_ns)
    wheel = WheelIntegral(timing.wheel_integral_gain)
    state = dynamic_state_from(plan.start)
    times, positions, headings, modes, errors = [], [], [], [], []
    now_ns = 0
    cpu = 0.0

    def on_tick(tick_ns: int, tick: FeedbackTick) -> None:
        # As the node sends: of the commands before the odometry only the one in force counts.
        sent.forget(now_ns)
        sent.replace(tick.commands)
        errors.append((tick_ns / NS_PER_S, tick.error.along, tick.error.cross,
                       tick.error.heading))

    while True:
        odom = kinematic_state(state)
        times.append(now_ns / NS_PER_S)
        positions.append(odom.position)
        headings.append(odom.heading)
        modes.append(state.mode)
        if now_ns >= end_ns:
            break
        if open_loop and now_ns % control_ns == 0:
            error = tracker.error(now_ns / NS_PER_S, odom)
            errors.append((now_ns / NS_PER_S, error.along, error.cross, error.heading))
        elif not open_loop and loop.running:
            started = time.process_time()
            failure = loop.advance(odom, now_ns, now_ns, lead_ns, sent, on_tick)
            if failure is not None:
                raise failure
            cpu += time.process_time() - started
        command = sent.in_force(now_ns)
        upcoming = [(u1, u2) for stamp, u1, u2 in sent.after(now_ns)
                    if stamp <= now_ns + lookahead_ns]
        if wheel.holds(command, odom, timing.bridge_period, timing.brake_deceleration):
            out = wheel.hold(believed, surface, odom, timing.bridge_period,
                             timing.brake_deceleration)
        else:
            out = wheel.drive(believed, actuate_ahead(believed, surface, odom, command, upcoming,
                                                      timing.bridge_lead,
                                                      extra_traction=wheel.traction(believed)),
                              odom, command, timing.bridge_period)
        pull = actual.magnet.force(out.magnet_current)
        step_ns = min(bridge_ns, end_ns - now_ns)
        t0, t1 = now_ns / NS_PER_S, (now_ns + step_ns) / NS_PER_S
        cuts = [t0] + sorted({e for p in pushes for e in (p.start, p.start + p.duration)
                              if t0 < e < t1}) + [t1]
        for begin, finish in zip(cuts[:-1], cuts[1:]):
            force = np.zeros(3)
            for p in pushes:
                if p.start <= begin < p.start + p.duration:
                    force += np.asarray(p.force, dtype=float)
            state, _ = model.advance(state, DynamicInputs(out.wheel_torque, out.steer_torque,
                                                          pull, force), finish - begin)
        now_ns += step_ns
    return GraphRun(np.array(times), np.array(positions), np.array(headings),
                    np.array(errors).reshape(-1, 4), tuple(modes), kinematic_state(state), cpu)
