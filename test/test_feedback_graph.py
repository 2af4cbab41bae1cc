"""
The planner's feedback mode through the live graph (simulator and planner processes).

On the nominal model (the kinematic simulator integrates exactly what the planner predicts)
the feedback's corrections vanish: the disk must end where the open loop ends, within 1e-6 m
and 1e-6 rad, on the paper's flat and sphere examples and on the torus config. The reference is
the open-loop run of the same graph, a second process pair; the tracking errors the planner
publishes must vanish too (the state it predicts is the plan's own). Both run at the planner's
and the simulator's defaults (feedback is the default), under sim time at 10 x real time: the
simulator's sim time waits for the planner's commands (cmd_accel_until), so none arrives after
its stamp, which the simulator would log.
"""

import math
import os
import signal
import time

from geometry_msgs.msg import Vector3Stamped
from graph_probe import DEEP, heading_error, NS, Probe, refusal_line
import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: Feedback and open loop on the nominal model end this close [m, rad]: there the feedback has
#: no error to correct.
SAME_END_TOLERANCE = 1e-6
#: Largest tracking error published on the nominal model [m, rad]: the prediction is exact
#: to the integrator's accuracy.
NOMINAL_TRACKING_ERROR = 1e-6
#: Sim seconds per wall second asked for: the graph tests' (test_graph.py), at which the
#: feedback diverged before the simulator waited for its commands (docs/planner.md, "Lead").
REAL_TIME_FACTOR = 10.0
#: The open-loop reference's control_lead_time [s of wall time]: its schedule is not paced.
OPEN_LOOP_LEAD = 0.5
#: The simulator's command_lockstep_timeout in the killed-planner test [s, wall clock].
LOCKSTEP_TIMEOUT = 1.0
#: Wall time allowed for one maneuver, feedback settling included [s].
TIMEOUT = 240.0
SQRT2 = math.sqrt(2.0)
EXAMPLES = {
    'flat': {'goal': (5.0, 10.0, 0.0), 'heading': (1.0, 0.0, 0.0), 'normal': (0.0, 0.0, 1.0)},
    'sphere': {'goal': (SQRT2, -SQRT2, 0.0), 'heading': (1.0 / SQRT2, 1.0 / SQRT2, 0.0),
               'normal': (SQRT2 / 2.0, -SQRT2 / 2.0, 0.0)},
    # config/torus.yaml: the outer equator at azimuth 170 degrees, heading up.
    'torus': {'goal': (-2.46201938253052, 0.4341204441673257, 0.0), 'heading': (0.0, 0.0, 1.0),
              'normal': (math.cos(math.radians(170.0)), math.sin(math.radians(170.0)), 0.0)},
}


def config(name):
    """Return the path of config/<name>.yaml in this source tree."""
    return os.path.join(REPO_ROOT, 'config', f'{name}.yaml')


def run_mode(start_executable, example, control, namespace):
    """
    Run the example's goal; return (goal_result, tracking errors, simulator log).

    ``control`` None: the planner's default.
    """
    spec = EXAMPLES[example]
    common = ['--ros-args', '--params-file', config(example), '-r', f'__ns:={namespace}']
    simulator = start_executable('simulator', *common, '-p', 'publish_clock:=true', '-p',
                                 f'real_time_factor:={REAL_TIME_FACTOR}')
    planner = start_executable('planner', *common, '-p', 'use_sim_time:=true', '-p',
                               'odom_timeout:=30.0',
                               *(['-p', f'control:={control}'] if control else []),
                               # The open loop's schedule goes out at once, its lead in wall
                               # time: 0.05 s (0.5 s of sim time) lost one command to a hiccup.
                               *(['-p', f'control_lead_time:={OPEN_LOOP_LEAD}']
                                 if control == 'open_loop' else []))
    probe = Probe(namespace=namespace, name=f'probe_{control or "default"}')
    errors = []
    probe.node.create_subscription(Vector3Stamped, 'tracking_error', errors.append, DEEP)
    try:
        probe.watch(simulator, planner)
        probe.wait_odom(what='odometry from the simulator')
        stamp = probe.send_goal(spec['goal'], spec['heading'], normal=spec['normal'])
        result = probe.result(stamp, timeout=TIMEOUT)
        assert result['status'] == 'SUCCEEDED', (result, probe.describe())
    finally:
        probe.close()
        simulator.stop()
        planner.stop()
    return result, errors, simulator.stderr()


