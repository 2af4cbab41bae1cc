"""
Final corrections through the live graph's timing, offline: how many, and how the heading rests.

For the flat scenarios of :mod:`rolling_disk_ros.scenarios` with a wrong robot model (the
heavier robot, the push back), the feedback runs the scenario's plan and the control settling
time (:func:`offline_run`: planner at 50 Hz with 0.05 s of lead, bridge at 100 Hz with half a
period of command_lead, the dynamic model), then plans corrections from where the disk is, each
run the same way from its pose at rest, until the disk is within 1 mm and 0.1 degree (at most
``--corrections``). Two ways of correcting:

- ``paper``: the paper's three phases to the goal every time (turn to face the goal, roll
  forwards, turn to the goal heading), the corrections before the reverse roll;
- ``default``: :func:`~rolling_disk_ros.core.planning.corrections.plan_correction` as the planner
node
  plans them, rolling backwards when that turns less and only turning in place when the
  position is already within its tolerance.

It prints each attempt's final errors (to the goal, in the disk's frame: the heading signed; on
these flat scenarios the planner's success metric has the same magnitudes) and the phases of
each correction, and for the first run the heading error at times after the plan's end (the
heading loop at rest, docs/tracking.md).
The offline graph loop does not brake at the end as the node does: each run's last command
stays in force until its end and the next attempt starts from its pose at rest; live the node
brakes at a time that varies with the machine's load, which is why the ``paper`` corrections
converge live only by chance.

Run: ``python bench/bench_corrections.py`` (about two minutes).
"""

import argparse
import math

import numpy as np

from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.graph_loop import GraphTiming, run_graph
from rolling_disk_ros.core.planning.corrections import plan_correction
from rolling_disk_ros.core.planning.tracking_errors import tracking_error
from rolling_disk_ros.scenarios import BRIDGE_LEAD, BRIDGE_RATE, CONTROL_SETTLE_TIME, \
    offline_run, SCENARIOS

#: The acceptance of the closed-loop tests [m], [rad].
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = math.radians(0.1)
#: Times after the plan's end at which the first run's heading error is printed [s].
REST_TIMES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)


def within(err):
    """Whether a goal error is within the acceptance."""
    return err.position <= POSITION_TOLERANCE and abs(err.heading) <= HEADING_TOLERANCE


def rest_headings(w, run):
    """Return the heading error [deg] of ``run`` at REST_TIMES after the plan's end."""
    out = []
    for dt in REST_TIMES:
        j = min(int(np.searchsorted(run.times, w.plan.duration + dt)), len(run.times) - 1)
        err = tracking_error(w.surface, run.positions[j], run.headings[j], w.goal_position,
                             w.goal_heading)
        out.append(math.degrees(err.heading))
    return out


def phase_angle(phase):
    """Return a steering phase's angle in degrees, a rolling phase's in radians."""
    return math.degrees(phase.angle) if phase.kind == 'steer' else phase.angle


def corrections(name, way, most):
    """Run the scenario and its corrections one way; print every attempt."""
    w, run = offline_run(SCENARIOS[name], open_loop=False)
    timing = GraphTiming(bridge_period=1.0 / BRIDGE_RATE, bridge_lead=BRIDGE_LEAD)
    rest = ' '.join(f'{h:+.3f}' for h in rest_headings(w, run))
    print(f'{name}, {way}: heading error after the plan (deg, at +{REST_TIMES[0]:g} .. '
          f'+{REST_TIMES[-1]:g} s): {rest}')
    state = DiskState(run.final.position, run.final.heading)
    err = tracking_error(w.surface, state.position, state.heading, w.goal_position,
                         w.goal_heading)
    print(f'  plan: {err.position * 1e3:.4f} mm, {math.degrees(err.heading):+.4f} deg')
    for k in range(1, most + 1):
        if within(err):
            break
        options = {'direction': 'forward'} if way == 'paper' else \
            {'position_tolerance': POSITION_TOLERANCE}
        plan = plan_correction(w.surface, w.believed.disk_radius, state, w.goal_position,
                               w.goal_heading, w.plan.phases[0].duration, **options)
        run = run_graph(w.surface, w.believed, plan, plan.duration + CONTROL_SETTLE_TIME,
                        timing, w.actual)
        state = DiskState(run.final.position, run.final.heading)
        err = tracking_error(w.surface, state.position, state.heading, w.goal_position,
                             w.goal_heading)
        phases = ', '.join(f'{p.kind} {phase_angle(p):+.3f}'
                           for p in plan.phases)
        print(f'  correction {k} ({phases}; steer in deg, roll in rad): '
              f'{err.position * 1e3:.4f} mm, {math.degrees(err.heading):+.4f} deg')
    print(f'  {"within" if within(err) else "NOT within"} 1 mm and 0.1 degree')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', action='append', choices=sorted(SCENARIOS),
                        help='scenario(s) to run (default: heavier, push_back)')
    parser.add_argument('--corrections', type=int, default=4, help='most corrections')
    args = parser.parse_args()
    for name in args.scenario or ('heavier', 'push_back'):
        for way in ('paper', 'default'):
            corrections(name, way, args.corrections)


if __name__ == '__main__':
    main()
