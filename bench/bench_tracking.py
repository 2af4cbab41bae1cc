"""
Cost of closed-loop tracking against the plant it drives, and its effect on the goal error.

For the paper's flat and sphere examples and the torus config it times building the tracker
(the reference knots), one :meth:`Tracker.command` (reference query, errors and law) against
one step of the kinematic plant under the plan's input over the same control period (the
baseline: what the simulator does per 50 Hz tick), and the share of a 50 Hz period the command
takes. Then, with the motors delivering 80 % of the commanded accelerations, it prints the
final goal error of the open loop, of the feedback alone and of the feedback with final
corrections, and the same for a 2.5 kg robot on the dynamic model driven by a bridge that
believes 2.0 kg (a 1 m move on the plane, T = 3 s), and for that move pushed back and sideways
by 3 N each for 1 s in the middle of the roll.

Run: ``python bench/bench_tracking.py`` (``--skip-torus`` leaves out the torus, whose
numerical geodesic takes seconds to plan; ``--calls N`` commands to time per example).
"""

import argparse
import math
import time

import numpy as np

from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.closed_loop import bridge_plant, kinematic_plant, Push, \
    reach_goal
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters
from rolling_disk_ros.core.surfaces import make_surface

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


def report(label, attempts, elapsed):
    """Print the final goal error, the peak tracking error and the CPU per simulated second."""
    err = attempts[-1].goal_error
    peak = max(np.abs(a.run.errors[:, :2]).max() for a in attempts)
    simulated = sum(float(a.run.times[-1]) for a in attempts)
    print(f'  {label:24s} final {err.position * 1e3:9.4f} mm {math.degrees(err.heading):+9.5f} '
          f'deg, peak tracking error {peak * 1e3:8.2f} mm, {len(attempts) - 1} corrections, '
          f'{elapsed / simulated:.3f} s CPU per simulated s')


def modes(surface, radius, plan, make_plant, phase_time, corrections=True):
    """Run open loop, feedback and feedback with corrections on fresh plants."""
    for label, count, open_loop in (('open loop', 0, True), ('feedback', 0, False),
                                    ('feedback + corrections', 3, False)):
        if count and not corrections:
            continue
        start = time.perf_counter()
        attempts = reach_goal(surface, radius, plan, make_plant(), PERIOD, 3.0, TOLERANCES,
                              count, phase_time=phase_time, open_loop=open_loop)
        report(label, attempts, time.perf_counter() - start)


def dynamic_case() -> None:
    """Run the dynamic model: the bridge believes 2.0 kg, the robot weighs 2.5 kg."""
    surface = make_surface('plane', {})
    radius, phase_time = 0.05, 3.0

    def robot(mass):
        return RobotParameters(mass=mass, disk_radius=radius, friction_coefficient=0.5,
                               gravity=np.array([0.0, 0.0, -9.81]), max_wheel_torque=6.0,
                               max_steer_torque=2.0, max_magnet_force=60.0,
                               magnet=MagnetModel(20.0, 100.0))
    plan = plan_maneuver(surface, radius, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.5, 0.0],
                         [1.0, 0.0, 0.0], phase_time=phase_time)
    print('dynamic model, plane, 1.1 m: bridge believes 2.0 kg, robot 2.5 kg')
    modes(surface, radius, plan, lambda: bridge_plant(surface, robot(2.0), robot(2.5)),
          phase_time)
    roll = plan.phases[1]
    direction = plan.path.start_tangent
    force = tuple(-3.0 * direction + 3.0 * np.cross([0.0, 0.0, 1.0], direction))
    push = Push(roll.start + 0.5 * roll.duration - 0.5, 1.0, force)
    print('dynamic model, plane, 1.1 m: 3 N back and 3 N sideways for 1 s mid-roll (2.0 kg)')
    modes(surface, radius, plan, lambda: bridge_plant(surface, robot(2.0), pushes=[push]),
          phase_time)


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
        print(f'  inputs x{SCALE}:')
        # On the torus each correction plans a numerical geodesic (seconds): left out.
        modes(surface, radius, plan, lambda: kinematic_plant(surface, radius, SCALE),
              plan.phases[0].duration, corrections=name != 'torus')
    dynamic_case()


if __name__ == '__main__':
    main()
