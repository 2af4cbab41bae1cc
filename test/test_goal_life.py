"""
The planner's goal life without ROS: events in, actions out, on real plans.

A small harness plays the rest of the graph: a disk integrated exactly under the commands sent
(:class:`~rolling_disk_ros.core.control.schedule.CommandSchedule`, optionally with motors that
deliver a fraction of the accelerations asked for), odometry every 10 ms in real time, the plans
asked for computed at once and handed back. What the tests read are the actions: commands,
results and statuses, as the planner node publishes them.
"""

import math

from action_msgs.msg import GoalStatus
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.goal_life import GoalLife, MAX_BRAKINGS
from rolling_disk_ros.core.control.goal_outcome import AnnounceUntil, GoalSettings, \
    GoalTolerances, Log, PublishPlan, PublishResult, PublishStatus, PublishTrackingError, \
    RequestPlan, SendCommands, Status
from rolling_disk_ros.core.control.goal_planning import ManeuverPlanner
from rolling_disk_ros.core.control.schedule import CommandSchedule
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.goal_errors import goal_errors
from rolling_disk_ros.core.surfaces import make_surface
from rolling_disk_ros.ros.goal_client import STATUS_NAMES

PLANE = make_surface('plane', {})
RADIUS = 0.2
PHASE_TIME = 0.5
ODOM_NS = 10_000_000
PERIOD_NS = 20_000_000
START_NS = 1_000_000_000
POSITION_TOLERANCE = 1e-3
HEADING_TOLERANCE = math.radians(0.1)


def goal_settings(**changes):
    """Return settings as the planner's node passes them (real time, short leads)."""
    values = {'tolerances': GoalTolerances(POSITION_TOLERANCE, HEADING_TOLERANCE, 1e-6),
              'surface_tolerance': 0.01, 'odom_timeout': 1.0, 'settle_ns': 100_000_000,
              'lead_ns': 50_000_000, 'brake_deceleration': 20.0,
              'limits': MotionLimits(200.0, 50.0, 500.0), 'horizon_ns': 60 * NS_PER_S,
              'control_lead_ns': 50_000_000, 'control_settle_ns': 1_000_000_000,
              'max_corrections': 2}
    values.update(changes)
    return GoalSettings(**values)


def heading(degrees):
    a = math.radians(degrees)
    return np.array([math.cos(a), math.sin(a), 0.0])


class Graph:
    """The goal life with a simulated disk around it (real time: now is the odometry stamp)."""

    def __init__(self, control='open_loop', input_scale=1.0, **changes):
        planner = ManeuverPlanner(PLANE, RADIUS, 'geodesic', 200, PHASE_TIME)
        self.life = GoalLife(planner, goal_settings(**changes), control, PERIOD_NS, False)
        self.disk = CommandSchedule(PLANE, RADIUS, DiskState(np.zeros(3), heading(0.0)),
                                    START_NS)
        self.scale = input_scale
        self.now = START_NS
        self.actions = []
        self.plan_requests = []
        self.hold_plans = False

    def act(self, actions):
        for action in actions:
            self.actions.append(action)
            if isinstance(action, SendCommands):
                for stamp, u1, u2 in action.commands:
                    self.disk.push(stamp, self.scale * u1, self.scale * u2)
            elif isinstance(action, RequestPlan):
                self.plan_requests.append(action)
        while self.plan_requests and not self.hold_plans:
            self.hand_back(self.plan_requests.pop(0))

    def hand_back(self, request, error=None):
        outcome = None
        if error is None:
            try:
                outcome = request.compute()
            except (ValueError, PlanningError) as failure:
                error = failure
        self.act(self.life.planned(request.goal, outcome, error, self.now, self.now))

    def goal(self, position, goal_heading):
        goal = self.life.new_goal(self.now, self.now)
        self.act(self.life.goal(goal, np.asarray(position, dtype=float),
                                np.asarray(goal_heading, dtype=float), self.now, self.now))
        return goal

    def step(self):
        self.now += ODOM_NS
        self.disk.advance(self.now)
        self.act(self.life.odometry(self.disk.state, self.now, self.now, self.now))
        if self.now % PERIOD_NS == 0:
            self.act(self.life.tick(self.now, self.now))

    def run(self, goal, seconds=30.0):
        """Step until ``goal`` ends (or ``seconds``); return its final result."""
        end = self.now + round(seconds * NS_PER_S)
        while goal.status == Status.EXECUTING and self.now < end:
            self.step()
        return self.results(goal)[-1]

    def results(self, goal):
        return [a for a in self.actions if isinstance(a, PublishResult) and a.goal is goal]

    def of(self, kind):
        return [a for a in self.actions if isinstance(a, kind)]


