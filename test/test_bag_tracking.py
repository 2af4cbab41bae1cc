"""
Analysis of the closed loop's topics: ``tracking_error`` and ``ground_truth`` in a bag.

The bag is written here with rosbags (not with the recorder) from known numbers: tracking
errors whose largest distance and heading are known in closed form, and a true final pose a
known distance and angle from the goal while the (noisy) odometry ends elsewhere.
"""

import math

from bag_builders import header, odometry, pose, topic_writer, TS, vector3, yaw_quaternion
import numpy as np
from rolling_disk_ros.bags.analysis import compute_metrics, load_run
from rolling_disk_ros.bags.reader import open_bag
from rosbags.rosbag2 import StoragePlugin, Writer

START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 20_000_000
TICKS = 101
#: The true final pose: 2 mm beside the goal, turned 0.2 degree.
TRUE_OFFSET = 2e-3
TRUE_TURN = math.radians(0.2)


def _odometry(stamp_ns, x, y, yaw):
    return odometry(stamp_ns, pose((x, y, 0.0), yaw_quaternion(yaw)))


def write_bag(path, with_tracking=True):
    """Write the run; return the tracking errors written, shape (TICKS, 3)."""
    t = np.arange(TICKS) * PERIOD_NS / 1e9
    errors = np.column_stack((3e-3 * np.sin(math.pi * t), -1e-3 * np.sin(2 * math.pi * t),
                              0.01 * np.exp(-t) * np.cos(3 * t)))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        names = {'odom': 'nav_msgs/msg/Odometry', 'goal_pose': 'geometry_msgs/msg/PoseStamped',
                 'ground_truth': 'nav_msgs/msg/Odometry'}
        if with_tracking:
            names['tracking_error'] = 'geometry_msgs/msg/Vector3Stamped'
        put = topic_writer(writer, names)
        put('goal_pose', START_NS, TS.types['geometry_msgs/msg/PoseStamped'](
            header=header(START_NS), pose=pose((1.0, 0.5, 0.0), yaw_quaternion(0.0))))
        for k in range(TICKS):
            stamp = START_NS + k * PERIOD_NS
            put('odom', stamp, _odometry(stamp, 1.0 + 5e-3, 0.5, 0.0))
            put('ground_truth', stamp, _odometry(stamp, 1.0, 0.5 + TRUE_OFFSET, TRUE_TURN))
            if with_tracking:
                put('tracking_error', stamp, TS.types['geometry_msgs/msg/Vector3Stamped'](
                    header=header(stamp, 'base_link'), vector=vector3(*errors[k])))
    return errors


def test_tracking_and_true_errors_from_a_bag(tmp_path):
    path = tmp_path / 'run'
    errors = write_bag(path)
    with open_bag(path) as bag:
        metrics = compute_metrics(load_run(bag))
    tracking = metrics['tracking_error']
    assert tracking['samples'] == TICKS
    # Largest hypot(along, cross) over the samples, and the heading's largest |value|: 0.01
    # at t = 0 (exp(-t) cos 3t decays).
    expected = max(math.hypot(a, c) for a, c, _ in errors)
    assert tracking['max_position_m'] == expected
    assert tracking['max_heading_rad'] == 0.01
    assert tracking['final'] == {'along_m': errors[-1, 0], 'cross_m': errors[-1, 1],
                                 'heading_rad': errors[-1, 2]}
    assert math.isclose(metrics['true_position_error_m'], TRUE_OFFSET, rel_tol=1e-9)
    assert math.isclose(metrics['true_heading_error_rad'], TRUE_TURN, rel_tol=1e-9)
    # The odometry's own error is the measured one, 5 mm.
    assert math.isclose(metrics['position_error_m'], 5e-3, rel_tol=1e-9)


def test_without_tracking_error_there_is_none(tmp_path):
    path = tmp_path / 'run'
    write_bag(path, with_tracking=False)
    with open_bag(path) as bag:
        metrics = compute_metrics(load_run(bag))
    assert metrics['tracking_error'] is None
    assert metrics['true_position_error_m'] is not None
