"""
The paper's two examples (the paper, section III and its figures) end to end.

Every expected number is derived here from the geometry: the phase angles from the headings,
the rolling angle from the path length, the triangular rates from w* = 2 angle / T, and the
roll phase on the sphere from its closed form x = R (cos th n0 + sin th d1),
gamma = -sin th n0 + cos th d1 with th = (pi / 2) s(tau).
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment, simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface

#: A simulated plan reaches its goal at rest: position and heading [m, 1], rates [rad/s] and the
#: invariants' residual.
GOAL_TOLERANCE = 1e-9
RATE_TOLERANCE = 1e-9
RESIDUAL_TOLERANCE = 1e-10
#: Exact closed forms, composed of a few rotations, agree to this.
EXACT = 1e-12

R_DISK = 0.2
T = 2.0
SQRT2 = math.sqrt(2.0)
SQRT5 = math.sqrt(5.0)

FLAT = {
    'surface': ('plane', {}),
    'start': ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    'goal': ([5.0, 10.0, 0.0], [1.0, 0.0, 0.0]),
    # Heading (0,1,0) -> (1,2,0)/sqrt5 is clockwise by atan(1/2); then to (1,0,0) by atan 2.
    'angles': (-math.atan(0.5), math.sqrt(125.0) / R_DISK, -math.atan(2.0)),
    'after_roll': ([5.0, 10.0, 0.0], [1.0 / SQRT5, 2.0 / SQRT5, 0.0]),
}
SPHERE = {
    'surface': ('sphere', {'radius': 2.0}),
    'start': ([0.0, 0.0, 2.0], [1.0, 0.0, 0.0]),
    'goal': ([SQRT2, -SQRT2, 0.0], [1.0, 1.0, 0.0]),
    # A quarter great circle of a sphere of radius 2 is pi long: 5 pi rad of rolling.
    'angles': (-math.pi / 4, 5.0 * math.pi, math.pi / 2),
    'after_roll': ([SQRT2, -SQRT2, 0.0], [0.0, 0.0, -1.0]),
}
EXAMPLES = {'flat': FLAT, 'sphere': SPHERE}


def plan_example(example):
    surface = make_surface(*example['surface'])
    return surface, plan_maneuver(surface, R_DISK, *example['start'], *example['goal'],
                                  phase_time=T)


def s_of_tau(tau):
    """Fraction of a bang-bang phase's angle done at tau = t / T."""
    return 2 * tau ** 2 if tau <= 0.5 else 1 - 2 * (1 - tau) ** 2


def triangle(tau):
    """Rate over a bang-bang phase as a fraction of its peak w*."""
    return 2 * tau if tau <= 0.5 else 2 * (1 - tau)


@pytest.mark.parametrize('name', EXAMPLES)
def test_phase_angles_and_peaks(name):
    example = EXAMPLES[name]
    _, plan = plan_example(example)
    assert [p.kind for p in plan.phases] == ['steer', 'roll', 'steer']
    for k, (phase, angle) in enumerate(zip(plan.phases, example['angles'])):
        assert phase.start == pytest.approx(k * T, abs=1e-15)
        assert phase.duration == T
        assert phase.angle == pytest.approx(angle, rel=1e-13)
        assert phase.peak_rate == pytest.approx(2.0 * angle / T, rel=1e-13)
    assert plan.duration == pytest.approx(3 * T, abs=1e-15)
    # The rounded figures of the design table.
    expected = {'flat': (-0.463648, 55.90170, -1.107149),
                'sphere': (-0.785398, 15.707963, 1.570796)}[name]
    np.testing.assert_allclose([p.angle for p in plan.phases], expected, atol=5e-6)


