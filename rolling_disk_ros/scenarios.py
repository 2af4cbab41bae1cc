"""
Closed-loop robustness scenarios: the robot is not what the command bridge believes.

Each :class:`Scenario` is a config file plus what differs in the simulated world: ``plant.*``
overrides of the dynamic simulator (the robot as it really is), a sideways push in the middle
of the rolling phase (the simulator's ``disturbance`` topic) and odometry noise. The graph
tests, the demo and ``bench/bench_closed_loop.py`` take them from here, so they run the same
worlds. :func:`offline_run` carries one out without ROS with the live graph's timing
(:mod:`rolling_disk_ros.core.offline.graph_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from typing import Dict, List, Optional, Tuple

import numpy as np

from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.offline.closed_loop import Push
from rolling_disk_ros.core.offline.graph_loop import GraphRun, GraphTiming, run_graph
from rolling_disk_ros.core.planning.maneuver import Plan, plan_maneuver
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface

CONFIG_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          'config')
#: The bridge's output rate (and the simulator's lockstep and odometry rate) [Hz].
BRIDGE_RATE = 100.0
#: The bridge's command_lead: half its period, so the held torques are right to second order.
BRIDGE_LEAD = 0.5 / BRIDGE_RATE
#: The planner's control_settle_time [s]: the heading loop needs about 3 s to settle at rest.
CONTROL_SETTLE_TIME = 4.0
#: The planner's settle_time [s]: longer than the bridge's cmd_timeout (0.5 s), so that after
#: the loop's last command the bridge's watchdog releases the wheel and the friction stops it
#: before the planner checks for rest (a command of zero acceleration holds the rates).
SETTLE_TIME = 1.0
#: The planner's max_corrections. The heavier robot needed 1, 1, 3, 4 and 3 in five live runs
#: when every correction was the paper's three phases (its heading rings at rest after each
#: 90 degree turn, so an attempt ended within 0.1 degree by chance); rolling back when that
#: turns less and turning in place when only the heading is out (docs/tracking.md) it needs
#: 2, 1, 2, 2, 2 (tolerances 1 mm, 0.1 degree) and 2, 2, 2, 1, 2, 2, 2 (its own 0.5 mm,
#: 0.05 degree): one correction for the roll's cross-track error, one turn in place ending
#: within 0.0001 degree.
MAX_CORRECTIONS = 4
#: The noise scenario's max_corrections. Offline (the graph loop with the same noise, seeds 1
#: to 3) it needs none and ends 0.17 to 0.39 mm and 0.006 to 0.026 degree off; live at half real
#: time 1, 2, 6, 3, 1, 0, 0 (load average 5 to 7 on 2 cores), at real time 1, 3, 1, 1 at 5, but
#: 3, 7 and more than 10 at 7 to 11 (main's corrections too: 7 and more than 10), each attempt
#: then ending 1 to 4 mm and up to 1.2 degrees off: the planner's timing under load, not the
#: corrections (docs/tracking.md).
NOISY_MAX_CORRECTIONS = 10
#: The command bridge for a robot model known only roughly (the wall scenarios of a wrong
#: model): it compensates 95 % of the resistances, so its law stays dissipative with a contact
#: force down to 95 % of the believed one (a magnet 5 % weaker), and it has integral action on
#: the wheel, so it holds and drives a robot heavier than believed (docs/command_bridge.md).
ROBUST_BRIDGE = {'friction_compensation': 0.95, 'wheel_integral_gain': 0.5}


@dataclass(frozen=True)
class Scenario:
    """
    One world for the closed loop.

    Attributes
    ----------
    name : str
        Its key in :data:`SCENARIOS`.
    config : str
        The config file's stem (config/<config>.yaml): surface, robot, start and goal.
    description : str
        What is wrong with the robot's model, for logs and figures.
    plant : dict
        ``plant.<name>`` overrides of the dynamic simulator (the robot as it really is).
    push : float
        Force [N] for ``push_duration`` seconds centred on the middle of the rolling phase;
        0: none.
    push_along : str
        Its direction: ``'sideways'`` (to the left of the rolling direction) or ``'back'``
        (against it).
    push_duration : float
        How long the push lasts [s].
    noise : (float, float)
        Standard deviations of the odometry's position [m] and heading [rad] noise.
    bridge : dict
        Command bridge parameters of this world (the robot model it believes in and how its
        torque law copes with being wrong about it).
    planner : dict
        Planner parameters of this world (goal tolerances half the bound on the final error,
        the rest a margin: for the noise of the mean pose, the creep at rest).

    """

    name: str
    config: str
    description: str
    plant: Dict[str, object] = field(default_factory=dict)
    push: float = 0.0
    push_along: str = 'sideways'
    push_duration: float = 1.0
    noise: Tuple[float, float] = (0.0, 0.0)
    bridge: Dict[str, object] = field(default_factory=dict)
    planner: Dict[str, object] = field(default_factory=dict)

    def config_path(self) -> str:
        """Return the path of the scenario's config file."""
        return os.path.join(CONFIG_DIR, f'{self.config}.yaml')

    def simulator_parameters(self) -> Dict[str, object]:
        """Return the simulator's parameters of this world: ``plant.*`` and the noise."""
        values: Dict[str, object] = {f'plant.{k}': v for k, v in self.plant.items()}
        if self.noise != (0.0, 0.0):
            values.update({'odom_position_noise': self.noise[0],
                           'odom_heading_noise': self.noise[1]})
        return values

    def node_parameters(self) -> Dict[str, Dict[str, object]]:
        """
        Return the parameters of this world and its timing by node (control mode aside).

        Keys ``simulator`` (dynamic model in lockstep with the bridge, ``plant.*``, noise),
        ``command_bridge`` (its rate, command_lead and :attr:`bridge`) and ``planner``
        (settling, corrections
        and :attr:`planner`). Sim time, the real-time factor and timeouts are the caller's.
        """
        return {
            'simulator': {'model': 'dynamic', 'publish_rate': BRIDGE_RATE,
                          'lockstep_period': 1.0 / BRIDGE_RATE, **self.simulator_parameters()},
            'command_bridge': {'publish_rate': BRIDGE_RATE, 'command_lead': BRIDGE_LEAD,
                               **self.bridge},
            'planner': {'max_corrections': MAX_CORRECTIONS,
                        'control_settle_time': CONTROL_SETTLE_TIME, 'settle_time': SETTLE_TIME,
                        **self.planner},
        }

    def node_arguments(self, node: str) -> List[str]:
        """Return :meth:`node_parameters` of ``node`` as ``-p name:=value`` pairs (flattened)."""
        return [a for k, v in self.node_parameters()[node].items()
                for a in ('-p', f'{k}:={v!r}')]


