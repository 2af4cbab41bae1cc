"""
The simulator's CPU in real time against bare rclpy nodes, and its sim-time rate flat out.

Run (nodes stay on this machine; use the sandbox where there is one)::

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    python bench/bench_simulator_cpu.py [--seconds S] [--repeats K]

- **Real time** (flat config, ``publish_rate`` 100 Hz): every process below runs at once and
  is measured over the same K windows of S wall seconds (CPU time of all its threads from
  ``/proc/<pid>/task/*/schedstat``, to the ns), each odometry topic with one subscriber (this
  bench). Printed: the median % of one core and the median of the per-window ratios to the
  bare node.

  - bare node: rclpy's SingleThreadedExecutor, a 100 Hz timer publishing a fresh
    ``nav_msgs/Odometry`` (the baseline);
  - bare node, EventsExecutor: the same on ``rclpy.experimental.EventsExecutor``;
  - floor: a bare node publishing what the simulator publishes per tick (Odometry,
    PoseStamped, JointState) with the simulator's entities otherwise absent;
  - the simulator idle, and the simulator rolling and steering at once (the commands flip
    sign every second, so both rates swing and never stop: every tick integrates).

- **Sim time flat out** (``publish_clock:=true, real_time_factor:=0.0``, odometry every 10 ms
  of sim time): sim seconds per wall second on ``/clock`` and per CPU second of the simulator
  process (its rate with a core to itself, whatever the load), idle and rolling and steering,
  on the sphere and the flat config; with the ceiling of the core alone (CommandSchedule in
  the same 10 ms strides, no ROS) from the same run.
"""

import argparse
import os
import statistics
import time

from bench_graph import BEST_EFFORT, core_factor, REPO, run, spin_until, start, stop
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
import numpy as np
from proc_cpu import load_line, schedstat_seconds
import rclpy
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.surfaces import make_surface
from rosgraph_msgs.msg import Clock

FLAT = os.path.join(REPO, 'config', 'flat.yaml')
SPHERE = os.path.join(REPO, 'config', 'sphere.yaml')
#: The commands of the maneuvering simulator [rad/s^2]; their sign flips every second.
COMMAND = (0.5, 0.3)

BARE = """
import sys
import rclpy
from nav_msgs.msg import Odometry
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
name, executor, messages = sys.argv[1:4]
rclpy.init()
node = rclpy.create_node(name)
odom = node.create_publisher(Odometry, name + '/odom', 10)
if messages == 'odometry':
    node.create_timer(0.01, lambda: odom.publish(Odometry()))
else:
    pose = node.create_publisher(PoseStamped, name + '/pose', 10)
    joints = node.create_publisher(JointState, name + '/joint_states', 10)

    def tick():
        odom.publish(Odometry())
        pose.publish(PoseStamped())
        joints.publish(JointState(name=['roll_joint', 'steer_joint'], position=[0.0, 0.0],
                                  velocity=[0.0, 0.0]))
    node.create_timer(0.01, tick)
if executor == 'events':
    from rclpy.experimental import EventsExecutor
    spinner = EventsExecutor()
else:
    from rclpy.executors import SingleThreadedExecutor
    spinner = SingleThreadedExecutor()
spinner.add_node(node)
try:
    while rclpy.ok():  # EventsExecutor.spin() does not return at shutdown on Jazzy 7.1
        spinner.spin_once(timeout_sec=0.1)
except KeyboardInterrupt:
    pass
"""


def simulator(name, *arguments):
    """Start a simulator node named ``name`` with its topics under ``name/``."""
    return start('-m', 'rolling_disk_ros.nodes.simulator', '--ros-args', '--params-file', FLAT,
                 '-p', 'cmd_timeout:=0.0', '-r', f'__node:={name}', '-r', f'__ns:=/{name}',
                 *arguments)


