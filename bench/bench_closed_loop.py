"""
The planner node's CPU per second of control: feedback ticks against the open loop.

The open-loop planner sends a plan's schedule once (``plan_commands``); in feedback it runs one
:func:`rolling_disk_ros.core.control.feedback_schedule.feedback_commands` per tick (the prediction
from the latest odometry over the lead, the reference, the law), at ``control_rate``. For the
paper's flat and sphere examples this times both over the whole plan, the feedback at 50 Hz
with the odometry 10 ms old plus a lead of 0.05 s (the default) and of 1 s, and prints the CPU
seconds per second of control. It uses what the node calls, without ROS (the node adds rclpy's
per-message cost: the simulator's odometry and /clock, which the open loop pays too).

Then, for each scenario of :mod:`rolling_disk_ros.scenarios` without noise (the dynamic model
through the bridge's torque law, with the live graph's timing: planner at 50 Hz with 0.05 s of
lead, bridge at 100 Hz with half a period of command_lead; :func:`offline_run`), both modes:
the final error to the goal after the plan and the control settling time (no corrections),
the peak tracking error and, in feedback, the planner's CPU per second of control there
(observer, prediction and law). The kinematic model's scenarios (weaker motors) are in
``bench/bench_tracking.py``.

Run: ``python bench/bench_closed_loop.py`` (about a minute and a half). With ``--figure PNG``
it also draws both modes on the heavier robot's scenario (:func:`plot_closed_loop`; the figure
in docs/tracking.md: ``--figure docs/images/closed_loop_heavier.png``).
"""

import argparse
import math
from pathlib import Path

import time

import numpy as np

from rolling_disk_ros.bags.figures import plot_closed_loop
from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.feedback_schedule import feedback_commands
from rolling_disk_ros.core.control.schedule import CommandSchedule, plan_commands
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.scenarios import offline_run, SCENARIOS

PERIOD_NS = 20_000_000
ODOM_PERIOD_NS = 10_000_000
START_NS = 1_000_000_000


def example(name):
    """Return (surface, radius, plan) of config/<name>.yaml's example."""
    values = read_parameters(config_path(name))
    surface = surface_from_parameters(values)
    radius = values['disk_radius']
    plan = plan_maneuver(surface, radius, values['initial_position'],
                         values['initial_heading'], values['example.goal_position'],
                         values['example.goal_heading'], phase_time=values['phase_time'])
    return surface, radius, plan


def odometry(surface, radius, plan, commands, until_ns):
    """Return the true states every ODOM_PERIOD_NS up to ``until_ns`` under ``commands``."""
    schedule = CommandSchedule(surface, radius, DiskState(plan.start.position,
                                                          plan.start.heading), 0)
    for command in commands:
        schedule.push(*command)
    states = {}
    for stamp in range(0, until_ns + 1, ODOM_PERIOD_NS):
        schedule.advance(stamp)
        states[stamp] = schedule.state
    return states


def main() -> None:
    """Print the CPU per second of control of both modes, then the scenarios' errors."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--figure', type=Path, help='write the heavier scenario figure here')
    args = parser.parse_args()
    for name in ('flat', 'sphere'):
        surface, radius, plan = example(name)
        t0 = time.process_time()
        commands = plan_commands(plan.segments, START_NS)
        open_loop = time.process_time() - t0
        end_ns = START_NS + round(plan.duration * NS_PER_S)
        states = odometry(surface, radius, plan, commands, end_ns)
        t0 = time.process_time()
        tracker = Tracker(surface, radius, plan)
        build = time.process_time() - t0
        # Warm-up (first calls fill caches), untimed.
        feedback_commands(tracker, surface, radius, states[0], 0, commands, START_NS,
                          START_NS, PERIOD_NS)
        for lead_ns in (50_000_000, 1_000_000_000):
            ticks = range(START_NS, end_ns, PERIOD_NS)
            peak = 0.0
            t0 = time.process_time()
            for tick in ticks:
                state_ns = max(0, (tick - lead_ns - ODOM_PERIOD_NS) // ODOM_PERIOD_NS
                               * ODOM_PERIOD_NS)
                result = feedback_commands(tracker, surface, radius, states[state_ns],
                                           state_ns, commands, START_NS, tick, PERIOD_NS)
                peak = max(peak, result.error.position)
            cpu = time.process_time() - t0
            seconds = len(ticks) * PERIOD_NS / NS_PER_S
            print(f'{name}: lead {lead_ns / 1e9:g} s, {len(ticks)} ticks: '
                  f'{cpu / len(ticks) * 1e3:.3f} ms per tick, {cpu / seconds:.4f} CPU s per s '
                  f'of control (tracker built in {build:.3f} s once per plan; open loop '
                  f'{open_loop * 1e3:.3f} ms per plan); nominal peak error {peak:.1e} m')
        assert np.isfinite(peak)
    for name, scenario in SCENARIOS.items():
        if scenario.noise != (0.0, 0.0):
            continue  # the offline loop has no odometry noise
        runs = {}
        for open_loop in (True, False):
            w, run = offline_run(scenario, open_loop)
            runs['open loop' if open_loop else 'feedback'] = run
            final = run.final
            miss = float(np.linalg.norm(final.position - w.goal_position))
            turn = math.degrees(math.atan2(float(np.linalg.norm(np.cross(final.heading,
                                                                         w.goal_heading))),
                                           float(final.heading @ w.goal_heading)))
            peak = float(np.max(np.hypot(run.errors[:, 1], run.errors[:, 2])))
            seconds = float(run.times[-1])
            cpu = '' if open_loop else \
                f', planner {run.control_cpu / seconds:.4f} CPU s per s of control'
            print(f'{name} ({scenario.description}), {"open loop" if open_loop else "feedback"}'
                  f': final {miss * 1e3:.3f} mm, {turn:.4f} deg; peak tracking error '
                  f'{peak * 1e3:.3f} mm, {math.degrees(np.max(np.abs(run.errors[:, 3]))):.3f} '
                  f'deg{cpu}')
        if args.figure is not None and name == 'heavier':
            tracker = Tracker(w.surface, w.believed.disk_radius, w.plan)
            reference = np.array([tracker.reference(t).position for t in run.times])
            title = f"{scenario.description} (dynamic model, the live graph's timing, offline)"
            print(f'figure: {plot_closed_loop(reference, runs, title, args.figure)}')


if __name__ == '__main__':
    main()
