"""
CPU cost of the nodes in real time, against a bare rclpy node, and the sim-time rate flat out.

Run (nodes stay on this machine; use the sandbox where there is one)::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/bench_node_cpu.py [--seconds S]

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

from bench_graph import core_factor, REPO, run, sim_time_factors, spin_until, start, stop, \
    TIMER
from geometry_msgs.msg import PoseStamped
from proc_cpu import cpu_seconds, load_line
import rclpy
from rolling_disk_ros.core.base.units import NS_PER_S

FLAT = os.path.join(REPO, 'config', 'flat.yaml')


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
    print(load_line())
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
    idle, rolling = sim_time_factors(args.seconds)
    print(f'  idle {idle:.1f} x, rolling and steering {rolling:.1f} x real time')
    print(f'  ceiling: the core alone (CommandSchedule in 10 ms strides, rolling and steering, '
          f'no ROS) {core_factor(args.seconds, 10 * NS_PER_S // 1000):.1f} x real time')
    print(load_line())
    rclpy.try_shutdown()


if __name__ == '__main__':
    run(main)
