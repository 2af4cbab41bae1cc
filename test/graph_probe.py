"""
The test's own node for the simulator, planner and graph tests.

It runs in a private rclpy Context (so it never touches the global one other tests use),
records what the package's nodes publish and publishes what a user, RViz or a planner would.
Every wait spins until a condition holds, with a generous timeout, and fails with the
stderr of the processes under test.
"""

import json
import math
import subprocess
import sys
import time

from action_msgs.msg import GoalStatusArray
from geometry_msgs.msg import AccelStamped, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

#: What the graph tests follow.
GRAPH_TOPICS = ('odom', 'goal_result', 'goal_status', 'plan_trajectory')
#: Default wait [s]: generous, for two busy CI cores.
TIMEOUT = 60.0
NS = 1_000_000_000
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as rclpy's time source takes it: the newest message only, so never a backlog.
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def stamp_ns(stamp):
    """Return a builtin_interfaces Time as integer nanoseconds."""
    return stamp.sec * NS + stamp.nanosec


def set_stamp(header, ns):
    """Set header.stamp from integer nanoseconds."""
    header.stamp.sec, header.stamp.nanosec = divmod(int(ns), NS)


def quaternion_x_axis(q):
    """Return the x axis of a unit quaternion (x, y, z, w), computed here independently."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)])


def quaternion_z_axis(q):
    """Return the z axis of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)])


def quaternion_with_axes(x_axis, z_axis):
    """Return (x, y, z, w) of the rotation with columns x_axis, z_axis x x_axis, z_axis."""
    from scipy.spatial.transform import Rotation
    x_axis = np.asarray(x_axis, float) / np.linalg.norm(x_axis)
    z_axis = np.asarray(z_axis, float) / np.linalg.norm(z_axis)
    matrix = np.column_stack((x_axis, np.cross(z_axis, x_axis), z_axis))
    return Rotation.from_matrix(matrix).as_quat()


def describe(processes):
    """Return the stderr of ``processes`` (started by conftest's start_executable)."""
    return '\n'.join(p.describe() for p in processes)


def spin_until(executor, processes, condition, what, timeout=TIMEOUT):
    """
    Spin ``executor`` until ``condition()`` is true.

    Fail, with the stderr of ``processes``, if one of them exits first or after ``timeout`` [s].
    """
    deadline = time.monotonic() + timeout
    while not condition():
        for process in processes:
            assert process.poll() is None, f'{process.name} exited\n' + describe(processes)
        assert time.monotonic() < deadline, f'timed out waiting for {what}\n' + \
            describe(processes)
        executor.spin_once(timeout_sec=0.01)


class OdomSample:
    """One odometry message, unpacked: wall receipt time, stamp, pose, rates."""

    def __init__(self, msg, radius):
        self.wall = time.monotonic()
        self.stamp_ns = stamp_ns(msg.header.stamp)
        self.frame_id = msg.header.frame_id
        self.child_frame_id = msg.child_frame_id
        p = msg.pose.pose.position
        self.position = np.array([p.x, p.y, p.z])
        self.heading = quaternion_x_axis(msg.pose.pose.orientation)
        self.normal = quaternion_z_axis(msg.pose.pose.orientation)
        t = msg.twist.twist
        self.angular = np.array([t.angular.x, t.angular.y, t.angular.z])
        self.linear = np.array([t.linear.x, t.linear.y, t.linear.z])
        self.rolling_rate = t.linear.x / radius
        self.steering_rate = t.angular.z

    def at_rest(self, tolerance=1e-6):
        """Whether both rates are below ``tolerance`` [rad/s]."""
        return max(abs(self.rolling_rate), abs(self.steering_rate)) <= tolerance


