"""
``rolling-disk goal X Y Z [--heading HX HY HZ | --yaw DEG] [--frame F] [--wait]``.

Publishes one goal pose on ``goal_pose`` (a relative name: ``--ros-args -r __ns:=/robot1``
sends it to that robot's planner) once a subscriber is there. The goal heading is the pose's
x axis: ``--heading`` gives it directly, ``--yaw DEG`` means (cos yaw, sin yaw, 0), which the
planner projects onto the tangent plane at the goal; the default is yaw 0, i.e. +x.
With ``--wait`` it follows this goal on ``goal_result`` (matched by the goal's header stamp)
and prints the outcome and the final errors.

Exit codes: 0 published (or, with ``--wait``, SUCCEEDED); 1 rejected, aborted or canceled;
2 bad arguments; 3 timeout (no planner listening, or no outcome in time).
"""

import argparse
import json
import math
import sys
import time
from typing import Optional

from rolling_disk_ros.cli.arguments import finite_float, positive_float

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_TIMEOUT = 3
#: Terminal statuses in goal_result.
TERMINAL = ('SUCCEEDED', 'ABORTED', 'CANCELED')
#: How long to wait for the goal to be delivered without --wait [s].
ACK_TIMEOUT = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the goal position, heading options, frame, --wait and --timeout."""
    for axis in 'xyz':
        parser.add_argument(axis, type=finite_float, metavar=axis.upper(),
                            help=f'goal contact point {axis} [m] in the odom frame')
    heading = parser.add_mutually_exclusive_group()
    heading.add_argument('--heading', nargs=3, type=finite_float, metavar=('HX', 'HY', 'HZ'),
                         help='goal heading (the pose x axis); projected onto the tangent plane')
    heading.add_argument('--yaw', type=finite_float, metavar='DEG',
                         help='goal heading (cos yaw, sin yaw, 0), projected onto the tangent '
                              'plane (default 0: +x)')
    parser.add_argument('--frame', default='odom', help='header.frame_id (default: odom)')
    parser.add_argument('--wait', action='store_true',
                        help='wait for the outcome; exit 0 only if the goal succeeds')
    parser.add_argument('--timeout', type=positive_float, default=None, metavar='S',
                        help='give up after S seconds (exit 3): waiting for the planner, and '
                             'with --wait for the outcome (default: 10 s for the planner, no '
                             'limit for the outcome)')
    parser.set_defaults(accepts_extra=True)


def _heading(args: argparse.Namespace):
    if args.heading is not None:
        return args.heading
    yaw = math.radians(args.yaw or 0.0)
    return [math.cos(yaw), math.sin(yaw), 0.0]


def _print_outcome(result: dict) -> None:
    line = f'goal {result["goal_id"]}: {result["status"]}: {result["reason"]}'
    print(line, flush=True)
    if 'position_error' in result:
        print(f'  position error {result["position_error"]:.3e} m, heading error '
              f'{result["heading_error"]:.3e} rad ({result["heading_error_deg"]:.3e} deg), '
              f'rates {result["rolling_rate"]:.1e} {result["steering_rate"]:.1e} rad/s',
              flush=True)


def run(args: argparse.Namespace) -> int:
    """Publish the goal, optionally wait for its outcome; return the exit code."""
    if args.extra and args.extra[0] != '--ros-args':
        print(f'rolling-disk goal: unrecognized arguments: {" ".join(args.extra)}',
              file=sys.stderr)
        return EXIT_USAGE
    heading = _heading(args)
    if not any(heading):
        print('rolling-disk goal: --heading must not be the zero vector', file=sys.stderr)
        return EXIT_USAGE

    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String

    from rolling_disk_ros.ros import qos
    from rolling_disk_ros.ros.conversions import goal_pose

    rclpy.init(args=['rolling-disk-goal', *args.extra])
    node: Optional[Node] = None
    try:
        node = Node('rolling_disk_goal')
        start = time.monotonic()
        results = []
        if args.wait:
            node.create_subscription(String, 'goal_result',
                                     lambda msg: results.append(msg.data), qos.RESULTS)
        publisher = node.create_publisher(PoseStamped, 'goal_pose', qos.STREAM)
        topic = publisher.topic_name
        subscriber_timeout = args.timeout if args.timeout is not None else 10.0
        while publisher.get_subscription_count() == 0:
            if time.monotonic() - start > subscriber_timeout:
                print(f'rolling-disk goal: no subscriber on {topic} after '
                      f'{subscriber_timeout:g} s (is the planner running in this namespace?)',
                      file=sys.stderr)
                return EXIT_TIMEOUT
            rclpy.spin_once(node, timeout_sec=0.05)
        # The stamp identifies the goal in goal_result; wall time keeps it unique and non-zero.
        stamp_ns = Clock(clock_type=ClockType.SYSTEM_TIME).now().nanoseconds
        publisher.publish(goal_pose([args.x, args.y, args.z], heading, args.frame, stamp_ns))
        print(f'published goal ({args.x:g}, {args.y:g}, {args.z:g}) heading '
              f'({heading[0]:.6g}, {heading[1]:.6g}, {heading[2]:.6g}) in {args.frame!r} on '
              f'{topic}', flush=True)
        if not args.wait:
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
            return EXIT_OK
        stamp = {'sec': stamp_ns // 1_000_000_000, 'nanosec': stamp_ns % 1_000_000_000}
        while True:
            while results:
                result = json.loads(results.pop(0))
                if result.get('goal_stamp') != stamp:
                    continue
                if result['status'] not in TERMINAL:
                    print(f'goal {result["goal_id"]}: {result["status"]}, '
                          f'{result.get("plan_duration", 0.0):g} s', flush=True)
                    continue
                _print_outcome(result)
                return EXIT_OK if result['status'] == 'SUCCEEDED' else EXIT_FAILED
            if args.timeout is not None and time.monotonic() - start > args.timeout:
                print(f'rolling-disk goal: no outcome after {args.timeout:g} s',
                      file=sys.stderr)
                return EXIT_TIMEOUT
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_FAILED
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