SCENARIOS = {s.name: s for s in (
    Scenario('nominal', 'closed_loop_flat', 'the robot the bridge believes in'),
    # The heavier robot's goal tolerances are half the acceptance (1 mm, 0.1 degree), so that a
    # correction ending near the bound is followed by another (a turn in place ends within
    # 0.0001 degree, docs/tracking.md) instead of passing by a hair.
    Scenario('heavier', 'closed_loop_flat', 'the robot weighs 2.5 kg, the bridge believes 2.0 kg',
             plant={'mass': 2.5},
             planner={'goal_position_tolerance': 0.5e-3,
                      'goal_heading_tolerance': math.radians(0.05)}),
    Scenario('push', 'closed_loop_flat', 'a 3 N sideways push for 1 s in the middle of the roll',
             push=3.0),
    Scenario('push_back', 'closed_loop_flat',
             'a 3 N push against the rolling direction for 1 s in the middle of the roll',
             push=3.0, push_along='back'),
    Scenario('noise', 'closed_loop_flat', 'odometry noise of 1 mm and 0.1 degree',
             noise=(1e-3, math.radians(0.1)),
             planner={'max_corrections': NOISY_MAX_CORRECTIONS,
                      'goal_position_tolerance': 1.5e-3,
                      'goal_heading_tolerance': math.radians(0.15)}),
    # On the wall the bridge holds at rest with SF m |g| / mu = 49 N, which carries exactly
    # 2.5 kg at mu = 0.5 (static friction at its limit), so the wall's heavier robot weighs
    # 2.4 kg.
    Scenario('wall_heavier', 'wall', 'on the wall, the robot weighs 2.4 kg, the bridge believes '
             '2.0 kg', plant={'mass': 2.4}, bridge=ROBUST_BRIDGE),
    Scenario('wall_push_back', 'wall',
             'on the wall, a 3 N push against the climb for 1 s in the middle of the roll',
             push=3.0, push_along='back'),
    Scenario('wall_slip', 'wall',
             'on the wall, kinetic friction 20 % below static and a magnet giving 97 % of the '
             'pull the bridge counts on: on the default law the robot slips briefly',
             plant={'kinetic_friction_coefficient': 0.4, 'magnet_gain': 0.97 * 20.0,
                    'magnet_saturation_force': 0.97 * 100.0}, bridge=ROBUST_BRIDGE),
)}


