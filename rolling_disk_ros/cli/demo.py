r"""
``rolling-disk demo``: the paper's maneuver through the live ROS 2 graph, with bag and figures.

Examples::

    rolling-disk demo                                # sphere example, real time, into demo_sphere/
    rolling-disk demo --example flat --fast --out /tmp/flat
    rolling-disk demo --example wall --model dynamic --fast   # bridge torques drive the disk
    rolling-disk demo --example wall --model dynamic --fast \
        --plant-param magnet_gain=14 --plant-param magnet_saturation_force=70  # 30 % weaker
    rolling-disk demo --scenario push_back --control feedback   # pushed 3 N back mid-roll
    rolling-disk demo --scenario push_back --compare            # both modes, one figure
    rolling-disk demo --scenario list

Starts the simulator, planner, command bridge and recorder as background processes (their logs
in ``DIR/logs``), configured by the example's parameter file; sends the example's goal; shows
the phase progress; waits for the outcome on ``goal_status``; stops the recorder cleanly;
analyzes the bag (``DIR/bag``) into figures and ``metrics.json`` in ``DIR``; prints a summary.
Exit 0 only if the goal was reached (status SUCCEEDED, and the bag's last odometry within 1 mm
of the goal, or its last ``ground_truth`` within 3 mm where it has one: odometry noise); 1 if
not, or with one line on stderr if a process died, the graph did not come up, or the command
bridge cannot start, exits or publishes no torque (``--no-bridge`` runs without it); 2 for bad
arguments.

Every process runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (the demo talks only to
itself) and, unless ``ROS_DOMAIN_ID`` is set, a domain of its own. ``--fast`` runs under sim
time: the simulator publishes ``/clock`` at ``--rate`` times real time and every other process
uses it. ``--model dynamic`` runs the simulator's dynamic model, driven by the bridge's
torques and magnet current instead of ``cmd_accel`` (the bridge is then required); with
``--fast`` sim time waits for the bridge at each of its ticks (``lockstep_period``), and the
figures include the contact mode, slip speed and traction against the friction limit. The bridge
then runs at 200 Hz with ``command_lead`` half its period, the simulator publishing the state at
that rate, and the planner counts rates up to 1e-3 rad/s as at rest (its rest_rate_tolerance);
``--plant-param NAME=VALUE`` makes the simulated robot differ from the bridge's
belief (the simulator's ``plant.NAME``).

``--scenario NAME`` runs a world of :mod:`rolling_disk_ros.scenarios` instead of an example: its
config, the dynamic model under sim time (at ``--rate``, default 1: the simulator in lockstep
with the bridge), its robot (``plant.*``, with ``--plant-param`` on top), odometry noise and
node parameters (bridge at 100 Hz with half a period of command_lead, the planner's settling
and corrections), and its push, which the demo publishes on ``disturbance`` at the push's time
after the plan's start. The summary then also gives the tracking error against the plan
measured from the bag (:mod:`rolling_disk_ros.bags.plan_tracking`, both control modes) and the
final error on ``ground_truth`` where the bag has it (with noise; the exit code then uses it).
``--compare`` runs twice, ``open_loop`` into ``OUT/open_loop`` and ``feedback`` into
``OUT/feedback``, and draws both from their bags into ``OUT/comparison.png``: paths against
the plan, position and heading tracking errors over time, the push shaded, final errors in the
legend; its exit code is the feedback run's.
"""

import argparse
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional

from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rolling_disk_ros.bags.recorder import DEFAULT_TOPICS, MATCHED_TOPIC, \
    NODE_NAME as RECORDER_NODE
from rolling_disk_ros.cli.arguments import finite_float, parameter_assignment
from rolling_disk_ros.config_files import config_path, example_names, read_parameters
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.disturbance import PushPublisher, TOPIC as DISTURBANCE_TOPIC
from rolling_disk_ros.ros.goal_client import GoalClient
from rolling_disk_ros.scenarios import CONTROL_SETTLE_TIME, push_events, push_window, \
    Scenario, SCENARIOS, SETTLE_TIME, world
