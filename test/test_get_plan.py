"""
The planner's ``get_plan`` service (nav_msgs/srv/GetPlan) over real DDS, beside the simulator.

A query plans without executing: its path must be the one the planner then publishes on
``plan`` when the same goal is sent (flat, sphere and torus examples); it must end at the goal;
bad requests get an empty path and a logged reason; and while a slow goal plans on the torus,
a query for a turn in place is answered at once and the planner keeps taking odometry in at
its rate (its executor is not held up by the planning).
"""

import math
import os
import time

from geometry_msgs.msg import PoseStamped
from graph_probe import NS, Probe, quaternion_with_axes, quaternion_x_axis, stamp_ns
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rolling_disk_ros.core.surfaces import make_surface
import yaml

pytestmark = pytest.mark.ros

TEST_DIR = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(TEST_DIR)
#: Same computation, same numbers: the query's path and the executed one agree to round-off.
SAME_PATH = 1e-9
#: The path ends at the goal, which lies on the surface: to round-off [m] and [1].
AT_GOAL = 1e-9
#: The turn in place must be answered this fast while a slow plan computes [s]: planning
#: never blocks the node.
QUICK_ANSWER = 0.05
#: Longest wait for the slow goal's plan [s] (11 s unloaded).
SLOW_PLAN_TIMEOUT = 120.0
#: Time for the slow goal's odometry at rest to start its planning [s] (odometry at 10 Hz
#: or more; two samples at rest are needed).
PLANNING_STARTED = 0.5
#: The odometry stand-in's rate [Hz]. At 10 Hz the planner kept up within one message on two
#: cores loaded to 8-9 (at 20, 50 and 100 Hz it fell up to 3, 7 and 20 messages behind there:
#: docs/planner.md, "Planning never blocks the node").
ODOM_RATE = 10.0
#: Its heading step per message [rad]: tells the messages apart (the match is to a tenth of a
#: step) and leaves the slow goal's start heading, so its geodesic search, as it is.
ODOM_STEP = 1e-8
#: How long this probe may take to receive the messages the planner answered from [s].
REFERENCE_TIMEOUT = 10.0
#: While a goal plans, the planner's latest odometry is at most this many periods behind an
#: independent subscriber's: planning does not hold up the planner's odometry intake.
ODOM_GAP = 3
#: Pause between two get_plan queries [s]: the queries sample the planner densely without
#: loading it much.
QUERY_PAUSE = 0.02


def example(name):
    """Return (surface, goal position, goal heading) of the example config/<name>.yaml."""
    with open(os.path.join(REPO, 'config', f'{name}.yaml')) as f:
        p = yaml.safe_load(f)['/**']['ros__parameters']
    s = dict(p['surface'])
    kind = s.pop('kind')
    return (make_surface(kind, s), np.array(p['example']['goal_position'], float),
            np.array(p['example']['goal_heading'], float))


def pose(surface, position, heading, frame='odom'):
    """Return a PoseStamped at ``position`` with x along ``heading`` and z the normal."""
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(c) for c in position)
    n = surface.normal(np.asarray(position, float))
    h = np.asarray(heading, float)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes(h - (h @ n) * n, n))
    return msg


def empty_start():
    """Return the start meaning 'the latest odometry': frame_id '' and a zero quaternion."""
    msg = PoseStamped()
    msg.pose.orientation.w = 0.0
    return msg


class PlanProbe(Probe):
    """A Probe with a get_plan client."""

    def __init__(self):
        super().__init__(topics=('odom', 'plan', 'goal_result', 'goal_status'))
        self.client = self.node.create_client(GetPlan, 'get_plan')

    def get_plan(self, goal, start=None, tolerance=0.0):
        """Call get_plan; return (response path, wall seconds from request to response)."""
        self.spin_until(self.client.service_is_ready, 'the get_plan service')
        request = GetPlan.Request(start=start or empty_start(), goal=goal,
                                  tolerance=float(tolerance))
        sent = time.monotonic()
        future = self.client.call_async(request)
        self.spin_until(future.done, 'the get_plan response')
        return future.result().plan, time.monotonic() - sent


@pytest.fixture
def probe():
    """Return a PlanProbe."""
    p = PlanProbe()
    yield p
    p.close()


def start_graph(start_executable, probe, name):
    """Start simulator and planner on config/<name>.yaml; wait for odometry."""
    config = os.path.join(REPO, 'config', f'{name}.yaml')
    simulator = start_executable('simulator', '--ros-args', '--params-file', config)
    planner = start_executable('planner', '--ros-args', '--params-file', config)
    probe.watch(simulator, planner)
    probe.wait_odom(what='odometry from the simulator')
    return planner


