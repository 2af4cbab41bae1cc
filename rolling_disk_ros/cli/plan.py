r"""
``rolling-disk plan X Y Z [--heading HX HY HZ | --yaw DEG] [--example NAME | --params-file F]``.

Plans the maneuver to a goal offline, without a ROS graph and without moving anything, with
the planner's own function (:func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`, or
with ``phase_time: auto``
:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`)
and the parameters of a config file (the ``/**`` section the nodes read), and prints the
phases, the duration, the path length and, for the robot parameters of that file (the command
bridge's defaults for the others), the peak torques, the peak magnet force and the smallest
margin on the limits (:func:`~rolling_disk_ros.core.feasibility.phase_time.plan_load`). The start
is ``--start`` or the file's ``initial_position`` / ``initial_heading``.

Examples::

    rolling-disk plan 5 10 0 --heading 1 0 0 --example flat
    rolling-disk plan 1.41421356 -1.41421356 0 --heading 1 1 0 --example sphere --json

The running planner answers the same question for the robot where it stands: its ``get_plan``
service (nav_msgs/srv/GetPlan, docs/planner.md) returns the path it would follow.

Exit codes: 0 planned (also when the robot could not carry it out: see ``min_margin`` and
``refused``); 2 bad arguments or a goal that cannot be planned, with one line on stderr.
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional

import numpy as np

from rolling_disk_ros.cli.arguments import add_goal_pose_arguments, finite_float, \
    positive_float
from rolling_disk_ros.cli.summary import phase_lines, surface_text
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import check_plan, DEFAULT_MAX_ACCELERATION, \
    DEFAULT_MAX_ROLL_RATE, DEFAULT_MAX_STEER_RATE, MotionLimits
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN, plan_load, \
    shortest_feasible_phase_time
from rolling_disk_ros.core.planning.maneuver import PATHS, plan_maneuver, SURFACE_TOLERANCE
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values
from rolling_disk_ros.core.surfaces import make_surface

#: Defaults of the planner node for what a config file may leave out.
DEFAULT_DISK_RADIUS = 0.2
DEFAULT_PHASE_TIME = 2.0


class UsageError(ValueError):
    """A missing or inconsistent combination of options."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the goal, the heading options, the config source, --start, --phase-time, --json."""
    add_goal_pose_arguments(parser)
    source = parser.add_mutually_exclusive_group()
    source.add_argument('--example', metavar='NAME',
                        help='parameters of config/<NAME>.yaml (flat, sphere, torus, ...)')
    source.add_argument('--params-file', metavar='FILE',
                        help='a ROS 2 parameter file (its /** section), as given to the nodes')
    parser.add_argument('--start', nargs=6, type=finite_float,
                        metavar=('X0', 'Y0', 'Z0', 'HX0', 'HY0', 'HZ0'),
                        help='start pose (default: initial_position and initial_heading of '
                             'the file)')
    parser.add_argument('--phase-time', metavar='S|auto',
                        help='phase time T [s], or auto: the shortest T the robot allows '
                             '(default: phase_time of the file, else 2.0)')
    parser.add_argument('--surface-tolerance', type=positive_float, default=SURFACE_TOLERANCE,
                        metavar='M', help='largest distance of start and goal from the surface '
                                          f'that is projected (default {SURFACE_TOLERANCE:g} m)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def _heading(args: argparse.Namespace) -> List[float]:
    if args.heading is not None:
        return list(args.heading)
    yaw = math.radians(args.yaw or 0.0)
    return [math.cos(yaw), math.sin(yaw), 0.0]


def read_source(args: argparse.Namespace) -> Dict[str, object]:
    """Read the parameters of ``--example NAME`` or ``--params-file F`` (none: empty)."""
    if args.example:
        return read_parameters(config_path(args.example))
    if args.params_file:
        return read_parameters(args.params_file)
    return {}


def plan_goal(values: Dict[str, object], start: Optional[List[float]], goal: List[float],
              phase_time: Optional[str], surface_tolerance: float) -> Dict[str, Any]:
    """Plan as the planner node would with these parameters; return a JSON-ready summary."""
    kind = str(values.get('surface.kind', 'plane'))
    surface = make_surface(kind, {k.split('.', 1)[1]: v for k, v in values.items()
                                  if k.startswith('surface.') and k != 'surface.kind'})
    radius = float(values.get('disk_radius', DEFAULT_DISK_RADIUS))
    if start is None:
        start = list(values.get('initial_position', [])) + \
            list(values.get('initial_heading', []))
        if len(start) != 6:
            raise UsageError('--start X0 Y0 Z0 HX0 HY0 HZ0 is required (or a file with '
                             'initial_position and initial_heading)')
    text = str(values.get('phase_time', DEFAULT_PHASE_TIME) if phase_time is None
               else phase_time)
    path = str(values.get('path', 'geodesic'))
    if path not in PATHS:
        raise UsageError(f'path {path!r} in the file: one of {", ".join(PATHS)}')
    robot = robot_from_values({k: v for k, v in values.items() if '.' not in k}, radius)
    x0, gamma0 = np.array(start[:3]), np.array(start[3:])
    xf, gammaf = np.array(goal[:3]), np.array(goal[3:])
    limits = MotionLimits(float(values.get('max_roll_rate', DEFAULT_MAX_ROLL_RATE)),
                          float(values.get('max_steer_rate', DEFAULT_MAX_STEER_RATE)),
                          float(values.get('max_acceleration', DEFAULT_MAX_ACCELERATION)))
    if text == 'auto':
        margin = float(values.get('phase_time_margin', DEFAULT_PLAN_MARGIN))
        seconds, plan, load = shortest_feasible_phase_time(
            robot, surface, x0, gamma0, xf, gammaf, margin, surface_tolerance=surface_tolerance,
            path=path, limits=limits)
    else:
        try:
            seconds = float(text)
        except ValueError:
            raise UsageError(f'--phase-time {text!r}: a number of seconds or auto') from None
        if not (math.isfinite(seconds) and seconds > 0.0):
            raise UsageError(f'--phase-time {text!r}: a number of seconds > 0 or auto')
        plan = plan_maneuver(surface, radius, x0, gamma0, xf, gammaf, seconds,
                             surface_tolerance, path)
        load = plan_load(robot, surface, plan)
    try:
        check_plan(plan.segments, limits)
        refused = None
    except PlanningError as error:
        refused = str(error)
    return {
        'surface': surface.describe(), 'disk_radius': radius, 'phase_time': seconds,
        'path_method': plan.path.method,
        'start_position': plan.start.position.tolist(),
        'start_heading': plan.start.heading.tolist(),
        'goal_position': plan.goal_position.tolist(), 'goal_heading': plan.goal_heading.tolist(),
        'duration': plan.duration, 'path_length': plan.path.length,
        'phases': [{'kind': p.kind, 'start': p.start, 'duration': p.duration,
                    'angle': p.angle, 'peak_rate': p.peak_rate} for p in plan.phases],
        'mass': robot.mass, 'peak_wheel_torque': load.peak_wheel_torque,
        'peak_steer_torque': load.peak_steer_torque,
        'peak_magnet_force': load.peak_magnet_force, 'max_wheel_torque': robot.max_wheel_torque,
        'max_steer_torque': robot.max_steer_torque, 'max_magnet_force': robot.max_magnet_force,
        'min_margin': load.min_margin, 'min_margin_time': load.min_margin_time,
        'min_margin_position': list(load.min_margin_position),
        'refused': refused,
    }


def _summary(result: Dict[str, Any]) -> str:
    lines = [f"{surface_text(result['surface'])}, disk radius {result['disk_radius']:g} m, "
             f"T = {result['phase_time']:.6g} s, path {result['path_method']}"]
    lines += phase_lines(result['phases'])
    margin = result['min_margin']
    where = ', '.join(f'{c:.4g}' for c in result['min_margin_position'])
    lines += [
        f"duration {result['duration']:.6g} s, path length {result['path_length']:.6f} m",
        f"robot {result['mass']:g} kg: peak torques {result['peak_wheel_torque']:.4g} / "
        f"{result['peak_steer_torque']:.4g} N m (limits {result['max_wheel_torque']:g} / "
        f"{result['max_steer_torque']:g}), peak magnet force "
        f"{result['peak_magnet_force']:.4g} N (limit {result['max_magnet_force']:g})",
        f"smallest margin {margin:.3g} at t = {result['min_margin_time']:.3f} s ({where})"
        + ('' if margin >= 0.0 else ': INFEASIBLE for this robot')]
    if result['refused']:
        lines.append(f"the planner would refuse it: {result['refused']}")
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``plan``; exit 2 with one line on stderr for any invalid input."""
    try:
        values = read_source(args)
        result = plan_goal(values, args.start, [args.x, args.y, args.z] + _heading(args),
                           args.phase_time, args.surface_tolerance)
    except (InvalidParameterError, PlanningError, UsageError, OSError) as error:
        print(f'rolling-disk plan: error: {error}', file=sys.stderr)
        return 2
    print(json.dumps(result) if args.json else _summary(result))
    return 0
