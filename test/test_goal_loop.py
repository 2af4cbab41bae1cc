"""
The planner's goal life driven offline (core/offline/goal_loop.py), and against the live graph.

Expected values are the paper's closed forms computed here (the flat example: the goal itself,
the heading (1, 2, 0)/sqrt5 at the end of the rolling phase, the switch times T/2 apart, the
braking at brake_deceleration along the first path) and docs/planner.md's reasons
(``preempted by goal <id>``, ``rejected: ...``, ``cannot plan: ...``); the live test compares the
offline loop's end with the real planner and simulator's, on odom.
"""

import math
import os

from graph_probe import GRAPH_TOPICS, heading_error, NS, Probe, stamp_ns
import numpy as np
import pytest
from robots import bridge_robot
from rolling_disk_ros.core.control.goal_outcome import Status
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.closed_loop import bridge_plant, kinematic_plant
from rolling_disk_ros.core.offline.goal_loop import GoalLoop, PlannerSettings, run_goal, \
    TIME_LIMIT
from rolling_disk_ros.core.surfaces import make_surface

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLANE = make_surface('plane', {})
SPHERE = make_surface('sphere', {'radius': 2.0, 'center': [0.0, 0.0, 0.0]})
R = 0.2
T = 2.0
START = DiskState(np.zeros(3), np.array([0.0, 1.0, 0.0]))
GOAL = (5.0, 10.0, 0.0)
GOAL_HEADING = (1.0, 0.0, 0.0)
#: The planner's documented default goal tolerances (docs/planner.md): 1 mm, 0.1 degree.
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = math.radians(0.1)
#: At rest, as the graph tests take it [rad/s].
REST_TOLERANCE = 1e-6
#: flat.yaml's phase time, the planner's other parameters at their defaults.
FLAT = PlannerSettings(phase_time=T)


def at(run, stamp):
    """Return the plant's state at odometry time ``stamp`` [ns] (which must be one)."""
    assert stamp in run.stamps_ns, stamp
    return run.states[run.stamps_ns.index(stamp)]


def test_the_settings_default_to_the_nodes():
    # The planner node declares its defaults from PlannerSettings; the simulator's odometry
    # rate and every field's being a declared parameter are what this checks.
    from rolling_disk_ros.nodes.planner import PARAMETERS as PLANNER
    from rolling_disk_ros.nodes.simulator import PARAMETERS as SIMULATOR
    declared = {p.name: p.default for p in PLANNER}
    declared['publish_rate'] = next(p.default for p in SIMULATOR if p.name == 'publish_rate')
    defaults = PlannerSettings()
    for name in defaults.__dataclass_fields__:
        if name != 'phase_time':  # declared by ros/robot.py (a number or auto)
            assert getattr(defaults, name) == declared[name], name
    assert defaults.phase_time == 2.0
    assert defaults.control_period_ns == 20_000_000  # 50 Hz
    assert defaults.odometry_period_ns == 10_000_000  # 100 Hz


def test_flat_example_open_loop_ends_on_the_goal():
    run = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT, control='open_loop')
    assert run.status == Status.SUCCEEDED and run.reason == 'reached the goal'
    assert run.corrections == 0
    assert np.linalg.norm(run.final.position - np.array(GOAL)) < 1e-9
    assert heading_error(run.final.heading, GOAL_HEADING) < 1e-9
    assert max(abs(run.final.rolling_rate), abs(run.final.steering_rate)) <= REST_TOLERANCE
    # The paper's schedule, sent whole: one command per half phase, T/2 apart, then zero.
    stamps = [c.stamp_ns for c in run.commands]
    assert np.diff(stamps).tolist() == [round(T / 2 * NS)] * 6
    assert run.commands[-1][1:] == (0.0, 0.0)
    start_ns = stamps[0]
    # At the end of the rolling phase (t = 2T) the disk is at the goal, heading (1, 2, 0)/sqrt5.
    rolled = at(run, start_ns + round(2 * T * NS))
    assert np.linalg.norm(rolled.position - np.array(GOAL)) < 1e-9
    assert heading_error(rolled.heading, np.array([1.0, 2.0, 0.0]) / math.sqrt(5.0)) < 1e-9
    # Before the plan's start it did not move.
    assert all(np.array_equal(s.position, START.position)
               for t, s in zip(run.stamps_ns, run.states) if t <= start_ns)


