"""
Faults over the live graph: killed nodes, signals, bad command lines, undeclared parameters.

Every node runs as its own process over the real middleware; the test's node (graph_probe)
watches what they publish. What is expected comes from the contract, not from the code: a
killed simulator must not leave its dead plan to the command bridge (zero torque once the
restarted simulator reports the disk at rest, where the plan would still be steering), a killed
planner must not leave ``rolling-disk goal --wait`` waiting (exit code 4 within the liveliness
lease), SIGINT and SIGTERM end every node with code 0 and no traceback.
"""

import os
import signal
import subprocess
import sys
import time

from cli_runner import run_cli
from graph_probe import Probe, RELIABLE
import pytest
from rolling_disk_ros.graph.processes import cli_argv
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FLAT = os.path.join(REPO_ROOT, 'config', 'flat.yaml')
#: The flat example's goal (from (0, 0, 0) heading +y).
GOAL = (5.0, 10.0, 0.0)
#: A torque this small is zero [N m] (the bridge's torques at rest on a plane are exact zeros).
ZERO_TORQUE = 1e-9
#: The goal client's exit code for an orphaned goal (README, docs/planner.md).
EXIT_ORPHANED = 4
#: How long `goal --wait` may take to notice a killed planner [s]: the planner's 2 s
#: liveliness lease plus a generous margin for two loaded cores; without the lease, Fast DDS
#: notices a killed participant only after 20 s.
ORPHAN_DEADLINE = 12.0


def node_args(*params):
    """Return ``--ros-args --params-file flat.yaml -p ...``."""
    args = ['--ros-args', '--params-file', FLAT]
    for param in params:
        args += ['-p', param]
    return args


@pytest.fixture
def probe():
    """Return a Probe following odometry and goal results, and the bridge's torques."""
    p = Probe(topics=('odom', 'goal_result'))
    p.torques = []
    p.node.create_subscription(
        Float64MultiArray, 'effort_controller/commands',
        lambda m: p.torques.append((time.monotonic(), list(m.data))), RELIABLE)
    yield p
    p.close()


def test_killed_simulator_leaves_no_dead_plan_to_the_bridge(start_executable, probe):
    # T = 5 s: the plan takes 15 s, so the restarted simulator is up while it would still run.
    planner = start_executable('planner', *node_args('phase_time:=5.0', 'odom_timeout:=1.0'))
    bridge = start_executable('command_bridge', *node_args())
    simulator = start_executable('simulator', *node_args())
    probe.watch(planner, bridge)
    probe.wait_odom(what='odometry from the simulator')
    probe.spin_until(lambda: probe.torques, 'torques from the bridge')
    goal = probe.send_goal(GOAL, (1.0, 0.0, 0.0))
    executing = probe.result(goal, ('EXECUTING',))
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 2.0, 'rolling')
    assert max(abs(t[1][0]) for t in probe.torques[-5:]) > 0.1  # the bridge drives the plan
    os.kill(simulator.popen.pid, signal.SIGKILL)
    simulator.popen.wait()
    result = probe.result(goal)
    assert result['status'] == 'ABORTED' and 'no odometry' in result['reason'], result
    # The planner's clock is the wall clock here: the plan's end in wall-clock seconds.
    end = executing['plan_start'] + executing['plan_duration']
    probe.watch(start_executable('simulator', *node_args()))
    probe.odom.clear()
    probe.wait_odom(what='odometry from the restarted simulator')
    assert time.time() < end - 1.0, 'the restarted simulator came too late to tell'
    restarted = time.monotonic()
    probe.spin_until(lambda: time.time() > end + 0.5, 'the end of the dead plan', timeout=30.0)
    # Allow the bridge one state_timeout (0.5 s) to take the new odometry.
    after = [t for wall, t in probe.torques if wall > restarted + 1.0]
    assert after, 'no torques from the bridge after the restart'
    assert max(abs(u) for t in after for u in t) <= ZERO_TORQUE, after[:5]
    assert probe.odom[-1].at_rest(0.0), 'the restarted simulator moved'
    assert planner.poll() is None and bridge.poll() is None


