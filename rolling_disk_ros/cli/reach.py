r"""
``rolling-disk reach --example NAME [--grid N] [--out DIR] [--json]``: a reachability map.

For the robot and the surface of a config file and a grid of N x N goal points over the surface
(:func:`~rolling_disk_ros.core.feasibility.goal_grid.goal_grid`), finds the shortest phase time T
that ``phase_time: auto`` would choose for the maneuver from the file's start pose to each goal
(arriving along the geodesic, or with ``--heading``), or why there is none, and the smallest
adhesion margin of that maneuver (:mod:`rolling_disk_ros.core.feasibility.reachability`), offline,
without ROS running. Writes into DIR (default ``reach_<NAME>``):

- ``reach.png``: phase time and adhesion margin as colour maps on the surface, unreachable goals
  marked (:mod:`rolling_disk_ros.bags.reach_figure`);
- ``reach.csv``: one row per goal.

and prints a summary, or with ``--json`` one JSON object (the summary, the files and every goal).
On surfaces without closed-form geodesics each goal's geodesic is solved numerically (0.1 s or
more each); a progress bar on stderr shows it when stderr is a terminal, or with ``--progress``.

Examples::

    rolling-disk reach --example sphere
    rolling-disk reach --example tank --grid 24 --out tank_map --json
    rolling-disk reach --example wall --heading 0 0 1

Exit codes: 0 mapped (also when no goal is reachable); 2 bad arguments or a start pose that
cannot be planned from, with one line on stderr.
"""

import argparse
import csv
import json
import math
from pathlib import Path
import re
import sys
import time
from typing import Any, Dict, List

import numpy as np

from rolling_disk_ros.cli.arguments import finite_float, positive_float
from rolling_disk_ros.cli.plan import DEFAULT_DISK_RADIUS, read_source, UsageError
from rolling_disk_ros.cli.progress import progress_bar
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import DEFAULT_COMMAND_HORIZON, DEFAULT_MAX_ACCELERATION, \
    DEFAULT_MAX_ROLL_RATE, DEFAULT_MAX_STEER_RATE, MotionLimits
from rolling_disk_ros.core.feasibility.goal_grid import goal_grid, GRID_SIZE_RANGE
from rolling_disk_ros.core.feasibility.maneuver_layout import plan_maneuvers
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN
from rolling_disk_ros.core.feasibility.reachability import reach
from rolling_disk_ros.core.planning.maneuver import SURFACE_TOLERANCE
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values

#: Default goal points per side of the grid (32 x 32 = 1024 maneuvers).
DEFAULT_GRID = 32
#: Default extent of the grid on unbounded surfaces, in distances from the start to the file's
#: example goal ...
EXTENT_PER_EXAMPLE_DISTANCE = 1.5
#: ... or this [m] without an example goal.
DEFAULT_EXTENT = 2.0
#: Range of --jobs (processes for the numerical geodesics).
JOBS_RANGE = (1, 64)
#: A number in a reason (blanked when alike reasons are counted).
NUMBER = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?')
#: Columns of reach.csv.
CSV_COLUMNS = ('row', 'col', 'x', 'y', 'z', 'heading_x', 'heading_y', 'heading_z', 'reachable',
               'phase_time', 'duration', 'phases', 'path_length', 'min_margin',
               'adhesion_margin', 'hold_margin', 'peak_magnet_force', 'limit', 'reason')


def _grid_size(text: str) -> int:
    low, high = GRID_SIZE_RANGE
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f'{value}: the grid size must be in [{low}, {high}]')
    return value