@pytest.mark.parametrize('closed_forms', [True, False], ids=['closed-forms', 'projected-rk4'])
@pytest.mark.parametrize('name', EXAMPLES)
def test_end_states(name, closed_forms):
    example = EXAMPLES[name]
    surface, plan = plan_example(example)
    trajectory = simulate(surface, R_DISK, plan.start, plan.segments, closed_forms=closed_forms)
    goal_x = np.array(example['goal'][0])
    goal_gamma = np.array(example['goal'][1]) / np.linalg.norm(example['goal'][1])
    final = trajectory.final
    assert np.linalg.norm(final.position - goal_x) < GOAL_TOLERANCE
    assert np.linalg.norm(final.heading - goal_gamma) < GOAL_TOLERANCE
    assert abs(final.rolling_rate) < RATE_TOLERANCE
    assert abs(final.steering_rate) < RATE_TOLERANCE
    assert np.abs(trajectory.rates[-1]).max() < RATE_TOLERANCE
    assert trajectory.max_residual < RESIDUAL_TOLERANCE
    np.testing.assert_allclose(trajectory.positions[-1], final.position, atol=0.0)
    # The joint angles add up to the phases' angles.
    steer = example['angles'][0] + example['angles'][2]
    assert final.roll_angle == pytest.approx(example['angles'][1], rel=1e-12)
    assert final.steer_angle == pytest.approx(steer, rel=1e-12)
    # End of phase 1 (turned in place toward the path) and of phase 2 (arrived).
    x0 = np.array(example['start'][0])
    after_roll_x, after_roll_gamma = (np.array(v) for v in example['after_roll'])
    chord = after_roll_x - x0
    n0 = surface.normal(x0)
    d1 = chord - (chord @ n0) * n0
    d1 /= np.linalg.norm(d1)
    for t, x, gamma in ((T, x0, d1), (2 * T, after_roll_x, after_roll_gamma)):
        (k,) = np.flatnonzero(np.isclose(trajectory.times, t, rtol=0.0, atol=1e-12))
        assert np.linalg.norm(trajectory.positions[k] - x) < GOAL_TOLERANCE
        assert np.linalg.norm(trajectory.headings[k] - gamma) < GOAL_TOLERANCE
        assert np.abs(trajectory.rates[k]).max() < RATE_TOLERANCE


def sphere_roll_closed_form(t):
    """(x, gamma, w_r) of the sphere example at time t in [T, 2T] (inside the roll phase)."""
    n0 = np.array([0.0, 0.0, 1.0])
    d1 = np.array([1.0, -1.0, 0.0]) / SQRT2
    tau = (t - T) / T
    theta = 0.5 * math.pi * s_of_tau(tau)
    x = 2.0 * (math.cos(theta) * n0 + math.sin(theta) * d1)
    gamma = -math.sin(theta) * n0 + math.cos(theta) * d1
    return x, gamma, 5.0 * math.pi * triangle(tau)


@pytest.mark.parametrize('closed_forms, tolerance', [(True, EXACT), (False, GOAL_TOLERANCE)],
                         ids=['closed-forms', 'projected-rk4'])
@pytest.mark.parametrize('sample_time', [0.1, 0.37])
def test_sphere_roll_phase_follows_the_closed_form(sample_time, closed_forms, tolerance):
    surface, plan = plan_example(SPHERE)
    trajectory = simulate(surface, R_DISK, plan.start, plan.segments, sample_time=sample_time,
                          closed_forms=closed_forms)
    inside = np.flatnonzero((trajectory.times >= T) & (trajectory.times <= 2 * T))
    assert len(inside) >= int(T / sample_time)
    times = trajectory.times[inside]
    # Samples every sample_time within each segment, plus every segment end.
    assert np.diff(times).max() <= sample_time + 1e-12
    for k in inside:
        x, gamma, w_r = sphere_roll_closed_form(trajectory.times[k])
        np.testing.assert_allclose(trajectory.positions[k], x, rtol=0.0, atol=tolerance)
        np.testing.assert_allclose(trajectory.headings[k], gamma, rtol=0.0, atol=tolerance)
        np.testing.assert_allclose(trajectory.rates[k], [w_r, 0.0], rtol=0.0, atol=1e-12)


@pytest.mark.parametrize('closed_forms, tolerance', [(True, EXACT), (False, GOAL_TOLERANCE)],
                         ids=['closed-forms', 'projected-rk4'])
