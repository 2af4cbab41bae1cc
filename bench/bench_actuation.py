"""
Cost of the actuation model: one bridge step, a whole plan, and ``phase_time: auto``.

Prints, for the paper's flat maneuver turned into a wall climb (2 kg, mu 0.5, 60 N magnet,
6 N m wheel torque, SF 1.25, margin 0.1) and for the paper's sphere maneuver: the time of one
``actuate_ahead`` call (what the bridge does per output at ``publish_rate``), of
``plan_load`` on a whole plan, and of ``shortest_feasible_phase_time``, with the T it finds and
the plan's peak loads. Baseline: the bridge's default publish_rate of 100 Hz leaves 10 ms per
step; the planner answers a goal within its 0.3 s command lead time.

Run: ``python bench/bench_actuation.py``.
"""

import numpy as np

from rolling_disk_ros.core.feasibility.phase_time import plan_load, shortest_feasible_phase_time
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.actuation import actuate_ahead
from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters
from rolling_disk_ros.core.surfaces import make_surface
from timing import timed

REPEATS = 2000
#: Interleaved rounds of the with / without command_lead comparison (medians).
LEAD_ROUNDS = 5
PLAN_REPEATS = 20


def robot(gravity, max_magnet_force=60.0, saturation=100.0):
    """Return the 2 kg acceptance robot under ``gravity``."""
    return RobotParameters(mass=2.0, disk_radius=0.2, friction_coefficient=0.5,
                           gravity=gravity, max_wheel_torque=6.0, max_steer_torque=2.0,
                           max_magnet_force=max_magnet_force,
                           magnet=MagnetModel(20.0, saturation), safety_factor=1.25,
                           rolling_resistance_arm=0.002, contact_patch_radius=0.005)


def main():
    """Print the figures."""
    plane = make_surface('plane', {})
    sphere = make_surface('sphere', {'radius': 2.0})
    wall = robot([0.0, -9.81, 0.0])
    state = DiskState(np.zeros(3), np.array([0.0, 1.0, 0.0]), 3.0, 0.1)
    _, step = timed(lambda: actuate_ahead(wall, plane, state, (5.0, 0.1), [(5.0, 0.1),
                                                                           (-5.0, 0.0)]),
                    REPEATS)
    print(f'actuate_ahead (one bridge step, 2 upcoming commands): {step * 1e6:.1f} us '
          f'(baseline: 10 ms per step at 100 Hz, {step / 0.01 * 100:.2f} % of it)')
    # The same step with command_lead = half of a 1 kHz period, from rest (the resistances at
    # their stiffest: held_sign's Newton iterations take the most substeps there).
    rest = DiskState(np.zeros(3), np.array([0.0, 1.0, 0.0]), 0.0, 0.0)
    for name, at in (('moving', state), ('from rest', rest)):
        pairs = [(timed(lambda: actuate_ahead(wall, plane, at, (5.0, 0.1)), REPEATS)[1],
                  timed(lambda: actuate_ahead(wall, plane, at, (5.0, 0.1), (), 5e-4),
                        REPEATS)[1]) for _ in range(LEAD_ROUNDS)]   # interleaved A B A B ...
        plain, led = (float(np.median(column)) for column in zip(*pairs))
        print(f'actuate_ahead {name}, lead 0.5 ms: {led * 1e6:.1f} us against {plain * 1e6:.1f} '
              f'us without (medians of {LEAD_ROUNDS} interleaved rounds; x {led / plain:.2f}; '
              f'{led / 1e-3 * 100:.1f} % of a 1 kHz period)')
    cases = (
        ('flat plan on a vertical wall', plane, wall,
         ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 10.0, 0.0], [1.0, 0.0, 0.0])),
        ('sphere plan under gravity', sphere, robot([0.0, 0.0, -9.81], 150.0, 200.0),
         ([0.0, 0.0, 2.0], [1.0, 0.0, 0.0], [2 ** 0.5, -2 ** 0.5, 0.0], [1.0, 1.0, 0.0])),
    )
    for name, surface, bot, poses in cases:
        plan = plan_maneuver(surface, 0.2, *poses, phase_time=2.0)
        load, per_plan = timed(lambda: plan_load(bot, surface, plan), PLAN_REPEATS)
        print(f'{name}, T = 2 s: plan_load {per_plan * 1e3:.1f} ms, peak wheel torque '
              f'{load.peak_wheel_torque:.4g} N m, steer {load.peak_steer_torque:.4g} N m, '
              f'magnet {load.peak_magnet_force:.4g} N, smallest margin {load.min_margin:.3g}')
        (t_auto, _, auto_load), per_auto = timed(
            lambda: shortest_feasible_phase_time(bot, surface, *poses), PLAN_REPEATS)
        print(f'{name}: phase_time auto T = {t_auto:.5g} s in {per_auto * 1e3:.0f} ms '
              f'(baseline: 300 ms command lead time), peak wheel torque '
              f'{auto_load.peak_wheel_torque:.4g} N m, magnet '
              f'{auto_load.peak_magnet_force:.4g} N, smallest margin '
              f'{auto_load.min_margin:.3g}')


if __name__ == '__main__':
    main()