def test_killed_planner_ends_goal_wait_with_its_own_code(start_executable, ros_env, probe):
    simulator = start_executable('simulator', *node_args())
    planner = start_executable('planner', *node_args('phase_time:=3.0'))
    probe.watch(simulator)
    probe.wait_odom()
    client = subprocess.Popen(cli_argv('goal', *map(str, GOAL), '--wait'), env=ros_env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = client.stdout.readline()
        assert line.startswith('published goal'), line + client.stderr.read()
        line = client.stdout.readline()
        assert 'EXECUTING' in line, line
        os.kill(planner.popen.pid, signal.SIGKILL)
        killed = time.monotonic()
        errors = [client.stderr.readline().strip()]  # printed (and flushed) when it noticed
        waited = time.monotonic() - killed
        code = client.wait(timeout=60.0)
        errors += client.stderr.read().strip().splitlines()
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    print(f'goal --wait ended {waited:.2f} s after the planner was killed')
    assert code == EXIT_ORPHANED, errors
    assert waited < ORPHAN_DEADLINE, waited
    assert len(errors) == 1 and 'planner went away' in errors[0] and 'lease' in errors[0], errors
    # A restarted planner serves a new goal: it brakes the disk (still running the old plan
    # in the simulator) to rest, then plans.
    # odom_timeout: a new planner may take seconds to discover the simulator's odometry; a
    # longer command lead keeps late commands from distorting the maneuver on a loaded machine.
    start_executable('planner', *node_args('phase_time:=3.0', 'odom_timeout:=10.0',
                                           'command_lead_time:=1.5'))
    done = run_cli('goal', '0', '1', '0', '--yaw', '90', '--wait', '--timeout', '90', env=ros_env)
    assert done.returncode == 0 and 'SUCCEEDED' in done.stdout, done.stdout + done.stderr
    assert simulator.poll() is None


@pytest.mark.parametrize('args, named', [
    (['--ros-args', '-r', '__ns:=//bad'], '__ns:=//bad'),
    (['--heading', '1e308', '1e308', '0'], 'finite non-zero'),
    (['--heading', '0', '0', '0'], 'finite non-zero'),
])
def test_goal_command_line_errors_are_one_line(ros_env, args, named):
    done = run_cli('goal', '1', '0', '0', *args, env=ros_env, timeout=60.0)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0].startswith('rolling-disk goal: ') and named in lines[0], done.stderr


@pytest.mark.parametrize('node', ['simulator', 'planner', 'command_bridge'])
def test_nodes_refuse_bad_ros_arguments_in_one_line(ros_env, node):
    proc = subprocess.run([sys.executable, '-m', f'rolling_disk_ros.nodes.{node}', '--ros-args',
                           '-r', '__ns:=//bad'], env=ros_env, capture_output=True, text=True,
                          timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith(f'{node}: invalid ROS arguments') and '//bad' in lines[0]


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_stop_every_node_mid_maneuver_with_code_0(start_executable, probe, sig):
    nodes = [start_executable(name, *node_args('phase_time:=2.0'))
             for name in ('simulator', 'planner', 'command_bridge')]
    probe.watch(*nodes)
    probe.wait_odom()
    probe.spin_until(lambda: probe.torques, 'torques from the bridge')
    goal = probe.send_goal(GOAL, (1.0, 0.0, 0.0))
    probe.result(goal, ('EXECUTING',))
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 1.0, 'rolling')
    for node in nodes:
        node.popen.send_signal(sig)
    for node in nodes:
        assert node.popen.wait(timeout=30.0) == 0, node.describe()
        assert 'Traceback' not in node.stderr(), node.describe()


@pytest.mark.parametrize('node, typo, meant', [
    ('simulator', 'publish_rat', 'publish_rate'),
    ('planner', 'phase_tme', 'phase_time'),
    ('command_bridge', 'cmd_timeot', 'cmd_timeout'),
])
def test_undeclared_parameter_overrides_are_named_once(start_executable, probe, node, typo,
                                                       meant):
    process = start_executable(node, *node_args(f'{typo}:=1.0', 'modle:=dynamic'))
    probe.watch(process)
    deadline = time.monotonic() + 60.0
    while 'ignoring parameter' not in process.stderr():
        assert process.poll() is None and time.monotonic() < deadline, process.describe()
        time.sleep(0.1)
    probe.spin_for(0.5)
    lines = [line for line in process.stderr().splitlines() if 'ignoring parameter' in line]
    assert len(lines) == 1, lines
    assert f'{typo} (did you mean {meant}?)' in lines[0] and 'modle' in lines[0], lines
    # Shared file sections (/**) address every node: their names are not counted.
    assert 'initial_position' not in lines[0] and 'mass' not in lines[0], lines
