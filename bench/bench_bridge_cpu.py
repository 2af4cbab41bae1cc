"""
CPU cost of the command bridge while it drives, against a bare rclpy node with the same topics.

Run (nodes stay on this machine; use the sandbox where there is one)::

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    python bench/bench_bridge_cpu.py [--seconds S] [--repeats K]

A feeder process publishes what the live graph gives the bridge during a maneuver on the flat
config: ``odom`` at 100 Hz (a disk rolling and turning on the plane, twist and all) and a
``cmd_accel`` in force every 100 ms (so the bridge actuates, never idles). Two processes take
both in, in the same windows:

- the command bridge (flat config, default ``publish_rate`` 100 Hz and ``diagnostic_period``
  1 s): the torque law per output, torques, magnet current and force out at 100 Hz,
  ``/diagnostics`` at 1 Hz;
- the peer: a bare rclpy node subscribing the same ``odom``, ``cmd_accel`` and ``e_stop`` with
  the same QoS and publishing the same messages at the same rates from a 100 Hz timer
  (Float64MultiArray, Float64 and WrenchStamped; a DiagnosticArray of the same size every
  second), computing nothing.

CPU is user + system time from ``/proc/<pid>/stat`` over each window of S wall seconds, in % of
one core; K windows, each printed with the bridge / peer ratio, then the median ratio. The
machine's load average is printed before and after. ``--compare DIR`` also runs the bridge of
another checkout DIR (say, before a change) in the same windows, in namespace ``/before``.

Then, per callback (CPU time of this process, ``time.process_time``, the bridge built in a
process of its own for this checkout and for DIR): one odometry message taken in, one output
(torque law, three publications, the diagnostics check) and the torque law alone
(``actuate_ahead``) in the same state and command.
"""

import argparse
import math
import os
import statistics
import subprocess
import sys
import time

from bench_graph import REPO, run, start, STARTED, stop
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from proc_cpu import cpu_seconds, load_line
import rclpy
from rolling_disk_ros.ros import qos
from std_msgs.msg import Float64, Float64MultiArray

FLAT = os.path.join(REPO, 'config', 'flat.yaml')

#: What the bridge subscribes to during a maneuver: odometry of a disk rolling at 1 m/s and
#: turning at 0.5 rad/s on the plane z = 0 (100 Hz), a command in force every 100 ms.
FEEDER = """
from geometry_msgs.msg import AccelStamped
import math
from nav_msgs.msg import Odometry
import rclpy
from rolling_disk_ros.ros import qos
rclpy.init()
node = rclpy.create_node('bridge_feeder')
odom_pub = node.create_publisher(Odometry, 'odom', qos.STREAM)
command_pub = node.create_publisher(AccelStamped, 'cmd_accel', qos.COMMANDS)
t0 = node.get_clock().now().nanoseconds
def odometry():
    now = node.get_clock().now().nanoseconds
    t = (now - t0) * 1e-9
    msg = Odometry()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    yaw = 0.5 * t
    msg.pose.pose.position.x = 2.0 * math.sin(yaw)
    msg.pose.pose.position.y = 2.0 * (1.0 - math.cos(yaw))
    msg.pose.pose.orientation.z = math.sin(0.5 * yaw)
    msg.pose.pose.orientation.w = math.cos(0.5 * yaw)
    msg.twist.twist.linear.x = 1.0
    msg.twist.twist.angular.z = 0.5
    odom_pub.publish(msg)
def command():
    msg = AccelStamped()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.header.frame_id = 'base_link'
    msg.accel.angular.y = 0.5
    msg.accel.angular.z = 0.1
    command_pub.publish(msg)
node.create_timer(0.01, odometry)
node.create_timer(0.1, command)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""

#: The peer: the bridge's subscriptions and publications at its rates, and nothing else.
PEER = """
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
import rclpy
from rolling_disk_ros.ros import qos
from std_msgs.msg import Bool, Float64, Float64MultiArray
rclpy.init()
node = rclpy.create_node('bare_bridge_peer')
torque_pub = node.create_publisher(Float64MultiArray, 'peer/effort_controller/commands',
                                   qos.STREAM)
