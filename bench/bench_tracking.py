"""
Cost of closed-loop tracking against the plant it drives, and its effect on the goal error.

For the paper's flat and sphere examples and the torus config it times building the tracker
(the reference knots), one :meth:`Tracker.command` (reference query, errors and law) against
one step of the kinematic plant under the plan's input over the same control period (the
baseline: what the simulator does per 50 Hz tick), and the share of a 50 Hz period the command
takes. Then, with the motors delivering 80 % of the commanded accelerations, it prints the
final goal error of the open loop, of the feedback alone and of the feedback with final corrections.

Run: ``python bench/bench_tracking.py`` (``--skip-torus`` leaves out the torus, whose
numerical geodesic takes seconds to plan; ``--calls N`` commands to time per example).
"""

import argparse
import math
import time

import numpy as np

from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.closed_loop import kinematic_plant, reach_goal
from rolling_disk_ros.core.dynamics import DiskState
from rolling_disk_ros.core.planner import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface
from rolling_disk_ros.core.tracking import Tracker

PERIOD = 0.02
SCALE = 0.8
TOLERANCES = (1e-3, math.radians(0.1))


def example(name):
    """Return (surface, radius, plan) of config/<name>.yaml's example."""
    values = read_parameters(config_path(name))
    params = {key[len('surface.'):]: value for key, value in values.items()
              if key.startswith('surface.') and key != 'surface.kind'}
    surface = make_surface(values['surface.kind'], params)
    radius = values['disk_radius']
    plan = plan_maneuver(surface, radius, values['initial_position'],
                         values['initial_heading'], values['example.goal_position'],
                         values['example.goal_heading'], phase_time=values['phase_time'])
    return surface, radius, plan


def main() -> None:
    """Print one block per example."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--skip-torus', action='store_true')
    parser.add_argument('--calls', type=int, default=100)
    args = parser.parse_args()
    names = ('flat', 'sphere') + (() if args.skip_torus else ('torus',))
    for name in names:
        surface, radius, plan = example(name)
        start = time.perf_counter()
        tracker = Tracker(surface, radius, plan)
        build = time.perf_counter() - start
        times = np.linspace(0.0, plan.duration, args.calls, endpoint=False) + 0.37 * PERIOD
        states = [tracker.reference(t) for t in times]
        states = [DiskState(r.position, r.heading, r.rolling_rate, r.steering_rate)
                  for r in states]
        plant = kinematic_plant(surface, radius)
        start = time.perf_counter()
        for t, state in zip(times, states):
            tracker.command(t, state)
        command = (time.perf_counter() - start) / len(times)
        start = time.perf_counter()
        for t, state in zip(times, states):
            plant(t, state, *plan.input_at(t), PERIOD)
        step = (time.perf_counter() - start) / len(times)
        print(f'{name}: tracker build {build * 1e3:.1f} ms for a {plan.duration:g} s plan; '
              f'command {command * 1e3:.3f} ms vs plant step {step * 1e3:.3f} ms '
              f'({command / PERIOD:.1%} of a 50 Hz period)')
        weak = kinematic_plant(surface, radius, SCALE)
        for label, corrections, open_loop in (('open loop', 0, True), ('feedback', 0, False),
                                              ('feedback + corrections', 3, False)):
            if name == 'torus' and corrections:
                continue  # each correction plans a numerical geodesic (seconds)
            attempts = reach_goal(surface, radius, plan, weak, PERIOD, 3.0, TOLERANCES,
                                  corrections, open_loop=open_loop)
            err = attempts[-1].goal_error
            peak = max(np.abs(a.run.errors[:, :2]).max() for a in attempts)
            print(f'  inputs x{SCALE}: {label:24s} final {err.position * 1e3:9.4f} mm '
                  f'{math.degrees(err.heading):+9.5f} deg, peak tracking error '
                  f'{peak * 1e3:8.2f} mm, {len(attempts) - 1} corrections')


if __name__ == '__main__':
    main()
