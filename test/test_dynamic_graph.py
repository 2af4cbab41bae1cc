"""
The live graph with the dynamic model: planner, command bridge and simulator (``model: dynamic``).

The simulator integrates the contact dynamics under the bridge's torques and magnet current,
in sim time, waiting for the bridge at each of its ticks (``lockstep_period`` = the bridge's
1 / publish_rate), and publishes the state at each of them (its ``publish_rate`` = the
bridge's). The reference is a second, offline computation of the same loop
(:func:`rolling_disk_ros.core.offline.bridge_loop.run_with_bridge`: the bridge's law at every tick,
the torques held in between), which the live graph must reproduce to round-off: that proves
the timing (switches on ticks, the state the bridge sees, the held inputs), not the physics.

The torques are a zero-order hold: the state-dependent terms (gravity along the heading, the
smoothed rolling resistance and pivot scrub starting from rest) would lag by up to a tick (at a
100 Hz bridge computing for the odometry as it is, the flat maneuver ends 0.18 m from the
goal). So the bridge runs at 1 kHz with ``command_lead`` = half its period, and the paper's
maneuvers must end within 1 mm and 0.1 degree of the goal with the contact sticking throughout.
The contact mode is read from the simulator's ``contact`` status on /diagnostics.
"""

import math
import os

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from graph_probe import heading_error, NS, Probe, quaternion_with_axes, RELIABLE, stamp_ns
import numpy as np
import pytest
from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.offline.bridge_loop import run_with_bridge
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The bridge's output rate and the simulator's lockstep [Hz of sim time].
CONTROL_RATE = 1000.0
#: The bridge's output rate for the tests that only hold the robot on the wall [Hz]: the
#: holding torque is the same at any rate, and 300 ticks pass quicker than 3000.
SLOW_CONTROL_RATE = 100.0
#: The bridge's command_lead [s]: half its output period.
COMMAND_LEAD = 0.5 / CONTROL_RATE
#: The bridge's magnet lookahead here [s]: not a whole number of ticks, so that a switch never
#: lies exactly at its end (where the bridge counts it in and the offline loop does not).
MAGNET_LOOKAHEAD = 0.0455
#: Idle on the wall, the robot must not move by more than this [m] (round-off of the heading
#: the bridge reads from odometry: the hold balances gravity to about 1e-15 of it).
HOLD_TOLERANCE = 1e-9
#: The paper's maneuvers through the bridge end within this of their goals [m, degree].
GOAL_POSITION_TOLERANCE = 1e-3
GOAL_HEADING_TOLERANCE = 0.1
#: Live and offline runs are the same computation [m, 1, rad/s]: they agree to round-off, except
#: that on a loaded machine the bridge may, once in thousands of ticks, tick before the state of
#: that instant arrived (/clock and odom are separate topics); it then predicts from the state
#: one tick before (over the odometry's age plus command_lead), which moves the end by a few
#: micrometres. One hundredth of the goal bound.
SAME_RUN_TOLERANCE = 1e-5
#: Wall time the simulator waits for the bridge at a tick [s]: a loaded machine may stall the
#: bridge for over a second, and going on without it would change the run.
LOCKSTEP_TIMEOUT = 60.0
#: Sim seconds per wall second asked for (the lockstep may hold it lower).
REAL_TIME_FACTOR = 2.0
#: Wall time allowed for a maneuver [s].
TIMEOUT = 300.0
SQRT2 = math.sqrt(2.0)
CONTACT = 'simulator: contact'
EXAMPLES = {
    'flat': {'goal': (5.0, 10.0, 0.0), 'heading': (1.0, 0.0, 0.0), 'normal': (0.0, 0.0, 1.0)},
    'sphere': {'goal': (SQRT2, -SQRT2, 0.0), 'heading': (1.0 / SQRT2, 1.0 / SQRT2, 0.0),
               'normal': (SQRT2 / 2.0, -SQRT2 / 2.0, 0.0)},
    'wall': {'goal': (0.0, 1.0, 1.5), 'heading': (0.0, 1.0, 0.0), 'normal': (1.0, 0.0, 0.0)},
}


def config(name):
    """Return the path of config/<name>.yaml in this source tree."""
    return os.path.join(REPO_ROOT, 'config', f'{name}.yaml')


