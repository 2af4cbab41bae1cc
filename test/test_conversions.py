"""Message conversions (ros.conversions) against independent closed forms; no graph needed."""

import math

from geometry_msgs.msg import AccelStamped
from graph_probe import quaternion_x_axis, quaternion_z_axis
import numpy as np
import pytest

from rolling_disk_ros.core.base.limits import MAX_COORDINATE, MAX_RATE, MotionLimits
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface
from rolling_disk_ros.ros.conversions import accel_command, checked_command, goal_pose, \
    goal_status_array, joint_state_from_state, joint_trajectory_from_plan, ns_to_time, \
    odometry_from_state, path_from_samples, state_from_odometry, time_to_ns, valid_stamp_ns

R = 0.2
NS = 1_000_000_000


@pytest.mark.parametrize('ns', [0, 1, NS - 1, NS, 1_797_062_491_309_902_008])
def test_time_round_trip(ns):
    stamp = ns_to_time(ns)
    assert stamp.sec == ns // NS and stamp.nanosec == ns % NS
    assert time_to_ns(stamp) == ns


def test_stamps_with_nanosec_beyond_a_second_are_not_valid_times():
    assert valid_stamp_ns(ns_to_time(5 * NS + NS - 1)) == 6 * NS - 1
    stamp = ns_to_time(0)
    stamp.sec, stamp.nanosec = 2 ** 31 - 1, 2 ** 32 - 1
    with pytest.raises(ValueError, match='nanosec = 4294967295 is not below 1e9'):
        valid_stamp_ns(stamp)
    # It would come back out as 2**31 + 3 seconds, beyond what a Time's int32 holds.
    assert ns_to_time(time_to_ns(stamp)).sec > 2 ** 31 - 1


def test_odometry_on_a_sphere():
    # On a sphere of radius 2: kappa_n = 1/2 along every tangent, geodesic torsion 0, so the
    # body twist is (0, r w_r / 2, w_s); the pose's z axis is the outward normal.
    sphere = make_surface('sphere', {'radius': 2.0})
    position = np.array([0.0, 2.0 * math.sin(0.3), 2.0 * math.cos(0.3)])
    normal = position / 2.0
    heading = np.array([1.0, 0.0, 0.0])
    state = DiskState(position, heading, 3.0, -0.4)
    msg = odometry_from_state(sphere, R, state, 12 * NS + 5, 'odom', 'base_link')
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    assert time_to_ns(msg.header.stamp) == 12 * NS + 5
    twist = msg.twist.twist
    np.testing.assert_allclose([twist.angular.x, twist.angular.y, twist.angular.z],
                               [0.0, R * 3.0 / 2.0, -0.4], atol=1e-15)
    np.testing.assert_allclose([twist.linear.x, twist.linear.y, twist.linear.z],
                               [R * 3.0, 0.0, 0.0], atol=1e-15)
    orientation = msg.pose.pose.orientation
    np.testing.assert_allclose(quaternion_x_axis(orientation), heading, atol=1e-15)
    np.testing.assert_allclose(quaternion_z_axis(orientation), normal, atol=1e-15)
    back = state_from_odometry(msg, R)
    np.testing.assert_allclose(back.position, position, atol=0.0)
    np.testing.assert_allclose(back.heading, heading, atol=1e-15)
    assert back.rolling_rate == pytest.approx(3.0, rel=1e-15)
    assert back.steering_rate == -0.4


def test_non_finite_odometry_is_refused():
    plane = make_surface('plane', {})
    msg = odometry_from_state(plane, R, DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0])), 0,
                              'odom', 'base_link')
    msg.twist.twist.linear.x = math.nan
    with pytest.raises(ValueError):
        state_from_odometry(msg, R)
    # A finite but absurd rate (the reported 1e20) is refused too, naming the bound.
    msg.twist.twist.linear.x = 1e20
    with pytest.raises(ValueError, match=f'beyond {MAX_RATE:g} rad/s'):
        state_from_odometry(msg, R)
    msg.twist.twist.linear.x = 0.0
    msg.pose.pose.position.x = 2.0 * MAX_COORDINATE
    with pytest.raises(ValueError, match='working range'):
        state_from_odometry(msg, R)
    msg.pose.pose.position.x = 0.0
    msg.pose.pose.orientation.w = math.inf
    with pytest.raises(ValueError):
        state_from_odometry(msg, R)


def test_commands():
    msg = accel_command(1.5, -2.5, 3 * NS, 'base_link')
    assert isinstance(msg, AccelStamped) and msg.header.frame_id == 'base_link'
    assert (msg.accel.angular.y, msg.accel.angular.z) == (1.5, -2.5)
    assert (msg.accel.linear.x, msg.accel.angular.x) == (0.0, 0.0)
    limits = MotionLimits(max_acceleration=2.5)
    assert checked_command(msg, 2 * NS, limits, NS) == (3 * NS, 1.5, -2.5)