def _jobs(text: str) -> int:
    low, high = JOBS_RANGE
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f'{value}: --jobs must be in [{low}, {high}]')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the config source, the grid, the goal heading, --start, --out, --json, --progress."""
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--example', metavar='NAME',
                        help='parameters of config/<NAME>.yaml (flat, sphere, tank, ...)')
    source.add_argument('--params-file', metavar='FILE',
                        help='a ROS 2 parameter file (its /** section), as given to the nodes')
    parser.add_argument('--grid', type=_grid_size, default=DEFAULT_GRID, metavar='N',
                        help=f'N x N goal points (default {DEFAULT_GRID})')
    parser.add_argument('--extent', type=positive_float, metavar='M',
                        help='half size of the grid on unbounded surfaces [m] (default: '
                             f'{EXTENT_PER_EXAMPLE_DISTANCE:g} x the distance to the example '
                             f'goal, else {DEFAULT_EXTENT:g} m); closed surfaces are covered '
                             'whole')
    parser.add_argument('--heading', nargs=3, type=finite_float, metavar=('HX', 'HY', 'HZ'),
                        help='one goal heading for every goal, projected onto its tangent plane '
                             '(default: arrive along the geodesic)')
    parser.add_argument('--start', nargs=6, type=finite_float,
                        metavar=('X0', 'Y0', 'Z0', 'HX0', 'HY0', 'HZ0'),
                        help='start pose (default: initial_position and initial_heading of '
                             'the file)')
    parser.add_argument('--out', metavar='DIR',
                        help='directory for reach.png and reach.csv (default reach_<NAME>)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--jobs', type=_jobs, default=1, metavar='J',
                        help='processes finding the geodesics of surfaces without closed-form '
                             'ones (torus, ellipsoid, hyperboloid, implicit; default 1)')
    parser.add_argument('--progress', action='store_true',
                        help='progress bar on stderr even when it is not a terminal')


def _number(value: float) -> Any:
    return float(value) if math.isfinite(value) else None


def reach_map(values: Dict[str, object], args: argparse.Namespace) -> Dict[str, Any]:
    """Map the reachable goals as the planner with ``phase_time: auto`` would plan them."""
    from rolling_disk_ros.bags.surface_json import surface_from_parameters
    surface = surface_from_parameters(values)
    if str(values.get('path', 'geodesic')) != 'geodesic':
        raise UsageError(f"path {values['path']!r} in the file: reach maps the geodesic path")
    radius = float(values.get('disk_radius', DEFAULT_DISK_RADIUS))
    robot = robot_from_values({k: v for k, v in values.items() if '.' not in k}, radius)
    start = args.start or (list(values.get('initial_position', []))
                           + list(values.get('initial_heading', [])))
    if len(start) != 6:
        raise UsageError('--start X0 Y0 Z0 HX0 HY0 HZ0 is required (or a file with '
                         'initial_position and initial_heading)')
    x0 = np.array(start[:3], dtype=float)
    extent = args.extent
    if extent is None:
        goal = values.get('example.goal_position')
        distance = float(np.linalg.norm(np.array(goal, dtype=float) - x0)) if goal else 0.0
        extent = EXTENT_PER_EXAMPLE_DISTANCE * distance if distance > 0.0 else DEFAULT_EXTENT
    margin = float(values.get('phase_time_margin', DEFAULT_PLAN_MARGIN))
    limits = MotionLimits(float(values.get('max_roll_rate', DEFAULT_MAX_ROLL_RATE)),
                          float(values.get('max_steer_rate', DEFAULT_MAX_STEER_RATE)),
                          float(values.get('max_acceleration', DEFAULT_MAX_ACCELERATION)))
    horizon = float(values.get('command_horizon', DEFAULT_COMMAND_HORIZON))
    grid = goal_grid(surface, x0, start[3:], args.grid, extent)
    show = args.progress or sys.stderr.isatty()
    began = time.perf_counter()
    maneuvers = plan_maneuvers(surface, x0, start[3:], grid.points.reshape(-1, 3),
                               args.heading, SURFACE_TOLERANCE,
                               progress_bar('reach: geodesics') if show else None, args.jobs)
    planned = time.perf_counter()
    result = reach(robot, surface, maneuvers, margin, limits=limits, command_horizon=horizon)
    searched = time.perf_counter()
    return {'surface': surface, 'robot': robot, 'grid': grid, 'maneuvers': maneuvers,
            'reach': result, 'extent': extent, 'margin': margin,
            'plan_seconds': planned - began, 'search_seconds': searched - planned}


def _rows(mapped: Dict[str, Any]) -> List[Dict[str, Any]]:
    grid, maneuvers, result = mapped['grid'], mapped['maneuvers'], mapped['reach']
    cols = grid.points.shape[1]
    rows = []
    for i, reason in enumerate(result.reasons):
        position = maneuvers.goal_positions[i]
        if not np.all(np.isfinite(position)):
            position = grid.points.reshape(-1, 3)[i]
        heading = maneuvers.goal_headings[i]
        rows.append({
            'row': i // cols, 'col': i % cols,
            'x': _number(position[0]), 'y': _number(position[1]), 'z': _number(position[2]),
            'heading_x': _number(heading[0]), 'heading_y': _number(heading[1]),
            'heading_z': _number(heading[2]), 'reachable': not reason,
            'phase_time': _number(result.phase_time[i]), 'duration': _number(result.duration[i]),
            'phases': int(result.phases[i]), 'path_length': _number(maneuvers.lengths[i]),
            'min_margin': _number(result.min_margin[i]),
            'adhesion_margin': _number(result.adhesion_margin[i]),
            'hold_margin': _number(result.hold_margin[i]),
            'peak_magnet_force': _number(result.peak_magnet_force[i]),
            'limit': result.limit[i], 'reason': reason})
    return rows


def _summary(mapped: Dict[str, Any], name: str) -> Dict[str, Any]:
    result = mapped['reach']
    ok = result.reachable
    reasons: Dict[str, int] = {}
    for reason in result.reasons:
        if reason:
            # The reason with its numbers blanked, so that alike reasons are counted together.
            key = NUMBER.sub('#', reason)
            reasons[key] = reasons.get(key, 0) + 1

    def extreme(values: np.ndarray, pick) -> Any:
        finite = values[ok & np.isfinite(values) & (result.phases > 0)]
        return float(pick(finite)) if finite.size else None

    return {
        'name': name, 'surface': mapped['surface'].describe(), 'mass': mapped['robot'].mass,
        'disk_radius': mapped['robot'].disk_radius, 'margin': mapped['margin'],
        'start_position': mapped['maneuvers'].start_position.tolist(),
        'start_heading': mapped['maneuvers'].start_heading.tolist(),
        'grid': list(mapped['grid'].points.shape[:2]), 'extent': mapped['extent'],
        'goals': int(ok.size), 'reachable': int(ok.sum()),
        # Over the goals with something to do (not the start pose itself).
        'phase_time_min': extreme(result.phase_time, np.min),
        'phase_time_max': extreme(result.phase_time, np.max),
        'duration_max': extreme(result.duration, np.max),
        'adhesion_margin_min': extreme(result.adhesion_margin, np.min),
        'hold_margin_min': extreme(result.hold_margin, np.min),
        'unreachable_reasons': reasons,
        'plan_seconds': mapped['plan_seconds'], 'search_seconds': mapped['search_seconds'],
    }


def _text(summary: Dict[str, Any]) -> str:
    surface = summary['surface']
    described = ', '.join(f'{k}={v}' for k, v in surface.items() if k != 'kind')
    rows, cols = summary['grid']

    def fmt(value: Any, unit: str) -> str:
        return 'n/a' if value is None else f'{value:.4g}{unit}'

    lines = [f"{surface['kind']} ({described}), robot {summary['mass']:g} kg, disk radius "
             f"{summary['disk_radius']:g} m, margin {summary['margin']:g}",
             f"{summary['reachable']} of {summary['goals']} goals ({rows} x {cols}) reachable; "
             f"phase time {fmt(summary['phase_time_min'], ' s')} to "
             f"{fmt(summary['phase_time_max'], ' s')}, longest maneuver "
             f"{fmt(summary['duration_max'], ' s')}",
             f"smallest adhesion margin {fmt(summary['adhesion_margin_min'], '')} (at rest along "
             f"the way {fmt(summary['hold_margin_min'], '')})"]
    lines += [f'  unreachable ({count}): {reason}'
              for reason, count in sorted(summary['unreachable_reasons'].items(),
                                          key=lambda item: -item[1])]
    lines.append(f"planned in {summary['plan_seconds']:.3g} s, phase times searched in "
                 f"{summary['search_seconds']:.3g} s; wrote {', '.join(summary['files'])}")
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``reach``; exit 2 with one line on stderr for any invalid input."""
    name = args.example or Path(args.params_file).stem
    try:
        mapped = reach_map(read_source(args), args)
    except (InvalidParameterError, PlanningError, UsageError, OSError) as error:
        print(f'rolling-disk reach: error: {error}', file=sys.stderr)
        return 2
    from rolling_disk_ros.bags.reach_figure import plot_reach
    out = Path(args.out or f'reach_{name}')
    out.mkdir(parents=True, exist_ok=True)
    rows = _rows(mapped)
    table = out / 'reach.csv'
    with open(table, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows({k: ('' if v is None else v) for k, v in row.items()} for row in rows)
    summary = _summary(mapped, name)
    surface = summary['surface']
    title = f"{name}: {surface['kind']}, {summary['mass']:g} kg robot"
    figure = plot_reach(mapped['grid'], mapped['reach'], mapped['maneuvers'].start_position,
                        mapped['margin'], title, out / 'reach.png')
    summary['files'] = [str(figure), str(table)]
    if args.json:
        print(json.dumps({**summary, 'results': rows}))
    else:
        print(_text(summary))
    return 0
