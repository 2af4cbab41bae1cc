"""
TF: the ``odom -> base_link`` transform of the odometry, broadcast on ``/tf`` (REP 105).

``tf2_msgs`` comes with every ROS 2 install but not with the PyPI wheels; where it cannot be
imported, :class:`OdometryBroadcaster` says so once and publishes nothing, and the node runs on
without TF (odometry, pose and markers are unaffected: markers are in the odom frame).
"""

from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.parameters import NodeParameter

try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # a pip-only install: the ROS 2 wheels on PyPI do not have tf2_msgs
    TFMessage = None

#: The TF topic (absolute: one tree for all robots, told apart by their frame ids).
TF_TOPIC = '/tf'
#: Said once at start-up when tf2_msgs is missing.
TF_UNAVAILABLE = ('publish_tf is true but tf2_msgs cannot be imported (it comes with every '
                  'ROS 2 install, not with the PyPI wheels): no TF on /tf; odom, pose and '
                  'markers are published as usual')
#: The simulator's switch for TF.
PUBLISH_TF = NodeParameter('publish_tf', True,
                           'broadcast odom_frame_id -> base_frame_id on /tf at every odometry '
                           'message (needs tf2_msgs)', read_only=True)


def transform_from_odometry(odom: Odometry) -> TransformStamped:
    """Return the odometry's pose as the transform header.frame_id -> child_frame_id."""
    transform = TransformStamped()
    transform.header = odom.header
    transform.child_frame_id = odom.child_frame_id
    position, orientation = odom.pose.pose.position, odom.pose.pose.orientation
    transform.transform.translation.x = position.x
    transform.transform.translation.y = position.y
    transform.transform.translation.z = position.z
    transform.transform.rotation = orientation
    return transform


class OdometryBroadcaster:
    """Publishes each odometry message's transform on /tf, if enabled and tf2_msgs exists."""

    def __init__(self, node: Node, enabled: bool) -> None:
        self._publisher = None
        if enabled and TFMessage is None:
            node.get_logger().warning(TF_UNAVAILABLE)
        elif enabled:
            self._publisher = node.create_publisher(TFMessage, TF_TOPIC, qos.TF)

    @property
    def active(self) -> bool:
        """Whether transforms are published."""
        return self._publisher is not None

    def publish(self, odom: Odometry) -> None:
        """Broadcast the transform of ``odom`` (nothing when inactive)."""
        if self._publisher is not None:
            self._publisher.publish(TFMessage(transforms=[transform_from_odometry(odom)]))