def query_when_the_planner_has_odometry(probe, goal, timeout=60.0):
    """
    Ask get_plan with an empty start until the planner has odometry (it refuses before).

    The probe's first odometry does not mean the planner's subscription has matched yet.
    """
    deadline = time.monotonic() + timeout
    while True:
        path, _ = probe.get_plan(goal)
        if path.poses or time.monotonic() > deadline:
            return path
        time.sleep(0.2)


def relative_times(path):
    """Return the poses' stamps relative to the path's header stamp [ns]."""
    start = stamp_ns(path.header.stamp)
    return [stamp_ns(p.header.stamp) - start for p in path.poses]


def positions(path):
    """Return the poses' positions, shape (k, 3)."""
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                     for p in path.poses])


@pytest.mark.parametrize('name', ['flat', 'sphere', 'torus'])
def test_get_plan_gives_the_path_the_planner_then_executes(start_executable, probe, name):
    surface, goal_position, goal_heading = example(name)
    start_graph(start_executable, probe, name)
    goal = pose(surface, goal_position, goal_heading)
    queried = query_when_the_planner_has_odometry(probe, goal)
    assert queried.header.frame_id == 'odom' and len(queried.poses) >= 2
    # It ends at the goal, stamped with non-decreasing planned times.
    assert np.linalg.norm(positions(queried)[-1] - goal_position) <= AT_GOAL
    final = quaternion_x_axis(queried.poses[-1].pose.orientation)
    assert np.linalg.norm(final - goal_heading / np.linalg.norm(goal_heading)) <= AT_GOAL
    times = relative_times(queried)
    assert times[0] == 0 and all(b >= a for a, b in zip(times, times[1:])) and times[-1] > 0
    # The same goal, executed: the same path, the same times from the start.
    assert probe.paths == []
    probe.send_goal(goal_position, goal_heading, normal=surface.normal(goal_position))
    probe.spin_until(lambda: probe.paths, 'the executed plan', timeout=120.0)
    executed = probe.paths[-1]
    assert len(executed.poses) == len(queried.poses)
    assert np.max(np.linalg.norm(positions(executed) - positions(queried), axis=1)) <= SAME_PATH
    assert relative_times(executed) == times
    for a, b in zip(executed.poses, queried.poses):
        qa, qb = a.pose.orientation, b.pose.orientation
        assert abs(qa.x * qb.x + qa.y * qb.y + qa.z * qb.z + qa.w * qb.w) == \
            pytest.approx(1.0, abs=SAME_PATH)


