"""
Messages of the closed loop: the planner's tracking error, the simulator's noisy odometry.

- ``tracking_error`` (geometry_msgs/Vector3Stamped, frame ``base_link``, stamped with the time
  the command computed from it takes effect): ``vector.x`` = along-track error [m] (the
  reference ahead: > 0), ``vector.y`` = cross-track error [m] (the reference to the left:
  > 0), ``vector.z`` = heading error [rad] in (-pi, pi] (the reference heading's angle about
  the surface normal from the disk's heading), as
  :class:`~rolling_disk_ros.core.planning.tracking_errors.TrackingError` defines them.
- The simulator's noisy ``odom`` (:func:`noisy_odometry`): the pose moved by
  :class:`~rolling_disk_ros.core.robot.odometry_noise.OdometryNoise`, the twist unchanged.
"""

import copy
import math
from typing import Dict, Optional

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from rolling_disk_ros.core.model.frames import matrix_from_quaternion
from rolling_disk_ros.core.planning.tracking_errors import TrackingError
from rolling_disk_ros.core.robot.odometry_noise import MAX_HEADING_STD, MAX_POSITION_STD, \
    OdometryNoise
from rolling_disk_ros.ros.conversions import ns_to_time, pose_from_core, pose_to_core
from rolling_disk_ros.ros.parameters import NodeParameter

#: The simulator's odometry noise parameters (0 and 0: no noise, no ground_truth).
ODOMETRY_NOISE = (
    NodeParameter('odom_position_noise', 0.0,
                  'standard deviation of each tangent component of the position error on odom '
                  '(with noise, ground_truth carries the true state)', 'm', 0.0,
                  MAX_POSITION_STD, read_only=True),
    NodeParameter('odom_heading_noise', 0.0,
                  'standard deviation of the heading error on odom, about the normal', 'rad',
                  0.0, MAX_HEADING_STD, read_only=True),
    NodeParameter('odom_noise_seed', 0, 'seed of the odometry noise', '', 0, 2**31 - 1,
                  read_only=True),
)


def odometry_noise(p: Dict[str, object]) -> Optional[OdometryNoise]:
    """Return the noise the parameters ask for, or None without any."""
    noise = OdometryNoise(float(p['odom_position_noise']), float(p['odom_heading_noise']),
                          int(p['odom_noise_seed']))
    return noise if noise.enabled else None


def tracking_error_message(error: TrackingError, stamp_ns: int,
                           frame_id: str) -> Vector3Stamped:
    """
    Return the tracking error as a Vector3Stamped (x along, y cross [m], z heading [rad]).

    Raises
    ------
    ValueError
        A component is not finite (nothing to publish).

    """
    values = (error.along, error.cross, error.heading)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f'tracking error {values} is not finite')
    msg = Vector3Stamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in values)
    return msg


def noisy_odometry(msg: Odometry, noise: OdometryNoise) -> Odometry:
    """
    Return a copy of ``msg`` whose pose carries the noise's position and heading errors.

    The twist and the covariances are kept; the orientation stays (heading, n x heading, n)
    with the true normal n.

    Raises
    ------
    ValueError
        The pose of ``msg`` is not finite (nothing to publish).

    """
    position, heading = pose_to_core(msg.pose.pose)
    q = msg.pose.pose.orientation
    normal = matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 2]
    measured, turned = noise.perturb(position, heading, normal)
    noisy = copy.deepcopy(msg)
    noisy.pose.pose = pose_from_core(measured, turned, normal)
    return noisy
