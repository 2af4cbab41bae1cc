"""
The live graph end to end: simulator and planner as separate processes, measured on odom.

The test's own node (graph_probe.Probe) sends goals and measures the outcome on ``odom``.
Expected values are the paper's (section III, computed here from the closed forms),
never taken from the planner: the goal pose itself, the peak rolling rate
w_r* = 2 * (path length / r) / T and the heading at the end of the rolling phase.
"""

from concurrent.futures import ThreadPoolExecutor
import math
import os

from cli_runner import run_cli
from geometry_msgs.msg import PoseStamped
from graph_probe import GRAPH_TOPICS, heading_error, NS, Probe, stamp_ns
import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: A goal is reached within 1 mm and 0.1 degree of it on odom, at rest.
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = math.radians(0.1)
REST_TOLERANCE = 1e-6
#: Sim-time runs ask for this real-time factor and must reach at least MIN_REAL_TIME_FACTOR.
REAL_TIME_FACTOR = 10.0
MIN_REAL_TIME_FACTOR = 5.0
#: The simulator's publish_rate in the sim-time runs [Hz of sim time].
SIM_PUBLISH_RATE = 100.0
T = 2.0
#: Odometry's rolling rate against the closed-form profile, relative to its peak.
ROLL_RATE_TOLERANCE = 1e-6
R = 0.2
#: The planner's odom_timeout in these tests [s, steady clock].
PLANNER_ODOM_TIMEOUT = 10.0
#: Braking deceleration of the preemption test [rad/s^2].
BRAKE = 20.0
SQRT2 = math.sqrt(2.0)

EXAMPLES = {
    # start (0,0,0) heading +y; path length sqrt(125); at the end of phase 2 gamma = (1,2,0)/sqrt5.
    'flat': {'goal': (5.0, 10.0, 0.0), 'heading': (1.0, 0.0, 0.0), 'normal': (0.0, 0.0, 1.0),
             'roll_angle': math.sqrt(125.0) / R,
             'phase2_heading': np.array([1.0, 2.0, 0.0]) / math.sqrt(5.0)},
    # sphere R = 2 from the north pole: a quarter great circle, roll angle R (pi/2) / r = 5 pi.
    'sphere': {'goal': (SQRT2, -SQRT2, 0.0), 'heading': (1.0 / SQRT2, 1.0 / SQRT2, 0.0),
               'normal': (SQRT2 / 2.0, -SQRT2 / 2.0, 0.0), 'roll_angle': 5.0 * math.pi,
               'phase2_heading': np.array([0.0, 0.0, -1.0])},
}


def config(name):
    """Return the path of config/<name>.yaml in this source tree."""
    return os.path.join(REPO_ROOT, 'config', f'{name}.yaml')


def start_graph(start_executable, example, timing, *extra, namespace=None,
                rate=REAL_TIME_FACTOR, control='open_loop'):
    """
    Start simulator and planner for an example; return (simulator, planner).

    The planner sends the paper's schedule once (``control: open_loop``) unless told: these
    tests measure that schedule and the simulator's own pace (in feedback sim time waits for
    the planner's commands, test_feedback_graph.py).
    """
    sim_args = ['--ros-args', '--params-file', config(example), *extra]
    # odom_timeout: a loaded 2-core machine can stall the simulator for over a second; a test
    # that wants the timeout sooner passes its own in ``extra`` (the later -p wins).
    planner_args = ['--ros-args', '--params-file', config(example), '-p',
                    f'odom_timeout:={PLANNER_ODOM_TIMEOUT}', '-p', f'control:={control}',
                    *extra]
    if namespace:
        sim_args += ['-r', f'__ns:={namespace}']
        planner_args += ['-r', f'__ns:={namespace}']
    if timing == 'sim':
        # The default rate, explicitly: at 10 x it means 1000 odom messages per wall second,
        # which the simulator, the planner and this test all keep up with.
        sim_args += ['-p', 'publish_clock:=true', '-p', f'real_time_factor:={rate}', '-p',
                     f'publish_rate:={SIM_PUBLISH_RATE}']
        planner_args += ['-p', 'use_sim_time:=true']
    return start_executable('simulator', *sim_args), start_executable('planner', *planner_args)