class Probe:
    """
    A node in its own context, optionally in a namespace, subscribed to ``topics``.

    Subscribe only to what a test uses: under sim time at 10 x real time the simulator
    publishes about 1000 messages per second on each of odom, pose and joint_states.
    """

    def __init__(self, namespace='', radius=0.2, name='graph_probe', topics=GRAPH_TOPICS):
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, namespace=namespace, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.radius = radius
        self.processes = []
        self.odom = []
        self.commands = []
        self.results = []
        self.statuses = []
        self.paths = []
        self.trajectories = []
        self.joint_states = []
        self.poses = []
        self.clock = []
        node = self.node
        subscriptions = {
            'odom': (Odometry, lambda m: self.odom.append(OdomSample(m, self.radius)),
                     DEEP),
            'cmd_accel': (AccelStamped, self.commands.append, DEEP),
            'goal_result': (String, lambda m: self.results.append(json.loads(m.data)),
                            LATCHED),
            'goal_status': (GoalStatusArray, self.statuses.append, LATCHED),
            'plan': (Path, self.paths.append, LATCHED),
            'plan_trajectory': (JointTrajectory, self.trajectories.append, LATCHED),
            'joint_states': (JointState, self.joint_states.append, DEEP),
            'pose': (PoseStamped, self.poses.append, DEEP),
            '/clock': (Clock, lambda m: self.clock.append((time.monotonic(),
                                                           stamp_ns(m.clock))), BEST_EFFORT),
        }
        for topic in topics:
            kind, callback, qos = subscriptions[topic]
            node.create_subscription(kind, topic, callback, qos)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', RELIABLE)
        self.cmd_pub = node.create_publisher(AccelStamped, 'cmd_accel', RELIABLE)
        self.odom_pub = node.create_publisher(Odometry, 'odom', RELIABLE)
        self.initial_pub = node.create_publisher(PoseWithCovarianceStamped, 'initialpose',
                                                 RELIABLE)
        self._goal_count = 0

    def close(self):
        """Destroy the node and shut its context down."""
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def watch(self, *processes):
        """Fail waits early, with their stderr, if any of these processes exits."""
        self.processes.extend(processes)

    def describe(self):
        """Return the stderr of the watched processes, for assertion messages."""
        return describe(self.processes)

    def spin_until(self, condition, what, timeout=TIMEOUT):
        """Spin until ``condition()`` is true; fail after ``timeout`` s."""
        spin_until(self.executor, self.processes, condition, what, timeout)

    def spin_for(self, seconds):
        """Spin for ``seconds`` of wall time (only to let something *not* happen)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_odom(self, count=1, what='odometry'):
        """Wait for ``count`` new odom messages; return the last."""
        start = len(self.odom)
        self.spin_until(lambda: len(self.odom) >= start + count, what)
        return self.odom[-1]

    def wait_subscribers(self, publisher, what):
        """Wait until ``publisher`` has a subscriber."""
        self.spin_until(lambda: publisher.get_subscription_count() > 0, what)

    def send_goal(self, position, heading=None, orientation=None, frame='odom',
                  normal=(0.0, 0.0, 1.0)):
        """Publish a goal; return its stamp (ns), which identifies it in goal_result."""
        self.wait_subscribers(self.goal_pub, 'the planner on goal_pose')
        msg = PoseStamped()
        msg.header.frame_id = frame
        self._goal_count += 1
        stamp = time.time_ns() + self._goal_count
        set_stamp(msg.header, stamp)
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = \
            (float(c) for c in position)
        if orientation is None:
            h = np.asarray(heading, float)
            n = np.asarray(normal, float)
            orientation = quaternion_with_axes(h - (h @ n) / (n @ n) * n, n)
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in orientation)
        self.goal_pub.publish(msg)
        return stamp

    def result(self, goal_stamp, statuses=('SUCCEEDED', 'ABORTED', 'CANCELED'),
               timeout=TIMEOUT):
        """Wait for the goal's goal_result with one of ``statuses``; return it."""
        key = {'sec': goal_stamp // NS, 'nanosec': goal_stamp % NS}

        def find():
            return next((r for r in self.results
                         if r['goal_stamp'] == key and r['status'] in statuses), None)

        self.spin_until(lambda: find() is not None, f'goal result {statuses}', timeout)
        return find()

    def send_command(self, u1, u2, at_ns=0, frame='base_link'):
        """Publish a timed AccelStamped (stamp 0: on arrival)."""
        msg = AccelStamped()
        msg.header.frame_id = frame
        set_stamp(msg.header, at_ns)
        msg.accel.angular.y = float(u1)
        msg.accel.angular.z = float(u2)
        self.cmd_pub.publish(msg)

    def final_rest(self, after_ns, what='the disk at rest'):
        """Wait for an odom stamped after ``after_ns`` at rest; return it."""
        self.spin_until(lambda: self.odom and self.odom[-1].stamp_ns >= after_ns
                        and self.odom[-1].at_rest(), what)
        return self.odom[-1]


def heading_error(a, b):
    """Return the angle between two directions [rad], computed with atan2."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def refusal_line(ros_env, node, params):
    """
    Start ``node`` with ``-p`` ``params``; assert it exits 1 with one line; return that line.

    The line must read ``<node>: invalid ...`` (a parameter refused at start-up).
    """
    args = [sys.executable, '-m', f'rolling_disk_ros.nodes.{node}', '--ros-args']
    for param in params:
        args += ['-p', param]
    proc = subprocess.run(args, env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'{node}: invalid '), proc.stderr
    return lines[0]