current_pub = node.create_publisher(Float64, 'peer/magnet/current', qos.STREAM)
force_pub = node.create_publisher(WrenchStamped, 'peer/magnet/force', qos.STREAM)
diagnostic_pub = node.create_publisher(DiagnosticArray, 'peer/diagnostics', qos.STREAM)
last = [None]
node.create_subscription(Odometry, 'odom', lambda m: last.__setitem__(0, m), qos.STREAM)
node.create_subscription(AccelStamped, 'cmd_accel', lambda m: None, qos.COMMANDS)
node.create_subscription(Bool, 'e_stop', lambda m: None, qos.LATCHED)
def tick():
    torque_pub.publish(Float64MultiArray(data=[0.0, 0.0]))
    current_pub.publish(Float64(data=0.0))
    wrench = WrenchStamped()
    if last[0] is not None:
        wrench.header.stamp = last[0].header.stamp
    wrench.header.frame_id = 'base_link'
    force_pub.publish(wrench)
def diagnostics():
    status = DiagnosticStatus(name='peer', message='ok', hardware_id='peer')
    status.values = [KeyValue(key=f'value_{i}', value='0') for i in range(19)]
    array = DiagnosticArray(status=[status])
    array.header.stamp = node.get_clock().now().to_msg()
    diagnostic_pub.publish(array)
node.create_timer(0.01, tick)
node.create_timer(1.0, diagnostics)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def window(processes, seconds, node):
    """% of one core of each process over the same ``seconds`` wall seconds (spinning node)."""
    before = [cpu_seconds(p) for p in processes]
    start_wall = time.monotonic()
    while time.monotonic() - start_wall < seconds:
        rclpy.spin_once(node, timeout_sec=0.05)
    wall = time.monotonic() - start_wall
    return [100.0 * (cpu_seconds(p) - b) / wall for p, b in zip(processes, before)]