@pytest.fixture
def probe():
    """Return a Probe in the root namespace, also following /clock; close it afterwards."""
    p = Probe(topics=GRAPH_TOPICS + ('/clock',))
    yield p
    p.close()


def assert_at_goal(sample, goal, heading):
    """Check an odom sample against a goal pose: 1 mm, 0.1 degree, at rest."""
    position_error = float(np.linalg.norm(sample.position - np.asarray(goal)))
    angle = heading_error(sample.heading, heading)
    assert position_error <= POSITION_TOLERANCE, (position_error, sample.position)
    assert angle <= HEADING_TOLERANCE, (angle, sample.heading)
    assert sample.at_rest(REST_TOLERANCE), (sample.rolling_rate, sample.steering_rate)
    return position_error, angle


def final_state(probe, goal_stamp):
    """Wait for the goal to succeed; return the first odom at rest after its plan's end."""
    result = probe.result(goal_stamp)
    assert result['status'] == 'SUCCEEDED', result
    executing = probe.result(goal_stamp, ('EXECUTING',))
    end_ns = round((executing['plan_start'] + executing['plan_duration']) * NS)
    return probe.final_rest(end_ns)


def run_example(probe, example):
    """Send the example's goal, wait for SUCCEEDED; return (result, plan start ns)."""
    spec = EXAMPLES[example]
    probe.wait_odom(what='odometry from the simulator')
    goal_stamp = probe.send_goal(spec['goal'], spec['heading'], normal=spec['normal'])
    probe.result(goal_stamp, ('EXECUTING',))
    probe.spin_until(lambda: probe.trajectories, 'plan_trajectory')
    start_ns = stamp_ns(probe.trajectories[-1].header.stamp)
    result = probe.result(goal_stamp)
    assert result['status'] == 'SUCCEEDED', result
    return result, start_ns


@pytest.mark.parametrize('timing', [pytest.param('real', marks=pytest.mark.slow), 'sim'])
@pytest.mark.parametrize('example', ['flat', 'sphere'])
def test_paper_maneuver(start_executable, probe, example, timing):
    spec = EXAMPLES[example]
    probe.watch(*start_graph(start_executable, example, timing))
    result, start_ns = run_example(probe, example)
    end_ns = start_ns + round(3 * T * NS)
    final = probe.final_rest(end_ns)
    assert_at_goal(final, spec['goal'], spec['heading'])
    during = [s for s in probe.odom if start_ns <= s.stamp_ns <= end_ns]
    # The rolling phase [T, 2T] follows the bang-bang profile (9): |w| = w* (1 - |2 tau / T - 1|)
    # with w* = 2 angle / T, at every odometry sample received (a loaded probe may miss some,
    # so each sample is checked at its own stamp rather than the peak looked for).
    peak = 2.0 * spec['roll_angle'] / T
    rolling = [s for s in during if start_ns + T * NS < s.stamp_ns < start_ns + 2 * T * NS]
    assert len(rolling) > 10, f'{len(rolling)} odometry samples in the rolling phase'
    for sample in rolling:
        tau = (sample.stamp_ns - start_ns) / NS - T
        expected = peak * (1.0 - abs(2.0 * tau / T - 1.0))
        assert abs(sample.rolling_rate) == pytest.approx(expected, abs=ROLL_RATE_TOLERANCE * peak)
    # Heading at the end of the rolling phase (t = 2T), nearest sample.
    switch = min(during, key=lambda s: abs(s.stamp_ns - (start_ns + round(2 * T * NS))))
    assert heading_error(switch.heading, spec['phase2_heading']) < 1e-3
    assert np.linalg.norm(switch.position - np.asarray(spec['goal'])) < 1e-3
    # Odometry is in odom, twist in base_link; the pose's z axis is the surface normal.
    assert (final.frame_id, final.child_frame_id) == ('odom', 'base_link')
    np.testing.assert_allclose(final.normal, spec['normal'], atol=1e-9)
    if timing == 'sim':
        # Sim seconds per wall second during the maneuver: slope of /clock against its receipt
        # times (depth 1, so each sample is the newest, whatever this test's backlog on odom).
        ticks = [(wall, ns / NS) for wall, ns in probe.clock if start_ns <= ns <= end_ns]
        factor = np.polyfit(*zip(*ticks), 1)[0]
        print(f'{example}: real-time factor measured on /clock {factor:.2f}')
        assert factor >= MIN_REAL_TIME_FACTOR


