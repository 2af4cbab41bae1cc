"""
Fuzzing the planner's subscribed topics over real DDS, with the simulator running.

Hypothesis (seeded: derandomized, no example database, no shrinking) generates batches of
adversarial ``goal_pose`` and ``odom`` messages: NaN, infinities, 1e308 and denormals in every
number, zero and non-unit quaternions, empty, foreign and absurd frames, stamps from the far
past to the far future (also negative and non-normalised), duplicates and bursts; in between
the simulator's own odometry keeps coming. Afterwards the planner must still be running, every
number it published (``cmd_accel``, ``plan``, ``plan_trajectory``, the ``goal_result`` JSON)
must be finite, and a valid goal must still succeed, measured on the simulator's ``pose``.
"""

import json
import math
import os
import time

from geometry_msgs.msg import PoseStamped
from graph_probe import heading_error, Probe
from hypothesis import given, HealthCheck, Phase, settings, strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from std_msgs.msg import String

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLAT = os.path.join(REPO_ROOT, 'config', 'flat.yaml')
#: Batches of messages (hypothesis examples) and their largest size: about 1000 messages.
BATCHES = 50
BATCH_SIZE = 20
#: Wall time between messages and after each batch [s] (a gap lets the planner take each).
MESSAGE_GAP = 0.01
BATCH_GAP = 0.2
#: The final goal must end this close to where it was sent (the planner's own tolerances).
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = 1.745e-3
INT32 = 2 ** 31 - 1

SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, -0.0, 0.0, 1.0, 5.0, 1e15]
numbers = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-20.0, 20.0))
frames = st.sampled_from(['', 'odom', 'map', 'base_link', '/odom', 'odom ', 'x' * 1000,
                          '\u00f6dom'])
quaternions = st.one_of(
    st.sampled_from([(0.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0),
                     (1e-320, 0.0, 0.0, 0.0), (1e308, 1e308, 0.0, 0.0)]),
    st.tuples(numbers, numbers, numbers, numbers))


@st.composite
def stamps(draw):
    """Return (sec, nanosec): zero, now, far past or future, extremes, non-normalised."""
    now = time.time_ns() // 10 ** 9
    sec = draw(st.one_of(st.sampled_from([0, now, now + 1, now - 1, now + 10 ** 6, INT32,
                                          -INT32 - 1, 1]),
                         st.integers(-INT32 - 1, INT32)))
    nanosec = draw(st.one_of(st.sampled_from([0, 999_999_999, 2 ** 32 - 1]),
                             st.integers(0, 2 ** 32 - 1)))
    return sec, nanosec


@st.composite
def messages(draw):
    """
    Return (topic, message, repeats): a goal or an odometry message, sent 1 to 4 times.

    Half of them start from a plausible message (a goal or a pose at rest within 3 m, frame
    odom, stamped now) with at most two fields made adversarial, so that many goals are
    accepted and preempt each other while odometry is fuzzed; the others are adversarial
    throughout.
    """
    goal = draw(st.booleans())
    msg = PoseStamped() if goal else Odometry()
    pose = msg.pose if goal else msg.pose.pose
    now = time.time_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10 ** 9)
    msg.header.frame_id = 'odom'
    pose.position.x, pose.position.y = draw(st.tuples(st.floats(-3.0, 3.0),
                                                      st.floats(-3.0, 3.0)))
    yaw = draw(st.floats(-math.pi, math.pi))
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
    if not goal:
        msg.child_frame_id = 'base_link'
        msg.twist.twist.linear.x = draw(st.sampled_from([0.0, 0.0, 0.1, -2.0]))
    fields = ['stamp', 'frame', 'x', 'y', 'z', 'orientation'] + \
        ([] if goal else ['speed', 'steering', 'child', 'twist'])
    plausible = draw(st.booleans())
    for name in draw(st.lists(st.sampled_from(fields), max_size=2)) if plausible else fields:
        if name == 'stamp':
            msg.header.stamp.sec, msg.header.stamp.nanosec = draw(stamps())
        elif name == 'frame':
            msg.header.frame_id = draw(frames)
        elif name in 'xyz':
            setattr(pose.position, name, draw(numbers))
        elif name == 'orientation':
            o = pose.orientation
            o.x, o.y, o.z, o.w = draw(quaternions)
        elif name == 'speed':
            msg.twist.twist.linear.x = draw(numbers)
        elif name == 'steering':
            msg.twist.twist.angular.z = draw(numbers)
        elif name == 'child':
            msg.child_frame_id = draw(frames)
        else:
            twist = msg.twist.twist
            twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y = \
                draw(st.tuples(*[numbers] * 4))
    return 'goal' if goal else 'odom', msg, draw(st.integers(1, 4))


