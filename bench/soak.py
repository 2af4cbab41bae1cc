"""
Soak test: random reachable goals on every config, in sim time as fast as it goes, for a while.

Run it with the network kept on this machine::

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    python bench/soak.py --duration 600 [--json soak.json] [--record]

For each parameter file in ``config/`` (or ``--configs``), one after the other, for
``--duration / number of configs`` seconds of sim time each: the simulator (``publish_clock``,
``real_time_factor: 0``, as fast as the machine allows), the planner and the command bridge on
sim time (and, with ``--record``, the recorder) are started as a user starts them; this process
sends one goal after another on ``goal_pose``, each a random point of the surface with a random
tangent heading that the core plans within the default motion limits
(:class:`rolling_disk_ros.core.base.limits.MotionLimits`) from the pose the disk is at, and waits
for its outcome on ``goal_result``. Meanwhile it counts the non-finite numbers in every message of
every topic the nodes publish (strings: the numbers of the JSON results and of the
``/diagnostics`` values), watches the processes (a process that exits is a crash: counted, its
last log line kept, restarted) and samples their resident memory (VmRSS from /proc) every
``--memory-period`` wall seconds.

Printed: per config, goals sent / succeeded / failed (with the reasons), the worst final
position and heading errors the planner reported, crashes, non-finite numbers by topic, RSS of
each node at the start, the end and its largest, and the speed (sim seconds per wall second);
``--json FILE`` writes all of it, the memory series included. Exit code 0 if no goal failed, no
process crashed and no number was non-finite; 1 otherwise.

Wall time: each config takes its sim share divided by the speed reached (the planner's
0.5 s wall-clock ``command_lead_time`` per goal included), plus about 20 s to start and stop
its processes. The figures of a run are in docs/bags.md.
"""

import argparse
from collections import Counter
import json
import math
import os
from pathlib import Path
import re
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(151 + os.getpid() % 80))
os.environ.pop('ROS_LOCALHOST_ONLY', None)

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from action_msgs.msg import GoalStatusArray  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry, Path as PathMsg  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rolling_disk_ros.bags.surface_json import surface_from_parameters  # noqa: E402
from rolling_disk_ros.config_files import read_parameters  # noqa: E402
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError  # noqa: E402
from rolling_disk_ros.core.base.limits import check_plan, MotionLimits  # noqa: E402
from rolling_disk_ros.core.model.frames import matrix_from_quaternion  # noqa: E402
from rolling_disk_ros.core.planning.maneuver import plan_maneuver  # noqa: E402
from rolling_disk_ros.graph.processes import localhost_environment, node_argv, \
    parameter_overlay, Process, record_argv, RECORDER, stop_graph  # noqa: E402
from rolling_disk_ros.ros import qos  # noqa: E402
from rolling_disk_ros.ros.conversions import goal_pose  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
import yaml  # noqa: E402

#: Topics watched for non-finite numbers: name -> (type, QoS). /clock is left out (integers).
WATCHED = {
    'odom': (Odometry, qos.STREAM), 'pose': (PoseStamped, qos.STREAM),
    'joint_states': (JointState, qos.STREAM), 'cmd_accel': (AccelStamped, qos.COMMANDS),
    'plan': (PathMsg, qos.LATCHED), 'plan_trajectory': (JointTrajectory, qos.LATCHED),
    'goal_status': (GoalStatusArray, qos.LATCHED), 'goal_result': (String, qos.RESULTS),
    'effort_controller/commands': (Float64MultiArray, qos.STREAM),
    'magnet/current': (Float64, qos.STREAM), 'magnet/force': (WrenchStamped, qos.STREAM),
    '/diagnostics': (DiagnosticArray, qos.STREAM),
    'surface_description': (String, qos.LATCHED),
}
#: Terminal goal states on goal_result.
TERMINAL = ('SUCCEEDED', 'ABORTED', 'CANCELED')
#: Wall seconds to wait for the graph (odometry, planner on goal_pose) after a start.
STARTUP_TIMEOUT = 120.0
#: Wall seconds a goal may take beyond its plan's length at the speed reached.
GOAL_MARGIN = 60.0
#: Draws of a random goal before giving up on one (each planned by the core).
MAX_DRAWS = 50
#: Goal distances are drawn up to this multiple of the reach the roll-rate limit allows.
REACH_FACTOR = 1.2
#: The next goal, drawn from where the current one should end, is kept if the disk ended
#: within this distance [m] of that point; otherwise one is drawn from where it is.
START_MATCH = 1e-6
#: Wall seconds between two RSS samples.
MEMORY_PERIOD = 5.0
#: The planner's odometry timeout in the soak [s, wall]: a loaded machine stalls the simulator.
PLANNER_ODOM_TIMEOUT = 10.0
MIB = 1024.0 * 1024.0
#: Distinct warnings kept per process (the most frequent).
WARNINGS_KEPT = 6
#: A number in a log line (replaced by '#' to group the warnings by kind).
NUMBER = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?')
#: Hex goal ids in log lines (grouped as well).
GOAL_ID = re.compile(r'\b[0-9a-f]{32}\b')


