"""
``rolling-disk goal X Y Z [--heading HX HY HZ | --yaw DEG] [--frame F] [--wait]``.

Publishes one goal pose on ``goal_pose`` (a relative name: ``--ros-args -r __ns:=/robot1``
sends it to that robot's planner) once a subscriber is there. The goal heading is the pose's
x axis: ``--heading`` gives it directly, ``--yaw DEG`` means (cos yaw, sin yaw, 0), which the
planner projects onto the tangent plane at the goal; the default is yaw 0, i.e. +x.
With ``--wait`` it follows this goal on ``goal_result`` (matched by the goal's header stamp)
and prints the outcome and the final errors.

Exit codes: 0 published (or, with ``--wait``, SUCCEEDED); 1 rejected, aborted or canceled;
2 bad arguments (also bad ``--ros-args``); 3 timeout (no planner listening, or no outcome in
time); 4 with ``--wait``, the planner went away before the goal ended (its ``goal_status``
publisher missed its liveliness lease of :data:`~rolling_disk_ros.ros.qos.PLANNER_LEASE` s, or
is gone: killed, crashed or stopped).
"""

import argparse
import math
import sys
import time

from rolling_disk_ros.cli.arguments import add_goal_pose_arguments, positive_float

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_TIMEOUT = 3
EXIT_ORPHANED = 4
#: How long to wait for the goal to be delivered without --wait [s].
ACK_TIMEOUT = 5.0
#: How long to wait for a planner to subscribe to goal_pose without --timeout [s].
SUBSCRIBER_TIMEOUT = 10.0
#: Spin period while waiting [s].
SPIN_PERIOD = 0.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the goal position, heading options, frame, --wait and --timeout."""
    add_goal_pose_arguments(parser)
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


def _fail(code: int, message: str) -> int:
    print(f'rolling-disk goal: {message}', file=sys.stderr, flush=True)
    return code


def run(args: argparse.Namespace) -> int:
    """Publish the goal, optionally wait for its outcome; return the exit code."""
    if args.extra and args.extra[0] != '--ros-args':
        return _fail(EXIT_USAGE, f'unrecognized arguments: {" ".join(args.extra)}')
    heading = _heading(args)

    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node

    from rolling_disk_ros.ros.conversions import goal_pose
    from rolling_disk_ros.ros.goal_client import GoalClient
    from rolling_disk_ros.ros.qos import PLANNER_LEASE
    from rolling_disk_ros.ros.runner import create_node, init, RosArgumentsError

    try:
        goal_pose([args.x, args.y, args.z], heading, args.frame, 0)
    except ValueError as error:
        return _fail(EXIT_USAGE, f'--heading: {error}')
    try:
        init(['rolling-disk-goal', *args.extra])
    except RosArgumentsError as error:
        return _fail(EXIT_USAGE, str(error))
    node = None
    try:
        node = create_node(lambda: Node('rolling_disk_goal'))
        client = GoalClient(node)
        start = time.monotonic()
        subscriber_timeout = args.timeout if args.timeout is not None else SUBSCRIBER_TIMEOUT
        while client.publisher.get_subscription_count() == 0:
            if time.monotonic() - start > subscriber_timeout:
                return _fail(EXIT_TIMEOUT, f'no subscriber on {client.topic} after '
                             f'{subscriber_timeout:g} s (is the planner running in this '
                             'namespace?)')
            rclpy.spin_once(node, timeout_sec=SPIN_PERIOD)
        client.send([args.x, args.y, args.z], heading, args.frame)
        print(f'published goal ({args.x:g}, {args.y:g}, {args.z:g}) heading '
              f'({heading[0]:.6g}, {heading[1]:.6g}, {heading[2]:.6g}) in {args.frame!r} on '
              f'{client.topic}', flush=True)
        if not args.wait:
            client.publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
            return EXIT_OK
        while True:
            for result in client.take_progress():
                print(f'goal {result["goal_id"]}: {result["status"]}, '
                      f'{result.get("plan_duration", 0.0):g} s', flush=True)
            outcome = client.outcome
            if outcome is not None:
                _print_outcome(outcome)
                return EXIT_OK if outcome['status'] == 'SUCCEEDED' else EXIT_FAILED
            if client.planner_gone:
                return _fail(EXIT_ORPHANED, f'the planner went away before the goal ended (its '
                             f'goal_status missed its liveliness lease of {PLANNER_LEASE:g} s)')
            if args.timeout is not None and time.monotonic() - start > args.timeout:
                return _fail(EXIT_TIMEOUT, f'no outcome after {args.timeout:g} s')
            rclpy.spin_once(node, timeout_sec=SPIN_PERIOD)
    except RosArgumentsError as error:
        return _fail(EXIT_USAGE, str(error))
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_FAILED
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