def all_finite(value):
    """Whether every number in a JSON value is finite."""
    if isinstance(value, dict):
        return all(all_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(all_finite(v) for v in value)
    return not isinstance(value, float) or math.isfinite(value)


def test_fuzzed_goals_and_odometry_harm_nothing(start_executable):
    probe = Probe(topics=('cmd_accel', 'plan', 'plan_trajectory', 'goal_result', 'pose'))
    raw_results = []
    probe.node.create_subscription(String, 'goal_result', lambda m: raw_results.append(m.data),
                                   10)
    try:
        args = ['--ros-args', '--params-file', FLAT]
        simulator = start_executable('simulator', *args)
        planner = start_executable('planner', *args, '-p', 'odom_timeout:=10.0')
        probe.watch(simulator, planner)
        probe.spin_until(lambda: probe.poses, 'the simulator')
        probe.wait_subscribers(probe.goal_pub, 'the planner on goal_pose')
        probe.spin_until(lambda: probe.odom_pub.get_subscription_count() > 0, 'odom matched')
        sent = []

        @settings(max_examples=BATCHES, derandomize=True, database=None, deadline=None,
                  phases=(Phase.explicit, Phase.generate),
                  suppress_health_check=list(HealthCheck))
        @given(st.lists(messages(), min_size=5, max_size=BATCH_SIZE))
        def publish_batch(batch):
            for topic, msg, repeats in batch:
                for _ in range(repeats):  # duplicates come as a burst
                    (probe.goal_pub if topic == 'goal' else probe.odom_pub).publish(msg)
                    sent.append(topic)
                probe.spin_for(MESSAGE_GAP)
            probe.spin_for(BATCH_GAP)  # the simulator's odometry alone for a while

        publish_batch()
        probe.spin_for(1.0)
        # Hundreds of messages of both kinds went out (50 batches of 5 to BATCH_SIZE; the
        # derandomized draw gives about 800).
        assert len(sent) > 600 and {'goal', 'odom'} <= set(sent), len(sent)
        assert planner.poll() is None, planner.describe()
        # The planner took the goals (a reply to most), some were accepted and preempted.
        statuses = [json.loads(text)['status'] for text in raw_results]
        assert len(statuses) > sent.count('goal') // 2, len(statuses)
        assert 'CANCELED' in statuses and 'EXECUTING' in statuses, set(statuses)
        assert 'Traceback' not in planner.stderr() and 'Warning' not in planner.stderr()

        # Every number published is finite (and commands within max_acceleration).
        for c in probe.commands:
            u = (c.accel.angular.y, c.accel.angular.z)
            assert all(math.isfinite(v) and abs(v) <= 1000.0 for v in u), u
        for path in probe.paths:
            for p in path.poses:
                values = [p.pose.position.x, p.pose.position.y, p.pose.position.z,
                          p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                          p.pose.orientation.w]
                assert all(math.isfinite(v) for v in values), values
        for trajectory in probe.trajectories:
            for point in trajectory.points:
                values = [*point.positions, *point.velocities, *point.accelerations]
                assert all(math.isfinite(v) for v in values), values
        for text in raw_results:
            assert all_finite(json.loads(text)), text

        # A valid goal still succeeds: 0.5 m ahead of wherever the disk is, heading +x.
        probe.poses.clear()
        probe.spin_until(lambda: probe.poses, 'a pose from the simulator')
        p = probe.poses[-1].pose.position
        goal = (p.x + 0.5, p.y, 0.0)
        result = probe.result(probe.send_goal(goal, (1.0, 0.0, 0.0)), timeout=60.0)
        assert result['status'] == 'SUCCEEDED', result
        probe.poses.clear()
        probe.spin_until(lambda: probe.poses, 'a pose after the goal')
        last = probe.poses[-1].pose
        position = np.array([last.position.x, last.position.y, last.position.z])
        assert np.linalg.norm(position - goal) <= POSITION_TOLERANCE, position
        q = last.orientation
        heading = [1.0 - 2.0 * (q.y * q.y + q.z * q.z), 2.0 * (q.x * q.y + q.z * q.w),
                   2.0 * (q.x * q.z - q.y * q.w)]
        assert heading_error(heading, (1.0, 0.0, 0.0)) <= HEADING_TOLERANCE, heading
    finally:
        probe.close()
