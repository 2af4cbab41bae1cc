"""
Closed loop through the live graph with the bridge and the dynamic simulator.

Planner (feedback or open loop), command bridge and the dynamic simulator (``model: dynamic``,
lockstep with the bridge), on config/closed_loop_flat.yaml.

Scenarios (issue 10): the robot weighs 2.5 kg while the bridge believes 2.0 kg; a 3 N
sideways push for 1 s in the middle of the roll (the simulator's ``disturbance``); odometry
noise of 1 mm and 0.1 degree. The open loop misses the goal by more than 5 mm (the torques
are a zero-order hold and the mass is wrong); the feedback, with its final corrections, ends
within 1 mm and 0.1 degree on the simulator's odometry; with the noise, the true final pose
(``ground_truth``) stays within 3 mm and 0.3 degree. The goal is the config's, measured
independently of the planner (its goal_result is only read for the plan's timing).
"""

import math
import os

from geometry_msgs.msg import WrenchStamped
from graph_probe import heading_error, NS, OdomSample, Probe, RELIABLE
from nav_msgs.msg import Odometry
import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPO_ROOT, 'config', 'closed_loop_flat.yaml')
GOAL = np.array([1.0, 0.5, 0.0])
GOAL_HEADING = np.array([1.0, 0.0, 0.0])
RADIUS = 0.05
#: The bridge's output rate and the simulator's lockstep [Hz of sim time].
CONTROL_RATE = 100.0
#: Wall time the simulator waits for the bridge at a tick [s].
LOCKSTEP_TIMEOUT = 60.0
#: Sim seconds per wall second asked for: slow, so that the planner keeps up on two cores.
REAL_TIME_FACTOR = 2.0
#: Wall time allowed for a goal, corrections included [s].
TIMEOUT = 400.0
#: Acceptance (issue 10).
OPEN_LOOP_MISS = 5e-3
FEEDBACK_POSITION = 1e-3
FEEDBACK_HEADING = math.radians(0.1)
NOISY_POSITION = 3e-3
NOISY_HEADING = math.radians(0.3)
PUSH = 3.0


def start_graph(start_executable, control, *simulator):
    """Start the dynamic simulator (lockstep), the bridge and the planner on sim time."""
    common = ['--ros-args', '--params-file', CONFIG]
    processes = [
        start_executable('simulator', *common, '-p', 'model:=dynamic', '-p',
                         'publish_clock:=true', '-p', f'real_time_factor:={REAL_TIME_FACTOR}',
                         '-p', f'lockstep_period:={1.0 / CONTROL_RATE}', '-p',
                         f'lockstep_timeout:={LOCKSTEP_TIMEOUT}',
                         *(arg for p in simulator for arg in ('-p', p))),
        start_executable('command_bridge', *common, '-p', 'use_sim_time:=true', '-p',
                         f'publish_rate:={CONTROL_RATE}'),
        start_executable('planner', *common, '-p', 'use_sim_time:=true', '-p',
                         'odom_timeout:=30.0', '-p', f'control:={control}', '-p',
                         'max_corrections:=3')]
    return processes


def run_goal(start_executable, control, *simulator, push=False):
    """Run the config's goal; return (goal_result, last odom, last ground_truth or None)."""
    probe = Probe(topics=('odom', 'goal_result', 'goal_status'))
    truth = []
    probe.node.create_subscription(Odometry, 'ground_truth',
                                   lambda m: truth.append(OdomSample(m, RADIUS)), RELIABLE)
    disturbance = probe.node.create_publisher(WrenchStamped, 'disturbance', RELIABLE)
    try:
        probe.watch(*start_graph(start_executable, control, *simulator))
        probe.wait_odom(what='odometry from the simulator')
        stamp = probe.send_goal(GOAL, GOAL_HEADING)
        executing = probe.result(stamp, ('EXECUTING',), timeout=TIMEOUT)
        if push:
            roll = next(p for p in executing['phases'] if p['kind'] == 'roll')
            # Sideways: the start tangent of the roll (the heading after the first turn).
            direction = GOAL - 0.0
            direction /= np.linalg.norm(direction)
            side = np.cross([0.0, 0.0, 1.0], direction) * PUSH
            begin_ns = round((executing['plan_start'] + roll['start'] + roll['duration'] / 2
                              - 0.5) * NS)
            for force, at_ns in ((side, begin_ns), (np.zeros(3), begin_ns + NS)):
                probe.spin_until(lambda: probe.odom[-1].stamp_ns >= at_ns, 'the push time',
                                 TIMEOUT)
                msg = WrenchStamped()
                msg.header.frame_id = 'odom'
                msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = \
                    (float(c) for c in force)
                disturbance.publish(msg)
        result = probe.result(stamp, timeout=TIMEOUT)
        probe.spin_for(0.5)
    finally:
        probe.close()
    return result, probe.odom[-1], (truth[-1] if truth else None)


def errors(sample):
    """Return the position [m] and heading [rad] errors of an odom sample to the goal."""
    return (float(np.linalg.norm(sample.position - GOAL)),
            heading_error(sample.heading, GOAL_HEADING))


def test_heavier_robot_open_loop_misses(start_executable):
    result, final, _ = run_goal(start_executable, 'open_loop', 'plant.mass:=2.5')
    position, heading = errors(final)
    print(f'open loop, 2.5 kg for 2.0 kg: {position:.4e} m, {math.degrees(heading):.4f} deg')
    assert result['status'] == 'ABORTED', result
    assert position > OPEN_LOOP_MISS


@pytest.mark.parametrize('scenario', ['heavier', 'push'])
def test_feedback_reaches_the_goal(start_executable, scenario):
    plant = ('plant.mass:=2.5',) if scenario == 'heavier' else ()
    result, final, _ = run_goal(start_executable, 'feedback', *plant,
                                push=scenario == 'push')
    position, heading = errors(final)
    print(f'feedback, {scenario}: {position:.4e} m, {math.degrees(heading):.4f} deg, '
          f'{result.get("corrections")} corrections, peak tracking error '
          f'{result.get("peak_tracking_error")}')
    assert result['status'] == 'SUCCEEDED', result
    assert position <= FEEDBACK_POSITION
    assert heading <= FEEDBACK_HEADING


def test_feedback_with_noisy_odometry_stays_near_the_goal(start_executable):
    result, _, truth = run_goal(start_executable, 'feedback', 'plant.mass:=2.5',
                                'odom_position_noise:=0.001',
                                f'odom_heading_noise:={math.radians(0.1)}')
    assert truth is not None
    position, heading = errors(truth)
    print(f'feedback, noise 1 mm and 0.1 deg: true end {position:.4e} m, '
          f'{math.degrees(heading):.4f} deg ({result["status"]}, '
          f'{result.get("corrections")} corrections)')
    assert position <= NOISY_POSITION
    assert heading <= NOISY_HEADING
