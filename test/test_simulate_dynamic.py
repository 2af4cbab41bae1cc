"""
``rolling-disk simulate --model dynamic`` and the offline bridge loop behind it.

References: with no resistances on a plane with gravity along the normal, the bridge's torques
are exact over any held period (constant inertia terms), so the loop must land the paper's
flat maneuver on its goal at round-off; a plant magnet 30 % weaker than the bridge believes
cannot hold the robot on a wall (the bridge sets SF m |g| / mu with SF = 1.25, the plant then
pulls 0.875 m |g| / mu); under a ceiling a magnet far too weak drops the robot at once.
"""

from cli_runner import simulate, simulate_json
import numpy as np
import pytest
from robots import bridge_robot, NO_RESISTANCES
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.offline.bridge_loop import run_with_bridge
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.contact_dynamics import DETACHED, SLIP
from rolling_disk_ros.core.robot.parameters import MagnetModel
from rolling_disk_ros.core.surfaces import make_surface

#: A climb with a turn on a vertical steel wall (normal +x, gravity -z), r = 5 cm, 2 kg, no
#: pivot scrub (a bridge that believes in a stronger magnet than the plant's over-compensates
#: the scrub, and the steering of the slipping robot runs away: slow to simulate).
WALL = ('--surface', 'plane', '--param', 'normal=1,0,0', '--start', '0', '0', '0', '0', '0',
        '1', '--goal', '0', '0.3', '0.6', '0', '1', '0', '--disk-radius', '0.05',
        '--robot-param', 'mass=2', '--phase-time', '2',
        '--robot-param', 'contact_patch_radius=0')


def test_flat_example_without_resistances_lands_on_the_goal_at_round_off():
    result = simulate_json('--example', 'flat', '--model', 'dynamic',
                           '--robot-param', 'rolling_resistance_arm=0',
                           '--robot-param', 'contact_patch_radius=0')
    assert result['model'] == 'dynamic' and result['contact_events'] == []
    assert result['final_mode'] == 'stick' and result['max_slip_speed'] == 0.0
    assert result['position_error'] < 1e-9 and result['heading_error'] < 1e-9
    np.testing.assert_allclose(result['final_position'], [5.0, 10.0, 0.0], atol=1e-9)
    assert max(abs(w) for w in result['final_rates']) < 1e-9
    assert result['max_residual'] < 1e-12
    # The example robot (1 kg) never needs more than its friction: 0.877 of it at most.
    assert 0.5 < result['max_traction_ratio'] < 1.0
    assert result['min_normal_force'] == pytest.approx(9.81, rel=1e-9)


def test_a_magnet_30_percent_too_weak_slips_on_the_wall():
    held = simulate_json(*WALL, '--model', 'dynamic')
    assert held['contact_events'] == [] and held['final_mode'] == 'stick'
    weak = simulate_json(*WALL, '--model', 'dynamic', '--plant-param', 'magnet_gain=14')
    modes = [e['mode'] for e in weak['contact_events']]
    assert modes and modes[0] == 'slip' and weak['contact_events'][0]['time'] == 0.0
    assert weak['max_slip_speed'] > 0.1 and weak['max_traction_ratio'] > 1.0
    assert all(e['time'] >= 0.0 for e in weak['contact_events'])


def test_the_kinematic_model_stays_the_default_and_unchanged():
    kinematic = simulate_json('--example', 'sphere')
    assert 'model' not in kinematic and 'contact_events' not in kinematic
    assert kinematic['position_error'] < 1e-9


@pytest.mark.parametrize('args, named', [
    (['--robot-param', 'mas=2'], '--robot-param'),
    (['--plant-param', 'magnet_gainn=2'], '--plant-param'),
    (['--robot-param', 'mass=-2'], 'mass'),
    (['--plant-param', 'kinetic_friction_coefficient=0.9'], 'kinetic_friction_coefficient'),
    (['--control-rate', '0'], '--control-rate'),
])
def test_bad_dynamic_options_exit_2_with_one_line(args, named):
    done = simulate('--example', 'flat', '--model', 'dynamic', *args)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], done.stderr


def robot(gravity, **changes):
    """Return the 2 kg, r = 5 cm robot with the bridge's limits and magnet, no resistances."""
    return bridge_robot(2.0, 0.05, gravity, **NO_RESISTANCES, **changes)


def test_under_a_ceiling_a_far_too_weak_magnet_drops_the_robot_at_the_start():
    ceiling = make_surface('plane', {'point': (0.0, 0.0, 1.0), 'normal': (0.0, 0.0, -1.0)})
    bridge = robot((0.0, 0.0, -9.81))
    plant = robot((0.0, 0.0, -9.81), magnet=MagnetModel(5.0, 100.0))
    plan = plan_maneuver(ceiling, 0.05, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.5, 0.0, 1.0),
                         (1.0, 0.0, 0.0), 2.0)
    run = run_with_bridge(ceiling, bridge, plan, plant=plant)
    assert run.events == ((0.0, DETACHED),)
    assert run.final.mode == DETACHED
    np.testing.assert_array_equal(run.final.position, plan.start.position)
    assert run.reports[0].normal_force < 0.0
    # The bridge asked for at least SF m |g| = 24.5 N; this plant's magnet gives a quarter.
    assert run.magnet_forces[0] < 0.5 * 2.0 * 9.81


def test_the_loop_holds_each_output_until_the_next_instant_and_splits_at_switches():
    wall = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
    bridge = robot((0.0, 0.0, -9.81))
    plan = plan_maneuver(wall, 0.05, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.3),
                         (0.0, 0.0, 1.0), 1.5)
    run = run_with_bridge(wall, bridge, plan, control_period=0.1)
    switches = {s.start for s in plan.segments} | {s.end for s in plan.segments}
    assert all(np.min(np.abs(run.times - t)) <= 1e-12 for t in switches)
    assert np.all(np.diff(run.times) <= 0.1 + 1e-12) and run.times[-1] == plan.duration
    assert len(run.states) == len(run.times) == len(run.reports) == len(run.wheel_torques)
    assert SLIP not in [mode for _, mode in run.events]


def test_with_half_a_period_of_lead_the_sphere_example_ends_within_a_millimetre():
    # The bridge's torques held for 1 ms: computed for the measured state they miss the pivot
    # scrub from rest and the gravity torque's drift; computed half a period ahead they are the
    # mean need to second order. It must end within 1 mm and 0.1 degree, with no slip.
    from test_contact_dynamics import example
    surface, bot, plan = example('sphere')
    errors = []
    for lead in (0.0, 0.5e-3):
        run = run_with_bridge(surface, bot, plan, control_period=1e-3, lead=lead)
        assert run.events == () and run.final.mode == 'stick'
        heading = float(np.degrees(np.arccos(np.clip(run.final.heading @ plan.goal_heading,
                                                     -1.0, 1.0))))
        errors.append((float(np.linalg.norm(run.final.position - plan.goal_position)),
                       heading))
    (position, heading), (led_position, led_heading) = errors
    assert led_position < 1e-3 and led_heading < 0.1
    assert position > 5.0 * led_position and heading > 2.0 * led_heading


def test_a_negative_lead_is_refused():
    wall = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
    plan = plan_maneuver(wall, 0.05, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.3),
                         (0.0, 0.0, 1.0), 1.5)
    with pytest.raises(InvalidParameterError, match='lead'):
        run_with_bridge(wall, robot((0.0, 0.0, -9.81)), plan, lead=-1e-3)
