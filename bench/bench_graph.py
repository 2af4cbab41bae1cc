"""
Time the live graph: goal-to-first-command latency, odometry rate and jitter, real-time factor.

Each figure is printed next to a baseline, and with the machine's load average (the figures
mean little on a machine busy with other work).

Run (nodes stay on this machine; use the sandbox where there is one)::

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python bench/bench_graph.py [--goals N] [--seconds S]

- **Latency**: wall time from publishing a goal to receiving the first ``cmd_accel``, over N
  goals. Baseline: a relay node that answers each goal with one AccelStamped at once (the same
  processes and transport, no planning).
- **Odometry**: rate and inter-arrival jitter of ``odom`` (100 Hz) as received, over S seconds.
  Baseline: a bare rclpy timer publishing Odometry at 100 Hz.
- **Real-time factor**: sim seconds per wall second of the simulator with
  ``publish_clock:=true, real_time_factor:=0.0`` (as fast as possible), measured on ``/clock``,
  idle and while rolling and steering. Baseline: the core alone (``CommandSchedule`` advanced
  in the node's 10 ms strides and in 1 ms steps, no ROS), the ceiling the node could reach.
"""

import argparse
import os
import statistics
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(50 + os.getpid() % 50))

from geometry_msgs.msg import AccelStamped, PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
import numpy as np  # noqa: E402
from proc_cpu import load_line  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rolling_disk_ros.core.control.schedule import CommandSchedule, NS_PER_S  # noqa: E402
from rolling_disk_ros.core.model.dynamics import DiskState  # noqa: E402
from rolling_disk_ros.core.surfaces import make_surface  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLAT = os.path.join(REPO, 'config', 'flat.yaml')
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)

RELAY = """
import rclpy
from geometry_msgs.msg import AccelStamped, PoseStamped
rclpy.init()
node = rclpy.create_node('relay')
pub = node.create_publisher(AccelStamped, 'cmd_accel', 100)
node.create_subscription(PoseStamped, 'goal_pose', lambda m: pub.publish(AccelStamped()), 10)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""
TIMER = """
import rclpy
from nav_msgs.msg import Odometry
rclpy.init()
node = rclpy.create_node('timer_publisher')
pub = node.create_publisher(Odometry, 'odom', 10)
node.create_timer(0.01, lambda: pub.publish(Odometry()))
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


#: Every process started, so that main() stops them whatever happens.
STARTED = []


def start(*args, pythonpath=None):
    """
    Start ``python ARGS`` on this machine only, the package on its path; return it.

    ``pythonpath`` replaces the path: the package of another checkout.
    """
    # Imported here, not above: bench_bridge_cpu.py --callbacks-only imports this module with
    # another checkout's package on the path, which may have no graph/.
    from rolling_disk_ros.graph.processes import localhost_environment, Process
    env = localhost_environment()
    if pythonpath is not None:
        env['PYTHONPATH'] = pythonpath
    process = Process(' '.join(args[:2]), [sys.executable, *args], env, None)
    STARTED.append(process)
    return process


def stop(*processes):
    """Ctrl-C the processes and wait for them (10 s, then SIGKILL)."""
    if processes:  # none with --callbacks-only (see start)
        from rolling_disk_ros.graph.processes import stop_all
        stop_all(processes, timeout=10.0)


def run(main):
    """Run a graph benchmark's ``main``, then stop every process it started, whatever happens."""
    try:
        main()
    finally:
        stop(*STARTED)


