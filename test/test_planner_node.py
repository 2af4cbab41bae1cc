"""
The planner node alone over real topics: its schedule, plan messages and every failure path.

The test's node plays the simulator (odometry of a disk that never moves, unless told) and
the user. Expected commands come from the paper's formulas computed here: phase angles
-atan(1/2), sqrt(125) / r and -atan2(2, 1) for the flat example, each phase a bang-bang
u = +-4 angle / T^2 over two halves of T / 2.
"""

import math
import time

from graph_probe import NS, Probe, quaternion_with_axes, refusal_line, set_stamp, stamp_ns
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros

R = 0.2
T = 0.5
TOPICS = ('cmd_accel', 'goal_result', 'goal_status', 'plan', 'plan_trajectory')
#: Wall time after a goal's acceptance by which its plan is computing [s] (five odometry
#: periods of the fake simulator).
PLAN_STARTED = 0.05
#: Wall time of odometry after which the planner knows its pace [s].
PACE_MEASURED = 1.0


class FakeSimulator:
    """Publishes odometry at 100 Hz from the probe: a fixed pose, given rates, wall stamps."""

    def __init__(self, probe, position, heading, rolling_rate=0.0):
        self.probe = probe
        self.msg = Odometry()
        self.msg.header.frame_id = 'odom'
        self.msg.child_frame_id = 'base_link'
        p = self.msg.pose.pose.position
        p.x, p.y, p.z = position
        o = self.msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes(heading, [0.0, 0.0, 1.0]))
        self.msg.twist.twist.linear.x = R * rolling_rate
        self.stamp_offset = 0  # [ns] added to the wall-clock stamps
        self.timer = probe.node.create_timer(0.01, self.publish)

    def publish(self):
        set_stamp(self.msg.header, time.time_ns() + self.stamp_offset)
        self.probe.odom_pub.publish(self.msg)

    def stop(self):
        self.timer.cancel()


@pytest.fixture
def probe():
    """Return a Probe following the planner's outputs."""
    p = Probe(topics=TOPICS)
    yield p
    p.close()


def start_planner(start_executable, probe, *params):
    """Start the planner (flat example, T = 0.5 s, open loop) with extra ``-p`` params."""
    # T = 0.5 s peaks at w_r = 224 rad/s on the flat example: above the default max_roll_rate.
    # The paper's open-loop schedule, sent whole (the fake simulator's disk never moves: the
    # feedback would correct towards the plan for ever); test_feedback_graph tests feedback.
    args = ['--ros-args', '-p', 'disk_radius:=0.2', '-p', f'phase_time:={T}', '-p',
            'max_roll_rate:=1000.0', '-p', 'control:=open_loop']
    for param in params:
        args += ['-p', param]
    planner = start_executable('planner', *args)
    probe.watch(planner)
    return planner


def test_schedule_and_plan_of_the_flat_example(start_executable, probe):
    planner = start_planner(start_executable, probe)
    FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sent_ns = time.time_ns()
    goal = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    probe.spin_until(lambda: len(probe.commands) >= 7, 'the whole schedule')
    stamps = [stamp_ns(c.header.stamp) for c in probe.commands]
    # One command per half phase, T / 2 apart, the first after the lead time; then zero.
    assert np.diff(stamps).tolist() == [round(T / 2 * NS)] * 6
    assert stamps[0] > sent_ns + 0.1 * NS
    assert {c.header.frame_id for c in probe.commands} == {'base_link'}
    angles = [-math.atan(0.5), math.sqrt(125.0) / R, -math.atan2(2.0, 1.0)]
    expected = []
    for channel, angle in zip(('steer', 'roll', 'steer'), angles):
        u = 4.0 * angle / T ** 2
        for sign in (1.0, -1.0):
            expected.append((sign * u, 0.0) if channel == 'roll' else (0.0, sign * u))
    expected.append((0.0, 0.0))
    got = [(c.accel.angular.y, c.accel.angular.z) for c in probe.commands]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    # plan: a path from the start to the goal; plan_trajectory: the same switches.
    probe.spin_until(lambda: probe.paths and probe.trajectories, 'plan and plan_trajectory')
    poses = probe.paths[-1].poses
    assert probe.paths[-1].header.frame_id == 'odom'
    assert (poses[0].pose.position.x, poses[0].pose.position.y) == (0.0, 0.0)
    assert (poses[-1].pose.position.x, poses[-1].pose.position.y) == \
        pytest.approx((5.0, 10.0), abs=1e-9)
    trajectory = probe.trajectories[-1]
    assert stamp_ns(trajectory.header.stamp) == stamps[0]
    assert [stamp_ns(p.time_from_start) for p in trajectory.points] == \
        [s - stamps[0] for s in stamps]
    # The fake disk never moves: after the last phase the planner reports the miss.
    result = probe.result(goal)
    assert result['status'] == 'ABORTED' and 'outside the goal tolerances' in result['reason']
    assert result['position_error'] == pytest.approx(math.sqrt(125.0), rel=1e-12)
    assert result['heading_error'] == pytest.approx(math.pi / 2, rel=1e-12)
    assert planner.poll() is None