def start_dynamic_graph(start_executable, example, *plant, bridge=(), rate=CONTROL_RATE):
    """
    Start simulator (dynamic, lockstep at ``rate``), planner and bridge on sim time.

    The planner sends the paper's schedule once (``control: open_loop``): the runs are compared
    with the offline bridge loop (core/offline/bridge_loop.py), which has no feedback.
    """
    common = ['--ros-args', '--params-file', config(example)]
    simulator = start_executable(
        'simulator', *common, '-p', 'model:=dynamic', '-p', 'publish_clock:=true', '-p',
        f'real_time_factor:={REAL_TIME_FACTOR}', '-p', f'lockstep_period:={1.0 / rate}',
        '-p', f'lockstep_timeout:={LOCKSTEP_TIMEOUT}', '-p', f'publish_rate:={rate}',
        *(arg for p in plant for arg in ('-p', p)))
    planner = start_executable('planner', *common, '-p', 'use_sim_time:=true', '-p',
                               'odom_timeout:=30.0', '-p', 'control:=open_loop')
    bridge = start_executable('command_bridge', *common, '-p', 'use_sim_time:=true', '-p',
                              f'publish_rate:={rate}',
                              *(arg for p in bridge for arg in ('-p', p)))
    return simulator, planner, bridge


@pytest.fixture
def probe():
    """Return a Probe following odom, goal results and the contact status."""
    p = Probe(topics=('odom', 'goal_result', 'goal_status'))
    p.contact = []

    def on_diagnostics(msg):
        p.contact.extend((stamp_ns(msg.header.stamp), s.message) for s in msg.status
                         if s.name == CONTACT)

    p.node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, RELIABLE)
    yield p
    p.close()


def send_example(probe, example):
    """Send the example's goal once odometry flows; return its stamp."""
    spec = EXAMPLES[example]
    probe.wait_odom(what='odometry from the simulator')
    probe.spin_until(lambda: probe.contact, 'the contact status')
    return probe.send_goal(spec['goal'], spec['heading'], normal=spec['normal'])


def offline_bridge_run(example):
    """Run the example's plan through the bridge's law and the dynamic model, offline (core)."""
    p = read_parameters(config(example))
    robot = robot_from_values(p, float(p['disk_radius']))
    surface = surface_from_parameters(p)
    plan = plan_maneuver(surface, float(p['disk_radius']), p['initial_position'],
                         p['initial_heading'], p['example.goal_position'],
                         p['example.goal_heading'], float(p['phase_time']))
    return run_with_bridge(surface, robot, plan, 1.0 / CONTROL_RATE, MAGNET_LOOKAHEAD,
                           lead=COMMAND_LEAD)


@pytest.mark.parametrize('example', ['flat', 'sphere'])
def test_paper_maneuver_through_the_bridge_as_offline_without_slip(
        start_executable, probe, example):
    spec = EXAMPLES[example]
    probe.watch(*start_dynamic_graph(start_executable, example,
                                     bridge=(f'magnet_lookahead:={MAGNET_LOOKAHEAD}',
                                             f'command_lead:={COMMAND_LEAD}')))
    goal = send_example(probe, example)
    executing = probe.result(goal, ('EXECUTING',), timeout=TIMEOUT)
    start_ns = round(executing['plan_start'] * NS)
    end_ns = round((executing['plan_start'] + executing['plan_duration']) * NS)
    probe.spin_until(lambda: probe.odom[-1].stamp_ns >= end_ns, 'the plan end', TIMEOUT)
    # The plan starts on the bridge's tick grid, so every switch falls on a tick.
    assert start_ns % round(NS / CONTROL_RATE) == 0, start_ns
    final = next(s for s in probe.odom if s.stamp_ns == end_ns)
    offline = offline_bridge_run(example)
    np.testing.assert_allclose(final.position, offline.final.position, rtol=0.0,
                               atol=SAME_RUN_TOLERANCE)
    np.testing.assert_allclose(final.heading, offline.final.heading, rtol=0.0,
                               atol=SAME_RUN_TOLERANCE)
    np.testing.assert_allclose([final.rolling_rate, final.steering_rate],
                               [offline.final.rolling_rate, offline.final.steering_rate],
                               rtol=0.0, atol=SAME_RUN_TOLERANCE)
    modes = {message.split(':', 1)[0] for stamp, message in probe.contact
             if start_ns <= stamp <= end_ns}
    assert modes == {'stick'}, modes
    assert offline.events == ()
    error = float(np.linalg.norm(final.position - np.asarray(spec['goal'])))
    angle = heading_error(final.heading, spec['heading'])
    print(f'{example} (dynamic, bridge at {CONTROL_RATE:g} Hz, lead {COMMAND_LEAD:g} s): at the '
          f'plan end {error:.3e} m and {math.degrees(angle):.3e} deg from the goal, rates '
          f'{final.rolling_rate:.2e}, {final.steering_rate:.2e} rad/s')
    assert error < GOAL_POSITION_TOLERANCE, error
    assert math.degrees(angle) < GOAL_HEADING_TOLERANCE, math.degrees(angle)