def test_bad_requests_get_an_empty_path_and_a_reason(start_executable, probe):
    surface, goal_position, goal_heading = example('flat')
    planner = start_graph(start_executable, probe, 'flat')
    # Every case below would also be refused without odometry, for that reason instead.
    assert query_when_the_planner_has_odometry(
        probe, pose(surface, goal_position, goal_heading)).poses
    cases = [
        (pose(surface, goal_position, goal_heading, frame='map'), None, 0.0,
         "goal in unknown frame 'map'"),
        (pose(surface, (5.0, 10.0, 1.0), goal_heading), None, 0.0, 'goal'),
        (pose(surface, goal_position, goal_heading), pose(surface, (0.0, 0.0, 0.0), (0, 1, 0),
                                                          frame='base'), 0.0,
         "start in unknown frame 'base'"),
        (pose(surface, goal_position, goal_heading), None, math.nan, 'tolerance nan'),
        (pose(surface, (1e9, 0.0, 0.0), goal_heading), None, 0.0, 'goal position'),
    ]
    for goal, start, tolerance, why in cases:
        path, _ = probe.get_plan(goal, start, tolerance)
        assert path.poses == [], why
        probe.spin_until(lambda: f'get_plan: no plan: {why}' in planner.stderr(), why)
    # 1 m off the plane is refused at the default tolerance (0.01 m), projected at 2 m.
    off = pose(surface, (5.0, 10.0, 1.0), goal_heading)
    path, _ = probe.get_plan(off, tolerance=2.0)
    assert np.linalg.norm(positions(path)[-1] - goal_position) <= AT_GOAL
    # A given start: the plan starts there (not at the odometry), nothing is executed.
    start = pose(surface, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    path, _ = probe.get_plan(pose(surface, goal_position, goal_heading), start)
    assert np.linalg.norm(positions(path)[0] - (1.0, 0.0, 0.0)) <= AT_GOAL
    probe.spin_for(0.5)
    assert probe.paths == [] and probe.results == []


def test_the_planner_is_not_held_up_while_a_slow_torus_goal_plans(
        start_executable, probe, ros_env):
    # Across a fat torus (R 2, r 1.9), outer equator to the opposite side: a numerical
    # geodesic of seconds (3 s unloaded) on the planner's worker thread. The odometry comes
    # from a stand-in for the simulator, at ODOM_RATE: at rest (so the goal plans), with
    # its heading creeping by ODOM_STEP per message, so that the start of every get_plan
    # answer (an empty start: the planner's latest odometry) tells which message the planner
    # had taken in. This probe takes the same stream in as a reference.
    params = {'surface.kind': 'torus', 'surface.major_radius': '2.0',
              'surface.minor_radius': '1.9', 'phase_time': '2.0'}
    surface = make_surface('torus', {'major_radius': 2.0, 'minor_radius': 1.9,
                                     'center': [0.0, 0.0, 0.0]})
    here = np.array([3.9, 0.0, 0.0])
    args = ['--ros-args'] + [w for k, v in params.items() for w in ('-p', f'{k}:={v}')]
    planner = start_executable('planner', *args)
    env = dict(ros_env, PYTHONPATH=os.pathsep.join((TEST_DIR, ros_env['PYTHONPATH'])))
    source = start_executable('odometry_source', *(str(c) for c in here), '1.0', '0.0', '0.0',
                              '0.0', '1.0', '0.0', str(ODOM_RATE), str(ODOM_STEP), env=env)
    probe.watch(planner, source)
    turn = pose(surface, here, (0.0, 0.0, 1.0))
    query_when_the_planner_has_odometry(probe, turn)  # the planner takes odometry in
    slow = probe.send_goal((-3.9, 0.0, 0.0), (0.0, 0.0, 1.0), normal=(-1.0, 0.0, 0.0))
    sent = time.monotonic()
    answers = []
    deadline = sent + SLOW_PLAN_TIMEOUT
    while not probe.paths and not any(r['status'] in ('ABORTED', 'CANCELED')
                                      for r in probe.results):
        assert time.monotonic() < deadline, 'no plan for the slow goal\n' + probe.describe()
        taken = len(probe.odom)  # messages this probe had taken in when it asked
        path, seconds = probe.get_plan(turn)
        answers.append((time.monotonic() - seconds, seconds, path, taken))
        probe.spin_for(QUERY_PAUSE)
    planned = time.monotonic()
    during = [a for a in answers if a[0] >= sent + PLANNING_STARTED]
    # The reference takes in the last messages the planner had (on a loaded machine this probe
    # may take them in a second or more after the planner did).
    starts = [quaternion_x_axis(path.poses[0].pose.orientation)
              for _, _, path, _ in during if path.poses]

    def reference_has_every_start():
        headings = np.array([s.heading for s in probe.odom])
        return all(np.min(np.linalg.norm(headings - start, axis=1)) <= ODOM_STEP / 10
                   for start in starts)
    probe.spin_until(reference_has_every_start, 'the messages the planner started from',
                     timeout=REFERENCE_TIMEOUT)
    headings = np.array([s.heading for s in probe.odom])
    lags = []
    for _, _, path, taken in during:
        if not path.poses:  # refused: the planner's latest odometry is older than odom_timeout
            lags.append(math.inf)
            continue
        # Which message the planner started from: the one with the answer's start heading.
        start = quaternion_x_axis(path.poses[0].pose.orientation)
        errors = np.linalg.norm(headings - start, axis=1)
        index = int(np.argmin(errors))
        assert errors[index] <= ODOM_STEP / 10
        lags.append(taken - 1 - index)
    assert len(during) >= 5
    seconds = sorted(a[1] for a in during)
    median = seconds[len(seconds) // 2]
    print(f'slow plan: {planned - sent:.2f} s; {len(during)} turn-in-place queries during '
          f'it, answered in {seconds[0] * 1e3:.1f} to {seconds[-1] * 1e3:.1f} ms, median '
          f'{median * 1e3:.1f} ms; planner behind this probe by at most {max(lags)} '
          f'odometry messages (median {sorted(lags)[len(lags) // 2]})')
    # Odometry kept arriving at its rate: at every query, the planner had taken in all the
    # messages the reference had taken in before it but those of the last ODOM_GAP periods.
    behind = [lag for lag in lags if lag > ODOM_GAP]
    assert not behind, (f'{len(behind)} of {len(lags)} queries found the planner more than '
                        f'{ODOM_GAP} odometry messages behind, up to {max(lags)} (inf: none '
                        'for odom_timeout)')
    assert probe.paths, 'no plan for the slow goal\n' + probe.describe()
    assert planned - sent > PLANNING_STARTED + 0.5, 'the plan was not slow: nothing shown'
    for _, _, path, _ in during:
        # Two poses, both here: a steering phase only, the planned time of one phase.
        assert len(path.poses) == 2
        assert np.max(np.linalg.norm(positions(path) - here, axis=1)) <= AT_GOAL
        assert relative_times(path)[-1] == 2 * NS   # one phase of phase_time 2 s
    # The median: a loaded machine may hold up a few answers.
    assert median <= QUICK_ANSWER, median
    assert probe.result(slow, ('EXECUTING', 'SUCCEEDED', 'ABORTED'))['status'] != 'ABORTED'
    assert 'get_plan: 1 phases (steer' in planner.stderr()