def test_odometry_loss_mid_maneuver_aborts(start_executable, probe):
    start_planner(start_executable, probe, 'odom_timeout:=0.3', f'phase_time:={10 * T}')
    simulator = FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    goal = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    probe.result(goal, ('EXECUTING',))
    simulator.stop()
    stopped = time.monotonic()
    result = probe.result(goal)
    assert result['status'] == 'ABORTED', result
    assert 'no odometry' in result['reason'] and 'during the maneuver' in result['reason']
    assert time.monotonic() - stopped < 5 * T  # the timeout, not the end of the plan


def test_goal_without_odometry_aborts(start_executable, probe):
    start_planner(start_executable, probe, 'odom_timeout:=0.3')
    result = probe.result(probe.send_goal((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert result['status'] == 'ABORTED' and 'before the start' in result['reason'], result


def test_a_disk_that_does_not_stop_aborts_after_braking(start_executable, probe):
    start_planner(start_executable, probe, 'brake_deceleration:=20.0')
    FakeSimulator(probe, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), rolling_rate=0.5)
    result = probe.result(probe.send_goal((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert result['status'] == 'ABORTED' and 'does not come to rest' in result['reason']
    # Each braking: u1 = -0.5 rad/s / (0.5 / 20 s) = -20 rad/s^2, then zero 25 ms later.
    brakes = [c for c in probe.commands if c.accel.angular.y != 0.0]
    assert len(brakes) == 3
    assert {c.accel.angular.y for c in brakes} == {-20.0}
    stamps = [stamp_ns(c.header.stamp) for c in probe.commands]
    assert stamps[1] - stamps[0] == 25_000_000


@pytest.mark.parametrize('params, named', [
    (['phase_time:=0.0'], 'phase_time'),
    (['goal_position_tolerance:=-1.0'], 'goal_position_tolerance'),
    (['goal_heading_tolerance:=4.0'], 'goal_heading_tolerance'),
    (['odom_timeout:=1'], '1.0, not 1'),
    (['surface.kind:=sphere', 'surface.normal:=[0.0, 0.0, 1.0]'], 'surface.normal'),
])
def test_bad_parameters_stop_the_node_with_one_line(ros_env, params, named):
    line = refusal_line(ros_env, 'planner', params)
    assert named in line and 'allowed' in line, line


def _set_parameter(probe, name, value):
    """Call the planner's set_parameters service; return the SetParametersResult."""
    client = probe.node.create_client(SetParameters, '/planner/set_parameters')
    probe.spin_until(client.service_is_ready, 'the planner parameter service')
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    future = client.call_async(request)
    probe.spin_until(future.done, f'the answer to setting {name}')
    return future.result().results[0]


def test_parameters_change_while_running_and_bad_values_are_refused(start_executable, probe):
    planner = start_planner(start_executable, probe)
    FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    # A goal 0.3 m off the plane is beyond the default surface_tolerance (0.01 m) ...
    rejected = probe.result(probe.send_goal((1.0, 0.0, 0.3), (1.0, 0.0, 0.0)))
    assert rejected['status'] == 'ABORTED' and 'off the plane' in rejected['reason']
    # ... an out-of-range new value is refused with the reason, the old one stays ...
    refused = _set_parameter(probe, 'surface_tolerance', -1.0)
    assert not refused.successful and 'surface_tolerance' in refused.reason
    read_only = _set_parameter(probe, 'disk_radius', 0.3)
    assert not read_only.successful
    # ... and a valid one takes effect at once: the same goal is now projected and planned.
    assert _set_parameter(probe, 'surface_tolerance', 0.5).successful
    accepted = probe.result(probe.send_goal((1.0, 0.0, 0.3), (1.0, 0.0, 0.0)), ('EXECUTING',))
    np.testing.assert_allclose(accepted['goal_position'], [1.0, 0.0, 0.0], atol=1e-15)
    assert planner.poll() is None


def _finite_commands(probe, max_acceleration):
    """Assert every cmd_accel so far is finite and within max_acceleration; return (u1, u2)s."""
    got = [(c.accel.angular.y, c.accel.angular.z) for c in probe.commands]
    assert all(math.isfinite(u) and abs(u) <= max_acceleration for pair in got for u in pair), got
    return got


def test_goals_beyond_the_physical_domain_are_rejected(start_executable, probe):
    planner = start_planner(start_executable, probe, 'max_roll_rate:=300.0',
                            'command_horizon:=600.0')
    FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    # Far away: beyond the working range of 1e6 m (the plane goes on, the robot does not).
    for distance in (1e15, 1e20, 1e308):
        result = probe.result(probe.send_goal((distance, 0.0, 0.0), (1.0, 0.0, 0.0)))
        assert result['status'] == 'ABORTED' and 'working range' in result['reason'], result
    # Within range, but the plan would roll faster than max_roll_rate: here with T = 0.5 s
    # the peak rolling rate is w* = 2 (L / r) / T = 20 L rad/s, 2000 rad/s at L = 100 m.
    result = probe.result(probe.send_goal((100.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert result['status'] == 'ABORTED' and 'max_roll_rate' in result['reason'], result
    assert '2000' in result['reason'], result
    assert probe.commands == [] and planner.poll() is None
    # A goal within the limits still runs (L = 5 m: 100 rad/s).
    result = probe.result(probe.send_goal((0.0, 5.0, 0.0), (0.0, 1.0, 0.0)), ('EXECUTING',))
    assert result['plan_duration'] == pytest.approx(T)


def test_a_plan_longer_than_the_command_horizon_is_refused(start_executable, probe):
    # Three phases of T = 0.5 s plus the 0.5 s lead: 2 s, more than a horizon of 1.5 s.
    start_planner(start_executable, probe, 'command_horizon:=1.5')
    FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    result = probe.result(probe.send_goal((1.0, 1.0, 0.0), (1.0, 0.0, 0.0)))
    assert result['status'] == 'ABORTED' and 'command_horizon' in result['reason'], result
    assert probe.commands == []
    # A turn in place (one phase, 0.5 s + 0.5 s) fits.
    result = probe.result(probe.send_goal((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)), ('EXECUTING',))
    assert result['plan_duration'] == pytest.approx(T)


def test_preempting_goals_brakes_with_finite_commands(start_executable, probe):
    planner = start_planner(start_executable, probe, f'phase_time:={4 * T}',
                            'brake_deceleration:=1e6')
    FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    first = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    executing = probe.result(first, ('EXECUTING',))
    probe.spin_for(0.5 * T)
    count = len(probe.commands)
    second = probe.send_goal((1.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert probe.result(first)['status'] == 'CANCELED'
    probe.spin_until(lambda: len(probe.commands) > count, 'the braking')
    # brake_deceleration 1e6 is beyond max_acceleration (1000 rad/s^2): the braking keeps to
    # the latter, and stops before the rest of the first schedule would have run.
    got = _finite_commands(probe, 1000.0)
    brake = probe.commands[count]
    brake_ns = stamp_ns(brake.header.stamp)
    end_ns = round((executing['plan_start'] + executing['plan_duration']) * NS)
    assert brake_ns < end_ns and got[count] != (0.0, 0.0), got
    # The second goal starts once the (fake, never moving) disk is at rest: it is.
    probe.result(second, ('EXECUTING',))
    assert planner.poll() is None


def test_a_dead_plan_is_replaced_by_a_zero_command(start_executable, probe):
    # The odometry stops mid-maneuver: the goal is aborted and, the state being unknown, one
    # zero command stamped at the abort replaces what is left of the schedule.
    start_planner(start_executable, probe, 'odom_timeout:=0.3', f'phase_time:={10 * T}')
    simulator = FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    goal = probe.send_goal((5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    executing = probe.result(goal, ('EXECUTING',))
    probe.spin_until(lambda: len(probe.commands) >= 7, 'the whole schedule')
    simulator.stop()
    stopped_ns = time.time_ns()
    assert probe.result(goal)['status'] == 'ABORTED'
    probe.spin_until(lambda: len(probe.commands) >= 8, 'the replacement')
    assert len(probe.commands) == 8
    last = probe.commands[-1]
    assert (last.accel.angular.y, last.accel.angular.z) == (0.0, 0.0)
    end_ns = round((executing['plan_start'] + executing['plan_duration']) * NS)
    assert stopped_ns < stamp_ns(last.header.stamp) < end_ns


@pytest.mark.parametrize('field, value, why', [
    ('position', 1e7, 'working range'),
    ('rate', 1e5, 'beyond'),
    ('stamp', 10 ** 6 * NS, 'ahead'),
])
def test_implausible_odometry_is_ignored(start_executable, probe, field, value, why):
    planner = start_planner(start_executable, probe, 'odom_timeout:=0.5')
    simulator = FakeSimulator(probe, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    if field == 'position':
        simulator.msg.pose.pose.position.x = value
    elif field == 'rate':
        simulator.msg.twist.twist.linear.x = R * value
    else:
        simulator.stamp_offset = value
    result = probe.result(probe.send_goal((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    assert result['status'] == 'ABORTED' and 'no odometry' in result['reason'], result
    assert 'odom ignored' in planner.stderr() and why in planner.stderr()


def test_planning_runs_off_the_executor_and_a_new_goal_drops_it(start_executable, probe):
    # On the torus (R 2, r 0.5) half way round the outer equator is a numerical geodesic,
    # seconds of computation; meanwhile the planner must answer goals, and a new goal cancels
    # the one whose plan is still computing (its plan is dropped when it comes).
    planner = start_planner(start_executable, probe, 'surface.kind:=torus',
                            'surface.major_radius:=2.0', 'surface.minor_radius:=0.5',
                            'phase_time:=2.0')
    FakeSimulator(probe, (2.5, 0.0, 0.0), (0.0, 1.0, 0.0))
    # A goal is planned once the planner has measured the odometry's pace (0.3 s windows).
    probe.spin_for(PACE_MEASURED)
    slow = probe.send_goal((-2.5, 0.0, 0.0), (0.0, 0.0, 1.0), normal=(1.0, 0.0, 0.0))

    def accepted():
        key = (slow // NS, slow % NS)
        return any((s.goal_info.stamp.sec, s.goal_info.stamp.nanosec) == key
                   for status in probe.statuses for s in status.status_list)

    probe.spin_until(accepted, 'the slow goal accepted on goal_status')
    # The plan starts after two odometry messages at rest (100 Hz here) and then computes for
    # 0.1 to 0.5 s (the planner's first geodesic loads SciPy): the next goals come meanwhile.
    probe.spin_for(PLAN_STARTED)
    sent = time.monotonic()
    rejected = probe.result(probe.send_goal((2.5, 0.0, 0.0), (0.0, 1.0, 0.0), frame='map'))
    answered = time.monotonic() - sent
    assert rejected['status'] == 'ABORTED' and 'unknown frame' in rejected['reason']
    # A turn in place preempts the slow goal at once, while its plan is still computing.
    turn = probe.send_goal((2.5, 0.0, 0.0), (0.0, 0.0, 1.0), normal=(1.0, 0.0, 0.0))
    canceled = probe.result(slow)
    assert canceled['status'] == 'CANCELED', canceled
    assert not [r for r in probe.results if r['status'] == 'EXECUTING' and
                r['goal_stamp'] == {'sec': slow // NS, 'nanosec': slow % NS}]
    print(f'a goal answered in {answered:.3f} s while the torus plan computed')
    assert answered < 2.0, answered  # while the plan took longer (its log line follows)
    executing = probe.result(turn, ('EXECUTING',), timeout=120.0)
    assert [p['kind'] for p in executing['phases']] == ['steer']
    probe.spin_until(lambda: 'dropped' in planner.stderr(), 'the dropped plan in the log')
    assert f'plan of goal {canceled["goal_id"]} dropped' in planner.stderr()
