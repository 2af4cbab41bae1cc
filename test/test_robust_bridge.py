"""
The bridge's law under a wrong robot model: the compensation share and the wheel's integral.

A 2 kg robot (r = 5 cm, mu 0.5, SF 1.25, the wall config's magnet) on a vertical wall, driven
at 100 Hz through the law and the dynamic model of a robot that is not the believed one. The
expected values are the closed forms of docs/command_bridge.md ("A law for a wrong model"):
the deficit torque (m' - m) r |g| of a heavier robot heading up, the stability bound
q = I / I' < 4 / (2 + g) of the integral where inertia acts, and the bound c <= F_c' / F_c of
the compensation share below which the law stays dissipative.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from robots import bridge_robot
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.control.wheel_integral import WheelIntegral
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.robot.actuation import actuate, actuate_ahead, brake_and_hold
from rolling_disk_ros.core.robot.contact_dynamics import dynamic_state_from, DynamicInputs, \
    DynamicModel, kinematic_state
from rolling_disk_ros.core.robot.parameters import MagnetModel
from rolling_disk_ros.core.surfaces import make_surface

G = 9.81
M = 2.0
R = 0.05
PERIOD = 0.01
LEAD = PERIOD / 2.0
DECELERATION = 20.0
WALL = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
START = np.array([0.0, 0.0, 0.5])
UP = np.array([0.0, 0.0, 1.0])
SIDEWAYS = np.array([0.0, 1.0, 0.0])
#: Rates below this count as at rest [rad/s] (the planner's rest_rate_tolerance).
AT_REST = 1e-6
#: Farthest the 2.4 kg robot may roll while the integral builds up [m] (measured 0.07 mm).
HOLD_DRIFT = 2e-4
#: Largest integral torque on the believed robot [N m], against the law's torques of about
#: 1 N m: where the rate sweeps through the resistance's stiff band near zero, held_sign and
#: the model's RK4 agree to about 1e-5 of the rate swept (measured 2.5e-7 N m).
NOMINAL_TORQUE = 1e-6
#: Smallest rate [rad/s] at the end of an unstable hold (a limit cycle: the braking's
#: deceleration bound caps it near brake_deceleration x period = 0.2 rad/s).
UNSETTLED = 1e-2
#: Relative agreement of the logarithm of the decay with (c / f)^N.
DECAY_TOLERANCE = 0.05


def believed(**changes):
    """Return the bridge's robot: the wall config's 2 kg robot, resistances at the defaults."""
    return bridge_robot(**{'mass': M, 'disk_radius': R, **changes})


def actual(mass=M, magnet_share=1.0, **changes):
    """Return the robot as it is: another mass (solid-disk inertias) or a weaker magnet."""
    return replace(believed(mass=mass, **changes), wheel_inertia=mass * R * R / 2.0,
                   steer_inertia=mass * R * R / 4.0,
                   magnet=MagnetModel(20.0 * magnet_share, 100.0 * magnet_share))


def hold_for(seconds, bridge, plant, gain, odometry_every=None):
    """
    Hold at rest at 100 Hz; return (rolling rates, final state, integral torque, last output).

    ``odometry_every``: a new (stamped) odometry every this many outputs; None: every output,
    unstamped.
    """
    model = DynamicModel(WALL, plant)
    state = dynamic_state_from(DiskState(START, UP))
    wheel = WheelIntegral(gain)
    rates = []
    odometry, stamp = kinematic_state(state), None
    for k in range(round(seconds / PERIOD)):
        if odometry_every is None or k % odometry_every == 0:
            odometry = kinematic_state(state)
            stamp = None if odometry_every is None else round(k * PERIOD * 1e9)
        out = wheel.hold(bridge, WALL, odometry, PERIOD, DECELERATION, stamp)
        state, _ = model.advance(state, DynamicInputs(out.wheel_torque, out.steer_torque,
                                                      plant.magnet.force(out.magnet_current)),
                                 PERIOD)
        rates.append(state.rolling_rate)
    return np.array(rates), state, wheel.torque, out


def test_the_integral_holds_a_heavier_robot_heading_up_the_wall():
    # 2.4 kg for 2.0 kg: the law's holding torque is short of (m' - m) r |g| = 0.196 N m,
    # twice the rolling resistance, and the robot rolls down; with the integral it stops, at
    # exactly zero rate, and the integral is that deficit.
    # The magnet covers the contact's extra d / r with the safety factor: SF m |g| / mu +
    # SF |d| / (r mu) = 49.05 + 9.81 N.
    rates, state, torque, out = hold_for(1.0, believed(), actual(2.4), 0.5)
    assert np.all(np.abs(rates[-50:]) <= AT_REST)
    assert -torque == pytest.approx((2.4 - M) * R * G, rel=1e-6)
    assert out.magnet_force == pytest.approx(1.25 * (M * G + abs(torque) / R) / 0.5, rel=1e-9)
    assert float(np.linalg.norm(state.position - START)) < HOLD_DRIFT
    assert state.mode == 'stick'
    rates, state, _, _ = hold_for(1.0, believed(), actual(2.4), 0.0)
    assert rates[-1] < -0.05
    assert START[2] - state.position[2] > 5e-3


def test_a_robot_of_sf_times_the_believed_mass_is_held_heading_up():
    # 2.5 kg = SF x 2.0 kg: the law's magnet alone carries it at the friction limit. With the
    # integral's share the magnet needs 49.05 + 12.26 N with SF, beyond the 60 N limit (so
    # the bridge reports it infeasible, a negative margin), and sets 60 N: 30 N of friction
    # for the 24.5 N of weight, held, also with a magnet 3 % weaker than believed.
    for share in (1.0, 0.97):
        rates, state, torque, out = hold_for(1.0, believed(), actual(2.5, share), 0.5)
        assert np.all(np.abs(rates[-50:]) <= AT_REST)
        assert -torque == pytest.approx((2.5 - M) * R * G, rel=1e-6)
        assert out.magnet_force == 60.0
        assert out.magnet_need == pytest.approx(1.25 * (M * G + abs(torque) / R) / 0.5,
                                                rel=1e-9)
        assert out.margin < 0.0
        assert state.mode == 'stick'
        assert float(np.linalg.norm(state.position - START)) < HOLD_DRIFT


def test_the_integral_counts_each_odometry_once():
    # Odometry at half the output rate: the repeated state is not counted again, and the law's
    # expectation spans the 20 ms between stamps; the robot is held as before, a little later.
    rates, state, torque, _ = hold_for(2.0, believed(), actual(2.4), 0.5, odometry_every=2)
    assert np.all(np.abs(rates[-50:]) <= AT_REST)
    assert -torque == pytest.approx((2.4 - M) * R * G, rel=1e-6)
    assert float(np.linalg.norm(state.position - START)) < 2.0 * HOLD_DRIFT


def test_a_gain_of_zero_is_brake_and_hold():
    state = DiskState(START, UP, 0.3, -0.1)
    wheel = WheelIntegral(0.0)
    for _ in range(3):
        out = wheel.hold(believed(), WALL, state, PERIOD, DECELERATION)
        reference = brake_and_hold(believed(), WALL, state, PERIOD, DECELERATION)
        assert (out.wheel_torque, out.steer_torque, out.magnet_current) == \
            (reference.wheel_torque, reference.steer_torque, reference.magnet_current)
    assert not wheel.holds((0.0, 0.0), DiskState(START, UP), PERIOD, DECELERATION)


def test_on_the_believed_robot_the_integral_stays_near_zero():
    # Driving up the wall and holding: the law's expectation is met, so d stays near zero.
    robot = believed()
    model = DynamicModel(WALL, robot)
    state = dynamic_state_from(DiskState(START, UP))
    wheel = WheelIntegral(0.5)
    for k in range(200):
        command = (4.0, 0.0) if k < 50 else (-4.0, 0.0) if k < 100 else (0.0, 0.0)
        odom = kinematic_state(state)
        if wheel.holds(command, odom, PERIOD, DECELERATION):
            out = wheel.hold(robot, WALL, odom, PERIOD, DECELERATION)
        else:
            out = wheel.drive(robot, actuate_ahead(robot, WALL, odom, command, (), LEAD), odom,
                              command, PERIOD)
        state, _ = model.advance(state, DynamicInputs(out.wheel_torque, out.steer_torque,
                                                      robot.magnet.force(out.magnet_current)),
                                 PERIOD)
        assert abs(wheel.torque) < NOMINAL_TORQUE
    assert wheel.holding
    assert abs(state.rolling_rate) < 1e-9


@pytest.mark.parametrize('ratio, stable', [(1.5, True), (1.7, False)])
def test_the_inertia_bound_of_the_integral(ratio, stable):
    # Where inertia acts (no rolling resistance) the hold is stable while the believed inertia
    # over the real one, q, stays below 4 / (2 + g) = 1.6 at g = 0.5: a robot of 1 kg with a
    # light wheel, I' = I / q, heading up; the deficit (m' - m) r |g| < 0 excites it.
    bridge = believed(rolling_resistance_arm=0.0)
    inertia = 1.5 * M * R * R
    light = replace(actual(1.0, rolling_resistance_arm=0.0),
                    wheel_inertia=inertia / ratio - 1.0 * R * R)
    rates, _, torque, _ = hold_for(2.0, bridge, light, 0.5)
    if stable:
        assert np.all(np.abs(rates[-20:]) <= AT_REST)
        assert -torque == pytest.approx((1.0 - M) * R * G, rel=1e-6)
    else:
        assert np.min(np.abs(rates[-20:])) > UNSETTLED


def test_the_compensation_share_scales_both_resistances():
    state = DiskState(START, SIDEWAYS, 0.02, -0.004)
    full = actuate(believed(), WALL, state, 0.3, 0.2)
    shared = actuate(believed(friction_compensation=0.9), WALL, state, 0.3, 0.2)
    inertia_a = 1.5 * M * R * R
    inertia_s = 0.25 * M * R * R
    # No gravity torque heading sideways: what is left over the inertial terms is resistance.
    assert shared.wheel_torque - inertia_a * 0.3 == pytest.approx(
        0.9 * (full.wheel_torque - inertia_a * 0.3), rel=1e-12)
    assert shared.steer_torque - inertia_s * 0.2 == pytest.approx(
        0.9 * (full.steer_torque - inertia_s * 0.2), rel=1e-12)
    assert shared.magnet_force == full.magnet_force
    with pytest.raises(InvalidParameterError, match='friction_compensation'):
        believed(friction_compensation=1.5)


@pytest.mark.parametrize('share, settles', [(1.0, False), (0.95, True)])
def test_the_steering_is_dissipative_below_the_real_contact_force(share, settles):
    # A magnet at f = 97 % of the believed pull: the law with all of the pivot scrub
    # compensated (share 1) turns the 3 % surplus near w_s = 0 into a negative damping and the
    # steering runs away from a 1 mrad/s disturbance, with u2 = 0 commanded; with a share of
    # c = 0.95 (below the real 0.97) what is left of the scrub damps it. The scrub settles the
    # rate within each period (I_s w_e / R = 0.16 ms), so the rate's creep torque is multiplied
    # by c / f per period: after N periods the rate is (c / f)^N of where it started.
    bridge = believed(friction_compensation=share)
    plant = actual(magnet_share=0.97)
    model = DynamicModel(WALL, plant)
    start = 1e-3
    periods = 200
    state = dynamic_state_from(DiskState(START, SIDEWAYS, 0.0, start))
    for _ in range(periods):
        out = actuate_ahead(bridge, WALL, kinematic_state(state), (0.0, 0.0), (), LEAD)
        state, _ = model.advance(state, DynamicInputs(out.wheel_torque, out.steer_torque,
                                                      plant.magnet.force(out.magnet_current)),
                                 PERIOD)
    if settles:
        decay = math.log(state.steering_rate / start) / (periods * math.log(share / 0.97))
        assert decay == pytest.approx(1.0, rel=DECAY_TOLERANCE)
    else:
        assert abs(state.steering_rate) > 0.1
        assert math.isfinite(state.steering_rate)
