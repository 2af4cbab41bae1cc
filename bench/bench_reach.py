"""
Maneuvers per second of ``rolling-disk reach``: the arrays against the scalar search.

For the flat and the sphere configs (closed-form geodesics), the goals of a 32 x 32 grid
(1024 maneuvers) go through
:func:`~rolling_disk_ros.core.feasibility.maneuver_layout.plan_maneuvers` and
:func:`~rolling_disk_ros.core.feasibility.reachability.reach` (the arrays), and a random sample
of the same goals through
:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time` one by one (the
scalar search the planner node runs: the baseline), interleaved, ``--repeats`` times; the medians
are printed as CPU time and maneuvers per second, with the wall time of the 1024 maneuvers (the
target: under 1 s). ``--numerical`` adds the torus config on a small grid (numerical
geodesics, goal by goal) against the scalar search on the same goals.

Run: ``python bench/bench_reach.py [--repeats N] [--numerical]``.
"""

import argparse
import statistics
import time

import numpy as np

from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.feasibility.goal_grid import goal_grid
from rolling_disk_ros.core.feasibility.maneuver_layout import plan_maneuvers
from rolling_disk_ros.core.feasibility.phase_time import shortest_feasible_phase_time
from rolling_disk_ros.core.feasibility.reachability import reach
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values

#: Goals per side of the grid of the closed-form configs (32 x 32 = 1024 maneuvers).
GRID = 32
#: Goals of that grid also searched one by one (the scalar search takes about 40 ms each).
SCALAR_SAMPLES = 20
#: Grid of the numerical config (``--numerical``).
NUMERICAL_GRID = 4


def setup(name):
    """Return surface, robot, start position, start heading and grid extent of a config."""
    values = read_parameters(config_path(name))
    surface = surface_from_parameters(values)
    robot = robot_from_values({k: v for k, v in values.items() if '.' not in k},
                              float(values['disk_radius']))
    x0 = np.array(values['initial_position'], dtype=float)
    gamma0 = np.array(values['initial_heading'], dtype=float)
    extent = 1.5 * float(np.linalg.norm(np.array(values['example.goal_position']) - x0))
    return surface, robot, x0, gamma0, extent


def arrays(surface, robot, x0, gamma0, goals):
    """Run the arrays on all goals; return (CPU s, wall s, reachable count)."""
    cpu, wall = time.process_time(), time.perf_counter()
    result = reach(robot, surface, plan_maneuvers(surface, x0, gamma0, goals))
    return (time.process_time() - cpu, time.perf_counter() - wall,
            int(result.reachable.sum()))


def scalar(surface, robot, x0, gamma0, goals, headings):
    """Run the scalar search goal by goal; return CPU s."""
    cpu = time.process_time()
    for goal, heading in zip(goals, headings):
        try:
            shortest_feasible_phase_time(robot, surface, x0, gamma0, goal, heading)
        except PlanningError:
            pass
    return time.process_time() - cpu


def compare(name, size, samples, repeats):
    """Print the figures of one config."""
    surface, robot, x0, gamma0, extent = setup(name)
    goals = goal_grid(surface, x0, gamma0, size, extent).points.reshape(-1, 3)
    maneuvers = plan_maneuvers(surface, x0, gamma0, goals)
    ok = np.flatnonzero([not r for r in maneuvers.reasons])
    pick = np.random.default_rng(0).choice(ok, min(samples, len(ok)), replace=False)
    vector_cpu, vector_wall, scalar_cpu = [], [], []
    for _ in range(repeats):
        cpu, wall, reachable = arrays(surface, robot, x0, gamma0, goals)
        vector_cpu.append(cpu)
        vector_wall.append(wall)
        scalar_cpu.append(scalar(surface, robot, x0, gamma0, maneuvers.goal_positions[pick],
                                 maneuvers.goal_headings[pick]))
    cpu, wall, once = (statistics.median(v) for v in (vector_cpu, vector_wall, scalar_cpu))
    vector_rate, scalar_rate = len(goals) / cpu, len(pick) / once
    print(f'{name:9s} arrays: {len(goals)} maneuvers in {cpu:.3f} s CPU ({wall:.3f} s wall), '
          f'{vector_rate:,.0f} maneuvers/s, {reachable} reachable | scalar search: '
          f'{len(pick)} in {once:.3f} s CPU, {scalar_rate:,.1f} maneuvers/s | '
          f'{vector_rate / scalar_rate:,.0f} x')


def main():
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeats', type=int, default=3, help='interleaved runs (median)')
    parser.add_argument('--numerical', action='store_true',
                        help='also the torus config on a small grid (slow)')
    args = parser.parse_args()
    print(f'medians of {args.repeats} interleaved runs; CPU seconds of this process')
    for name in ('flat', 'sphere'):
        compare(name, GRID, SCALAR_SAMPLES, args.repeats)
    if args.numerical:
        compare('torus', NUMERICAL_GRID, NUMERICAL_GRID ** 2, 1)


if __name__ == '__main__':
    main()