@pytest.mark.parametrize('control', ['open_loop', 'feedback'])
def test_preemption_brakes_then_plans_the_new_goal(start_executable, probe, control):
    # At 3 x real time the planner's command lead (0.3 s of wall time) is 0.9 s of sim time,
    # so the braking starts well inside the rolling phase (in feedback: where the loop's
    # commands end, control_lead_time after the latest odometry).
    probe.watch(*start_graph(start_executable, 'flat', 'sim', '-p',
                             f'brake_deceleration:={BRAKE}', '-p', 'command_lead_time:=0.3',
                             rate=3.0, control=control))
    probe.wait_odom()
    first = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    # Preempt in the middle of the rolling phase.
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 20.0, 'rolling')
    preempted_at = len(probe.odom)
    second = probe.send_goal((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    cancelled = probe.result(first)
    assert cancelled['status'] == 'CANCELED' and 'preempted' in cancelled['reason'], cancelled
    assert_at_goal(final_state(probe, second), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    result = probe.result(second)
    # Between the two, the disk came to rest on the line of the first path, (1, 2, 0)/sqrt5
    # (past the first goal, maybe: stopping from 50 rad/s at 20 rad/s^2 takes r w^2 / 2a =
    # 12.5 m), decelerating uniformly at the braking bound just before.
    after = probe.odom[preempted_at:]
    rest_index = next(i for i, s in enumerate(after) if s.at_rest(REST_TOLERANCE))
    rest = after[rest_index]
    assert np.linalg.norm(np.cross(rest.position, [1.0, 2.0, 0.0])) < 1e-6
    assert float(rest.position @ np.array([1.0, 2.0, 0.0])) > 1.0
    braking = after[rest_index - 6:rest_index - 1]
    slope = np.polyfit([s.stamp_ns / NS for s in braking], [s.rolling_rate for s in braking], 1)
    assert slope[0] == pytest.approx(-BRAKE, rel=1e-6)
    # The latched status lists both goals: canceled (5) and succeeded (4).

    def statuses():
        return {bytes(s.goal_info.goal_id.uuid).hex(): s.status
                for s in (probe.statuses[-1].status_list if probe.statuses else [])}

    probe.spin_until(lambda: statuses().get(result['goal_id']) == 4, 'status SUCCEEDED')
    assert statuses()[cancelled['goal_id']] == 5


def test_invalid_goals_are_rejected_and_the_planner_keeps_serving(start_executable, probe):
    probe.watch(*start_graph(start_executable, 'flat', 'sim'))
    probe.wait_odom()
    along_normal = (0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))  # x axis = +z
    cases = [
        ({'position': (1.0, 0.0, 0.0), 'heading': (1.0, 0.0, 0.0), 'frame': 'map'},
         'unknown frame'),
        ({'position': (math.nan, 0.0, 0.0), 'heading': (1.0, 0.0, 0.0)}, 'non-finite'),
        ({'position': (1.0, 0.0, 0.5), 'heading': (1.0, 0.0, 0.0)}, 'off the plane'),
        ({'position': (1.0, 0.0, 0.0), 'orientation': along_normal}, 'along the surface normal'),
        ({'position': (1.0, 0.0, 0.0), 'orientation': (0.0, 0.0, 0.0, 0.0)}, 'zero'),
    ]
    for goal, reason in cases:
        result = probe.result(probe.send_goal(**goal))
        assert result['status'] == 'ABORTED', result
        assert result['reason'].startswith('rejected') and reason in result['reason'], result
    # The disk never moved, and an empty frame_id is taken as odom.
    assert probe.odom[-1].at_rest(0.0)
    final = final_state(probe, probe.send_goal((1.0, 0.0, 0.0), (1.0, 0.0, 0.0), frame=''))
    assert_at_goal(final, (1.0, 0.0, 0.0), (1.0, 0.0, 0.0))


@pytest.mark.slow
def test_simulator_restart_mid_plan_aborts_the_goal(start_executable, probe):
    # The planner may discover a restarted simulator only at its next discovery announcement
    # (Fast DDS: every 3 s), after this test did: its odom_timeout must cover that.
    simulator, planner = start_graph(start_executable, 'flat', 'real', '-p', 'odom_timeout:=4.0')
    probe.watch(planner)
    probe.wait_odom()
    goal = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 10.0, 'rolling')
    simulator.stop()
    result = probe.result(goal)
    assert result['status'] == 'ABORTED' and 'no odometry' in result['reason'], result
    # A new simulator starts over at the initial pose; the planner serves the next goal.
    probe.watch(start_executable('simulator', '--ros-args', '--params-file', config('flat')))
    probe.odom.clear()
    probe.wait_odom()
    result = probe.result(probe.send_goal((0.0, 0.5, 0.0), (0.0, 1.0, 0.0)))
    assert result['status'] == 'SUCCEEDED', result


@pytest.mark.slow
def test_two_robots_in_two_namespaces(start_executable):
    goals = {'/robot1': ((5.0, 10.0, 0.0), (1.0, 0.0, 0.0)),
             '/robot2': ((-1.0, 2.0, 0.0), (0.0, -1.0, 0.0))}
    probes = {}
    try:
        for namespace in goals:
            probes[namespace] = Probe(namespace=namespace, name='probe_' + namespace[1:])
            probes[namespace].watch(*start_graph(start_executable, 'flat', 'real',
                                                 '-p', 'phase_time:=1.5', namespace=namespace))
        stamps = {}
        for namespace, (position, heading) in goals.items():
            probes[namespace].wait_odom()
            stamps[namespace] = probes[namespace].send_goal(position, heading)
        for namespace, (position, heading) in goals.items():
            assert_at_goal(final_state(probes[namespace], stamps[namespace]), position, heading)
    finally:
        for p in probes.values():
            p.close()


def test_goal_command_line(start_executable, ros_env, probe):
    # The nodes started the way users do without colcon: rolling-disk node NAME --ros-args.
    flat = ['--ros-args', '--params-file', config('flat')]
    simulator = start_executable('rolling-disk', 'node', 'simulator', *flat, '-p',
                                 'publish_clock:=true', '-p', 'real_time_factor:=10.0')
    planner = start_executable('rolling-disk', 'node', 'planner', *flat, '-p',
                               'use_sim_time:=true')
    probe.watch(simulator, planner)
    # Two calls that do not depend on the graph run alongside the goals: a usage error and a
    # namespace no planner listens in.

    def goal(*args):
        done = run_cli('goal', *args, env=ros_env)
        return done.returncode, done.stdout + done.stderr

    with ThreadPoolExecutor(2) as pool:
        usage = pool.submit(goal, '5', '9')
        nobody = pool.submit(goal, '1', '2', '0', '--timeout', '1', '--ros-args', '-r',
                             '__ns:=/nobody')
        # A goal sent before the simulator publishes is aborted (no odometry for 1 s): wait.
        probe.wait_odom(what='odometry from the simulator')
        code, out = goal('5', '10', '0', '--heading', '1', '0', '0', '--wait', '--timeout', '60')
        assert code == 0, out + simulator.describe() + planner.describe()
        assert 'SUCCEEDED' in out and 'position error' in out, out
        code, out = goal('5', '10', '3', '--wait', '--timeout', '60')
        assert code == 1 and 'rejected' in out and 'off the plane' in out, out
        code, out = goal('5', '9', '0', '--yaw', '90', '--wait', '--timeout', '60')
        assert code == 0 and 'SUCCEEDED' in out, out
        code, out = usage.result()
        assert code == 2, out
        code, out = nobody.result()
        assert code == 3 and 'no subscriber on /nobody/goal_pose' in out, out
    code, out = goal('0', '0', '0')  # no --wait: published, delivered
    assert code == 0 and 'published goal' in out, out
    assert simulator.poll() is None and planner.poll() is None


def documented_goal(example):
    """Return the ``ros2 topic pub`` payload docs/planner.md gives for an example, as a dict."""
    with open(os.path.join(REPO_ROOT, 'docs', 'planner.md'), encoding='utf-8') as stream:
        lines = [line for line in stream if line.startswith('ros2 topic pub --once goal_pose')]
    payloads = [yaml.safe_load(line.split(' "', 1)[1].rsplit('"', 1)[0]) for line in lines]
    # The flat example's goal is (5, 10, 0), the sphere's (sqrt2, -sqrt2, 0).
    x = EXAMPLES[example]['goal'][0]
    return next(p for p in payloads if p['pose']['position']['x'] == pytest.approx(x))


def set_fields(msg, values):
    """Fill a message from a dict, as ``ros2 topic pub`` does (rosidl_runtime_py)."""
    for name, value in values.items():
        if isinstance(value, dict):
            set_fields(getattr(msg, name), value)
        else:
            setattr(msg, name, type(getattr(msg, name))(value))


@pytest.mark.parametrize('example', ['flat', 'sphere'])
def test_documented_ros2_topic_pub_goal(start_executable, probe, example):
    probe.watch(*start_graph(start_executable, example, 'sim'))
    probe.wait_odom()
    msg = PoseStamped()
    set_fields(msg, documented_goal(example))
    assert msg.header.frame_id == 'odom' and stamp_ns(msg.header.stamp) == 0
    probe.wait_subscribers(probe.goal_pub, 'the planner')
    probe.goal_pub.publish(msg)
    # A zero stamp: the planner stamps the goal on arrival; follow the only goal there is.
    probe.spin_until(lambda: any(r['status'] == 'SUCCEEDED' for r in probe.results),
                     'the documented goal to succeed')
    result = next(r for r in probe.results if r['status'] == 'SUCCEEDED')
    executing = next(r for r in probe.results if r['status'] == 'EXECUTING')
    final = probe.final_rest(round((executing['plan_start'] + executing['plan_duration']) * NS))
    assert_at_goal(final, EXAMPLES[example]['goal'], EXAMPLES[example]['heading'])
    assert result['goal_id'] == executing['goal_id']


def _example_goal(name):
    """Return the goal position and heading of config/<name>.yaml (the test's reference)."""
    with open(config(name), encoding='utf-8') as stream:
        example = yaml.safe_load(stream)['/**']['ros__parameters']['example']
    return example['goal_position'], example['goal_heading']


@pytest.mark.slow
@pytest.mark.parametrize('example, path', [('torus', 'geodesic'), ('cylinder', 'plane_section')])
def test_maneuver_on_other_surfaces(start_executable, probe, example, path):
    # The torus: a long path round the tube, a numerical geodesic planned on the worker; the
    # cylinder: the paper's plane section, steered while rolling (thousands of commands).
    goal, heading = _example_goal(example)
    probe.watch(*start_graph(start_executable, example, 'sim', '-p', f'path:={path}',
                             rate=5.0))
    probe.wait_odom()
    result = probe.result(probe.send_goal(goal, heading, normal=_normal(example, goal)),
                          timeout=180.0)
    assert result['status'] == 'SUCCEEDED', result
    final = probe.final_rest(0)
    assert_at_goal(final, goal, heading)


def _normal(example, x):
    """Return the unit surface normal at ``x`` of the torus (R 2, r 0.5) or unit cylinder."""
    x = np.asarray(x, float)
    radial = np.array([x[0], x[1], 0.0]) / math.hypot(x[0], x[1])
    if example == 'cylinder':
        return radial
    tube = x - 2.0 * radial
    return tube / np.linalg.norm(tube)
