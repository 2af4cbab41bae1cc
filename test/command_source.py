"""
A stand-alone command source for the fault tests: a teleop that keeps sending one command.

``python -c 'from command_source import main; main()' U1 U2 RATE`` publishes (U1, U2) on
``cmd_accel`` (stamp 0: apply on arrival) RATE times per second until it is killed, the way a
joystick node keeps a robot moving. The fault tests kill it with SIGKILL to see what the
nodes do when their command source dies.
"""

import sys

from geometry_msgs.msg import AccelStamped
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main(args=None):
    """Publish the command given on the command line until killed."""
    argv = sys.argv[1:] if args is None else args
    u1, u2, rate = (float(a) for a in argv[:3])
    rclpy.init()
    node = rclpy.create_node('command_source')
    publisher = node.create_publisher(
        AccelStamped, 'cmd_accel', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = AccelStamped()
    msg.header.frame_id = 'base_link'
    msg.accel.angular.y, msg.accel.angular.z = u1, u2
    node.create_timer(1.0 / rate, lambda: publisher.publish(msg))
    return spin_until_killed(node)


def spin_until_killed(node):
    """Spin ``node`` until Ctrl-C or a kill, then destroy it and shut down; return 0."""
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