def test_flat_example_in_feedback_succeeds_within_the_tolerances():
    run = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT)
    assert run.status == Status.SUCCEEDED, run.reason
    assert run.errors.position <= POSITION_TOLERANCE
    assert run.errors.heading <= HEADING_TOLERANCE
    assert np.linalg.norm(run.final.position - np.array(GOAL)) <= POSITION_TOLERANCE
    # Period by period: far more commands than the open loop's seven.
    assert len(run.commands) > 100


def test_feedback_corrects_weak_motors():
    # Motors that deliver 90 % of the accelerations: the feedback still gets there.
    run = run_goal(PLANE, R, START, (1.0, 1.0, 0.0), GOAL_HEADING,
                   PlannerSettings(phase_time=1.0, rest_rate_tolerance=1e-3),
                   plant=kinematic_plant(PLANE, R, 0.9))
    assert run.status == Status.SUCCEEDED, run.reason
    assert np.linalg.norm(run.final.position - np.array([1.0, 1.0, 0.0])) <= POSITION_TOLERANCE
    assert heading_error(run.final.heading, GOAL_HEADING) <= HEADING_TOLERANCE


def test_feedback_through_the_bridge_law_on_the_dynamic_model():
    # The command bridge's torques on the 1 kg robot of config/flat.yaml; rest is taken at
    # 1e-4 rad/s (the bridge holds a creeping robot's rates, docs/tracking.md).
    plant = bridge_plant(PLANE, bridge_robot())
    run = run_goal(PLANE, R, START, (1.0, 1.0, 0.0), GOAL_HEADING,
                   PlannerSettings(phase_time=1.0, rest_rate_tolerance=1e-4), plant=plant)
    assert run.status == Status.SUCCEEDED, run.reason
    assert np.linalg.norm(run.final.position - np.array([1.0, 1.0, 0.0])) <= POSITION_TOLERANCE
    assert heading_error(run.final.heading, GOAL_HEADING) <= HEADING_TOLERANCE


def test_a_goal_under_way_at_the_time_limit():
    run = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT, time_limit=1.0)
    assert run.status == Status.EXECUTING and run.reason == TIME_LIMIT
    assert run.stamps_ns[-1] == NS  # odometry up to the limit, every 10 ms from 0
    assert np.diff(run.stamps_ns).tolist() == [NS // 100] * 100


def test_a_second_goal_preempts_the_first():
    loop = GoalLoop(PLANE, R, START, FLAT, control='open_loop')
    first = loop.goal(GOAL, GOAL_HEADING)
    while loop.state.rolling_rate < 20.0:  # into the rolling phase
        loop.run_until(loop.now_ns + 10_000_000)
    preempted_at = len(loop.result(first).states)
    second = loop.goal((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    cancelled = loop.result(first)
    assert cancelled.status == Status.CANCELED
    assert cancelled.reason == f'preempted by goal {second.id_hex}'
    run = loop.run(second, 120.0)
    assert run.status == Status.SUCCEEDED, run.reason
    assert run.errors.position <= POSITION_TOLERANCE and run.errors.heading <= HEADING_TOLERANCE
    # Between the two the disk came to rest on the line of the first path, past (1, 2, 0),
    # decelerating uniformly at brake_deceleration just before.
    after = run.states[preempted_at:]
    rest_index = next(i for i, s in enumerate(after)
                      if max(abs(s.rolling_rate), abs(s.steering_rate)) <= REST_TOLERANCE)
    rest = after[rest_index]
    assert np.linalg.norm(np.cross(rest.position, [1.0, 2.0, 0.0])) < 1e-9
    assert float(rest.position @ np.array([1.0, 2.0, 0.0])) > 1.0
    stamps = run.stamps_ns[preempted_at:]
    braking = slice(rest_index - 6, rest_index - 1)
    slope = np.polyfit([t / NS for t in stamps[braking]],
                       [s.rolling_rate for s in after[braking]], 1)[0]
    assert slope == pytest.approx(-FLAT.brake_deceleration, rel=1e-9)


def test_a_goal_off_the_sphere_is_rejected():
    start = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]))
    # 1 m above the north pole of the sphere of radius 2: beyond the 1 cm surface tolerance.
    run = run_goal(SPHERE, R, start, (0.0, 0.0, 3.0), (1.0, 0.0, 0.0), FLAT)
    assert run.status == Status.ABORTED
    assert run.reason.startswith('rejected: ') and '1 m off the sphere' in run.reason
    assert not run.commands
    assert np.array_equal(run.final.position, start.position)


