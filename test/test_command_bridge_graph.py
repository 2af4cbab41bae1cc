"""
The whole graph on the paper's sphere under gravity: the magnet never below the requirement.

Simulator (owning sim time, faster than real time), planner and bridge run as separate
processes with config/sphere.yaml; this test sends the paper's goal and records odom, cmd_accel
and magnet/force. Every magnet/force sample carries the stamp of the odometry it was computed
from, so the test recomputes the requirement for exactly that state and the command in force
then, from the equations, independently of the bridge's code.
"""

import functools
import math
import os

from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
import graph_probe
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPHERE_CONFIG = os.path.join(REPO, 'config', 'sphere.yaml')
TIMEOUT = 120.0
G = np.array([0.0, 0.0, -9.81])
M, R_DISK, R_SPHERE, MU, SF = 2.0, 0.2, 2.0, 0.5, 1.25
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
SIM_TIME_YAML = """\
/**/simulator:
  ros__parameters:
    publish_clock: true
    real_time_factor: 2.0
/**/planner:
  ros__parameters:
    odom_timeout: 10.0
"""


def quaternion_matrix(q):
    """Return the rotation matrix of a quaternion (x, y, z, w)."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def requirement(odom, u1):
    """SF m (|a_t - g_t| / mu + g . n + v^2 / R), at least the holding force and 0."""
    p = odom.pose.pose.position
    x = np.array([p.x, p.y, p.z])
    o = odom.pose.pose.orientation
    gamma = quaternion_matrix(np.array([o.x, o.y, o.z, o.w]))[:, 0]
    n = x / np.linalg.norm(x)                     # the sphere's outward normal
    gamma = gamma - (gamma @ n) * n
    gamma /= np.linalg.norm(gamma)
    sigma = np.cross(n, gamma)
    v = odom.twist.twist.linear.x
    w_s = odom.twist.twist.angular.z
    a_t = R_DISK * u1 * gamma + v * w_s * sigma
    g_n = G @ n
    g_t = G - g_n * n
    moving = SF * M * (np.linalg.norm(a_t - g_t) / MU + g_n + v * v / R_SPHERE)
    holding = SF * M * (np.linalg.norm(g_t) / MU + g_n)
    return max(moving, holding, 0.0)


def stamp_ns(header):
    """Return a header's stamp in nanoseconds."""
    return header.stamp.sec * 10 ** 9 + header.stamp.nanosec


def test_sphere_maneuver_keeps_the_magnet_above_the_requirement(start_executable, tmp_path):
    # The simulator owns time at 2 x real time; the planner tolerates odometry pauses of a
    # loaded machine (a params file beats -p: this goes in a file).
    extra = tmp_path / 'sim_time.yaml'
    extra.write_text(SIM_TIME_YAML)
    common = ['--ros-args', '--params-file', SPHERE_CONFIG, '--params-file', str(extra)]
    start_executable('simulator', *common)
    planner = start_executable('planner', *common, '-p', 'use_sim_time:=true')
    bridge = start_executable('command_bridge', *common, '-p', 'use_sim_time:=true',
                              '-p', 'gravity:=[0.0, 0.0, -9.81]', '-p', 'mass:=2.0',
                              '-p', 'friction_coefficient:=0.5', '-p', 'safety_factor:=1.25',
                              '-p', 'max_magnet_force:=150.0',
                              '-p', 'magnet_saturation_force:=200.0',
                              '-p', 'max_wheel_torque:=20.0')
    rclpy.init()
    node = rclpy.create_node('graph_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    odoms, commands, forces, torques, results = {}, [], [], [], []
    try:
        node.create_subscription(Odometry, 'odom',
                                 lambda m: odoms.setdefault(stamp_ns(m.header), m), RELIABLE)
        node.create_subscription(AccelStamped, 'cmd_accel', lambda m: commands.append(
            (stamp_ns(m.header), m.accel.angular.y)), RELIABLE)
        node.create_subscription(WrenchStamped, 'magnet/force', lambda m: forces.append(
            (stamp_ns(m.header), -m.wrench.force.z)), RELIABLE)
        node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 lambda m: torques.append(list(m.data)), RELIABLE)
        node.create_subscription(String, 'goal_result', lambda m: results.append(m.data),
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        goal_pub = node.create_publisher(PoseStamped, 'goal_pose', RELIABLE)

        spin_until = functools.partial(graph_probe.spin_until, executor, (planner, bridge),
                                       timeout=TIMEOUT)

        spin_until(lambda: odoms and forces and goal_pub.get_subscription_count() > 0
                   and planner.stderr().count('waiting for goals'), 'the graph')
        goal = PoseStamped()
        goal.header.frame_id = 'odom'
        goal.pose.position.x, goal.pose.position.y = math.sqrt(2.0), -math.sqrt(2.0)
        # Heading (1, 1, 0)/sqrt2 with the normal +x/sqrt2 - y/sqrt2: the frame's quaternion.
        gamma = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
        n = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
        rotation = np.column_stack((gamma, np.cross(n, gamma), n))
        w = 0.5 * math.sqrt(1.0 + np.trace(rotation))
        goal.pose.orientation.w = w
        goal.pose.orientation.x = (rotation[2, 1] - rotation[1, 2]) / (4 * w)
        goal.pose.orientation.y = (rotation[0, 2] - rotation[2, 0]) / (4 * w)
        goal.pose.orientation.z = (rotation[1, 0] - rotation[0, 1]) / (4 * w)
        goal_pub.publish(goal)
        spin_until(lambda: any('SUCCEEDED' in r or 'ABORTED' in r for r in results),
                   'the outcome of the goal')
        assert 'SUCCEEDED' in results[-1], results[-1]
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()

    commands.sort()
    start = commands[0][0]
    end = commands[-1][0]
    checked = [0, 0, 0]
    worst = math.inf
    for stamp, force in forces:
        odom = odoms.get(stamp)
        if odom is None or not start <= stamp <= end:
            continue
        in_force = [u1 for t, u1 in commands if t <= stamp]
        need = requirement(odom, in_force[-1] if in_force else 0.0)
        assert force >= need * (1.0 - 1e-9) - 1e-9, (stamp, force, need)
        worst = min(worst, force - need)
        checked[min(int((stamp - start) / (2 * 10 ** 9)), 2)] += 1
    # Three phases of 2 s, the bridge at 100 Hz of sim time: many samples in each phase.
    assert min(checked) >= 20, (checked, len(forces), len(odoms))
    peak = max(requirement(odoms[s], [u for t, u in commands if t <= s][-1])
               for s, _ in forces if s in odoms and start <= s <= end)
    # The design notes: 25.9 N/kg at SF 1 just before the equator.
    assert peak == pytest.approx(SF * M * 25.9, rel=5e-3)
    assert all(math.isfinite(v) for t in torques for v in t)
    print(f'{sum(checked)} magnet samples checked, smallest slack {worst:.3g} N, peak requirement '
          f'{peak:.5g} N')
