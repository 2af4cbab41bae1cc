"""
Cost of the dynamic model per simulated second, against the kinematic integrator, same run.

Each case advances one motion in the simulator's physics ticks (default 1 ms) with both
models: the dynamic model (:class:`DynamicModel.advance` under held inputs) and the kinematic
integrator (:func:`integrate_segment` under the accelerations the dynamic model gives while it
sticks). The cases: rolling down a wall while sticking, steering round a sphere while sticking
(with the resistances), sliding sideways down a wall, and a slow slip (the stiff regime). CPU
time (``time.process_time``, so that other processes on the machine do not count) per
simulated second, and the ratio to the kinematic integrator.

Run: ``python bench/bench_dynamics.py [--seconds S] [--tick DT]``.
"""

import argparse
import time
from typing import Callable, Tuple

import numpy as np
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.robot.contact_dynamics import DynamicInputs, DynamicModel, \
    DynamicState, kinematic_state
from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters
from rolling_disk_ros.core.surfaces import make_surface, Surface


def _robot(**changes: object) -> RobotParameters:
    values = {'mass': 2.0, 'disk_radius': 0.05, 'friction_coefficient': 0.5,
              'gravity': (0.0, 0.0, -9.81), 'max_wheel_torque': 6.0, 'max_steer_torque': 2.0,
              'max_magnet_force': 60.0, 'magnet': MagnetModel(20.0, 100.0)}
    values.update(changes)
    return RobotParameters(**values)  # type: ignore[arg-type]


def _cases() -> Tuple[Tuple[str, Surface, RobotParameters, DynamicState, DynamicInputs], ...]:
    wall = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
    sphere = make_surface('sphere', {'radius': 2.0})
    x = np.array([0.0, 0.0, 2.0])
    down, sideways = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    resisting = _robot(rolling_resistance_arm=0.002, contact_patch_radius=0.005)
    return (
        ('wall, rolling down, stick', wall, _robot(),
         DynamicState(np.zeros(3), down, 0.0, 0.0, np.zeros(3)), DynamicInputs(0.0, 0.0, 40.0)),
        ('sphere, steering, stick', sphere, resisting,
         DynamicState(x, np.array([1.0, 0.0, 0.0]), 10.0, 0.5, np.zeros(3)),
         DynamicInputs(0.05, 0.05, 40.0)),
        ('wall, sliding down, slip', wall, _robot(),
         DynamicState(np.zeros(3), sideways, 0.0, 0.0, np.zeros(3)),
         DynamicInputs(0.0, 0.0, 30.0)),
        ('wall, slow slip, slip', wall, _robot(),
         DynamicState(np.zeros(3), sideways, 0.0, 0.0, np.zeros(3)),
         DynamicInputs(0.0, 0.0, 39.0)),
    )


def _cpu(run: Callable[[], None]) -> float:
    start = time.process_time()
    run()
    return time.process_time() - start


def main() -> None:
    """Print the CPU time per simulated second of both models for every case."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seconds', type=float, default=1.0, help='simulated time per case')
    parser.add_argument('--tick', type=float, default=1e-3, help='physics tick [s]')
    args = parser.parse_args()
    ticks = int(round(args.seconds / args.tick))
    print(f'{ticks} ticks of {args.tick * 1e3:g} ms per case; CPU ms per simulated second')
    print(f'{"case":30s} {"dynamic":>9s} {"kinematic":>10s} {"ratio":>7s}  modes')
    for name, surface, robot, start, inputs in _cases():
        model = DynamicModel(surface, robot)
        modes = set()

        def dynamic() -> None:
            state = start
            for _ in range(ticks):
                state, events = model.advance(state, inputs, args.tick)
                modes.update(mode for _, mode in events)
            modes.add(state.mode)

        # The kinematic integrator under the accelerations the dynamic model gives at the start.
        u1, u2 = model.accelerations(start, inputs)

        def kinematic() -> None:
            state = kinematic_state(start)
            for _ in range(ticks):
                state = integrate_segment(surface, robot.disk_radius, state, u1, u2, args.tick)

        kinematic()  # warm up (imports, caches)
        dynamic_s = _cpu(dynamic) / args.seconds
        kinematic_s = _cpu(kinematic) / args.seconds
        print(f'{name:30s} {dynamic_s * 1e3:9.1f} {kinematic_s * 1e3:10.1f} '
              f'{dynamic_s / kinematic_s:7.2f}  {", ".join(sorted(modes))}')


if __name__ == '__main__':
    main()
