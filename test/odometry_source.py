"""
A stand-alone odometry source for the planner tests: a disk at rest whose heading creeps.

``python -c 'from odometry_source import main; main()' X Y Z NX NY NZ HX HY HZ RATE STEP``
publishes nav_msgs/Odometry on ``odom`` RATE times per second until it is killed: frame
``odom``, child ``base_link``, position (X, Y, Z), z axis the normal (NX, NY, NZ), zero twist
(so the planner sees the disk at rest and plans its goals), and a heading that starts at
(HX, HY, HZ) and turns by STEP rad about the normal with every message, so that every message
is told apart by its heading (message k: k STEP rad). Each is stamped with the wall clock at
publication.
"""

import sys

from command_source import spin_until_killed
from graph_probe import quaternion_with_axes, RELIABLE
from nav_msgs.msg import Odometry
import numpy as np
import rclpy


def main(args=None):
    """Publish the odometry given on the command line until killed."""
    argv = sys.argv[1:] if args is None else args
    values = [float(a) for a in argv[:11]]
    position, normal, heading = (np.array(values[i:i + 3]) for i in (0, 3, 6))
    rate, step = values[9:11]
    normal /= np.linalg.norm(normal)
    heading /= np.linalg.norm(heading)
    side = np.cross(normal, heading)
    rclpy.init()
    node = rclpy.create_node('odometry_source')
    publisher = node.create_publisher(Odometry, 'odom', RELIABLE)
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(c) for c in position)
    count = [0]

    def publish():
        angle = count[0] * step
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes(
            np.cos(angle) * heading + np.sin(angle) * side, normal))
        msg.header.stamp = node.get_clock().now().to_msg()
        publisher.publish(msg)
        count[0] += 1

    node.create_timer(1.0 / rate, publish)
    return spin_until_killed(node)