def count_nonfinite(value) -> int:
    """Return how many float numbers in a message (nested, arrays included) are not finite."""
    if isinstance(value, float):
        return 0 if math.isfinite(value) else 1
    if isinstance(value, np.ndarray):
        if value.dtype.kind == 'f':
            return int(np.count_nonzero(~np.isfinite(value)))
        return 0
    if isinstance(value, (bool, int, str, bytes)):
        return 0
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        if type(value).__name__ == 'array' and value.typecode in 'fd':
            return int(np.count_nonzero(~np.isfinite(np.frombuffer(value, dtype=value.typecode))))
        return sum(count_nonfinite(item) for item in value)
    fields = getattr(value, 'get_fields_and_field_types', None)
    if fields is None:
        return 0
    return sum(count_nonfinite(getattr(value, name)) for name in fields())


def count_nonfinite_json(text: str) -> int:
    """Return the non-finite numbers of a JSON text (NaN, Infinity; unparsable text: 1)."""
    found = []
    try:
        json.loads(text, parse_constant=lambda name: found.append(name) or 0.0)
    except ValueError:
        return 1
    return len(found)


def count_nonfinite_diagnostics(message: DiagnosticArray) -> int:
    """Return the non-finite numbers among the values of a DiagnosticArray (strings)."""
    count = 0
    for status in message.status:
        for item in status.values:
            for word in item.value.replace(',', ' ').split():
                try:
                    count += 0 if math.isfinite(float(word)) else 1
                except ValueError:
                    continue
    return count


def rss_bytes(pid: int) -> float:
    """Return the resident set size [bytes] of a process (NaN if it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return math.nan


def log_warnings(path: Path):
    """Return the WARN and ERROR lines of a node's log, grouped by kind: [(count, text)]."""
    kinds = Counter()
    try:
        lines = path.read_text(errors='replace').splitlines()
    except OSError:
        return []
    for line in lines:
        if '[WARN]' in line or '[ERROR]' in line:
            text = line.split(']: ', 1)[-1]
            kinds[NUMBER.sub('#', GOAL_ID.sub('<goal>', text))] += 1
    return [(count, text) for text, count in kinds.most_common(WARNINGS_KEPT)]


class SoakNode(Node):
    """Sends the goals, follows their results, counts non-finite numbers on every topic."""

    def __init__(self) -> None:
        super().__init__('rolling_disk_soak')
        self.messages = dict.fromkeys(WATCHED, 0)
        self.nonfinite = dict.fromkeys(WATCHED, 0)
        self.odom = None
        self.results = {}
        for name, (msg_type, profile) in WATCHED.items():
            self.create_subscription(msg_type, name, self._watcher(name), profile)
        self._goal_pub = self.create_publisher(PoseStamped, 'goal_pose', qos.STREAM)

    def _watcher(self, name: str):
        def on_message(message) -> None:
            self.messages[name] += 1
            if isinstance(message, String):
                self.nonfinite[name] += count_nonfinite_json(message.data)
                if name == 'goal_result':
                    self._on_result(message.data)
            elif isinstance(message, DiagnosticArray):
                self.nonfinite[name] += count_nonfinite_diagnostics(message)
            else:
                self.nonfinite[name] += count_nonfinite(message)
            if name == 'odom':
                self.odom = message
        return on_message

    def _on_result(self, text: str) -> None:
        try:
            result = json.loads(text)
            stamp = result['goal_stamp']
            key = int(stamp['sec']) * 1_000_000_000 + int(stamp['nanosec'])
        except (ValueError, KeyError, TypeError):
            return
        if result.get('status') in TERMINAL:
            self.results[key] = result

    def ready(self) -> bool:
        """Whether odometry flows and a planner listens on goal_pose."""
        return self.odom is not None and any(
            info.node_name == 'planner'
            for info in self.get_subscriptions_info_by_topic(self._goal_pub.topic_name))

    def pose(self):
        """Return the last odometry's (position, heading) and its sim time [s]."""
        p = self.odom.pose.pose
        q = p.orientation
        heading = matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 0]
        stamp = self.odom.header.stamp
        return (np.array([p.position.x, p.position.y, p.position.z]), heading,
                stamp.sec + stamp.nanosec * 1e-9)

    def send_goal(self, position, heading) -> int:
        """Publish a goal stamped with the wall time (its identity); return that stamp [ns]."""
        stamp_ns = time.time_ns()
        self._goal_pub.publish(goal_pose(position, heading, 'odom', stamp_ns))
        return stamp_ns