from std_msgs.msg import Float64MultiArray, String
import yaml

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
#: Sim seconds per wall second with --fast.
FAST_RATE = 5.0
#: Sim seconds per wall second asked for with --scenario (the lockstep may hold it lower).
SCENARIO_RATE = 1.0
#: The word that lists the scenarios.
LIST = 'list'
#: The order of the --compare runs: the control modes (the exit code is the last one's).
COMPARED = ('open_loop', 'feedback')
#: The --compare figure, in OUT.
COMPARISON_FIGURE = 'comparison.png'
#: Wall seconds to wait for the graph to come up (processes start, discover each other).
STARTUP_TIMEOUT = 120.0
#: Wall seconds allowed beyond the plan's duration (scaled to wall time) for the outcome.
OUTCOME_MARGIN = 60.0
#: Sim seconds recorded after the outcome, so the bag ends with the disk at rest.
TAIL_TIME = 0.3
#: Wall seconds a process gets to exit after SIGINT before it is killed.
STOP_TIMEOUT = 20.0
#: Topics whose publishers the recorder must have matched before the goal is sent.
RECORDED_BEFORE_GOAL = ('odom', 'cmd_accel', 'goal_pose', 'goal_status', 'joint_states')
#: The same for the bridge's topics, when it runs.
BRIDGE_TOPICS = ('effort_controller/commands', 'magnet/current', 'magnet/force')
#: The bag's last odometry must be this close to the goal [m] for exit code 0.
BAG_GOAL_TOLERANCE = 1e-3
#: With odometry noise (ground_truth in the bag), its last true pose must be this close [m]:
#: the planner judges the goal on the noisy odometry, and with 1 mm and 0.1 degree of noise the
#: closed loop keeps the true end within 3 mm (the noise scenario measured 0.06 to 1.1 mm).
TRUE_GOAL_TOLERANCE = 3e-3
#: The planner's odom_timeout in the demo [s, wall clock]: its default (1 s) aborts the goal
#: when a loaded machine stalls the simulator that long.
PLANNER_ODOM_TIMEOUT = 10.0
#: Wall seconds to wait for the bridge's first torque once everything else is ready.
BRIDGE_WAIT = 30.0
#: The simulator models ``--model`` chooses from.
MODELS = ('kinematic', 'dynamic')
#: Bridge output rate with --model dynamic [Hz]: also the simulator's publish_rate and, with
#: --fast, its lockstep; the bridge's command_lead is half its period. Offline (rolling-disk
#: simulate --model dynamic --control-rate 200 --bridge-lead 0.0025) the flat, sphere, wall and
#: tank examples then end within 0.26 mm of their goals.
DYNAMIC_CONTROL_RATE = 200.0
#: The planner's rest_rate_tolerance with --model dynamic [rad/s]: driven open loop through
#: the bridge's torques the disk ends its plan still creeping at about 1e-4 rad/s (the flat
#: example: 8e-5 rad/s, 17 um/s) until the bridge's watchdog brakes it; the planner's default
#: (1e-6) is the kinematic model's.
DYNAMIC_REST_RATE_TOLERANCE = 1e-3
#: With --model dynamic --fast, how long sim time waits for the bridge at a tick [s, wall
#: clock] once it has run (until its first outputs the simulator waits without a limit).
LOCKSTEP_TIMEOUT = 30.0
#: Environment variables that would send discovery elsewhere than this machine.
UNSAFE_VARIABLES = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                    'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


class DemoError(RuntimeError):
    """The demo cannot go on (a node died, the graph did not come up); one-line message."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``demo``."""
    from rolling_disk_ros.nodes.planner import CONTROLS, PARAMETERS
    control = next(p.default for p in PARAMETERS if p.name == 'control')
    parser.add_argument('--example',
                        help='example: config/<EXAMPLE>.yaml (flat, sphere, wall, tank, ...; '
                        'default sphere), or the path of a parameter file with example.goal_*')
    parser.add_argument('--scenario', metavar='NAME',
                        help='a closed-loop scenario instead (rolling_disk_ros.scenarios: its '
                        "config, robot, push and noise; model dynamic, sim time); 'list' lists "
                        'them')
    parser.add_argument('--out', help='output directory (default: demo_<EXAMPLE or SCENARIO>)')
    parser.add_argument('--fast', action='store_true',
                        help='run under sim time, faster than real time')
    parser.add_argument('--rate', type=finite_float,
                        help=f'sim seconds per wall second with --fast (default {FAST_RATE:g}; '
                        f'with --scenario {SCENARIO_RATE:g})')
    parser.add_argument('--no-bridge', action='store_true',
                        help='run without the command bridge (without this option the demo '
                        'fails if the bridge cannot start, exits or publishes no torque)')
    parser.add_argument('--model', choices=MODELS,
                        help="simulator model: 'dynamic' is driven by the bridge's torques and "
                        'magnet current, and can slip and fall (default kinematic; dynamic '
                        'with --scenario)')
    parser.add_argument('--control', choices=CONTROLS, default=control,
                        help="planner: 'feedback' corrects the commands at 50 Hz towards the "
                        "plan and plans final corrections (default: the planner's, "
                        '%(default)s)')
    parser.add_argument('--compare', action='store_true',
                        help='run open_loop and feedback in turn (OUT/open_loop, OUT/feedback) '
                        'and draw both against the plan from their bags into '
                        f'OUT/{COMPARISON_FIGURE}')
    parser.add_argument('--plant-param', type=parameter_assignment, action='append',
                        default=[], metavar='NAME=VALUE',
                        help='with --model dynamic: the simulated robot differs from the '
                        "bridge's in this robot parameter (the simulator's plant.NAME, e.g. "
                        'magnet_gain=14 magnet_saturation_force=70 for a magnet 30 %% weaker); '
                        'repeatable')


