"""
Time how fast the simulator takes in a burst of cmd_accel, and what a flood does to odom.

Run (nodes stay on this machine; use the sandbox where there is one)::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/bench_command_intake.py [--count N]

N commands the simulator refuses (u1 = 1e308) are published at once, then a marker command in
a frame of its own; the intake rate is N over the time until the simulator logs the marker's
refusal (DDS delivers in order per writer, rclpy takes them in one by one). Meanwhile the
odometry rate is measured. Baseline: the same burst into a bare rclpy node with a 1 kHz timer
and a cmd_accel subscription that counts (rclpy's own ceiling next to a fast timer). Each
figure is printed with the machine's load average.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(50 + os.getpid() % 50))

from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

COMMANDS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
#: The baseline node: a 1 kHz timer and a counting cmd_accel subscription; it prints 'marker'
#: when the marker frame arrives.
BARE = """
import rclpy
from geometry_msgs.msg import AccelStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node('bare')
def take(msg):
    if msg.header.frame_id == 'marker':
        print("'marker'", flush=True)
node.create_subscription(AccelStamped, 'cmd_accel', take,
                         QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
node.create_timer(0.001, lambda: None)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def burst(node, count, log_path, odom):
    """Publish ``count`` refused commands and a marker; return (intake [1/s], odom [Hz])."""
    publisher = node.create_publisher(AccelStamped, 'cmd_accel', COMMANDS)
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    msg = AccelStamped()
    msg.header.frame_id = 'base_link'
    msg.accel.angular.y = 1e308
    start = time.monotonic()
    for _ in range(count):
        publisher.publish(msg)
    marker = AccelStamped()
    marker.header.frame_id = 'marker'
    time.sleep(1.1)             # past the simulator's one-second log throttle
    publisher.publish(marker)
    received = len(odom)
    since = time.monotonic()
    while "'marker'" not in open(log_path).read():
        rclpy.spin_once(node, timeout_sec=0.01)
    end = time.monotonic()
    node.destroy_publisher(publisher)
    return count / (end - start), (len(odom) - received) / max(end - since, 1e-9)


def run(argv, count, node, odom):
    """Start ``argv`` with its output in a file, burst it, stop it; return the figures."""
    with tempfile.NamedTemporaryFile('w+', suffix='.log') as log:
        proc = subprocess.Popen(argv, stdout=log, stderr=log)
        try:
            return burst(node, count, log.name, odom)
        finally:
            proc.terminate()
            proc.wait(30)


def main():
    """Print the simulator's command intake and odom rate under a burst, and the baseline."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--count', type=int, default=3000, help='commands in the burst')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_command_intake')
    odom = []
    node.create_subscription(Odometry, 'odom', lambda m: odom.append(m), 10)
    try:
        base, _ = run([sys.executable, '-c', BARE], args.count, node, odom)
        simulator, rate = run([sys.executable, '-m', 'rolling_disk_ros.nodes.simulator'],
                              args.count, node, odom)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    load = os.getloadavg()[0]
    print(f'burst of {args.count} cmd_accel (load average {load:.1f}):')
    print(f'  simulator intake {simulator:.0f} commands/s, odom {rate:.0f} Hz meanwhile '
          f'(100 Hz asked)')
    print(f'  baseline: bare rclpy node with a 1 kHz timer {base:.0f} commands/s')


if __name__ == '__main__':
    main()