def draw_goal(surface, radius: float, phase_time: float, position, heading, rng,
              limits: MotionLimits):
    """
    Return a random goal (position, heading, plan duration [s]) plannable within the limits.

    The point is the projection onto the surface of a random offset of the current position, up
    to :data:`REACH_FACTOR` times the rolling distance the roll-rate limit allows in one phase
    (r w_max T / 2); the heading a random tangent direction there.

    None if no draw in :data:`MAX_DRAWS` was plannable within the limits.
    """
    reach = radius * limits.max_roll_rate * phase_time / 2.0
    for _ in range(MAX_DRAWS):
        offset = rng.normal(size=3)
        offset *= REACH_FACTOR * reach * rng.uniform() / np.linalg.norm(offset)
        try:
            goal = surface.project(position + offset)
            normal = surface.normal(goal)
            direction = rng.normal(size=3)
            direction -= (direction @ normal) * normal
            goal_heading = direction / np.linalg.norm(direction)
            plan = plan_maneuver(surface, radius, position, heading, goal, goal_heading,
                                 phase_time)
            check_plan(plan.segments, limits)
        except (PlanningError, InvalidParameterError, FloatingPointError, ValueError):
            continue
        return goal, goal_heading, plan.duration
    return None


class Graph:
    """The processes of one config: simulator, planner, bridge, optionally the recorder."""

    NODES = ('simulator', 'planner', 'command_bridge')

    def __init__(self, config: Path, out: Path, record: bool, rate: float) -> None:
        self.config = config
        self.logs = out / 'logs'
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = localhost_environment()
        overlay = {
            '/**/simulator': {'publish_clock': True, 'real_time_factor': rate},
            '/**/planner': {'use_sim_time': True, 'odom_timeout': PLANNER_ODOM_TIMEOUT},
            '/**/command_bridge': {'use_sim_time': True},
        }
        self.overlay = self.logs / 'soak_parameters.yaml'
        self.overlay.write_text(yaml.safe_dump(parameter_overlay(overlay)))
        self.argv = {name: node_argv(name, ['--params-file', str(config), '--params-file',
                                            str(self.overlay)]) for name in self.NODES}
        if record:
            self.argv[RECORDER] = record_argv(out / 'bag', config)
        self.processes = {}
        self.starts = dict.fromkeys(self.argv, 0)
        self.crashes = []
        for name in self.argv:
            self._start(name)

    def _start(self, name: str) -> None:
        self.starts[name] += 1
        label = name if self.starts[name] == 1 else f'{name}_{self.starts[name]}'
        self.processes[name] = Process(label, self.argv[name], self.env, self.logs)

    def check(self) -> None:
        """Count and restart every process that exited (a crash)."""
        for name, process in list(self.processes.items()):
            if not process.running():
                self.crashes.append({'process': name, 'exit_code': process.returncode,
                                     'last_line': process.last_line()})
                self._start(name)

    def rss(self):
        """Return the resident memory [bytes] of each process now."""
        return {name: rss_bytes(process.pid) for name, process in self.processes.items()}

    def stop(self):
        """SIGINT every process (the recorder first); return their exit codes."""
        return stop_graph(self.processes)

    def warnings(self):
        """Return each node's warnings, grouped by kind, over all its starts."""
        return {name: [w for log in sorted(self.logs.glob(f'{name}*.log'))
                       for w in log_warnings(log)] for name in self.argv}


def _sample_memory(node, graph: Graph, memory, period) -> None:
    memory['samples'].append({'wall_s': time.monotonic() - memory['start'],
                              'sim_s': node.pose()[2] if node.odom else None,
                              'rss_mib': {k: v / MIB for k, v in graph.rss().items()}})
    memory['next'] = time.monotonic() + period


def _spin_until(node, condition, timeout: float, graph: Graph, memory, period) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
        graph.check()
        if time.monotonic() >= memory['next']:
            _sample_memory(node, graph, memory, period)
    return True