@dataclass(frozen=True, eq=False)
class World:
    """A scenario's surface, robots and plan, read from its config file."""

    surface: Surface
    believed: RobotParameters
    actual: RobotParameters
    plan: Plan
    goal_position: np.ndarray
    goal_heading: np.ndarray


def world(scenario: Scenario) -> World:
    """Read the scenario's config; return its surface, both robots and the plan."""
    p = read_parameters(scenario.config_path())
    radius = float(p['disk_radius'])
    believed = {**p, **scenario.bridge}
    surface = surface_from_parameters(p)
    goal, heading = (np.asarray(p[f'example.goal_{k}'], dtype=float)
                     for k in ('position', 'heading'))
    plan = plan_maneuver(surface, radius, p['initial_position'], p['initial_heading'], goal,
                         heading, float(p['phase_time']))
    return World(surface, robot_from_values(believed, radius),
                 robot_from_values({**believed, **scenario.plant}, radius), plan, goal, heading)


def push_window(scenario: Scenario, w: World) -> Optional[Push]:
    """
    Return the scenario's push on ``w.plan`` (times since the plan's start), or None.

    The rolling direction gamma is taken along the chord from the start to the goal in the
    start's tangent plane (the rolling direction on a plane); sideways is sigma = n x gamma,
    back is -gamma.
    """
    if scenario.push == 0.0:
        return None
    roll = next(p for p in w.plan.phases if p.kind == 'roll')
    start = roll.start + roll.duration / 2.0 - scenario.push_duration / 2.0
    return Push(start, scenario.push_duration,
                tuple(float(c) for c in scenario.push * push_direction(w, scenario.push_along)))


def push_events(push: Push, plan_start_ns: int) -> Tuple[Tuple[int, Tuple[float, ...]], ...]:
    """
    Return the push as the forces to publish on ``disturbance`` and from when.

    Returns
    -------
    tuple of (int, tuple of float)
        (time [ns], force [N] in the odom frame, shape (3,)): the push's force at its start,
        zero at its end (``plan_start_ns`` + the push's times since the plan's start).

    """
    begin_ns = plan_start_ns + round(push.start * NS_PER_S)
    return ((begin_ns, tuple(push.force)),
            (begin_ns + round(push.duration * NS_PER_S), (0.0, 0.0, 0.0)))


def push_direction(w: World, along: str) -> np.ndarray:
    """Return the unit direction of a push, shape (3,), in the odom frame."""
    x0 = w.plan.start.position
    n = w.surface.normal(x0)
    chord = w.goal_position - x0
    chord = chord - (chord @ n) * n
    gamma = chord / np.linalg.norm(chord)
    return -gamma if along == 'back' else np.cross(n, gamma)


def offline_run(scenario: Scenario, open_loop: bool, timing: Optional[GraphTiming] = None,
                settle: float = CONTROL_SETTLE_TIME) -> Tuple[World, GraphRun]:
    """Carry the scenario's plan out with the live graph's timing, without ROS."""
    w = world(scenario)
    timing = timing or GraphTiming(
        bridge_period=1.0 / BRIDGE_RATE, bridge_lead=BRIDGE_LEAD,
        wheel_integral_gain=float(scenario.bridge.get('wheel_integral_gain', 0.0)))
    push = push_window(scenario, w)
    run = run_graph(w.surface, w.believed, w.plan, w.plan.duration + settle, timing, w.actual,
                    () if push is None else (push,), open_loop)
    return w, run
