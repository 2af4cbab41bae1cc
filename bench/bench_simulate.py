"""
Time to simulate the example maneuvers against scipy's DOP853 on the same equations.

Run: ``python bench/bench_simulate.py [--repeat N] [--examples NAME ...]``. For each example
config (the paper's sphere and flat ones, and the torus, ellipsoid and implicit surfaces, which
have no closed-form geodesic flow) it prints the CPU time per run (best of N) and the final
position error of:

- scipy's DOP853 (``solve_ivp``, restarted at every switch so that it is not penalised by the
  discontinuities) at rtol = atol = 1e-10 ... 1e-13, the baseline;
- the generic projected integrator (``closed_forms=False``: every segment by Dormand-Prince
  with projection);
- the integrator with its closed forms where they are exact.

Errors are against a reference end point: DOP853 at rtol = atol = 3e-14 (the tightest it
accepts). The ratio printed for the generic integrator is the baseline's time at the generic
integrator's own error (interpolated log-log between the baseline's tolerances; its most
accurate run when the generic integrator is more accurate still) over the generic integrator's
time: the speed-up at equal final error. Acceptance: at least 3 on the surfaces without closed
forms.
"""

import argparse
import math
import time
from typing import Callable, List, Tuple

import numpy as np
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.model.dynamics import vector_field
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning.maneuver import Plan, plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface, Surface
from scipy.integrate import solve_ivp

EXAMPLES = ('sphere', 'flat', 'torus', 'ellipsoid', 'implicit')
#: Tolerances of the DOP853 baseline runs (rtol = atol).
BASELINE_TOLERANCES = (1e-10, 1e-11, 1e-12, 1e-13)
#: Tolerance of the reference run (scipy refuses rtol below 100 machine epsilons).
REFERENCE_TOLERANCE = 3e-14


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


def _dop853(surface: Surface, radius: float, plan: Plan, tolerance: float) -> np.ndarray:
    z = plan.start.as_vector()
    for seg in plan.segments:
        sol = solve_ivp(lambda t, y, s=seg: vector_field(surface, radius, y, s.u1, s.u2),
                        (seg.start, seg.end), z, method='DOP853', rtol=tolerance,
                        atol=tolerance)
        z = sol.y[:, -1]
    return z[:3]


def _best_of(repeat: int, fn: Callable[[], np.ndarray]) -> Tuple[float, np.ndarray]:
    """Best CPU time of ``repeat`` runs [s] and the result."""
    best, result = float('inf'), None
    for _ in range(repeat):
        t0 = time.process_time()
        result = fn()
        best = min(best, time.process_time() - t0)
    return best, result


def _baseline_time_at(error: float, runs: List[Tuple[float, float]]) -> float:
    """Baseline CPU time at final ``error``: log-log interpolation over (error, time) runs."""
    runs = sorted(runs, reverse=True)
    if error <= runs[-1][0]:
        return runs[-1][1]
    if error >= runs[0][0]:
        return runs[0][1]
    for (e0, t0), (e1, t1) in zip(runs, runs[1:]):
        if e1 <= error <= e0:
            w = math.log(error / e0) / math.log(e1 / e0) if e1 < e0 else 0.0
            return math.exp(math.log(t0) + w * (math.log(t1) - math.log(t0)))
    return runs[-1][1]


def main() -> None:
    """Print the comparison for every example."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=3, help='runs per method (best time)')
    parser.add_argument('--examples', nargs='+', choices=EXAMPLES, default=EXAMPLES)
    args = parser.parse_args()
    for name in args.examples:
        surface, radius, plan = _example(name)
        reference = _dop853(surface, radius, plan, REFERENCE_TOLERANCE)
        print(f'{name} example ({plan.duration:.0f} s maneuver), CPU time, best of '
              f'{args.repeat}:')
        baseline = []
        for tolerance in BASELINE_TOLERANCES:
            seconds, final = _best_of(args.repeat,
                                      lambda t=tolerance: _dop853(surface, radius, plan, t))
            error = float(np.linalg.norm(final - reference))
            baseline.append((error, seconds))
            print(f'  {"DOP853 rtol " + format(tolerance, ".0e") + " (baseline)":34s} '
                  f'{seconds * 1e3:8.2f} ms  error {error:8.2e} m')
        for label, closed_forms in (('generic projected RK (8th order)', False),
                                    ('closed forms where exact', True)):
            seconds, final = _best_of(args.repeat, lambda c=closed_forms: simulate(
                surface, radius, plan.start, plan.segments, closed_forms=c).final.position)
            error = float(np.linalg.norm(final - reference))
            ratio = _baseline_time_at(error, baseline) / seconds
            print(f'  {label:34s} {seconds * 1e3:8.2f} ms  error {error:8.2e} m  '
                  f'x{ratio:6.1f} faster than DOP853 at equal error')


if __name__ == '__main__':
    main()
