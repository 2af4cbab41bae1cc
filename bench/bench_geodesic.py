"""
Planning a geodesic maneuver on every surface: time to plan and final error.

For each example config (config/<kind>.yaml of the issue-6 surfaces, plus a few harder cases:
a thin and a fat torus, a flat ellipsoid, a narrow-waisted hyperboloid, a quartic implicit
surface) it times ``plan_maneuver`` (the shortest geodesic: closed form on cylinder and cone,
the numerical solver otherwise), then integrates the plan with the projected integrator and
prints the path length, the solver's method, the final position and heading errors and the
largest invariant residual, then the median and largest plan time of the numerical solver
beside the closed forms' (the floor). Times are CPU seconds of this process (the wall time is
printed too; on a shared machine it also counts the other processes). Acceptance: errors
below 1e-6 m / 1e-6 rad, residual below 1e-9; plans in a median of 50 ms, none over 0.3 s.

Run: ``python bench/bench_geodesic.py`` (add ``--repeats N`` to average N plans, and
``--path plane_section`` for the paper's path, steered while rolling).
"""

import argparse
import time

import numpy as np

from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.errors import PlanningError
# Imported here so that the first plan does not count the import of scipy.integrate.
import rolling_disk_ros.core.geodesic  # noqa: F401, I100
from rolling_disk_ros.core.integrator import simulate
from rolling_disk_ros.core.planner import PATHS, plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

CONFIGS = ('cylinder', 'cone', 'torus', 'ellipsoid', 'hyperboloid', 'implicit')
#: (label, kind, parameters, start, start heading, goal, goal heading); goals are projected.
HARD_CASES = (
    ('thin torus, half way round', 'torus', {'major_radius': 2.0, 'minor_radius': 0.2},
     (2.2, 0.0, 0.0), (0.0, 1.0, 0.0), (-2.2, 0.05, 0.0), (0.0, 0.0, 1.0)),
    ('fat torus, outer to inner side', 'torus', {'major_radius': 1.0, 'minor_radius': 0.9},
     (1.9, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.3, 0.2, 0.5), (1.0, 0.0, 0.0)),
    ('flat ellipsoid, across the rim', 'ellipsoid', {'semi_axes': (5.0, 1.0, 0.3)},
     (0.0, 0.0, 0.3), (1.0, 0.0, 0.0), (-1.0, 0.5, -0.25), (0.0, 1.0, 0.0)),
    ('narrow hyperboloid, round the waist', 'hyperboloid', {'semi_axes': (1.0, 2.0, 0.5)},
     (-1.1, 0.6, -0.27), (0.0, 0.0, 1.0), (0.94, 0.74, 0.05), (0.0, 0.0, 1.0)),
    ('implicit quartic x^4+y^4+z^4=1', 'implicit', {'phi': 'x**4 + y**4 + z**4 - 1'},
     (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.7, 0.6, 0.7), (0.0, 0.0, 1.0)),
)


def cases():
    """Yield (label, surface, radius, phase time, start, heading, goal, goal heading)."""
    for name in CONFIGS:
        values = read_parameters(config_path(name))
        params = {key[len('surface.'):]: value for key, value in values.items()
                  if key.startswith('surface.') and key != 'surface.kind'}
        yield (f'config/{name}.yaml', make_surface(values['surface.kind'], params),
               values['disk_radius'], values['phase_time'], values['initial_position'],
               values['initial_heading'], values['example.goal_position'],
               values['example.goal_heading'])
    for label, kind, params, start, heading, goal, goal_heading in HARD_CASES:
        surface = make_surface(kind, params)
        yield (label, surface, 0.2, 2.0, surface.project(np.array(start)), heading,
               surface.project(np.array(goal)), goal_heading)


def main() -> None:
    """Print one line per case, then the median and largest numerical plan time."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeats', type=int, default=1, help='plans per case (mean time)')
    parser.add_argument('--path', choices=PATHS, default='geodesic', help='rolling path')
    args = parser.parse_args()
    print(f'{"case":38s} {"cpu [s]":>8s} {"wall [s]":>8s} {"length [m]":>11s} '
          f'{"pos err [m]":>12s} {"head err":>9s} {"residual":>9s}  method')
    numerical, closed = [], []
    for label, surface, radius, phase_time, start, heading, goal, goal_heading in cases():
        begin, cpu = time.perf_counter(), time.process_time()
        try:
            for _ in range(args.repeats):
                plan = plan_maneuver(surface, radius, start, heading, goal, goal_heading,
                                     phase_time, path=args.path)
        except PlanningError as error:
            print(f'{label:38s} no plan: {error}')
            continue
        elapsed = (time.perf_counter() - begin) / args.repeats
        cpu = (time.process_time() - cpu) / args.repeats
        (numerical if 'shooting' in plan.path.method else closed).append(cpu)
        trajectory = simulate(surface, radius, plan.start, plan.segments)
        final = trajectory.final
        position_error = float(np.linalg.norm(final.position - plan.goal_position))
        heading_error = float(np.linalg.norm(final.heading - plan.goal_heading))
        print(f'{label:38s} {cpu:8.3f} {elapsed:8.3f} {plan.path.length:11.6f} '
              f'{position_error:12.2e} {heading_error:9.2e} {trajectory.max_residual:9.2e}  '
              f'{plan.path.method}')
    if numerical:
        print(f'numerical geodesics ({len(numerical)}): median {np.median(numerical):.3f} s, '
              f'largest {max(numerical):.3f} s of CPU (target: median 0.050 s, largest 0.3 s)')
    if closed:
        print(f'closed forms ({len(closed)}, the floor): median {np.median(closed):.4f} s')


if __name__ == '__main__':
    main()
