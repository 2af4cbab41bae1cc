"""
``phase_time: auto`` in the live graph: the planner picks a T the bridge reports feasible.

The paper's flat maneuver turned into a climb up a vertical wall (gravity [0, -9.81, 0] on the
plane z = 0) for a 2 kg robot with mu 0.5, a 60 N magnet and 6 N m of wheel torque. One YAML
file with the robot's parameters configures both the planner and the bridge. The expected T is
the closed form of the magnet's binding constraint, computed here.
"""

import functools
import json
import math
import os
import re

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
import graph_probe
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLAT_CONFIG = os.path.join(REPO, 'config', 'flat.yaml')
TIMEOUT = 120.0
G = 9.81
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Appended to config/flat.yaml's parameters, whose phase_time becomes auto. (One file: rcl does
#: not let a later params file or -p turn an earlier file's double into the string 'auto'.)
ROBOT_YAML = """\
    phase_time_margin: 0.1
    mass: 2.0
    friction_coefficient: 0.5
    safety_factor: 1.25
    gravity: [0.0, -9.81, 0.0]
    max_magnet_force: {magnet}
    max_wheel_torque: 6.0
    max_steer_torque: 2.0
"""

#: The simulator owns time, 4 x real time; the planner tolerates odometry pauses of a loaded
#: machine (a params file beats -p, so this goes in the file).
SIM_TIME_YAML = """\
/**/simulator:
  ros__parameters:
    publish_clock: true
    real_time_factor: 4.0
/**/planner:
  ros__parameters:
    odom_timeout: 10.0
"""


def closed_form_phase_time():
    """Return T at which SF m |a d + g e_y| / mu = 0.9 x 60 N, a = 4 L / T^2, d = (1, 2)/sqrt5."""
    reach = 0.5 * 0.9 * 60.0 / (1.25 * 2.0)
    b = 2.0 * G * 2.0 / math.sqrt(5.0)
    a = (-b + math.sqrt(b * b - 4.0 * (G * G - reach * reach))) / 2.0
    return math.sqrt(4.0 * math.sqrt(125.0) / a)


def run_graph(start_executable, tmp_path, magnet):
    """Run simulator, planner and bridge on the wall; send the goal; return what was seen."""
    with open(FLAT_CONFIG) as f:
        # The example's robot (its mass) gives way to this test's.
        flat = re.sub(r'^ *mass: .*\n', '', f.read(), flags=re.MULTILINE)
    assert 'phase_time: 2.0\n' in flat
    config = tmp_path / 'wall.yaml'
    config.write_text(flat.replace('phase_time: 2.0\n', 'phase_time: auto\n' +
                                   ROBOT_YAML.format(magnet=magnet)) + SIM_TIME_YAML)
    common = ['--ros-args', '--params-file', str(config)]
    start_executable('simulator', *common)
    planner = start_executable('planner', *common, '-p', 'use_sim_time:=true')
    bridge = start_executable('command_bridge', *common, '-p', 'use_sim_time:=true',
                              '-p', 'diagnostic_period:=0.05')
    seen = {'diagnostics': [], 'torques': [], 'forces': [], 'results': [], 'plans': []}
    rclpy.init()
    node = rclpy.create_node('auto_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: seen['diagnostics'].extend(m.status), RELIABLE)
        node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 lambda m: seen['torques'].append(list(m.data)), RELIABLE)
        node.create_subscription(WrenchStamped, 'magnet/force',
                                 lambda m: seen['forces'].append(-m.wrench.force.z), RELIABLE)
        node.create_subscription(String, 'goal_result',
                                 lambda m: seen['results'].append(json.loads(m.data)), LATCHED)
        node.create_subscription(JointTrajectory, 'plan_trajectory',
                                 lambda m: seen['plans'].append(m), LATCHED)
        goal_pub = node.create_publisher(PoseStamped, 'goal_pose', RELIABLE)

        spin_until = functools.partial(graph_probe.spin_until, executor, (planner, bridge),
                                       timeout=TIMEOUT)

        # Until its first odometry the bridge holds with the worst-case force of any
        # orientation (above this test's cap); the bound is for the outputs with a state.
        spin_until(lambda: goal_pub.get_subscription_count() > 0
                   and any(s.name.endswith('actuation') and 'odometry' not in s.message
                           for s in seen['diagnostics'])
                   and 'waiting for goals' in planner.stderr(), 'the graph')
        seen['forces'].clear()
        seen['torques'].clear()
        goal = PoseStamped()
        goal.header.frame_id = 'odom'
        goal.pose.position.x, goal.pose.position.y = 5.0, 10.0
        goal.pose.orientation.w = 1.0          # heading +x, normal +z
        goal_pub.publish(goal)
        spin_until(lambda: any(r['status'] in ('SUCCEEDED', 'ABORTED')
                               for r in seen['results']), 'the outcome')
        # A little more of the bridge's view after the end.
        count = len(seen['torques'])
        spin_until(lambda: len(seen['torques']) > count + 20, 'outputs after the goal')
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    seen['planner_log'] = planner.stderr()
    return seen


def test_auto_phase_time_is_feasible_for_the_bridge_on_the_wall(start_executable, tmp_path):
    seen = run_graph(start_executable, tmp_path, 60.0)
    outcome = seen['results'][-1]
    assert outcome['status'] == 'SUCCEEDED', outcome
    plan = seen['plans'][-1]
    end = plan.points[-1].time_from_start
    phase_time = (end.sec + end.nanosec * 1e-9) / 3.0
    expected = closed_form_phase_time()
    assert expected * (1.0 - 1e-6) <= phase_time <= expected * 1.002, (phase_time, expected)
    assert 'phase_time auto: T = ' in seen['planner_log']
    # The bridge: never infeasible, never saturated, margin >= 0.1 - round-off, within limits.
    statuses = [s for s in seen['diagnostics'] if s.name.endswith('actuation')]
    assert len(statuses) > 50
    for status in statuses:
        assert 'infeasible' not in status.message and 'saturated' not in status.message, \
            status.message
    # The margin the plan keeps while its commands are in force (status 'ok'); the idle hold
    # before the goal arrives is not part of the plan.
    margins = [float(kv.value) for s in statuses if s.message == 'ok'
               for kv in s.values if kv.key == 'margin']
    assert len(margins) > 50
    assert min(margins) >= 0.1 - 1e-6, min(margins)
    assert max(seen['forces']) <= 0.9 * 60.0 * (1.0 + 1e-6)
    assert max(abs(t[0]) for t in seen['torques']) < 0.9 * 6.0
    print(f'auto T = {phase_time:.6g} s (closed form {expected:.6g} s), smallest margin '
          f'{min(margins):.4g}, peak magnet {max(seen["forces"]):.4g} N, peak wheel torque '
          f'{max(abs(t[0]) for t in seen["torques"]):.4g} N m')


def test_auto_phase_time_says_when_no_time_can_work(start_executable, tmp_path):
    seen = run_graph(start_executable, tmp_path, 40.0)
    outcome = seen['results'][-1]
    assert outcome['status'] == 'ABORTED', outcome
    assert 'no phase time can be feasible' in outcome['reason'], outcome
    assert 'max_magnet_force' in outcome['reason'], outcome