@pytest.mark.parametrize('example', ['flat', 'sphere', 'torus'])
def test_feedback_ends_with_the_open_loop_on_the_nominal_model(start_executable, example):
    open_loop, none, _ = run_mode(start_executable, example, 'open_loop', '/open')
    feedback, errors, log = run_mode(start_executable, example, None, '/closed')
    assert none == []  # open loop publishes no tracking error
    assert 'in the past' not in log  # every command arrived before it took effect
    gap = float(np.linalg.norm(np.subtract(feedback['final_position'],
                                           open_loop['final_position'])))
    turn = heading_error(feedback['final_heading'], open_loop['final_heading'])
    print(f'{example}: feedback - open loop end {gap:.3e} m, {turn:.3e} rad; '
          f'{len(errors)} tracking errors')
    assert gap <= SAME_END_TOLERANCE
    assert turn <= SAME_END_TOLERANCE
    # 50 Hz over the plan (3 T = 6 s) and the settling (2 s), every tick published.
    assert len(errors) >= 0.9 * 50 * 8
    peak = max(max(abs(e.vector.x), abs(e.vector.y), abs(e.vector.z)) for e in errors)
    assert peak <= NOMINAL_TRACKING_ERROR
    assert all(e.header.frame_id == 'base_link' for e in errors)
    assert feedback['control'] == 'feedback' and feedback['corrections'] == 0
    assert feedback['peak_tracking_error']['position'] <= NOMINAL_TRACKING_ERROR


@pytest.mark.parametrize('params, named', [
    (['control:=closed'], 'control'),
    (['control_rate:=0.5'], 'control_rate'),
    (['max_corrections:=-1'], 'max_corrections'),
    (['control_lead_time:=20.0'], 'control_lead_time'),
])
def test_bad_feedback_parameters_stop_the_planner_with_one_line(ros_env, params, named):
    line = refusal_line(ros_env, 'planner', params)
    assert named in line and 'allowed' in line, line


def test_a_killed_planner_holds_sim_time_for_the_lockstep_timeout_only(start_executable):
    # Mid-roll the planner dies: sim time stays at its last command (more were announced) for
    # command_lockstep_timeout of wall time, then goes on, and the simulator's cmd_timeout
    # brakes the disk. Without the lockstep 2 s of sim time pass in 0.2 s at 10 x. Sim time is
    # read on /clock (the newest only: odometry at 1 kHz of wall time would lag in this probe).
    spec = EXAMPLES['flat']
    common = ['--ros-args', '--params-file', config('flat'), '-r', '__ns:=/killed']
    simulator = start_executable('simulator', *common, '-p', 'publish_clock:=true', '-p',
                                 f'real_time_factor:={REAL_TIME_FACTOR}', '-p',
                                 f'command_lockstep_timeout:={LOCKSTEP_TIMEOUT}')
    planner = start_executable('planner', *common, '-p', 'use_sim_time:=true', '-p',
                               'odom_timeout:=30.0')
    probe = Probe(namespace='/killed', name='probe_killed',
                  topics=('goal_result', 'goal_status', '/clock'))
    try:
        probe.watch(simulator, planner)
        probe.spin_until(lambda: probe.clock, '/clock from the simulator')
        goal = probe.send_goal(spec['goal'], spec['heading'], normal=spec['normal'])
        start_ns = round(probe.result(goal, ('EXECUTING',), TIMEOUT)['plan_start'] * NS)
        # The roll is the plan's second T = 2 s: kill in its middle.
        probe.spin_until(lambda: probe.clock[-1][1] >= start_ns + 3 * NS, 'mid-roll', TIMEOUT)
        os.kill(planner.popen.pid, signal.SIGKILL)
        killed = time.monotonic()
        probe.processes.remove(planner)  # its exit is the test's, no failure of the waits
        at_ns = probe.clock[-1][1]
        probe.spin_until(lambda: probe.clock[-1][1] > at_ns + 2 * NS,
                         'sim time going on without the planner', TIMEOUT)
        resumed = time.monotonic() - killed
        probe.spin_until(lambda: 'braking to rest' in simulator.stderr(),
                         "the simulator's cmd_timeout braking", TIMEOUT)
    finally:
        probe.close()
        simulator.stop()
        planner.stop()
    print(f'sim time went 2 s on {resumed:.2f} s of wall time after the planner was killed')
    assert resumed >= 0.8 * LOCKSTEP_TIMEOUT
    assert 'lockstep: no command within' in simulator.stderr()