def callbacks(calls):
    """Print the CPU time [us] per odometry message, per output and per torque law call."""
    from nav_msgs.msg import Odometry
    from geometry_msgs.msg import AccelStamped
    from rolling_disk_ros.core.robot.actuation import actuate_ahead
    from rolling_disk_ros.nodes.command_bridge import CommandBridgeNode
    rclpy.init(args=['--ros-args', '--params-file', FLAT])
    bridge = CommandBridgeNode()
    odometry = Odometry()
    odometry.header.frame_id = 'odom'
    odometry.pose.pose.position.x, odometry.pose.pose.position.y = 1.2, 0.4
    odometry.pose.pose.orientation.z, odometry.pose.pose.orientation.w = 0.28, 0.96
    odometry.twist.twist.linear.x, odometry.twist.twist.angular.z = 1.0, 0.5
    command = AccelStamped()
    command.accel.angular.y, command.accel.angular.z = 0.5, 0.1

    def intake():
        odometry.header.stamp = bridge.get_clock().now().to_msg()
        bridge._on_odometry(odometry)

    def per_call(function, chunk=100):
        # In chunks of 100 calls, each after a fresh command and odometry (untimed): the
        # bridge keeps actuating, as in a maneuver, instead of timing out.
        best = math.inf
        for _ in range(3):
            used = 0.0
            for _ in range(calls // chunk):
                bridge._on_command(command)
                intake()
                start_cpu = time.process_time()
                for _ in range(chunk):
                    function()
                used += time.process_time() - start_cpu
            best = min(best, used / (calls // chunk * chunk))
        return best * 1e6

    for _ in range(20):  # the output timer has fired (before, a bridge may tick on odometry)
        rclpy.spin_once(bridge, timeout_sec=0.02)
    intake_us = per_call(intake)
    output_us = per_call(bridge._on_tick)
    state = bridge._state
    law_us = per_call(lambda: actuate_ahead(bridge._robot, bridge._surface, state, (0.5, 0.1),
                                            [(0.5, 0.1)]))
    print(f'odometry in {intake_us:.1f} us, one output {output_us:.1f} us (of which the torque '
          f'law {law_us:.1f} us)')
    bridge.destroy_node()
    rclpy.try_shutdown()


def main():
    """Measure the bridge and its peer in the same windows; print each window and the median."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='length of a window [s]')
    parser.add_argument('--repeats', type=int, default=5, help='number of windows')
    parser.add_argument('--compare', metavar='DIR',
                        help='also run the command bridge of the checkout DIR')
    parser.add_argument('--calls', type=int, default=2000,
                        help='callbacks timed per figure of the per-callback part')
    parser.add_argument('--callbacks-only', action='store_true',
                        help='only time the callbacks of the checkout on PYTHONPATH')
    args = parser.parse_args()
    if args.callbacks_only:
        callbacks(args.calls)
        return
    print(load_line())
    rclpy.init()
    node = rclpy.create_node('bench_bridge_cpu')
    # Both nodes' outputs have a matched subscriber (as the controller and the magnet driver
    # would be); the bridge's are checked: it must be actuating, not idling or refusing.
    received = {'torques': [], 'diagnostics': []}
    for prefix in ('', 'peer/', 'before/'):
        keep = prefix == ''
        node.create_subscription(
            Float64MultiArray, prefix + 'effort_controller/commands',
            (lambda m: received['torques'].append(tuple(m.data))) if keep else (lambda m: None),
            qos.STREAM)
        node.create_subscription(Float64, prefix + 'magnet/current', lambda m: None, qos.STREAM)
        node.create_subscription(WrenchStamped, prefix + 'magnet/force', lambda m: None,
                                 qos.STREAM)
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: received['diagnostics'].append(m.status[0].message),
                             qos.STREAM)
    node.create_subscription(DiagnosticArray, 'peer/diagnostics', lambda m: None, qos.STREAM)
    start('-c', FEEDER)
    bridge = start('-m', 'rolling_disk_ros.nodes.command_bridge', '--ros-args',
                   '--params-file', FLAT)
    peer = start('-c', PEER)
    measured = [bridge, peer]
    if args.compare:
        tree = os.path.abspath(args.compare)
        measured.append(start('-m', 'rolling_disk_ros.nodes.command_bridge', '--ros-args',
                              '--params-file', FLAT, '-r', '__ns:=/before', '-r',
                              'odom:=/odom', '-r', 'cmd_accel:=/cmd_accel', '-r',
                              'e_stop:=/e_stop', pythonpath=tree))
    # Start-up (imports, discovery, the first outputs) is not what is measured.
    window((), 8.0, node)
    received['torques'].clear()
    ratios, before = [], []
    for k in range(args.repeats):
        bridge_cpu, peer_cpu, *other = window(measured, args.seconds, node)
        ratios.append(bridge_cpu / peer_cpu)
        line = f'  window {k + 1} ({args.seconds:g} s): command bridge {bridge_cpu:.1f} %, ' \
            f'bare peer {peer_cpu:.1f} % of a core: {ratios[-1]:.2f} x'
        if other:
            before.append(other[0] / peer_cpu)
            line += f'; {args.compare}: {other[0]:.1f} %, {before[-1]:.2f} x'
        print(line)
    torques = received['torques']
    print(f'  the bridge meanwhile: {len(torques) / (args.seconds * args.repeats):.0f} Hz of '
          f'torques, last {torques[-1] if torques else None} N m, last diagnostics '
          f'{received["diagnostics"][-1] if received["diagnostics"] else None!r}')
    print(f'command bridge / bare rclpy peer, 100 Hz in and out: median '
          f'{statistics.median(ratios):.2f} x over {args.repeats} windows (target: at '
          'most 1.5 x)')
    if before:
        print(f'{args.compare} command bridge / the same peer: median '
              f'{statistics.median(before):.2f} x')
    node.destroy_node()
    rclpy.try_shutdown()
    stop(*STARTED)
    print('per callback, CPU time:')
    for tree in [REPO] + ([os.path.abspath(args.compare)] if args.compare else []):
        line = subprocess.run([sys.executable, __file__, '--callbacks-only', '--calls',
                               str(args.calls)], env=dict(os.environ, PYTHONPATH=tree),
                              capture_output=True, text=True).stdout.strip().splitlines()
        print(f'  {tree}: {line[-1] if line else "failed"}')
    print(load_line())


if __name__ == '__main__':
    run(main)