def spin_until(node, condition, timeout=60.0):
    """Spin ``node`` until ``condition()``; raise after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError('the graph did not answer in time')
        rclpy.spin_once(node, timeout_sec=0.005)


def latencies(node, goals, wait_for_result):
    """Publish ``goals`` goals; return the goal-to-first-command latencies [s]."""
    commands = []
    node.create_subscription(AccelStamped, 'cmd_accel',
                             lambda m: commands.append(time.monotonic()), RELIABLE)
    publisher = node.create_publisher(PoseStamped, 'goal_pose', 10)
    spin_until(node, lambda: publisher.get_subscription_count() > 0
               and node.count_publishers('cmd_accel') > 0)
    if wait_for_result:  # the planner needs odometry before it plans
        odom = []
        node.create_subscription(Odometry, 'odom', odom.append, RELIABLE)
        spin_until(node, lambda: odom)
        time.sleep(0.5)
    result = []
    for k in range(goals):
        goal = PoseStamped()
        goal.header.frame_id = 'odom'
        goal.pose.position.x = 0.5 if k % 2 == 0 else 0.0
        goal.pose.orientation.w = 1.0
        commands.clear()
        sent = time.monotonic()
        publisher.publish(goal)
        spin_until(node, lambda: commands, timeout=10.0)
        result.append(commands[0] - sent)
        # Let the rest of this plan go by, and drain its commands before the next goal.
        deadline = time.monotonic() + wait_for_result + 0.2
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.005)
    return result


def arrivals(node, topic, kind, seconds):
    """Receipt times of ``topic`` over ``seconds`` s."""
    times = []
    node.create_subscription(kind, topic, lambda m: times.append(time.monotonic()), RELIABLE)
    spin_until(node, lambda: times)
    times.clear()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.005)
    return np.array(times)


def clock_factor(node, seconds, clock):
    """Sim seconds per wall second on /clock over ``seconds``."""
    clock.clear()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.005)
    walls = [w for w, _ in clock]
    sims = [s for _, s in clock]
    return float(np.polyfit(walls, sims, 1)[0])


def core_factor(seconds, step, surface=None, begin=None, command=(1.0, 0.5)):
    """
    Sim seconds per wall second of CommandSchedule alone, rolling and steering.

    Advanced every ``step`` ns under ``command`` (u1, u2) [rad/s^2] from rest at ``begin``
    (a DiskState) on ``surface`` (default: the sphere config's, from its top).
    """
    if surface is None:
        surface = make_surface('sphere', {'radius': 2.0})
        begin = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]))
    schedule = CommandSchedule(surface, 0.2, begin, 0, command)
    t = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        t += step
        schedule.advance(t)
    return t / NS_PER_S / (time.perf_counter() - start)


def sim_time_factors(seconds):
    """
    Sim seconds per wall second of the simulator flat out: (idle, rolling and steering).

    On the sphere config with ``publish_clock:=true, real_time_factor:=0.0`` (odometry every
    10 ms of sim time), each measured on /clock over ``seconds``.
    """
    node = rclpy.create_node('bench_clock')
    clock = []
    node.create_subscription(Clock, '/clock', lambda m: clock.append(
        (time.monotonic(), m.clock.sec + 1e-9 * m.clock.nanosec)), BEST_EFFORT)
    command = node.create_publisher(AccelStamped, 'cmd_accel', 10)
    simulator = start('-m', 'rolling_disk_ros.nodes.simulator', '--ros-args', '--params-file',
                      os.path.join(REPO, 'config', 'sphere.yaml'), '-p', 'publish_clock:=true',
                      '-p', 'real_time_factor:=0.0', '-p', 'cmd_timeout:=0.0')
    spin_until(node, lambda: len(clock) > 10 and command.get_subscription_count() > 0)
    idle = clock_factor(node, seconds, clock)
    moving = AccelStamped()
    moving.accel.angular.y, moving.accel.angular.z = 0.1, 0.05
    command.publish(moving)
    rolling = clock_factor(node, seconds, clock)
    stop(simulator)
    node.destroy_node()
    return idle, rolling


def describe(name, values, unit='ms', scale=1e3):
    """Return 'name: median, p95, max' of values."""
    v = np.asarray(values) * scale
    return (f'{name}: median {np.median(v):.3f} {unit}, p95 {np.percentile(v, 95):.3f} {unit}, '
            f'max {v.max():.3f} {unit} (n = {len(v)})')


def main():
    """Run the three measurements and print them with their baselines."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--goals', type=int, default=20)
    parser.add_argument('--seconds', type=float, default=5.0)
    args = parser.parse_args()
    rclpy.init()
    print(load_line())
    print('== goal-to-first-command latency (wall clock)')
    node = rclpy.create_node('bench_latency')
    relay = start('-c', RELAY)
    base = latencies(node, args.goals, 0.0)
    stop(relay)
    node.destroy_node()
    node = rclpy.create_node('bench_latency_planner')
    flat = ['--ros-args', '--params-file', FLAT, '-p', 'phase_time:=0.1']
    simulator = start('-m', 'rolling_disk_ros.nodes.simulator', *flat)
    planner = start('-m', 'rolling_disk_ros.nodes.planner', *flat)
    measured = latencies(node, args.goals, 1.0)
    stop(planner, simulator)
    node.destroy_node()
    print('  ' + describe('planner (plan, path, trajectory, 5-7 commands)', measured))
    print('  first goals [ms]: ' + ', '.join(f'{1e3 * v:.1f}' for v in measured[:5]))
    print('  ' + describe('baseline relay (one command, no planning)', base))

    print(f'== odometry rate and jitter ({args.seconds:g} s, as received)')
    for label, process_args in (
            ('simulator (publish_rate 100 Hz, update_rate 1 kHz)',
             ('-m', 'rolling_disk_ros.nodes.simulator', *flat)),
            ('baseline bare rclpy timer, 100 Hz', ('-c', TIMER))):
        node = rclpy.create_node('bench_odom')
        process = start(*process_args)
        times = arrivals(node, 'odom', Odometry, args.seconds)
        stop(process)
        node.destroy_node()
        gaps = np.diff(times)
        print(f'  {label}: {len(times) / (times[-1] - times[0]):.2f} Hz, inter-arrival '
              f'{1e3 * gaps.mean():.3f} ms +- {1e3 * statistics.pstdev(gaps):.3f} ms '
              f'(std), p99 {1e3 * np.percentile(gaps, 99):.3f} ms, max {1e3 * gaps.max():.3f} ms')

    print(f'== simulator real-time factor flat out ({args.seconds:g} s each)')
    idle, rolling = sim_time_factors(args.seconds)
    print(f'  simulator node (odom, pose, joint_states at 100 Hz sim, /clock): idle '
          f'{idle:.1f} x, rolling and steering (Runge-Kutta) {rolling:.1f} x real time')
    for stride in (10, 1):
        print(f'  baseline core alone (CommandSchedule advanced every {stride} ms, rolling and '
              f'steering): {core_factor(args.seconds, stride * NS_PER_S // 1000):.1f} x '
              'real time')
    print(load_line())
    rclpy.try_shutdown()


if __name__ == '__main__':
    run(main)
