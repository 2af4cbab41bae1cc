"""
Closed loop through the live graph: planner (feedback), command bridge and dynamic simulator.

The scenarios (rolling_disk_ros/scenarios.py, config/closed_loop_flat.yaml): the robot weighs
2.5 kg while the bridge believes 2.0 kg; a 3 N sideways push for 1 s in the middle of the
roll (the simulator's ``disturbance``), and one of 3 N against the rolling direction; odometry
noise of 1 mm and 0.1 degree. The bridge runs at 100 Hz with half a period of command_lead,
the simulator in lockstep with it. The sideways push barely moves the robot while the contact
sticks (friction carries it), so its open loop does not miss the goal; the push back does.
On config/wall.yaml (the scenarios named wall_*): the same push against the climb; a robot of
2.4 kg; kinetic friction 20 % below static with a magnet 3 % weaker than believed, where the
open loop on the bridge's default law slips briefly. The last two run with the bridge's
friction_compensation and wheel_integral_gain (scenarios.ROBUST_BRIDGE: with the default law
the idle hold lets the heavier robot fall before the goal arrives, and the heading cycles under
the weaker magnet; docs/tracking.md).

The open-loop baselines run offline, through
:func:`rolling_disk_ros.core.offline.graph_loop.run_graph` (the live graph's timing without ROS;
checked here against the bridge's own offline loop): a live open loop would cost as much as the
feedback run and prove nothing more. The feedback runs are live; their end is measured on the
probe's own odometry (or ``ground_truth`` with noise) against the config's goal, not taken from
the planner's result.
"""

from dataclasses import replace
import math

from diagnostic_msgs.msg import DiagnosticArray
from graph_probe import heading_error, NS, OdomSample, Probe, RELIABLE, stamp_ns
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rolling_disk_ros.core.offline.bridge_loop import run_with_bridge
from rolling_disk_ros.core.offline.graph_loop import GraphTiming, run_graph
from rolling_disk_ros.ros.disturbance import PushPublisher
from rolling_disk_ros.scenarios import BRIDGE_LEAD, BRIDGE_RATE, offline_run, push_events, \
    push_window, SCENARIOS, world

pytestmark = [pytest.mark.slow]

#: The closed loop's marks [m, rad]: the open loop's miss it must beat, its own end, and its end
#: with noisy odometry.
OPEN_LOOP_MISS = 5e-3
FEEDBACK_POSITION = 1e-3
FEEDBACK_HEADING = math.radians(0.1)
NOISY_POSITION = 3e-3
NOISY_HEADING = math.radians(0.3)
#: The offline graph loop and the bridge's offline loop are the same computation in open loop
#: when every switch of the plan falls on a bridge tick [m, 1].
SAME_RUN_TOLERANCE = 1e-9
#: Sim time after which the bridge's idle hold has caught the robot (wheel integral) [s].
HOLD_SETTLED = 0.5
#: Longest slip counted as brief [s].
MAX_BRIEF_SLIP = 1.0
#: Largest shift of the open loop's end by the sideways push [m] (friction carries it).
SIDEWAYS_SHIFT = 1e-4
#: Wall time the simulator's lockstep waits for the bridge [s] (a loaded machine stalls it).
LOCKSTEP_TIMEOUT = 60.0
#: Sim seconds per wall second asked for (the lockstep may hold it lower).
REAL_TIME_FACTOR = 1.0
#: With odometry noise, half real time: on a machine loaded by other live graphs (load average
#: 5 to 7 on 2 cores) the noise scenario at 1 x ended SUCCEEDED in 4 of 5 runs (1, 3, 1, 1
#: corrections; once ABORTED after 10, 3.8 mm off) and at 0.5 x in 5 of 5 (1, 2, 6, 3, 1
#: corrections, true end 0.16 to 1.69 mm, 0.011 to 0.161 degree): a stall of the planner costs
#: half the sim time, and the noise makes every late command count (docs/tracking.md).
NOISY_REAL_TIME_FACTOR = 0.5
#: Wall time allowed for a goal, corrections included [s].
TIMEOUT = 600.0


def test_graph_loop_open_loop_is_the_bridge_loop():
    w = world(SCENARIOS['heavier'])
    timing = GraphTiming(bridge_period=1.0 / BRIDGE_RATE, bridge_lead=BRIDGE_LEAD,
                         magnet_lookahead=0.045)
    run = run_graph(w.surface, w.believed, w.plan, w.plan.duration, timing, w.actual,
                    open_loop=True)
    reference = run_with_bridge(w.surface, w.believed, w.plan, 1.0 / BRIDGE_RATE, 0.045,
                                w.actual, BRIDGE_LEAD)
    np.testing.assert_allclose(run.final.position, reference.final.position, rtol=0.0,
                               atol=SAME_RUN_TOLERANCE)
    np.testing.assert_allclose(run.final.heading, reference.final.heading, rtol=0.0,
                               atol=SAME_RUN_TOLERANCE)