def real_time(seconds, repeats):
    """Print the real-time CPU of the processes, measured over the same windows."""
    processes = {
        'bare node (SingleThreadedExecutor, Odometry at 100 Hz)':
            ('bare', start('-c', BARE, 'bare', 'single', 'odometry')),
        'bare node on the EventsExecutor': ('events', start('-c', BARE, 'events', 'events',
                                                            'odometry')),
        'floor: bare node, Odometry + PoseStamped + JointState at 100 Hz':
            ('floor', start('-c', BARE, 'floor', 'single', 'state')),
        'simulator idle': ('idle', simulator('idle')),
        'simulator rolling and steering': ('moving', simulator('moving')),
    }
    node = rclpy.create_node('bench_simulator_cpu')
    received = {name: [] for name, _ in processes.values()}
    for name, _ in processes.values():
        node.create_subscription(Odometry, f'/{name}/odom', received[name].append, 10)
    command = node.create_publisher(AccelStamped, '/moving/cmd_accel', 10)
    spin_until(node, lambda: all(received.values()) and command.get_subscription_count() > 0)
    sign = [1.0]

    def drive():
        msg = AccelStamped()
        msg.accel.angular.y, msg.accel.angular.z = COMMAND[0] * sign[0], COMMAND[1] * sign[0]
        command.publish(msg)
        sign[0] = -sign[0]
    drive()
    node.create_timer(1.0, drive)
    time.sleep(1.0)  # start-up (imports, surface mesh) is not what is measured
    usage = {label: [] for label in processes}
    for _ in range(repeats):
        before = {label: schedstat_seconds(p) for label, (_, p) in processes.items()}
        start_wall = time.monotonic()
        while time.monotonic() - start_wall < seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        wall = time.monotonic() - start_wall
        for label, (_, process) in processes.items():
            usage[label].append(100.0 * (schedstat_seconds(process) - before[label]) / wall)
    stop(*(p for _, p in processes.values()))
    node.destroy_node()
    base = usage[next(iter(processes))]
    print(f'== real time, flat config, publish_rate 100 Hz ({repeats} windows of {seconds:g} s, '
          'medians)')
    for label, values in usage.items():
        ratio = statistics.median(v / b for v, b in zip(values, base))
        print(f'  {label}: {statistics.median(values):.2f} % of a core ({ratio:.2f} x the bare '
              'node)')


def clock_factor(node, clock, seconds, process):
    """
    Return the sim seconds per wall second on /clock over ``seconds``, and per CPU second.

    The second is per CPU second of ``process``: what it reaches with a core to itself,
    whatever the machine's load.
    """
    clock.clear()
    cpu = schedstat_seconds(process)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.005)
    cpu = schedstat_seconds(process) - cpu
    walls, sims = zip(*clock)
    return float(np.polyfit(walls, sims, 1)[0]), (sims[-1] - sims[0]) / cpu


def flat_out(config, seconds):
    """Return the (wall, CPU) sim-time factors of the simulator, idle and maneuvering."""
    node = rclpy.create_node('bench_clock')
    clock = []
    node.create_subscription(Clock, '/clock', lambda m: clock.append(
        (time.monotonic(), m.clock.sec + 1e-9 * m.clock.nanosec)), BEST_EFFORT)
    command = node.create_publisher(AccelStamped, 'cmd_accel', 10)
    process = start('-m', 'rolling_disk_ros.nodes.simulator', '--ros-args', '--params-file',
                    config, '-p', 'publish_clock:=true', '-p', 'real_time_factor:=0.0', '-p',
                    'cmd_timeout:=0.0')
    spin_until(node, lambda: len(clock) > 10 and command.get_subscription_count() > 0)
    idle = clock_factor(node, clock, seconds, process)
    moving = AccelStamped()
    moving.accel.angular.y, moving.accel.angular.z = 0.1, 0.05
    command.publish(moving)
    rolling = clock_factor(node, clock, seconds, process)
    stop(process)
    node.destroy_node()
    return idle, rolling


def main():
    """Run both measurements and print them with their baselines."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=4.0)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    rclpy.init()
    print(load_line())
    real_time(args.seconds, args.repeats)
    print('== sim time flat out (publish_clock, real_time_factor 0, odometry every 10 ms of sim '
          'time), sim s per wall s')
    for label, config, surface, state in (
            ('sphere', SPHERE, make_surface('sphere', {'radius': 2.0}),
             DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]))),
            ('flat', FLAT, make_surface('plane', {}),
             DiskState(np.zeros(3), np.array([0.0, 1.0, 0.0])))):
        idle, rolling = flat_out(config, args.seconds)
        print(f'  {label} config: idle {idle[0]:.1f} x, rolling and steering {rolling[0]:.1f} x '
              f'real time; per CPU second of the simulator: idle {idle[1]:.1f} x, rolling and '
              f'steering {rolling[1]:.1f} x; the core alone (no ROS) '
              f'{core_factor(args.seconds, NS_PER_S // 100, surface, state, (0.1, 0.05)):.1f} x')
    print(load_line())
    rclpy.try_shutdown()


if __name__ == '__main__':
    run(main)
