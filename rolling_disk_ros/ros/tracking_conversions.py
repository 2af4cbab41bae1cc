"""
Messages of the closed loop: the planner's tracking error, the simulator's noisy odometry.

- ``tracking_error`` (geometry_msgs/Vector3Stamped, frame ``base_link``, stamped with the time
  the command computed from it takes effect): ``vector.x`` = along-track error [m] (the
  reference ahead: > 0), ``vector.y`` = cross-track error [m] (the reference to the left:
  > 0), ``vector.z`` = heading error [rad] in (-pi, pi] (the reference heading's angle about
  the surface normal from the disk's heading), as
  :class:`~rolling_disk_ros.core.tracking_errors.TrackingError` defines them.
"""

import math

from geometry_msgs.msg import Vector3Stamped
from rolling_disk_ros.core.tracking_errors import TrackingError
from rolling_disk_ros.ros.conversions import ns_to_time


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