@pytest.mark.parametrize('name', ['heavier', 'push_back', 'wall_heavier', 'wall_push_back',
                                  'wall_slip'])
def test_open_loop_misses_the_goal(name):
    w, run = offline_run(SCENARIOS[name], open_loop=True)
    miss = float(np.linalg.norm(run.final.position - w.goal_position))
    print(f'{name}, open loop (offline graph timing): {miss * 1e3:.2f} mm, '
          f'{math.degrees(heading_error(run.final.heading, w.goal_heading)):.3f} deg')
    assert miss > OPEN_LOOP_MISS


def test_a_sideways_push_barely_moves_a_sticking_robot():
    # Friction carries the 3 N (mu_s F_c is about 20 N), and the force acts at the contact
    # point: the open loop ends within 0.1 mm of its end without the push (measured 0.056 mm).
    _, pushed = offline_run(SCENARIOS['push'], open_loop=True)
    _, free = offline_run(SCENARIOS['nominal'], open_loop=True)
    assert set(pushed.modes) == {'stick'}
    assert float(np.linalg.norm(pushed.final.position - free.final.position)) < SIDEWAYS_SHIFT


def slip_intervals(run):
    """Return the (first, last) times [s] of each run of consecutive 'slip' ticks."""
    slipping = np.array([mode == 'slip' for mode in run.modes])
    edges = np.flatnonzero(np.diff(np.concatenate(([0], slipping.astype(int), [0]))))
    return [(run.times[a], run.times[b - 1]) for a, b in zip(edges[::2], edges[1::2])]


def test_the_wall_open_loop_slips_briefly_and_sticks_again():
    # Kinetic friction 20 % below static and a magnet 3 % weaker than the bridge believes,
    # with the bridge's default law (the exact inverse of the sticking model, all of the
    # resistances compensated): the steering runs away, the contact slips several times in the
    # roll and the final turn and catches again each time (measured: four slips of 0.13 to
    # 0.49 s); it ends at rest on the wall, sticking.
    _, run = offline_run(replace(SCENARIOS['wall_slip'], bridge={}), open_loop=True)
    slips = slip_intervals(run)
    rounded = [(round(float(a), 2), round(float(b), 2)) for a, b in slips]
    print(f'wall_slip, open loop: slips (s) {rounded}')
    assert slips
    assert all(b - a < MAX_BRIEF_SLIP for a, b in slips)
    assert run.modes[-1] == 'stick'


def test_offline_feedback_reaches_the_goal_on_the_nominal_robot():
    # With half a period of command_lead the bridge's held torques are right to second order:
    # the tracking error stays below 0.1 mm and the end is within the tolerances with no
    # correction (measured 0.000 mm, 0.0000 degree).
    w, run = offline_run(SCENARIOS['nominal'], open_loop=False)
    assert float(np.linalg.norm(run.final.position - w.goal_position)) <= FEEDBACK_POSITION
    assert heading_error(run.final.heading, w.goal_heading) <= FEEDBACK_HEADING
    assert float(np.max(np.hypot(run.errors[:, 1], run.errors[:, 2]))) <= 0.1 * \
        FEEDBACK_POSITION
    assert set(run.modes) == {'stick'}


def contact_changes(messages):
    """Return the simulator's contact modes as [(stamp [ns], mode)], one entry per change."""
    changes = []
    for msg in messages:
        for status in msg.status:
            if status.name.endswith(': contact'):
                mode = status.message.split(':')[0]
                if not changes or changes[-1][1] != mode:
                    changes.append((stamp_ns(msg.header.stamp), mode))
    return changes