def test_a_plan_beyond_the_limits_aborts_after_its_delay():
    # The flat example peaks at 2 (sqrt125 / r) / T = 55.9 rad/s: beyond max_roll_rate 50.
    settings = PlannerSettings(phase_time=T, max_roll_rate=50.0)
    run = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, settings, control='open_loop',
                   plan_delay=0.3)
    assert run.status == Status.ABORTED
    assert run.reason.startswith('cannot plan: ') and 'max_roll_rate' in run.reason
    assert not run.commands
    # It came back 0.3 s after the plan was asked for (the second odometry at rest).
    assert run.stamps_ns[-1] == pytest.approx(0.31 * NS, abs=0.01 * NS)


def test_a_slow_plan_starts_later_by_its_delay():
    quick = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT, control='open_loop')
    slow = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT, control='open_loop',
                    plan_delay=0.25)
    assert slow.status == Status.SUCCEEDED, slow.reason
    assert slow.commands[0].stamp_ns - quick.commands[0].stamp_ns == round(0.25 * NS)
    np.testing.assert_allclose(slow.final.position, quick.final.position, atol=1e-12)


@pytest.mark.ros
def test_the_live_graph_ends_where_the_offline_loop_does(start_executable):
    flat = os.path.join(REPO_ROOT, 'config', 'flat.yaml')
    probe = Probe(topics=GRAPH_TOPICS + ('cmd_accel',))
    try:
        probe.watch(start_executable('simulator', '--ros-args', '--params-file', flat),
                    start_executable('planner', '--ros-args', '--params-file', flat, '-p',
                                     'control:=open_loop', '-p', 'odom_timeout:=10.0'))
        probe.wait_odom(what='odometry from the simulator')
        goal = probe.send_goal(GOAL, GOAL_HEADING)
        executing = probe.result(goal, ('EXECUTING',))
        result = probe.result(goal)
        assert result['status'] == 'SUCCEEDED', result
        end_ns = round((executing['plan_start'] + executing['plan_duration']) * NS)
        live = probe.final_rest(end_ns)
        commands = [(stamp_ns(c.header.stamp), c.accel.angular.y, c.accel.angular.z)
                    for c in probe.commands]
    finally:
        probe.close()
    offline = run_goal(PLANE, R, START, GOAL, GOAL_HEADING, FLAT, control='open_loop')
    assert offline.status == Status.SUCCEEDED, offline.reason
    print(f'live - offline: {np.linalg.norm(live.position - offline.final.position):.3g} m, '
          f'{heading_error(live.heading, offline.final.heading):.3g} rad')
    assert np.linalg.norm(live.position - offline.final.position) < 1e-6
    assert heading_error(live.heading, offline.final.heading) < 1e-6
    # The same schedule: the same inputs at the same times after its start.
    assert len(commands) == len(offline.commands)
    np.testing.assert_allclose([c[1:] for c in commands],
                               [c[1:] for c in offline.commands], rtol=1e-12, atol=1e-12)
    assert [c[0] - commands[0][0] for c in commands] == \
        [c.stamp_ns - offline.commands[0].stamp_ns for c in offline.commands]
