"""
Messages and topics of the bags the tests write themselves with rosbags, not with the recorder.

The analysis tests write runs whose numbers they know in closed form; these build the messages
(ROS 2 Jazzy types, in rosbags' own typestore ``TS``) and the topics' connections.
"""

import math

import numpy as np
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)
NS_PER_S = 1_000_000_000


def header(stamp_ns, frame='odom'):
    """Return a std_msgs/Header stamped ``stamp_ns`` [ns] in ``frame``."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return TS.types['std_msgs/msg/Header'](
        stamp=TS.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame)


def vector3(x=0.0, y=0.0, z=0.0):
    """Return a geometry_msgs/Vector3."""
    return TS.types['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def yaw_quaternion(yaw):
    """Return (x, y, z, w) of the rotation by ``yaw`` [rad] about +z."""
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def pose(position, quaternion):
    """Return a geometry_msgs/Pose at ``position`` (3,) [m], ``quaternion`` (x, y, z, w)."""
    x, y, z = (float(c) for c in position)
    qx, qy, qz, qw = quaternion
    return TS.types['geometry_msgs/msg/Pose'](
        position=TS.types['geometry_msgs/msg/Point'](x=x, y=y, z=z),
        orientation=TS.types['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw))


def odometry(stamp_ns, at, linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0)):
    """
    Return a nav_msgs/Odometry of base_link in odom at the Pose ``at``.

    ``linear`` [m/s] and ``angular`` [rad/s] are the twist in base_link; both covariances are
    zero.
    """
    return TS.types['nav_msgs/msg/Odometry'](
        header=header(stamp_ns), child_frame_id='base_link',
        pose=TS.types['geometry_msgs/msg/PoseWithCovariance'](pose=at, covariance=np.zeros(36)),
        twist=TS.types['geometry_msgs/msg/TwistWithCovariance'](
            twist=TS.types['geometry_msgs/msg/Twist'](linear=vector3(*linear),
                                                      angular=vector3(*angular)),
            covariance=np.zeros(36)))


def topic_writer(writer, kinds, namespace=''):
    """
    Add a connection ``namespace/name`` to an open rosbags ``writer`` for each topic of ``kinds``.

    ``kinds`` maps topic names to message types. Return ``put(name, receive_ns, msg)``, which
    writes ``msg`` on that topic, received at ``receive_ns`` [ns].
    """
    connections = {name: writer.add_connection(f'{namespace}/{name}', kind, typestore=TS)
                   for name, kind in dict(kinds).items()}

    def put(name, receive_ns, msg):
        connection = connections[name]
        writer.write(connection, receive_ns, TS.serialize_cdr(msg, connection.msgtype))

    return put