def demo_environment() -> Dict[str, str]:
    """Return the environment for the demo's processes: localhost discovery, own domain."""
    env = dict(os.environ)
    for name in UNSAFE_VARIABLES:
        env.pop(name, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    env['PYTHONUNBUFFERED'] = '1'
    package_root = str(Path(__file__).resolve().parent.parent.parent)
    env['PYTHONPATH'] = os.pathsep.join(
        [package_root] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return env


class Process:
    """A background process of the demo, its output in a log file."""

    def __init__(self, name: str, argv: List[str], env: Dict[str, str], log_dir: Path):
        self.name = name
        self.log_path = log_dir / f'{name}.log'
        with open(self.log_path, 'wb') as log:
            self.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                          stderr=subprocess.STDOUT, env=env,
                                          start_new_session=True)

    def running(self) -> bool:
        """Whether it has not exited yet."""
        return self.popen.poll() is None

    def last_line(self) -> str:
        """Return the last line of its log (why it stopped, usually)."""
        lines = self.log_path.read_text(errors='replace').strip().splitlines()
        return lines[-1] if lines else '(no output)'

    def stop(self, timeout: float = STOP_TIMEOUT) -> Optional[int]:
        """SIGINT, wait, then SIGKILL its process group; return the exit code."""
        if self.running():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        return self.popen.returncode


def _node_argv(name: str, ros_args: List[str]) -> List[str]:
    return [sys.executable, '-m', 'rolling_disk_ros.cli.main', 'node', name, '--ros-args',
            *ros_args]


def _bridge_importable() -> Optional[str]:
    """None if the bridge module imports and has a main(), else why not."""
    try:
        import importlib
        module = importlib.import_module('rolling_disk_ros.nodes.command_bridge')
    except Exception as exc:  # noqa: B902 - any failure means: run without the bridge
        return f'{type(exc).__name__}: {exc}'
    return None if hasattr(module, 'main') else f'no main() in {module.__name__}'


def _unique_bag_path(out: Path) -> Path:
    bag = out / 'bag'
    index = 1
    while bag.exists():
        bag = out / f'bag_{index}'
        index += 1
    return bag


def _say(text: str) -> None:
    print(text, flush=True)


def _scenario_list() -> str:
    return '\n'.join(f'  {name}: {s.description}' for name, s in SCENARIOS.items())


def _scenario(args: argparse.Namespace) -> Optional[Scenario]:
    """Return the scenario asked for (None: an example); settle its options. Raises ValueError."""
    if args.scenario is None:
        args.example = args.example or 'sphere'
        args.model = args.model or 'kinematic'
        args.rate = FAST_RATE if args.rate is None else args.rate
        return None
    scenario = SCENARIOS.get(args.scenario)
    if scenario is None:
        raise ValueError(f'unknown scenario {args.scenario!r}; the scenarios:\n'
                         f'{_scenario_list()}')
    if args.example is not None:
        raise ValueError('--scenario and --example exclude each other (a scenario has its '
                         'config)')
    if args.model == 'kinematic':
        raise ValueError('--scenario runs the dynamic model (drop --model kinematic)')
    args.example = scenario.config_path()
    args.model = 'dynamic'
    args.fast = True
    args.rate = SCENARIO_RATE if args.rate is None else args.rate
    return scenario


def run(args: argparse.Namespace) -> int:
    """Run the demo; return 0 if the goal was reached."""
    if args.scenario == LIST:
        print(f'rolling-disk demo: the scenarios (--scenario NAME):\n{_scenario_list()}')
        return EXIT_USAGE
    try:
        scenario = _scenario(args)
    except ValueError as exc:
        print(f'rolling-disk demo: {exc}', file=sys.stderr)
        return EXIT_USAGE
    try:
        example = Path(args.example)
        config = (example if example.suffix == '.yaml' and example.is_file()
                  else config_path(args.example))
    except FileNotFoundError:
        print(f'rolling-disk demo: unknown example {args.example!r} (available: '
              f'{", ".join(example_names())})', file=sys.stderr)
        return EXIT_USAGE
    parameters = read_parameters(config)
    if 'example.goal_position' not in parameters:
        print(f'rolling-disk demo: {config} has no example.goal_position', file=sys.stderr)
        return EXIT_USAGE
    if args.plant_param and args.model != 'dynamic':
        print('rolling-disk demo: --plant-param needs --model dynamic', file=sys.stderr)
        return EXIT_USAGE
    if args.model == 'dynamic' and args.no_bridge:
        print('rolling-disk demo: --model dynamic needs the command bridge (drop --no-bridge)',
              file=sys.stderr)
        return EXIT_USAGE
    if args.fast and not args.rate > 0.0:
        print(f'rolling-disk demo: --rate must be > 0, got {args.rate}', file=sys.stderr)
        return EXIT_USAGE
    why = None if args.no_bridge else _bridge_importable()
    if why is not None:
        print(f'rolling-disk demo: the command bridge cannot start: {why} (--no-bridge runs '
              'without it)', file=sys.stderr)
        return EXIT_FAILED
    out = Path(args.out or f'demo_{scenario.name if scenario else config.stem}')
    env = demo_environment()
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    for name in UNSAFE_VARIABLES:
        os.environ.pop(name, None)
    if not args.compare:
        return Demo(args, config, parameters, out, env, args.control, scenario).run()
    return _compare(args, config, parameters, out, env, scenario)


def _compare(args: argparse.Namespace, config: Path, parameters: Dict[str, object], out: Path,
             env: Dict[str, str], scenario: Optional[Scenario]) -> int:
    """Run each control mode of :data:`COMPARED`, then draw both; return the last one's code."""
    from rolling_disk_ros.bags.figures import plot_comparison
    from rolling_disk_ros.bags.plan_tracking import plan_tracking
    from rolling_disk_ros.bags.reader import BagError, open_bag
    bags, code = {}, EXIT_FAILED
    for control in COMPARED:
        demo = Demo(args, config, parameters, out / control, env, control, scenario)
        code = demo.run()
        if demo.interrupted:
            return EXIT_FAILED
        bags[control] = demo.bag
    try:
        runs = {}
        for control, bag in bags.items():
            with open_bag(bag) as opened:
                runs[control.replace('_', ' ')] = plan_tracking(opened)
    except BagError as exc:
        print(f'rolling-disk demo: no comparison: {exc}', file=sys.stderr)
        return EXIT_FAILED
    source = next(iter(runs.values())).source
    title = (f'{scenario.description if scenario else config.stem} (live graph, dynamic '
             f'model, on {source})' if args.model == 'dynamic' else f'{config.stem} (live graph)')
    figure = plot_comparison(runs, title, out / COMPARISON_FIGURE)
    _say(f'demo: comparison figure {figure}: ' + '; '.join(
        f'{label} final {_mm(run.final_position_error)}, '
        f'{_deg(math.degrees(run.final_heading_error))}, peak tracking error '
        f'{_mm(run.peak_position_error)}' for label, run in runs.items()))
    return code


class Demo:
    """The demo's processes, its own node, and the steps from start-up to the summary."""

    def __init__(self, args: argparse.Namespace, config: Path, parameters: Dict[str, object],
                 out: Path, env: Dict[str, str], control: str,
                 scenario: Optional[Scenario] = None) -> None:
        self.args = args
        self.config = config
        self.parameters = parameters
        self.out = out
        self.env = env
        self.control = control
        self.scenario = scenario
        (out / 'logs').mkdir(parents=True, exist_ok=True)
        self.bag = _unique_bag_path(out)
        self.interrupted = False
        self.processes: Dict[str, Process] = {}
        self.bridge_note = ''

    def _start_processes(self) -> None:
        # The demo's own settings go in a second parameter file, in node sections: a
        # node-specific section of the config (/**/simulator) would beat a -p override.
        overlay = {'/**/simulator': {}, '/**/planner': {'odom_timeout': PLANNER_ODOM_TIMEOUT},
                   '/**/command_bridge': {}}
        if self.args.fast:
            overlay['/**/simulator'].update(publish_clock=True,
                                            real_time_factor=float(self.args.rate))
            overlay['/**/planner']['use_sim_time'] = True
            overlay['/**/command_bridge']['use_sim_time'] = True
        overlay['/**/planner']['control'] = self.control
        if self.scenario is not None:
            for node, values in self.scenario.node_parameters().items():
                overlay[f'/**/{node}'].update(_nested(values))
            overlay['/**/simulator']['lockstep_timeout'] = LOCKSTEP_TIMEOUT
            if self.args.plant_param:  # an empty mapping does not parse as a parameter
                overlay['/**/simulator'].setdefault('plant', {}).update(self.args.plant_param)
        elif self.args.model == 'dynamic':
            overlay['/**/simulator']['model'] = 'dynamic'
            overlay['/**/command_bridge'].update(publish_rate=DYNAMIC_CONTROL_RATE,
                                                 command_lead=0.5 / DYNAMIC_CONTROL_RATE)
            overlay['/**/simulator']['publish_rate'] = DYNAMIC_CONTROL_RATE
            overlay['/**/planner']['rest_rate_tolerance'] = DYNAMIC_REST_RATE_TOLERANCE
            if self.args.plant_param:
                overlay['/**/simulator']['plant'] = dict(self.args.plant_param)
            if self.args.fast:
                overlay['/**/simulator'].update(lockstep_period=1.0 / DYNAMIC_CONTROL_RATE,
                                                lockstep_timeout=LOCKSTEP_TIMEOUT)
        overlay_path = self.out / 'logs' / 'demo_parameters.yaml'
        overlay_path.write_text(yaml.safe_dump(
            {node: {'ros__parameters': values} for node, values in overlay.items() if values}),
            encoding='utf-8')
        common = ['--params-file', str(self.config), '--params-file', str(overlay_path)]
        logs = self.out / 'logs'
        record = [sys.executable, '-m', 'rolling_disk_ros.cli.main', 'record', '-o',
                  str(self.bag), '--params-file', str(self.config)]
        # Neither /clock nor sim time for the recorder: following /clock costs a callback per
        # tick, and the receive time the middleware stamps does not lag behind a busy executor.
        # The analysis maps those times onto the messages' sim-time stamps.
        record += [t for t in DEFAULT_TOPICS if t != '/clock']
        self.processes['recorder'] = Process('recorder', record, self.env, logs)
        self.processes['simulator'] = Process(
            'simulator', _node_argv('simulator', common), self.env, logs)
        self.processes['planner'] = Process(
            'planner', _node_argv('planner', common), self.env, logs)
        if self.args.no_bridge:
            self.bridge_note = 'bridge not started (--no-bridge)'
        else:
            self.processes['bridge'] = Process(
                'bridge', _node_argv('command_bridge', common), self.env, logs)

    def _check_alive(self) -> None:
        for name, process in list(self.processes.items()):
            if process.running():
                continue
            hint = '; --no-bridge runs without it' if name == 'bridge' else ''
            raise DemoError(f'{name} exited with code {process.popen.returncode}: '
                            f'{process.last_line()} (log: {process.log_path}{hint})')

    def run(self) -> int:
        """Start everything, run the goal, stop everything, analyze; return the exit code."""
        what = (f'scenario {self.scenario.name} ({self.scenario.description}; {self.config})'
                if self.scenario else f'example {self.args.example} ({self.config})')
        _say(f'demo: {what}, control {self.control}, '
             f'{"sim time at %g x real time" % self.args.rate if self.args.fast else "real time"}'
             f', ROS_DOMAIN_ID={self.env["ROS_DOMAIN_ID"]}, discovery on localhost')
        outcome = None
        failed = False
        self._start_processes()
        rclpy.init(args=['rolling-disk-demo'])
        try:
            node = DemoNode(self.args.fast, self._push() is not None)
            try:
                outcome = self._drive(node)
            finally:
                node.destroy_node()
        except DemoError as exc:
            failed = True
            print(f'rolling-disk demo: {exc}', file=sys.stderr)
        except KeyboardInterrupt:
            self.interrupted = True
            print('rolling-disk demo: interrupted; stopping', file=sys.stderr)
        finally:
            rclpy.try_shutdown()
            self._stop_all()
        if self.interrupted or failed:
            return EXIT_FAILED
        return self._report(outcome)

    def _drive(self, node) -> Optional[dict]:
        """Wait for the graph, send the goal, follow it; return the outcome (None: none)."""
        deadline = time.monotonic() + STARTUP_TIMEOUT
        _say('demo: waiting for simulator, planner and recorder ...')
        bridge_deadline = None
        while True:
            self._check_alive()
            bridge = 'bridge' in self.processes
            missing = node.missing(RECORDED_BEFORE_GOAL + (BRIDGE_TOPICS if bridge else ())
                                   + ((DISTURBANCE_TOPIC,) if node.pusher else ()))
            if bridge and node.torque_count == 0 and not node.missing(RECORDED_BEFORE_GOAL):
                # Its timers run on /clock: silent means it has no time (or no state) yet.
                bridge_deadline = bridge_deadline or time.monotonic() + BRIDGE_WAIT
                if time.monotonic() > bridge_deadline:
                    raise DemoError(f'the command bridge published no torque on '
                                    f'{node.resolve_topic_name(BRIDGE_TOPICS[0])} in '
                                    f'{BRIDGE_WAIT:g} s (log: {self.processes["bridge"].log_path}'
                                    '; --no-bridge runs without it)')
                missing = missing or 'no torque from the bridge yet'
            if not missing:
                break
            if time.monotonic() > deadline:
                raise DemoError(f'the graph did not come up in {STARTUP_TIMEOUT:g} s: '
                                f'{missing} (logs in {self.out / "logs"})')
            node.spin_once(0.05)
        goal_position = [float(v) for v in self.parameters['example.goal_position']]
        goal_heading = [float(v) for v in self.parameters['example.goal_heading']]
        phases = self._planned_phases(goal_position, goal_heading)
        node.send_goal(goal_position, goal_heading)
        _say(f'demo: goal {goal_position} heading {goal_heading} sent; plan: '
             + ', '.join(f'{p.kind} {p.angle:+.4f} rad' for p in phases))
        total = phases[-1].start + phases[-1].duration if phases else 0.0
        if self.scenario is not None:
            # Every attempt (the plan, then each correction's) may last as long, settling too.
            total = (total + CONTROL_SETTLE_TIME + SETTLE_TIME) * (
                1 + self.scenario.node_parameters()['planner']['max_corrections'])
        wall_budget = total / (self.args.rate if self.args.fast else 1.0) + OUTCOME_MARGIN
        deadline = time.monotonic() + wall_budget
        progress = PhaseProgress(phases, total)
        push, plan_start_ns = self._push(), None
        while node.outcome is None:
            self._check_alive()
            if time.monotonic() > deadline:
                raise DemoError(f'no outcome on goal_status within {wall_budget:.0f} s')
            node.spin_once(0.05)
            if node.plan_start_ns is not None:
                if push is not None and plan_start_ns is None:
                    # The first plan's start (corrections start later plans without a push).
                    plan_start_ns = node.plan_start_ns
                    node.pusher.arm(push_events(push, plan_start_ns))
                progress.show(node.now_ns() - node.plan_start_ns)
            if node.pusher is not None and node.odom_stamp_ns is not None:
                node.pusher.update(node.odom_stamp_ns)
        progress.finish()
        tail_end = node.now_ns() + round(TAIL_TIME * 1e9)
        tail_deadline = time.monotonic() + STOP_TIMEOUT
        while node.now_ns() < tail_end and time.monotonic() < tail_deadline:
            node.spin_once(0.05)
        return node.outcome

    def _push(self):
        """Return the scenario's push (times since the plan's start), or None."""
        return None if self.scenario is None else push_window(self.scenario,
                                                              world(self.scenario))

    def _planned_phases(self, goal_position, goal_heading):
        """Return the phases of the example's plan, planned here with the core (for progress)."""
        from rolling_disk_ros.bags.surface_json import surface_from_parameters
        from rolling_disk_ros.core.planning.maneuver import plan_maneuver
        p = self.parameters
        plan = plan_maneuver(surface_from_parameters(p), float(p['disk_radius']),
                             p['initial_position'], p['initial_heading'], goal_position,
                             goal_heading, float(p['phase_time']))
        return plan.phases

    def _stop_all(self) -> None:
        recorder = self.processes.pop('recorder', None)
        if recorder is not None:
            code = recorder.stop()
            if code not in (0, None):
                _say(f'demo: recorder exited with code {code}: {recorder.last_line()}')
        for process in self.processes.values():
            process.stop()

    def _report(self, outcome: Optional[dict]) -> int:
        """Analyze the bag, print the summary; return the exit code."""
        from rolling_disk_ros.bags.analysis import compute_metrics, load_run
        from rolling_disk_ros.bags.figures import write_figures
        from rolling_disk_ros.bags.reader import BagError, open_bag
        try:
            with open_bag(self.bag) as bag:
                run_data = load_run(bag)
                metrics = compute_metrics(run_data)
                metrics.update({'bag': str(self.bag), 'storage': bag.storage,
                                'bag_version': bag.version})
        except BagError as exc:
            print(f'rolling-disk demo: {exc}', file=sys.stderr)
            return EXIT_FAILED
        figures = write_figures(run_data, self.out)
        metrics['figures'] = [str(p) for p in figures]
        metrics['outcome'] = outcome
        metrics['scenario'] = None if self.scenario is None else self.scenario.name
        metrics['control'] = self.control
        metrics['plan_tracking'] = self._plan_tracking()
        (self.out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n',
                                               encoding='utf-8')
        status = outcome['status'] if outcome else 'no outcome'
        _say(f'demo: goal {status}' + (f': {outcome["reason"]}' if outcome and
                                       outcome.get('reason') else ''))
        _say(f'  final position error {_mm(metrics["position_error_m"])}, heading error '
             f'{_deg(metrics["heading_error_deg"])} (last odometry in the bag vs the goal)')
        if metrics['true_position_error_m'] is not None:
            _say(f'  true final error {_mm(metrics["true_position_error_m"])}, heading error '
                 f'{_deg(math.degrees(metrics["true_heading_error_rad"]))} (last ground_truth '
                 'in the bag vs the goal)')
        against = metrics['plan_tracking']
        if against is not None:
            _say(f'  against the plan (from the bag, on {against["source"]}): peak tracking '
                 f'error {_mm(against["peak_position_m"])}, '
                 f'{_deg(math.degrees(against["peak_heading_rad"]))}'
                 + ''.join(f'; push ({", ".join(f"{c:.3g}" for c in p["force_n"])}) N from '
                           f't = {p["start_s"]:.3f} to {p["end_s"]:.3f} s'
                           for p in against['pushes']))
        tracking = metrics['tracking_error']
        if tracking is not None:
            _say(f'  tracking error: max {_mm(tracking["max_position_m"])}, '
                 f'{_deg(math.degrees(tracking["max_heading_rad"]))}; final '
                 f'{_mm(math.hypot(tracking["final"]["along_m"], tracking["final"]["cross_m"]))}'
                 f', {_deg(math.degrees(tracking["final"]["heading_rad"]))}')
        residuals = metrics['residuals']
        if residuals is not None:
            _say(f'  largest distance from the surface {residuals["max_distance_m"]:.2e} m, '
                 f'|gamma.n| {residuals["max_heading_normal"]:.2e}')
        torques = ', '.join(f'{k} {v:.3g} N m' for k, v in metrics['peak_torques'].items()
                            if v is not None)
        _say(f'  peak torques: {torques or "n/a"}' + (f' ({self.bridge_note})'
                                                      if self.bridge_note else ''))
        margin = metrics['min_adhesion_margin']
        _say(f'  smallest adhesion margin: {"n/a" if margin is None else f"{margin:.3g}"}')
        if metrics['contact_events'] is not None:
            _say(f'  contact: {metrics["slip_events"]} slip events; '
                 + ', '.join(f'{e["mode"]} at {e["time"]:.3f} s'
                             for e in metrics['contact_events'][:8]))
        messages = sum(info['count'] for info in metrics['topics'].values())
        _say(f'  bag: {self.bag} ({metrics["storage"]}, metadata version '
             f'{metrics["bag_version"]}, {messages} messages, '
             f'{metrics["odometry_samples"]} odometry)')
        _say(f'  figures: {", ".join(p.name for p in figures)} in {self.out}; metrics.json')
        if not (outcome and outcome['status'] == 'SUCCEEDED'):
            return EXIT_FAILED
        true = metrics['true_position_error_m']
        if true is not None:
            if true > TRUE_GOAL_TOLERANCE:
                _say(f'demo: the true end (the last ground_truth in the bag) is {_mm(true)} '
                     f'from the goal, more than {_mm(TRUE_GOAL_TOLERANCE)}')
                return EXIT_FAILED
            return EXIT_OK
        error = metrics['position_error_m']
        if error is None or error > BAG_GOAL_TOLERANCE:
            _say(f'demo: the bag disagrees: its last odometry is {_mm(error)} from the goal '
                 f'(more than {_mm(BAG_GOAL_TOLERANCE)}); the recording missed the end')
            return EXIT_FAILED
        return EXIT_OK

    def _plan_tracking(self) -> Optional[dict]:
        """Return the run against its plans, from the bag (None without a plan)."""
        from rolling_disk_ros.bags.plan_tracking import plan_tracking, push_spans
        from rolling_disk_ros.bags.reader import BagError, open_bag
        try:
            with open_bag(self.bag) as bag:
                run = plan_tracking(bag)
        except BagError:
            return None
        forces = [f for _, f in run.disturbances if any(f)]
        return {'source': run.source, 'peak_position_m': run.peak_position_error,
                'peak_heading_rad': run.peak_heading_error,
                'final_position_m': run.final_position_error,
                'final_heading_rad': run.final_heading_error,
                'pushes': [{'start_s': a, 'end_s': b, 'force_n': [float(c) for c in f]}
                           for (a, b), f in zip(push_spans(run), forces)]}


def _nested(values: Dict[str, object]) -> Dict[str, object]:
    """Parameters as a params file nests them: ``{'plant.mass': 2.5}`` -> ``{'plant': {...}}``."""
    nested: Dict[str, object] = {}
    for name, value in values.items():
        head, _, rest = name.partition('.')
        if rest:
            nested.setdefault(head, {}).update(_nested({rest: value}))
        else:
            nested[name] = value
    return nested


def _mm(value: Optional[float]) -> str:
    return 'n/a' if value is None else f'{value * 1e3:.3g} mm'


def _deg(value: Optional[float]) -> str:
    return 'n/a' if value is None else f'{value:.3g} deg'


class DemoNode(Node):
    """The demo's own node: watches the graph, sends the goal, follows its status."""

    def __init__(self, sim_time: bool, pushes: bool = False) -> None:
        super().__init__('rolling_disk_demo', parameter_overrides=[
            Parameter('use_sim_time', value=sim_time)])
        self.odom_count = 0
        #: The latest odometry's stamp [ns] (the simulator's time; lockstep holds it).
        self.odom_stamp_ns: Optional[int] = None
        self.pusher = PushPublisher(self) if pushes else None
        self.torque_count = 0
        self._goals = GoalClient(self)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.STREAM)
        self.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 self._on_torque, qos.STREAM)
        self._recorder_matched: Dict[str, int] = {}
        self.create_subscription(String, f'/{RECORDER_NODE}/{MATCHED_TOPIC[2:]}',
                                 self._on_matched, qos.LATCHED)

    def _on_matched(self, msg: String) -> None:
        try:
            self._recorder_matched = dict(json.loads(msg.data))
        except (TypeError, ValueError):
            pass

    def _on_odom(self, msg: Odometry) -> None:
        self.odom_count += 1
        self.odom_stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_torque(self, msg: Float64MultiArray) -> None:
        self.torque_count += 1

    @property
    def outcome(self) -> Optional[dict]:
        """Return the goal's final result (goal_result JSON), None while it runs."""
        return self._goals.outcome

    @property
    def plan_start_ns(self) -> Optional[int]:
        """Return the start of the goal's plan [ns], once it executes."""
        return self._goals.plan_start_ns

    def _recorded(self, topic: str) -> bool:
        """Whether the recorder's subscription has matched every publisher of the topic."""
        name = self.resolve_topic_name(topic)
        publishers = self.count_publishers(name)
        return publishers > 0 and self._recorder_matched.get(name, 0) >= publishers

    def missing(self, topics) -> str:
        """Say what the graph still lacks before the goal can go out ('' when ready)."""
        lacking = []
        if self.odom_count == 0:
            lacking.append('no odometry from the simulator')
        if not any(info.node_name == 'planner' for info in
                   self.get_subscriptions_info_by_topic(self._goals.topic)) \
                or self._goals.publisher.get_subscription_count() < 2:
            lacking.append('planner and recorder not both matched on goal_pose')
        unrecorded = [t for t in topics if not self._recorded(t)]
        if unrecorded:
            lacking.append(f'recorder not yet on {", ".join(unrecorded)}')
        return '; '.join(lacking)

    def send_goal(self, position, heading) -> None:
        """Publish the goal, stamped with the wall time that identifies it in the results."""
        self._goals.send(position, heading)

    def now_ns(self) -> int:
        """Return the node's time (sim time with --fast) [ns]."""
        return self.get_clock().now().nanoseconds

    def spin_once(self, timeout: float) -> None:
        """Handle callbacks for up to ``timeout`` s."""
        rclpy.spin_once(self, timeout_sec=timeout)


class PhaseProgress:
    """Shows which phase runs: a bar on a terminal, one line per phase otherwise."""

    WIDTH = 30

    def __init__(self, phases, total: float) -> None:
        self.phases = phases
        self.total = total
        self.current = -1
        self.tty = sys.stdout.isatty()

    def show(self, elapsed_ns: int) -> None:
        """Update the display for the time since the plan's start [ns]."""
        t = max(0.0, elapsed_ns / 1e9)
        index = next((i for i, p in enumerate(self.phases) if t < p.start + p.duration),
                     len(self.phases) - 1)
        phase = self.phases[index]
        label = (f'phase {index + 1}/{len(self.phases)} {phase.kind} '
                 f'{phase.angle:+.4f} rad')
        if self.tty:
            filled = int(self.WIDTH * min(t / self.total, 1.0)) if self.total else self.WIDTH
            print(f'\r  [{"#" * filled}{"." * (self.WIDTH - filled)}] t = {t:6.2f} s  '
                  f'{label}   ', end='', flush=True)
        elif index != self.current:
            _say(f'  t = {t:.2f} s: {label}')
        self.current = index

    def finish(self) -> None:
        """End the bar's line."""
        if self.tty and self.current >= 0:
            print(flush=True)
