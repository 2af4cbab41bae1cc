"""
Benchmark of ``rolling-disk record``: odometry at 1 kHz for 10 s, messages lost, recorder CPU.

Run it with the network kept on this machine::

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    python bench/bench_record.py [--rate 1000] [--seconds 10]

A publisher in this process sends nav_msgs/Odometry at the given rate (busy-waiting on
perf_counter, each message numbered in ``pose.position.x``) while the recorder runs as a
separate process, exactly as a user starts it. Printed: messages published, recorded and
lost (numbers missing from the bag), the publish rate achieved, the recorder's CPU use
(user + system, from /proc) over the publishing window as a fraction of one core, and the
bag's largest receive gap. Baseline for comparison: the publisher's own CPU fraction.

``--kill`` measures what a crash loses instead: right after the last message the recorder is
killed with SIGKILL, the unclosed bag is read back through the package's reader (which
recovers its complete chunks), and the lost messages are the newest ones missing; printed in
messages and in seconds of the publish rate. ``--repeat N`` runs it N times::

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    python bench/bench_record.py --rate 100 --seconds 5 --kill --repeat 5
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
os.environ.pop('ROS_LOCALHOST_ONLY', None)

from nav_msgs.msg import Odometry  # noqa: E402, I100
import numpy as np  # noqa: E402
from proc_cpu import cpu_seconds  # noqa: E402
import rclpy  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rolling_disk_ros.bags.reader import open_bag  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
#: Seconds to wait for the recorder to subscribe, and for acknowledgements.
TIMEOUT = 60.0


def recovered_numbers(bag: Path) -> list:
    """Numbers (position.x) of the odometry a killed recorder's bag gives back."""
    with open_bag(bag) as reader:
        return [int(m.pose.pose.position.x) for _, _, m in reader.messages()]


def main() -> int:
    """Run the benchmark (``--repeat`` times) and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--rate', type=float, default=1000.0, help='publish rate [Hz]')
    parser.add_argument('--seconds', type=float, default=10.0, help='publishing time [s]')
    parser.add_argument('--kill', action='store_true',
                        help='SIGKILL the recorder after the last message; count the loss')
    parser.add_argument('--repeat', type=int, default=1, help='runs')
    args = parser.parse_args()
    codes = [run_once(args) for _ in range(args.repeat)]
    return max(codes)


def run_once(args: argparse.Namespace) -> int:
    """Run the benchmark once and print the figures; return 0 if nothing was lost."""
    count = int(round(args.rate * args.seconds))
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bench'
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(REPO), os.environ.get('PYTHONPATH', '')]))
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'rolling_disk_ros.cli.main', 'record', '-o', str(bag),
             'odom'], env=env, stderr=subprocess.PIPE, text=True)
        rclpy.init()
        node = rclpy.create_node('bench_record_publisher')
        publisher = node.create_publisher(Odometry, 'odom', 10)
        deadline = time.monotonic() + TIMEOUT
        while publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline or recorder.poll() is not None:
                recorder.kill()
                print('recorder did not subscribe', file=sys.stderr)
                return 1
            time.sleep(0.05)
        msg = Odometry()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.orientation.w = 1.0
        cpu_start = cpu_seconds(recorder)
        own_start = time.process_time()
        start = time.perf_counter()
        for i in range(count):
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.pose.pose.position.x = float(i)
            publisher.publish(msg)
            target = start + (i + 1) / args.rate
            while time.perf_counter() < target:
                pass
        elapsed = time.perf_counter() - start
        if args.kill:
            recorder.kill()
            recorder.wait()
            node.destroy_node()
            rclpy.try_shutdown()
            numbers = recovered_numbers(bag)
            lost = count - len(numbers)
            intact = numbers == list(range(len(numbers)))
            print(f'killed after {count} messages at {count / elapsed:.1f} Hz: recovered '
                  f'{len(numbers)}, lost the last {lost} = {lost / args.rate:.2f} s; '
                  f'recovered ones in order without holes: {intact}')
            return 0 if intact else 1
        cpu_recorder = cpu_seconds(recorder) - cpu_start
        cpu_publisher = time.process_time() - own_start
        acked = publisher.wait_for_all_acked(Duration(seconds=TIMEOUT))
        node.destroy_node()
        rclpy.try_shutdown()
        recorder.send_signal(signal.SIGINT)
        _, stderr = recorder.communicate(timeout=TIMEOUT)
        with AnyReader([bag]) as reader:
            numbers = []
            stamps = []
            for connection, stamp, raw in reader.messages():
                numbers.append(reader.deserialize(raw, connection.msgtype).pose.pose.position.x)
                stamps.append(stamp)
        recorded = np.unique(np.array(numbers, dtype=int))
        lost = count - len(recorded)
        gap = float(np.max(np.diff(np.sort(stamps)))) / 1e9 if len(stamps) > 1 else float('nan')
        print(f'published {count} Odometry messages in {elapsed:.3f} s '
              f'({count / elapsed:.1f} Hz, target {args.rate:.0f} Hz); all acked: {acked}')
        print(f'recorded {len(numbers)} messages, {len(recorded)} distinct; lost {lost}; '
              f'duplicates {len(numbers) - len(recorded)}')
        print(f'recorder CPU over the publishing window: {cpu_recorder:.2f} s '
              f'= {cpu_recorder / elapsed:.1%} of one core '
              f'(baseline, the busy-waiting publisher: {cpu_publisher / elapsed:.1%})')
        print(f'largest receive gap in the bag: {gap * 1e3:.2f} ms '
              f'(publish period {1e3 / args.rate:.2f} ms); recorder exit code '
              f'{recorder.returncode}')
        if recorder.returncode != 0:
            print(stderr, file=sys.stderr)
        return 0 if lost == 0 and recorder.returncode == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