def test_statuses_are_those_of_action_msgs():
    for status in Status:
        assert status == getattr(GoalStatus, f'STATUS_{status.name}')
        assert STATUS_NAMES[status] == status.name


def test_open_loop_goal_reached():
    graph = Graph()
    goal = graph.goal([0.5, 0.2, 0.0], heading(30.0))
    assert [type(a) for a in graph.actions] == [Log, PublishStatus]  # waits for odometry
    final = graph.run(goal)
    assert final.reason == 'reached the goal' and goal.status == Status.SUCCEEDED
    # The whole schedule went out at once, after the lead, from the disk at rest.
    sent = graph.of(SendCommands)
    assert len(sent) == 1 and sent[0].commands[0][0] >= START_NS + 50_000_000
    assert sent[0].commands[-1][1:] == (0.0, 0.0)
    executing = [r for r in graph.results(goal) if r.reason == 'executing']
    assert len(executing) == 1 and executing[0].extra['control'] == 'open_loop'
    assert len(graph.of(PublishPlan)) == 1
    # The result's errors are the success metric's, of the disk's pose.
    errors = goal_errors(graph.disk.state, goal.position, goal.heading)
    assert final.extra['position_error'] == pytest.approx(errors.position, abs=1e-12)
    assert final.extra['position_error'] <= POSITION_TOLERANCE
    assert final.extra['heading_error'] <= HEADING_TOLERANCE
    status = graph.of(PublishStatus)[-1]
    assert status.goals == ((goal.uuid, goal.stamp_ns, int(Status.SUCCEEDED)),)
    assert not graph.of(AnnounceUntil) and not graph.of(PublishTrackingError)


def test_feedback_goal_reached_without_corrections_on_the_nominal_model():
    graph = Graph('feedback')
    goal = graph.goal([0.4, -0.3, 0.0], heading(-60.0))
    final = graph.run(goal)
    assert goal.status == Status.SUCCEEDED, final.reason
    assert final.extra['corrections'] == 0
    assert final.extra['peak_tracking_error']['position'] < 1e-9
    assert graph.of(PublishTrackingError) and graph.of(AnnounceUntil)
    # Period by period: many batches, each in time order.
    batches = graph.of(SendCommands)
    assert len(batches) > 50
    assert all(list(b.commands) == sorted(b.commands) for b in batches)


@pytest.mark.parametrize('most', [0, 1, 3])
def test_weak_motors_correct_up_to_max_corrections(most):
    # Motors delivering 80 %: the feedback leaves a residual the corrections remove; the
    # goal life plans at most max_corrections of them, and aborts after the last if it is
    # still outside (0: at once).
    # The brakings are computed for the nominal model: at 80 % the disk creeps on at about
    # 1e-4 rad/s, so rest is taken at 1e-2 rad/s here.
    graph = Graph('feedback', input_scale=0.8, max_corrections=most,
                  control_settle_ns=200_000_000,
                  tolerances=GoalTolerances(POSITION_TOLERANCE, HEADING_TOLERANCE, 1e-2))
    goal = graph.goal([0.6, 0.1, 0.0], heading(45.0))
    final = graph.run(goal, 60.0)
    corrections = [r for r in graph.results(goal) if r.reason.startswith('correction ')]
    assert len(corrections) <= most
    assert [r.reason.split(':')[0] for r in corrections] == [
        f'correction {k} of at most {most}' for k in range(1, len(corrections) + 1)]
    assert final.extra['corrections'] == len(corrections)
    if goal.status == Status.SUCCEEDED:
        assert final.extra['position_error'] <= POSITION_TOLERANCE
        assert final.extra['heading_error'] <= HEADING_TOLERANCE
    else:
        assert goal.status == Status.ABORTED
        assert len(corrections) == most
        assert final.reason.startswith('ended outside the goal tolerances')
        assert final.extra['position_error'] > POSITION_TOLERANCE or \
            final.extra['heading_error'] > HEADING_TOLERANCE
    if most == 0:
        assert goal.status == Status.ABORTED  # 80 % of the motion is far off
    if most == 3:
        assert goal.status == Status.SUCCEEDED and corrections


def test_a_new_goal_preempts_and_brakes():
    graph = Graph()
    first = graph.goal([0.5, 0.0, 0.0], heading(0.0))
    while graph.disk.state.rolling_rate == 0.0 and graph.now < START_NS + NS_PER_S:
        graph.step()
    for _ in range(5):
        graph.step()
    moving = graph.disk.state.rolling_rate
    assert moving != 0.0
    second = graph.goal([0.3, 0.3, 0.0], heading(90.0))
    assert first.status == Status.CANCELED
    assert graph.results(first)[-1].reason == f'preempted by goal {second.id_hex}'
    braking = graph.of(SendCommands)[-1].commands
    assert len(braking) == 2 and braking[-1][1:] == (0.0, 0.0)
    assert braking[0][0] >= graph.now and math.copysign(1.0, braking[0][1]) != \
        math.copysign(1.0, moving)
    final = graph.run(second)
    assert second.status == Status.SUCCEEDED, final.reason
    assert graph.of(PublishStatus)[-1].goals == (
        (first.uuid, first.stamp_ns, int(Status.CANCELED)),
        (second.uuid, second.stamp_ns, int(Status.SUCCEEDED)))