@pytest.mark.parametrize('magnet', ['as believed', '30 % weaker'])
def test_on_the_wall_a_magnet_too_weak_slips(start_executable, probe, magnet):
    # The real magnet pulls 30 % less than the bridge believes: F(I) scaled by 0.7 (gain and
    # saturation force both: F_sat tanh(k I^2 / F_sat) is then exactly 0.7 F).
    plant = ('plant.magnet_gain:=14.0', 'plant.magnet_saturation_force:=70.0') \
        if magnet == '30 % weaker' else ()
    probe.watch(*start_dynamic_graph(start_executable, 'wall', *plant, rate=SLOW_CONTROL_RATE))
    probe.wait_odom(what='odometry from the simulator')
    # Idle, the bridge holds the wheel against gravity (tau = m r |g| heading up).
    probe.spin_until(lambda: probe.contact and probe.contact[-1][0] > 2 * NS,
                     'two seconds of sim time with the bridge', TIMEOUT)
    # Put the robot back at rest, heading up. The bridge holds it with F = SF m |g| / mu =
    # 49 N, so that mu_s F = 24.5 N carries m |g| = 19.6 N; the weak magnet's 0.7 F gives only
    # 17.2 N: it slips at once.
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.z = 0.5
    o = msg.pose.pose.orientation
    up, normal = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes(up, normal))
    reset_ns = probe.odom[-1].stamp_ns
    probe.initial_pub.publish(msg)
    probe.spin_until(lambda: probe.contact[-1][0] > reset_ns + NS, 'one second after the reset',
                     TIMEOUT)
    after = [m.split(':', 1)[0] for stamp, m in probe.contact if stamp > reset_ns + NS // 10]
    if magnet == '30 % weaker':
        assert 'slip' in after, set(after)
    else:
        # (It may creep: the bridge's feedforward has no position feedback, and its first tick
        # after the reset still compensates the rolling resistance of the motion before.)
        assert set(after) == {'stick'}, set(after)


def test_idle_on_the_wall_the_bridge_holds_the_robot_in_place(start_executable, probe):
    # No goal, no command: the bridge's idle output holds the robot heading up the wall,
    # tau_roll = -m r (g . gamma) = m r |g| and the holding magnet SF m |g| / mu. Closed form:
    # no motion at all (zero torque would roll it down at 2/3 g: 29 m in 3 s).
    start = np.array([0.0, 0.0, 0.5])
    probe.watch(*start_dynamic_graph(start_executable, 'wall', rate=SLOW_CONTROL_RATE))
    probe.wait_odom(what='odometry from the simulator')
    # /diagnostics is matched on its own: its first seconds may pass before it is.
    probe.spin_until(lambda: probe.contact, 'the contact status on /diagnostics', TIMEOUT)
    end_ns = probe.contact[0][0] + 3 * NS
    probe.spin_until(lambda: probe.odom[-1].stamp_ns > end_ns and probe.contact[-1][0] > end_ns,
                     'three seconds of sim time with the contact status', TIMEOUT)
    for sample in probe.odom:
        np.testing.assert_allclose(sample.position, start, rtol=0.0, atol=HOLD_TOLERANCE)
        assert np.linalg.norm(sample.linear) <= HOLD_TOLERANCE, sample.linear
    modes = {message.split(':', 1)[0] for stamp, message in probe.contact}
    assert modes == {'stick'}, modes
