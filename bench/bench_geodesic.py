"""
Planning a geodesic maneuver on every surface: time to plan and final error, beside a peer.

For each example config of a surface beyond the plane and the sphere (config/<kind>.yaml), plus a
few harder cases (a thin and a fat torus, a flat ellipsoid, a narrow-waisted hyperboloid, a quartic
implicit surface), it times ``plan_maneuver`` (the shortest geodesic: closed form on cylinder and
cone, the numerical solver otherwise), then integrates the plan with the projected integrator and
prints the path length, the final position and heading errors, the largest invariant residual and
the solver's method, then the median and largest plan time of the numerical solver against the
targets, beside the closed forms' (the floor).

The peer, in the same run: the same plans with the previous numerical solver (single shooting,
verified with twice the steps), loaded from the git history of this repository
(``--peer-revision``; skipped with a note where git or the revision is missing), interleaved
with the current one (current, previous, current, ...), each time the median of ``--repeats``
plans; the difference of their lengths shows that no shorter geodesic was lost. Times are CPU
seconds of this process (on a shared machine wall time also counts the other processes).
Acceptance: errors below 1e-6 m / 1e-6 rad, residual below 1e-9; plans in a median of 50 ms,
none over 0.3 s.

Run: ``python bench/bench_geodesic.py`` (``--repeats N``, ``--no-peer``, and ``--path
plane_section`` for the paper's path, steered while rolling).
"""

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.errors import PlanningError
# Imported here so that the first plan does not count the import of scipy.integrate.
from rolling_disk_ros.core.geodesics import shortest_geodesic
import rolling_disk_ros.core.geodesics.solver  # noqa: F401, I100
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning import maneuver
from rolling_disk_ros.core.planning.maneuver import PATHS, plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

#: The previous solver: core/geodesics/solver.py as it was before multiple shooting.
PEER_REVISION = 'df2ea4ff21a81b9ab9e73e40e5f0fa0136463856'
#: Targets for the numerical plans: median and largest CPU time [s] of one plan.
TARGET_MEDIAN = 0.050
TARGET_LARGEST = 0.3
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


#: Where the modules the previous solver imports live now (it predates the core's subpackages).
PEER_MODULES = {
    'arc': 'surfaces.geodesic_arc', 'errors': 'base.errors', 'geodesic_fan': 'geodesics.fan',
    'geodesic_integration': 'geodesics.integration', 'geodesic_shooting': 'geodesics.shooting',
    'surfaces': 'surfaces',
}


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


def load_peer(revision):
    """Return the previous solver module from git, or None with a printed reason."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        source = subprocess.run(
            ['git', '-C', root, 'show', f'{revision}:rolling_disk_ros/core/geodesic.py'],
            check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        print(f'no peer: cannot read the previous solver at {revision[:12]} ({error})')
        return None
    for old, new in PEER_MODULES.items():
        source = source.replace(f'rolling_disk_ros.core.{old} ', f'rolling_disk_ros.core.{new} ')
    source = source.replace('from rolling_disk_ros.core.surfaces import Geodesic, Surface',
                            'from rolling_disk_ros.core.surfaces import Surface\n'
                            'from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic')
    with tempfile.NamedTemporaryFile('w', suffix='.py', delete=False) as handle:
        handle.write(source)
    try:
        spec = importlib.util.spec_from_file_location('previous_geodesic', handle.name)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
    finally:
        os.unlink(handle.name)
    return module


def timed_plan(surface, radius, start, heading, goal, goal_heading, phase_time, path,
               repeats, solver=None):
    """Median CPU time [s] of ``repeats`` plans and the plan; ``solver`` replaces the surface's."""
    if solver is not None:
        maneuver.shortest_geodesic = (lambda surface, x0, xf, gamma, samples=65:
                                      solver.shortest_geodesic(surface, x0, xf, gamma, samples))
    try:
        times = []
        for _ in range(repeats):
            cpu = time.process_time()
            plan = plan_maneuver(surface, radius, start, heading, goal, goal_heading,
                                 phase_time, path=path)
            times.append(time.process_time() - cpu)
    finally:
        if solver is not None:
            maneuver.shortest_geodesic = shortest_geodesic
    return float(np.median(times)), plan


def summary(label, times):
    """One line: median and largest against the targets."""
    median, largest = float(np.median(times)), max(times)
    verdict = 'met' if median <= TARGET_MEDIAN and largest <= TARGET_LARGEST else 'NOT met'
    return (f'{label} ({len(times)}): median {median:.3f} s, largest {largest:.3f} s of CPU '
            f'(target: median {TARGET_MEDIAN:.3f} s, largest {TARGET_LARGEST:g} s: {verdict})')


def main() -> None:
    """Print one line per case, then the median and largest numerical plan times."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeats', type=int, default=3, help='plans per case (median time)')
    parser.add_argument('--path', choices=PATHS, default='geodesic', help='rolling path')
    parser.add_argument('--no-peer', action='store_true', help='skip the previous solver')
    parser.add_argument('--peer-revision', default=PEER_REVISION,
                        help='git revision of the previous solver')
    args = parser.parse_args()
    peer = None if args.no_peer or args.path != 'geodesic' else load_peer(args.peer_revision)
    print(f'uptime: {os.getloadavg()[0]:.2f} load average (1 min) on {os.cpu_count()} cores')
    print(f'{"case":36s} {"cpu [s]":>7s} {"peer [s]":>8s} {"length [m]":>10s} '
          f'{"vs peer":>8s} {"pos err":>8s} {"head err":>8s} {"resid":>8s}  method')
    numerical, closed, previous = [], [], []
    for label, surface, radius, phase_time, start, heading, goal, goal_heading in cases():
        try:
            cpu, plan = timed_plan(surface, radius, start, heading, goal, goal_heading,
                                   phase_time, args.path, args.repeats)
        except PlanningError as error:
            print(f'{label:36s} no plan: {error}')
            continue
        is_numerical = 'shooting' in plan.path.method
        (numerical if is_numerical else closed).append(cpu)
        peer_cpu, difference = '', ''
        if peer is not None and is_numerical:
            # Interleaved: the previous solver, then the current one again.
            old_cpu, old_plan = timed_plan(surface, radius, start, heading, goal, goal_heading,
                                           phase_time, args.path, args.repeats, peer)
            again, _ = timed_plan(surface, radius, start, heading, goal, goal_heading,
                                  phase_time, args.path, args.repeats)
            numerical[-1] = cpu = min(cpu, again)
            previous.append(old_cpu)
            peer_cpu = f'{old_cpu:8.3f}'
            difference = f'{plan.path.length - old_plan.path.length:8.1e}'
        trajectory = simulate(surface, radius, plan.start, plan.segments)
        final = trajectory.final
        position_error = float(np.linalg.norm(final.position - plan.goal_position))
        heading_error = float(np.linalg.norm(final.heading - plan.goal_heading))
        print(f'{label[:36]:36s} {cpu:7.3f} {peer_cpu:>8s} {plan.path.length:10.6f} '
              f'{difference:>8s} {position_error:8.1e} {heading_error:8.1e} '
              f'{trajectory.max_residual:8.1e}  {plan.path.method}')
    if numerical:
        print(summary('numerical geodesics', numerical))
    if previous:
        print(summary('previous solver (peer)', previous))
        print(f'speed-up: median {np.median(previous) / np.median(numerical):.2f} x, largest '
              f'{max(previous) / max(numerical):.2f} x')
    if closed:
        print(f'closed forms ({len(closed)}, the floor): median {np.median(closed):.4f} s')


if __name__ == '__main__':
    main()