def test_a_plan_that_fails_aborts_and_a_late_one_is_dropped():
    graph = Graph()
    graph.hold_plans = True
    goal = graph.goal([1.0, 0.0, 0.0], heading(0.0))
    for _ in range(3):
        graph.step()
    assert len(graph.plan_requests) == 1 and goal.planning
    graph.hand_back(graph.plan_requests.pop(), PlanningError('no way'))
    assert goal.status == Status.ABORTED
    assert graph.results(goal)[-1].reason == 'cannot plan: no way'
    assert not graph.of(SendCommands)  # nothing was sent, nothing to replace
    # A plan computed for a goal preempted meanwhile is dropped, and the next goal plans.
    first = graph.goal([1.0, 0.0, 0.0], heading(0.0))
    graph.step()
    graph.step()
    request = graph.plan_requests.pop()
    second = graph.goal([0.0, 1.0, 0.0], heading(90.0))
    assert first.status == Status.CANCELED
    graph.step()
    assert not graph.plan_requests  # one plan at a time: the first is still computing
    graph.hand_back(request)
    assert Log('info', f'plan of goal {first.id_hex} dropped: the goal ended while it was '
                       'computed') in graph.actions
    assert [r.goal for r in graph.plan_requests] == [second]


def test_a_plan_beyond_the_horizon_or_the_limits_is_refused():
    graph = Graph(horizon_ns=1 * NS_PER_S)
    goal = graph.goal([1.0, 1.0, 0.0], heading(0.0))
    graph.run(goal, 1.0)
    assert goal.status == Status.ABORTED
    assert graph.results(goal)[-1].reason.startswith('cannot plan: the plan lasts 1.5 s')
    graph = Graph(limits=MotionLimits(1.0, 50.0, 500.0))
    goal = graph.goal([1.0, 0.0, 0.0], heading(0.0))
    graph.run(goal, 1.0)
    assert goal.status == Status.ABORTED
    assert 'max_roll_rate' in graph.results(goal)[-1].reason


def test_a_goal_off_the_surface_is_rejected():
    graph = Graph()
    goal = graph.goal([1.0, 0.0, 0.5], heading(0.0))
    assert goal.status == Status.ABORTED
    assert graph.results(goal)[-1].reason.startswith('rejected: ')
    assert graph.life.active is None


def test_odometry_that_stops_aborts_with_a_zero_command():
    graph = Graph()
    goal = graph.goal([2.0, 0.0, 0.0], heading(0.0))
    for _ in range(40):  # into the roll
        graph.step()
    assert graph.disk.state.rolling_rate != 0.0
    wall = graph.now + round(1.01 * NS_PER_S)
    graph.act(graph.life.watchdog(graph.now, wall))
    assert goal.status == Status.ABORTED
    assert graph.results(goal)[-1].reason == \
        'no odometry on odom for 1 s during the maneuver (simulator or robot stopped?)'
    assert graph.of(SendCommands)[-1].commands == ((graph.now, 0.0, 0.0),)


def test_a_disk_that_keeps_moving_aborts_after_the_brakings():
    # Motors delivering 10 % never stop a disk that rolls: every braking falls short.
    graph = Graph(input_scale=0.1)
    graph.disk.reset(DiskState(np.zeros(3), heading(0.0), 5.0, 0.0))
    goal = graph.goal([1.0, 0.0, 0.0], heading(0.0))
    final = graph.run(goal, 20.0)
    assert goal.status == Status.ABORTED
    assert final.reason.startswith(f'the disk does not come to rest after {MAX_BRAKINGS} '
                                   'brakings')
    assert goal.brakings == MAX_BRAKINGS


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(x=st.floats(-1.0, 1.0), y=st.floats(-1.0, 1.0), turn=st.floats(-180.0, 180.0),
       control=st.sampled_from(['open_loop', 'feedback']))
def test_nominal_goals_succeed(x, y, turn, control):
    graph = Graph(control)
    goal = graph.goal([x, y, 0.0], heading(turn))
    final = graph.run(goal)
    assert goal.status == Status.SUCCEEDED, final.reason
    assert final.extra['position_error'] <= POSITION_TOLERANCE
    assert final.extra['heading_error'] <= HEADING_TOLERANCE