def run_goal(start_executable, scenario, control='feedback',
             real_time_factor=REAL_TIME_FACTOR):
    """Run the scenario's goal live; return (world, result, last odom, last truth, contacts)."""
    w = world(scenario)
    config = scenario.config_path()
    common = ['--ros-args', '--params-file', config]
    radius = w.believed.disk_radius
    probe = Probe(topics=('odom', 'goal_result', 'goal_status'), radius=radius)
    truth, diagnostics = [], []
    probe.node.create_subscription(Odometry, 'ground_truth',
                                   lambda m: truth.append(OdomSample(m, radius)), RELIABLE)
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append,
                                   RELIABLE)
    pusher = PushPublisher(probe.node)
    try:
        probe.watch(
            start_executable('simulator', *common, '-p', 'publish_clock:=true', '-p',
                             f'real_time_factor:={real_time_factor}', '-p',
                             f'lockstep_timeout:={LOCKSTEP_TIMEOUT}',
                             *scenario.node_arguments('simulator')),
            start_executable('command_bridge', *common, '-p', 'use_sim_time:=true',
                             *scenario.node_arguments('command_bridge')),
            start_executable('planner', *common, '-p', 'use_sim_time:=true', '-p',
                             'odom_timeout:=30.0', '-p', f'control:={control}',
                             *scenario.node_arguments('planner')))
        # The goal goes to a robot at rest: a heavier robot on the wall creeps until the
        # bridge's wheel integral has learnt its weight (within 0.2 s), and a goal that
        # arrives meanwhile has the planner brake a robot the bridge is still catching.
        probe.final_rest(round(HOLD_SETTLED * NS), 'the robot held at rest by the bridge')
        stamp = probe.send_goal(w.goal_position, w.goal_heading)
        executing = probe.result(stamp, ('EXECUTING',), timeout=TIMEOUT)
        push = push_window(scenario, w)
        if push is not None:
            pusher.arm(push_events(push, round(executing['plan_start'] * NS)))
            probe.spin_until(lambda: pusher.update(probe.odom[-1].stamp_ns), 'the push times',
                             TIMEOUT)
        result = probe.result(stamp, timeout=TIMEOUT)
        probe.spin_for(0.5)
    finally:
        probe.close()
    return (w, result, probe.odom[-1], (truth[-1] if truth else None),
            contact_changes(diagnostics))


@pytest.mark.ros
@pytest.mark.parametrize('name', ['heavier', 'push_back', 'wall_push_back', 'wall_heavier',
                                  'wall_slip'])
def test_feedback_reaches_the_goal_through_the_dynamic_graph(start_executable, name):
    w, result, final, _, contact = run_goal(start_executable, SCENARIOS[name])
    position = float(np.linalg.norm(final.position - w.goal_position))
    heading = heading_error(final.heading, w.goal_heading)
    print(f'{name}, feedback (live): {position * 1e3:.4f} mm, {math.degrees(heading):.4f} deg, '
          f'{result.get("corrections")} corrections, peak tracking error '
          f'{result.get("peak_tracking_error")}, contact modes {[m for _, m in contact]}')
    assert result['status'] == 'SUCCEEDED', result
    assert position <= FEEDBACK_POSITION
    assert heading <= FEEDBACK_HEADING


@pytest.mark.ros
def test_feedback_with_noisy_odometry_stays_near_the_goal(start_executable):
    w, result, _, truth, _ = run_goal(start_executable, SCENARIOS['noise'],
                                      real_time_factor=NOISY_REAL_TIME_FACTOR)
    assert truth is not None
    position = float(np.linalg.norm(truth.position - w.goal_position))
    heading = heading_error(truth.heading, w.goal_heading)
    print(f'noise, feedback (live): true end {position * 1e3:.4f} mm, '
          f'{math.degrees(heading):.4f} deg ({result["status"]}, '
          f'{result.get("corrections")} corrections)')
    # SUCCEEDED: the mean pose at rest was within the scenario's tolerances, half the bounds;
    # an ABORTED end is wherever the last attempt left the robot and meets the bounds by chance.
    assert result['status'] == 'SUCCEEDED', result
    assert position <= NOISY_POSITION
    assert heading <= NOISY_HEADING


@pytest.mark.ros
def test_the_wall_open_loop_slips_live_on_the_exact_bridge(start_executable):
    # The slip scenario's open loop through the live graph, with the bridge's default law (all
    # of the resistances compensated): the simulator's contact status shows the slips and the
    # robot ends sticking, far from the goal (measured: slips of 1.37, 0.36 and 0.21 s, 1.8 m
    # off; the live start differs from the offline one by the idle time before the goal, so
    # the slips do too). With the scenario's bridge the law stays dissipative and neither mode
    # slips (the feedback test above).
    w, result, final, _, contact = run_goal(
        start_executable, replace(SCENARIOS['wall_slip'], bridge={}), control='open_loop')
    miss = float(np.linalg.norm(final.position - w.goal_position))
    slips = [(a / NS, b / NS) for (a, mode), (b, _) in zip(contact, contact[1:])
             if mode == 'slip']
    print(f'wall_slip, open loop (live, exact bridge): {miss * 1e3:.1f} mm, slips (s) '
          f'{[(round(a, 2), round(b - a, 2)) for a, b in slips]}, {result["status"]}')
    assert slips
    assert contact[-1][1] == 'stick'
    assert miss > OPEN_LOOP_MISS