@pytest.mark.parametrize('u1, u2, stamp_ns, named', [
    (math.nan, 0.0, 0, 'u1 = nan'),
    (0.0, -math.inf, 0, 'u2 = -inf'),
    (1e308, 0.0, 0, 'max_acceleration = 10'),
    (0.0, -10.5, 0, '|u2| = 10.5'),
    (1.0, 0.0, 5 * NS + 1, 'command_horizon = 3 s'),
    (1.0, 0.0, (2 ** 31 - 1) * NS, 'command_horizon'),
])
def test_commands_beyond_the_limits_are_refused_naming_value_and_limit(u1, u2, stamp_ns, named):
    # Now is 2 s, the horizon 3 s: a stamp up to 5 s passes, 1 ns later does not.
    limits = MotionLimits(max_acceleration=10.0)
    assert checked_command(accel_command(10.0, -10.0, 5 * NS, ''), 2 * NS, limits, 3 * NS) \
        == (5 * NS, 10.0, -10.0)
    with pytest.raises(ValueError, match=named.replace('|', r'\|')):
        checked_command(accel_command(u1, u2, stamp_ns, ''), 2 * NS, limits, 3 * NS)


@pytest.mark.parametrize('change', [
    {'position': np.array([math.nan, 0.0, 0.0])},
    {'position': np.array([2.0 * MAX_COORDINATE, 0.0, 0.0])},
    {'heading': np.array([math.inf, 0.0, 0.0])},
    {'rolling_rate': 2.0 * MAX_RATE},
    {'steering_rate': math.nan},
    {'roll_angle': math.inf},
])
def test_states_with_non_finite_or_absurd_numbers_are_not_converted(change):
    plane = make_surface('plane', {})
    fields = {'position': np.zeros(3), 'heading': np.array([1.0, 0.0, 0.0])}
    fields.update(change)
    state = DiskState(**fields)
    with pytest.raises(ValueError, match='not published'):
        odometry_from_state(plane, R, state, NS, 'odom', 'base_link')
    with pytest.raises(ValueError, match='not published'):
        joint_state_from_state(state, NS, ('roll_joint', 'steer_joint'))
    # The same pose with sane numbers converts.
    odometry_from_state(plane, R, DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]),
                                            MAX_RATE, -MAX_RATE), NS, 'odom', 'base_link')


def test_joint_state():
    state = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]), 2.0, -1.0, 10.0, 0.5)
    msg = joint_state_from_state(state, NS, ('roll_joint', 'steer_joint'))
    assert list(msg.name) == ['roll_joint', 'steer_joint']
    assert list(msg.position) == [10.0, 0.5] and list(msg.velocity) == [2.0, -1.0]


def test_plan_messages_of_the_flat_example():
    plane = make_surface('plane', {})
    plan = plan_maneuver(plane, R, np.zeros(3), np.array([0.0, 1.0, 0.0]),
                         np.array([5.0, 10.0, 0.0]), np.array([1.0, 0.0, 0.0]), 2.0)
    start = 100 * NS
    trajectory = joint_trajectory_from_plan(plan, start, 'base_link')
    assert list(trajectory.joint_names) == ['roll', 'steer']
    assert time_to_ns(trajectory.header.stamp) == start
    # A switch every T/2 = 1 s, and a final point at 3T.
    assert [time_to_ns(p.time_from_start) for p in trajectory.points] == \
        [k * NS for k in range(7)]
    # The paper's angles (section III): steer -atan(1/2), roll sqrt(125)/r,
    # steer -atan2(2, 1); the final point holds their sums, at rest, with zero input.
    last = trajectory.points[-1]
    assert last.positions[0] == pytest.approx(math.sqrt(125.0) / R, rel=1e-12)
    assert last.positions[1] == pytest.approx(-math.atan(0.5) - math.atan2(2.0, 1.0),
                                              rel=1e-12)
    np.testing.assert_allclose(last.velocities, [0.0, 0.0], atol=1e-12)
    assert list(last.accelerations) == [0.0, 0.0]
    # Phase 1 turns by -atan(1/2): u2 = 4 angle / T^2 = -atan(1/2) rad/s^2 first (T = 2 s).
    assert trajectory.points[0].accelerations[1] == pytest.approx(-math.atan(0.5), rel=1e-12)
    points = np.array([[0.0, 0.0, 0.0], [5.0, 10.0, 0.0]])
    headings = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    path = path_from_samples(plane, points, headings, np.array([0.0, 6.0]), start, 'odom')
    assert path.header.frame_id == 'odom' and len(path.poses) == 2
    end = path.poses[-1]
    assert time_to_ns(end.header.stamp) == start + 6 * NS
    assert (end.pose.position.x, end.pose.position.y) == pytest.approx((5.0, 10.0), abs=1e-9)
    np.testing.assert_allclose(quaternion_x_axis(end.pose.orientation), [1.0, 0.0, 0.0],
                               atol=1e-9)


@pytest.mark.parametrize('heading', [(1.0, 0.0, 0.0), (0.3, -2.0, 0.5), (0.0, 0.0, -1.0)])
def test_goal_pose_x_axis_is_the_heading(heading):
    msg = goal_pose([1.0, 2.0, 3.0], heading, 'odom', 7)
    assert msg.header.frame_id == 'odom' and time_to_ns(msg.header.stamp) == 7
    h = np.array(heading) / np.linalg.norm(heading)
    np.testing.assert_allclose(quaternion_x_axis(msg.pose.orientation), h, atol=1e-15)
    with pytest.raises(ValueError):
        goal_pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 'odom', 0)


def test_goal_status_array():
    msg = goal_status_array([(bytes(range(16)), 5 * NS + 1, 4)])
    (entry,) = msg.status_list
    assert bytes(entry.goal_info.goal_id.uuid) == bytes(range(16))
    assert time_to_ns(entry.goal_info.stamp) == 5 * NS + 1 and entry.status == 4
