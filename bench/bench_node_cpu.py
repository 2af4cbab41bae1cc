"""
CPU cost of the nodes in real time, against a bare rclpy node, and the sim-time rate flat out.

Run (nodes stay on this machine; use the sandbox where there is one)::

    ../shared/ros-sandbox python bench/bench_node_cpu.py [--seconds S]

- **CPU**: user + system time from ``/proc/<pid>/stat`` of each process over the same window
  of S wall seconds, in % of one core, printed with its ratio to the baseline running in that
  same window: a bare rclpy node whose 100 Hz timer publishes a fresh ``nav_msgs/Odometry``.
  Windows: the flat config idle (simulator, command bridge and planner up, no goal) and during
  the paper's flat maneuver (a goal sent, the simulator rolling and steering, the bridge
  actuating 100 Hz commands, the planner receiving odometry).
- **Sim-time rate**: sim seconds per wall second of the simulator with ``publish_clock:=true,
  real_time_factor:=0.0`` on the sphere config (odometry every 10 ms of sim time), on
  ``/clock``, idle and rolling and steering, with the ceiling of the core alone (the
  integrator in the same 10 ms strides, no ROS).
"""

import argparse
import os
import time

from bench_graph import BEST_EFFORT, clock_factor, core_factor, REPO, spin_until, start, \
    STARTED, stop, TIMER
from geometry_msgs.msg import AccelStamped, PoseStamped
import rclpy
from rolling_disk_ros.core.units import NS_PER_S
from rosgraph_msgs.msg import Clock

FLAT = os.path.join(REPO, 'config', 'flat.yaml')
SPHERE = os.path.join(REPO, 'config', 'sphere.yaml')
#: Clock ticks per second of /proc/<pid>/stat times.
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(process):
    """User + system CPU time [s] of ``process`` so far, from /proc/<pid>/stat."""
    with open(f'/proc/{process.pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def cpu_window(processes, seconds, node=None):
    """% of one core of each process over the same ``seconds`` s (spinning ``node``)."""
    before = {name: cpu_seconds(p) for name, p in processes.items()}
    start_wall = time.monotonic()
    while time.monotonic() - start_wall < seconds:
        if node is None:
            time.sleep(0.05)
        else:
            rclpy.spin_once(node, timeout_sec=0.05)
    wall = time.monotonic() - start_wall
    return {name: 100.0 * (cpu_seconds(p) - before[name]) / wall
            for name, p in processes.items()}


def report(label, usage):
    """Print each process's CPU and its ratio to the bare node's."""
    base = usage['bare rclpy node, Odometry at 100 Hz']
    print(f'== {label}')
    for name, value in usage.items():
        print(f'  {name}: {value:.1f} % of a core ({value / base:.2f} x the bare node)')


def main():
    """Run both measurements and print them with their baselines."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=4.0)
    args = parser.parse_args()
    rclpy.init()
    print('load average (1, 5, 15 min): ' + ', '.join(f'{v:.2f}' for v in os.getloadavg())
          + f' on {os.cpu_count()} CPUs')
    flat = ('--ros-args', '--params-file', FLAT)
    processes = {
        'bare rclpy node, Odometry at 100 Hz': start('-c', TIMER),
        'simulator (update_rate 1 kHz, publish_rate 100 Hz)':
            start('-m', 'rolling_disk_ros.nodes.simulator', *flat, '-r', 'odom:=sim_odom',
                  '-r', 'cmd_accel:=sim_cmd_accel'),
        'command bridge (100 Hz)':
            start('-m', 'rolling_disk_ros.nodes.command_bridge', *flat, '-r', 'odom:=sim_odom',
                  '-r', 'cmd_accel:=sim_cmd_accel'),
        'planner': start('-m', 'rolling_disk_ros.nodes.planner', *flat, '-r', 'odom:=sim_odom',
                         '-r', 'cmd_accel:=sim_cmd_accel'),
    }
    node = rclpy.create_node('bench_node_cpu')
    goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
    spin_until(node, lambda: goal_pub.get_subscription_count() > 0
               and node.count_publishers('sim_cmd_accel') > 0
               and node.count_subscribers('sim_odom') >= 2)
    time.sleep(2.0)  # start-up (imports, surface) is not what is measured
    report(f'idle, flat config ({args.seconds:g} s)', cpu_window(processes, args.seconds))
    goal = PoseStamped()
    goal.header.frame_id = 'odom'
    goal.pose.position.x, goal.pose.position.y = 5.0, 10.0
    goal.pose.orientation.w = 1.0
    goal_pub.publish(goal)
    cpu_window({}, 0.5, node)  # the planner plans and the maneuver starts
    report(f"the paper's flat maneuver ({args.seconds:g} s)",
           cpu_window(processes, args.seconds, node))
    stop(*processes.values())
    node.destroy_node()

    print('== simulator flat out in sim time, sphere config, odometry every 10 ms of sim time')
    node = rclpy.create_node('bench_clock')
    clock = []
    node.create_subscription(Clock, '/clock', lambda m: clock.append(
        (time.monotonic(), m.clock.sec + 1e-9 * m.clock.nanosec)), BEST_EFFORT)
    command = node.create_publisher(AccelStamped, 'cmd_accel', 10)
    simulator = start('-m', 'rolling_disk_ros.nodes.simulator', '--ros-args', '--params-file',
                      SPHERE, '-p', 'publish_clock:=true', '-p', 'real_time_factor:=0.0',
                      '-p', 'cmd_timeout:=0.0')
    spin_until(node, lambda: len(clock) > 10 and command.get_subscription_count() > 0)
    idle = clock_factor(node, args.seconds, clock)
    moving = AccelStamped()
    moving.accel.angular.y, moving.accel.angular.z = 0.1, 0.05
    command.publish(moving)
    rolling = clock_factor(node, args.seconds, clock)
    stop(simulator)
    node.destroy_node()
    print(f'  idle {idle:.1f} x, rolling and steering {rolling:.1f} x real time')
    print(f'  ceiling: the core alone (CommandSchedule in 10 ms strides, rolling and steering, '
          f'no ROS) {core_factor(args.seconds, 10 * NS_PER_S // 1000):.1f} x real time')
    print('load average (1, 5, 15 min): ' + ', '.join(f'{v:.2f}' for v in os.getloadavg())
          + f' on {os.cpu_count()} CPUs')
    rclpy.try_shutdown()


if __name__ == '__main__':
    try:
        main()
    finally:
        stop(*STARTED)
