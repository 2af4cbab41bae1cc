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

This verb holds the options and the demo's node settings; the pieces it calls are
:mod:`rolling_disk_ros.graph.processes` (the processes and their environment),
:mod:`rolling_disk_ros.graph.watcher` (the demo's node: the graph coming up, the goal's
outcome), :class:`rolling_disk_ros.cli.progress.PhaseProgress` and
:mod:`rolling_disk_ros.bags.demo_report` (metrics, figures, summary and verdict from the bag).
"""

import argparse
from pathlib import Path
import sys
from typing import Dict, Optional

import rclpy
from rolling_disk_ros.bags.recorder import DEFAULT_TOPICS
from rolling_disk_ros.cli.arguments import finite_float, parameter_assignment
from rolling_disk_ros.cli.progress import PhaseProgress
from rolling_disk_ros.config_files import config_path, example_names, read_parameters
from rolling_disk_ros.graph.processes import GraphError, keep_on_this_machine, \
    localhost_environment, node_argv, parameter_overlay, Process, record_argv, RECORDER, \
    stop_graph, STOP_TIMEOUT
from rolling_disk_ros.graph.watcher import BRIDGE, BRIDGE_WAIT, DemoWatcher, STARTUP_TIMEOUT
from rolling_disk_ros.scenarios import CONTROL_SETTLE_TIME, push_window, Scenario, SCENARIOS, \
    SETTLE_TIME, world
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
#: Wall seconds allowed beyond the plan's duration (scaled to wall time) for the outcome.
OUTCOME_MARGIN = 60.0
#: Sim seconds recorded after the outcome, so the bag ends with the disk at rest.
TAIL_TIME = 0.3
#: The planner's odom_timeout in the demo [s, wall clock]: its default (1 s) aborts the goal
#: when a loaded machine stalls the simulator that long.
PLANNER_ODOM_TIMEOUT = 10.0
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


#: What the demo's messages about a process add, by process name.
HINTS = {BRIDGE: '; --no-bridge runs without it'}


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
    parser.add_argument('--bridge-wait', type=finite_float, default=BRIDGE_WAIT,
                        metavar='SECONDS',
                        help='how long the bridge may stay silent once the rest of the graph is '
                        f'up (default %(default)g s; at most {STARTUP_TIMEOUT:g})')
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
    if not 0.0 < args.bridge_wait <= STARTUP_TIMEOUT:
        print(f'rolling-disk demo: --bridge-wait must be in (0, {STARTUP_TIMEOUT:g}] s, got '
              f'{args.bridge_wait:g}', file=sys.stderr)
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
    env = localhost_environment()
    keep_on_this_machine(env)
    if not args.compare:
        return Demo(args, config, parameters, out, env, args.control, scenario).run()
    return _compare(args, config, parameters, out, env, scenario)


def _compare(args: argparse.Namespace, config: Path, parameters: Dict[str, object], out: Path,
             env: Dict[str, str], scenario: Optional[Scenario]) -> int:
    """Run each control mode of :data:`COMPARED`, then draw both; return the last one's code."""
    from rolling_disk_ros.bags.demo_report import comparison_line, comparison_runs
    from rolling_disk_ros.bags.figures import plot_comparison
    from rolling_disk_ros.bags.reader import BagError
    bags, code = {}, EXIT_FAILED
    for control in COMPARED:
        demo = Demo(args, config, parameters, out / control, env, control, scenario)
        code = demo.run()
        if demo.interrupted:
            return EXIT_FAILED
        bags[control] = demo.bag
    try:
        runs = comparison_runs(bags)
    except BagError as exc:
        print(f'rolling-disk demo: no comparison: {exc}', file=sys.stderr)
        return EXIT_FAILED
    source = next(iter(runs.values())).source
    title = (f'{scenario.description if scenario else config.stem} (live graph, dynamic '
             f'model, on {source})' if args.model == 'dynamic' else f'{config.stem} (live graph)')
    figure = plot_comparison(runs, title, out / COMPARISON_FIGURE)
    _say(comparison_line(figure, runs))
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
        overlay_path.write_text(yaml.safe_dump(parameter_overlay(overlay)), encoding='utf-8')
        common = ['--params-file', str(self.config), '--params-file', str(overlay_path)]
        logs = self.out / 'logs'
        # Neither /clock nor sim time for the recorder: following /clock costs a callback per
        # tick, and the receive time the middleware stamps does not lag behind a busy executor.
        # The analysis maps those times onto the messages' sim-time stamps.
        record = record_argv(self.bag, self.config, [t for t in DEFAULT_TOPICS if t != '/clock'])
        self.processes[RECORDER] = Process(RECORDER, record, self.env, logs)
        self.processes['simulator'] = Process(
            'simulator', node_argv('simulator', common), self.env, logs)
        self.processes['planner'] = Process(
            'planner', node_argv('planner', common), self.env, logs)
        if self.args.no_bridge:
            self.bridge_note = 'bridge not started (--no-bridge)'
        else:
            self.processes[BRIDGE] = Process(
                BRIDGE, node_argv('command_bridge', common), self.env, logs)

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
            node = DemoWatcher(self.args.fast, self._push() is not None)
            try:
                outcome = self._drive(node)
            finally:
                node.destroy_node()
        except GraphError as exc:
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
        _say('demo: waiting for simulator, planner and recorder ...')
        node.wait_for_graph(self.processes, self.out / 'logs', HINTS, self.args.bridge_wait)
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
        node.follow_goal(PhaseProgress(phases, total), wall_budget, self._push(), self.processes,
                         HINTS)
        node.spin_for(TAIL_TIME, STOP_TIMEOUT)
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
        code = stop_graph(self.processes).get(RECORDER)
        if code not in (0, None):
            _say(f'demo: recorder exited with code {code}: '
                 f'{self.processes[RECORDER].last_line()}')

    def _report(self, outcome: Optional[dict]) -> int:
        """Analyze the bag, print the summary; return the exit code."""
        from rolling_disk_ros.bags.demo_report import demo_metrics, summary_lines, verdict
        from rolling_disk_ros.bags.reader import BagError
        try:
            metrics, figures = demo_metrics(
                self.bag, self.out, outcome,
                None if self.scenario is None else self.scenario.name, self.control)
        except BagError as exc:
            print(f'rolling-disk demo: {exc}', file=sys.stderr)
            return EXIT_FAILED
        for line in summary_lines(metrics, figures, outcome, self.bridge_note, self.out):
            _say(line)
        reached, why_not = verdict(metrics, outcome)
        if why_not:
            _say(why_not)
        return EXIT_OK if reached else EXIT_FAILED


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