def test_sphere_roll_phase_by_integrate_segment(closed_forms, tolerance):
    surface = make_surface('sphere', {'radius': 2.0})
    d1 = np.array([1.0, -1.0, 0.0]) / SQRT2
    start = DiskState(np.array([0.0, 0.0, 2.0]), d1)
    accel = 2.0 * (5.0 * math.pi) / T  # 2 w* / T
    for elapsed in (0.1, 0.25, 0.5, 0.8, 1.0):
        state = integrate_segment(surface, R_DISK, start, accel, 0.0, elapsed, closed_forms)
        x, gamma, w_r = sphere_roll_closed_form(T + elapsed)
        np.testing.assert_allclose(state.position, x, atol=tolerance)
        np.testing.assert_allclose(state.heading, gamma, atol=tolerance)
        assert state.rolling_rate == pytest.approx(w_r, rel=1e-14)
        assert state.roll_angle == pytest.approx(0.5 * accel * elapsed ** 2, rel=1e-14)
        assert state.steering_rate == 0.0
    middle = integrate_segment(surface, R_DISK, start, accel, 0.0, 1.0, closed_forms)
    for elapsed in (0.3, 0.75, 1.0):
        state = integrate_segment(surface, R_DISK, middle, -accel, 0.0, elapsed, closed_forms)
        x, gamma, w_r = sphere_roll_closed_form(T + 1.0 + elapsed)
        np.testing.assert_allclose(state.position, x, atol=tolerance)
        np.testing.assert_allclose(state.heading, gamma, atol=tolerance)
        assert state.rolling_rate == pytest.approx(w_r, abs=1e-12)


@pytest.mark.parametrize('name', EXAMPLES)
def test_rate_profiles_are_triangles_with_peak_w_star(name):
    example = EXAMPLES[name]
    surface, plan = plan_example(example)
    trajectory = simulate(surface, R_DISK, plan.start, plan.segments, sample_time=0.05)
    peaks = [2.0 * angle / T for angle in example['angles']]
    channels = (1, 0, 1)  # steer, roll, steer: column of (w_r, w_s)
    for t, rates, inputs in zip(trajectory.times, trajectory.rates, trajectory.inputs):
        phase = min(int(t / T + 1e-9), 2)
        tau = t / T - phase
        expected = np.zeros(2)
        expected[channels[phase]] = peaks[phase] * triangle(tau)
        np.testing.assert_allclose(rates, expected, rtol=0.0, atol=1e-12)
        # Inputs: +2 w*/T on the first half of each phase, -2 w*/T on the second, 0 after.
        accel = np.zeros(2)
        if t < 3 * T - 1e-9:
            half = 1.0 if tau < 0.5 - 1e-9 else -1.0
            accel[channels[phase]] = half * 2.0 * peaks[phase] / T
        np.testing.assert_allclose(inputs, accel, rtol=1e-13, atol=0.0)
        np.testing.assert_allclose(plan.input_at(t + 1e-6), accel, rtol=1e-13, atol=0.0)
    # The peaks themselves are sampled (at the middle of each phase).
    for phase, peak in enumerate(peaks):
        (k,) = np.flatnonzero(np.isclose(trajectory.times, (phase + 0.5) * T, atol=1e-12))
        assert trajectory.rates[k, channels[phase]] == pytest.approx(peak, rel=1e-13)
    assert plan.input_at(-1.0) == (0.0, 0.0)
    assert plan.input_at(3 * T) == (0.0, 0.0)


@pytest.mark.parametrize('sample_time', [None, 0.37, 0.01])
@pytest.mark.parametrize('phase_time', [2.0, 2.7, 1.3])
def test_rest_between_phases_is_exact_whatever_the_sampling(phase_time, sample_time):
    # Each phase brings its rate back to exactly zero (w0 + u T/2 - u T/2), so the next phase
    # starts truly at rest and its closed form applies: the maneuver ends at round-off.
    surface = make_surface(*SPHERE['surface'])
    plan = plan_maneuver(surface, R_DISK, *SPHERE['start'], *SPHERE['goal'],
                         phase_time=phase_time)
    trajectory = simulate(surface, R_DISK, plan.start, plan.segments, sample_time=sample_time)
    for k in range(1, 4):
        (i,) = np.flatnonzero(np.isclose(trajectory.times, k * phase_time, rtol=0, atol=1e-9))
        np.testing.assert_array_equal(trajectory.rates[i], [0.0, 0.0])
    goal_gamma = np.array(SPHERE['goal'][1]) / SQRT2
    assert np.linalg.norm(trajectory.final.position - np.array(SPHERE['goal'][0])) < 1e-13
    assert np.linalg.norm(trajectory.final.heading - goal_gamma) < 1e-13
