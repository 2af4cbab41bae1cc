"""
Time to simulate the paper's sphere example against scipy's DOP853 on the same equations.

Run: ``python bench/bench_simulate.py [--repeat N]``. Prints wall time per run, the final
position error against the goal and the ratio to the DOP853 baseline (rtol = atol = 1e-12,
restarted at every switch as well so that it is not penalised by the discontinuities).
"""

import argparse
import time
from typing import Callable, Tuple

import numpy as np
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.dynamics import vector_field
from rolling_disk_ros.core.integrator import simulate
from rolling_disk_ros.core.planner import Plan, plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface, Surface
from scipy.integrate import solve_ivp


def _example(name: str) -> Tuple[Surface, float, Plan]:
    values = read_parameters(config_path(name))
    surface = make_surface(values['surface.kind'], {
        k.split('.', 1)[1]: v for k, v in values.items()
        if k.startswith('surface.') and k != 'surface.kind'})
    radius = float(values['disk_radius'])
    plan = plan_maneuver(surface, radius, np.array(values['initial_position'], float),
                         np.array(values['initial_heading'], float),
                         np.array(values['example.goal_position'], float),
                         np.array(values['example.goal_heading'], float),
                         float(values['phase_time']))
    return surface, radius, plan


def _dop853(surface: Surface, radius: float, plan: Plan) -> np.ndarray:
    z = plan.start.as_vector()
    for seg in plan.segments:
        sol = solve_ivp(lambda t, y, s=seg: vector_field(surface, radius, y, s.u1, s.u2),
                        (seg.start, seg.end), z, method='DOP853', rtol=1e-12, atol=1e-12)
        z = sol.y[:, -1]
    return z[:3]


def _best_of(repeat: int, fn: Callable[[], np.ndarray]) -> Tuple[float, np.ndarray]:
    best, result = float('inf'), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def main() -> None:
    """Print the comparison for both paper examples."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--repeat', type=int, default=5)
    args = parser.parse_args()
    for name in ('sphere', 'flat'):
        surface, radius, plan = _example(name)
        runs = {
            'DOP853 rtol 1e-12 (baseline)': lambda: _dop853(surface, radius, plan),
            'generic projected RK (8th order)': lambda: simulate(
                surface, radius, plan.start, plan.segments, closed_forms=False).final.position,
            'closed forms where exact': lambda: simulate(
                surface, radius, plan.start, plan.segments).final.position,
        }
        print(f'{name} example ({plan.duration:.0f} s maneuver), best of {args.repeat}:')
        baseline = None
        for label, fn in runs.items():
            seconds, final = _best_of(args.repeat, fn)
            baseline = baseline or seconds
            error = float(np.linalg.norm(final - plan.goal_position))
            print(f'  {label:32s} {seconds * 1e3:9.2f} ms  error {error:8.2e} m  '
                  f'speed-up x{baseline / seconds:7.1f}')


if __name__ == '__main__':
    main()