def soak_config(config: Path, sim_seconds: float, rng, args, out: Path) -> dict:
    """Run the goals of one config for ``sim_seconds`` of sim time; return its report."""
    parameters = read_parameters(config)
    surface = surface_from_parameters(parameters)
    radius = float(parameters.get('disk_radius', 0.2))
    phase_time = parameters.get('phase_time', 2.0)
    phase_time = float(phase_time) if phase_time != 'auto' else 2.0
    limits = MotionLimits()
    graph = Graph(config, out, args.record, args.real_time_factor)
    node = SoakNode()
    memory = {'samples': [], 'next': time.monotonic(), 'start': time.monotonic()}
    report = {'config': config.stem, 'surface': surface.describe(), 'sent': 0,
              'succeeded': 0, 'failed': [], 'worst_position_error_m': 0.0,
              'worst_heading_error_rad': 0.0, 'sim_s': 0.0, 'speed': None}
    wall_start = time.monotonic()
    try:
        if not _spin_until(node, node.ready, STARTUP_TIMEOUT, graph, memory,
                           args.memory_period):
            report['failed'].append({'goal': None, 'status': 'not started', 'reason': (
                f'the graph did not come up in {STARTUP_TIMEOUT:g} s (logs in {graph.logs})')})
            return report
        sim_start = node.pose()[2]
        speed = 1.0
        upcoming = None
        while node.pose()[2] - sim_start < sim_seconds:
            position, heading, _ = node.pose()
            if upcoming is None or np.linalg.norm(position - upcoming[1]) > START_MATCH:
                upcoming = draw_goal(surface, radius, phase_time, position, heading, rng,
                                     limits), position
            if upcoming[0] is None:
                report['failed'].append({'goal': None, 'reason': f'no plannable goal from '
                                         f'{position.tolist()} in {MAX_DRAWS} draws'})
                break
            (goal, goal_heading, duration), _ = upcoming
            stamp = node.send_goal(goal, goal_heading)
            report['sent'] += 1
            # Draw the next goal now, from where this one should end, while the disk moves
            # (planning while it rests would let the sim time race ahead unused).
            upcoming = draw_goal(surface, radius, phase_time, goal, goal_heading, rng,
                                 limits), goal
            budget = duration / max(speed, 0.1) + GOAL_MARGIN
            if not _spin_until(node, lambda: stamp in node.results, budget, graph, memory,
                               args.memory_period):
                report['failed'].append({'goal': goal.tolist(), 'status': 'timeout',
                                         'reason': f'no result within {budget:.0f} s (wall)'})
                continue
            result = node.results.pop(stamp)
            if 'warm' not in memory:  # RSS from here on: lazy imports and caches are in
                memory['warm'] = len(memory['samples'])
                _sample_memory(node, graph, memory, args.memory_period)
            elapsed = time.monotonic() - wall_start
            speed = max((node.pose()[2] - sim_start) / elapsed, 0.1) if elapsed > 0 else 1.0
            if result['status'] == 'SUCCEEDED':
                report['succeeded'] += 1
            else:
                report['failed'].append({'goal': goal.tolist(), 'status': result['status'],
                                         'reason': result.get('reason', '')})
            for key, worst in (('position_error', 'worst_position_error_m'),
                               ('heading_error', 'worst_heading_error_rad')):
                value = result.get(key)
                if isinstance(value, (int, float)) and not value <= report[worst]:
                    report[worst] = float(value)
        report['sim_s'] = node.pose()[2] - sim_start
        _sample_memory(node, graph, memory, args.memory_period)
    finally:
        report['wall_s'] = time.monotonic() - wall_start
        report['messages'] = dict(node.messages)
        report['nonfinite'] = dict(node.nonfinite)
        node.destroy_node()
        report['crashes'] = list(graph.crashes)
        report['exit_codes'] = graph.stop()
        report['warnings'] = graph.warnings()
        report['memory'] = memory['samples']
        report['memory_warm_index'] = memory.get('warm', 0)
    report['speed'] = report['sim_s'] / report['wall_s'] if report['wall_s'] else None
    return report


def memory_summary(samples):
    """Return per process: RSS [MiB] at 0, 25, 50, 75 and 100 % of the samples, and the largest."""
    names = sorted({name for sample in samples for name in sample['rss_mib']})
    summary = {}
    for name in names:
        values = [s['rss_mib'][name] for s in samples
                  if name in s['rss_mib'] and math.isfinite(s['rss_mib'][name])]
        if values:
            summary[name] = {'over_time': [values[round(q * (len(values) - 1))]
                                           for q in (0.0, 0.25, 0.5, 0.75, 1.0)],
                             'max': max(values)}
    return summary


