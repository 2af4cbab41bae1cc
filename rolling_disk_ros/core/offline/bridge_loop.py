"""
A plan carried out by the command bridge's torque law driving the dynamic model, offline.

What the live graph does with ``model: dynamic``, without ROS: at every control instant the
bridge's law (:func:`rolling_disk_ros.core.robot.actuation.actuate_ahead`) turns the plan's command
(u1, u2) in force and the current state into wheel and steering torques and a magnet setpoint
(raised to cover the commands due within the magnet lookahead), and the dynamic model
(:class:`rolling_disk_ros.core.robot.contact_dynamics.DynamicModel`) integrates the robot under
those inputs, held until the next instant. The control instants are every ``control_period``
seconds and every switch of the plan's inputs, so that no held torque straddles a switch. The
bridge may believe in another robot than the one simulated (``plant``): a weaker magnet, a
wetter wall. As on the live graph, the magnet is driven by the bridge's coil current, which the
plant's magnet model turns into a force.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.robot.actuation import actuate_ahead
from rolling_disk_ros.core.robot.contact_dynamics import ContactReport, dynamic_state_from, \
    DynamicInputs, DynamicModel, DynamicState, kinematic_state
from rolling_disk_ros.core.robot.parameters import check_number, RobotParameters
from rolling_disk_ros.core.surfaces import Surface

#: The bridge's default output period [s] (its publish_rate of 100 Hz).
DEFAULT_CONTROL_PERIOD = 0.01
#: The bridge's default magnet lookahead [s].
DEFAULT_MAGNET_LOOKAHEAD = 0.05
#: Control instants closer than this [s] to a switch of the plan are merged into it.
INSTANT_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class BridgeRun:
    """
    Result of :func:`run_with_bridge`.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Control instants since the plan's start, and its end [s].
    states : tuple of DynamicState
        The state at each of ``times``.
    reports : tuple of ContactReport
        The contact under the inputs applied from each instant (the last: those of the
        instant before).
    wheel_torques, steer_torques, magnet_forces : ndarray, shape (k,)
        The bridge's torques applied from each instant [N m] and the plant magnet's pull [N].
    events : tuple of (float, str)
        Contact mode switches: (time since the plan's start [s], new mode).
    final : DynamicState
        The state at the end of the plan.

    """

    times: np.ndarray
    states: Tuple[DynamicState, ...]
    reports: Tuple[ContactReport, ...]
    wheel_torques: np.ndarray
    steer_torques: np.ndarray
    magnet_forces: np.ndarray
    events: Tuple[Tuple[float, str], ...]
    final: DynamicState


def _instants(plan: Plan, control_period: float) -> np.ndarray:
    end = plan.duration
    switches = [t for s in plan.segments for t in (s.start, s.end)]
    count = int(np.floor(end / control_period))
    ticks = list(np.arange(count + 1) * control_period)
    times = np.unique(np.clip(np.array(ticks + switches + [0.0, end]), 0.0, end))
    keep = [times[0]]
    for t in times[1:]:
        if t - keep[-1] > INSTANT_TOLERANCE:
            keep.append(t)
    keep[-1] = end
    return np.array(keep)


def _upcoming(plan: Plan, start: float, until: float) -> List[Tuple[float, float]]:
    return [(s.u1, s.u2) for s in plan.segments if s.start < until and s.end > start]


def run_with_bridge(surface: Surface, robot: RobotParameters, plan: Plan,
                    control_period: float = DEFAULT_CONTROL_PERIOD,
                    magnet_lookahead: float = DEFAULT_MAGNET_LOOKAHEAD,
                    plant: Optional[RobotParameters] = None,
                    lead: float = 0.0) -> BridgeRun:
    """
    Carry out ``plan`` with the bridge's torques and magnet setpoint on the dynamic model.

    Parameters
    ----------
    surface : Surface
        The surface M (the plan's).
    robot : RobotParameters
        The robot the bridge computes with (its ``disk_radius`` the plan's r).
    plan : Plan
        The maneuver; the robot starts at ``plan.start``, sticking.
    control_period : float
        Time between two outputs of the bridge [s], > 0.
    magnet_lookahead : float
        The magnet covers the commands due this far ahead [s], >= 0.
    plant : RobotParameters, optional
        The robot simulated; default ``robot``. Its magnet model turns the bridge's coil
        current into the pull force.
    lead : float
        The bridge computes for the state this far ahead [s], >= 0 (``actuate_ahead``'s
        ``lead``; half the control period makes the held torques right to second order).

    """
    period = check_number('control_period', control_period, 'a finite number > 0 s',
                          lambda v: v > 0.0)
    lookahead = check_number('magnet_lookahead', magnet_lookahead, 'a finite number >= 0 s',
                             lambda v: v >= 0.0)
    lead = check_number('lead', lead, 'a finite number >= 0 s', lambda v: v >= 0.0)
    plant = plant or robot
    model = DynamicModel(surface, plant)
    state = dynamic_state_from(plan.start)
    times = _instants(plan, period)
    states, reports, outputs, events = [state], [], [], []
    for t, t_next in zip(times[:-1], times[1:]):
        command = plan.input_at(t)
        out = actuate_ahead(robot, surface, kinematic_state(state), command,
                            _upcoming(plan, t, t + lookahead), lead)
        pull = plant.magnet.force(out.magnet_current) if plant is not robot \
            else out.magnet_force
        inputs = DynamicInputs(out.wheel_torque, out.steer_torque, pull)
        reports.append(model.report(state, inputs))
        outputs.append((out.wheel_torque, out.steer_torque, pull))
        state, switched = model.advance(state, inputs, t_next - t)
        events.extend((float(t + dt), mode) for dt, mode in switched)
        states.append(state)
    if outputs:
        reports.append(model.report(state, inputs))
        outputs.append(outputs[-1])
    else:
        out = actuate_ahead(robot, surface, kinematic_state(state), (0.0, 0.0))
        pull = plant.magnet.force(out.magnet_current)
        reports.append(model.report(state, DynamicInputs(0.0, 0.0, pull)))
        outputs.append((0.0, 0.0, pull))
    values = np.array(outputs)
    return BridgeRun(times, tuple(states), tuple(reports), values[:, 0], values[:, 1],
                     values[:, 2], tuple(events), state)