def print_report(reports) -> None:
    """Print the soak's figures as tables."""
    print(f'{"config":<12} {"sim s":>8} {"wall s":>7} {"speed":>6} {"sent":>5} {"ok":>5} '
          f'{"failed":>6} {"worst pos m":>11} {"worst hdg rad":>13} {"crashes":>7} '
          f'{"non-finite":>10}')
    for r in reports:
        print(f'{r["config"]:<12} {r.get("sim_s", 0.0):8.1f} {r["wall_s"]:7.1f} '
              f'{r["speed"] or 0.0:6.2f} {r["sent"]:5d} {r["succeeded"]:5d} '
              f'{len(r["failed"]):6d} {r["worst_position_error_m"]:11.2e} '
              f'{r["worst_heading_error_rad"]:13.2e} {len(r["crashes"]):7d} '
              f'{sum(r["nonfinite"].values()):10d}')
    print('\nfailures and crashes:')
    for r in reports:
        for failure in r['failed']:
            print(f'  {r["config"]}: {failure.get("status", "not sent")}: {failure["reason"]}')
        for crash in r['crashes']:
            print(f'  {r["config"]}: {crash["process"]} exited with {crash["exit_code"]}: '
                  f'{crash["last_line"]}')
    print('\nnode warnings (count x kind, numbers as #):')
    for r in reports:
        for name, kinds in r['warnings'].items():
            for count, text in kinds:
                print(f'  {r["config"]} {name}: {count} x {text}')
    print('\nmessages checked / non-finite numbers, by topic (all configs):')
    for topic in WATCHED:
        checked = sum(r['messages'][topic] for r in reports)
        bad = sum(r['nonfinite'][topic] for r in reports)
        print(f'  {topic:<28} {checked:9d} / {bad}')
    print('\nresident memory [MiB] from the end of the first goal to the end of the config, '
          'at 0, 25, 50, 75, 100 % of the samples (largest):')
    for r in reports:
        warm = r['memory'][r['memory_warm_index']:] or r['memory']
        for name, m in memory_summary(warm).items():
            series = ' '.join(f'{v:6.1f}' for v in m['over_time'])
            print(f'  {r["config"]:<12} {name:<15} {series}   ({m["max"]:.1f})')
    print('\nexit codes at the stop (SIGINT):')
    for r in reports:
        print(f'  {r["config"]:<12} ' + ', '.join(f'{k} {v}' for k, v in r['exit_codes'].items()))


def main() -> int:
    """Run the soak on the configs; print the report; return 0 if nothing went wrong."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=600.0,
                        help='total sim time [s], shared evenly by the configs (default 600)')
    parser.add_argument('--configs', nargs='*', metavar='NAME',
                        help='config names (default: every config/*.yaml)')
    parser.add_argument('--seed', type=int, default=13, help='random seed of the goals')
    parser.add_argument('--record', action='store_true', help='run the recorder as well')
    parser.add_argument('--real-time-factor', type=float, default=0.0,
                        help="the simulator's real_time_factor (default 0: as fast as it goes)")
    parser.add_argument('--memory-period', type=float, default=MEMORY_PERIOD,
                        help='wall seconds between RSS samples (default %(default)s)')
    parser.add_argument('--json', metavar='FILE', help='write the full report as JSON')
    parser.add_argument('--out', default='soak_out', help='logs (and bags) directory')
    args = parser.parse_args()
    if not (math.isfinite(args.duration) and args.duration > 0.0):
        parser.error(f'--duration must be a finite number > 0, got {args.duration}')
    names = args.configs or sorted(p.stem for p in (REPO / 'config').glob('*.yaml'))
    configs = [REPO / 'config' / f'{name}.yaml' for name in names]
    missing = [str(c) for c in configs if not c.is_file()]
    if missing:
        parser.error(f'no such config: {", ".join(missing)}')
    rng = np.random.default_rng(args.seed)
    share = args.duration / len(configs)
    out = Path(args.out)
    reports = []
    rclpy.init()
    try:
        for config in configs:
            print(f'soak: {config.stem} for {share:.0f} s of sim time ...', file=sys.stderr,
                  flush=True)
            reports.append(soak_config(config, share, rng, args, out / config.stem))
    finally:
        rclpy.try_shutdown()
    print_report(reports)
    if args.json:
        Path(args.json).write_text(json.dumps(reports, indent=1) + '\n')
    bad = any(r['failed'] or r['crashes'] or any(r['nonfinite'].values()) for r in reports)
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
