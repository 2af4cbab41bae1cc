"""
Odometry noise: the core's draws, and the simulator's odom against its ground_truth.

The statistics are checked against the standard deviations asked for (sample estimates of
n = 2000 draws are within 10 % with overwhelming probability: the relative standard error
of a sample standard deviation is 1 / sqrt(2 n) = 1.6 %), the geometry against invariants
(the measured heading is a unit vector orthogonal to the normal, the position error lies in
the tangent plane), and the node's ground_truth against the known start pose at rest.
"""

import math
import os

from graph_probe import OdomSample, Probe, RELIABLE
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.robot.odometry_noise import MAX_SIGMAS, OdometryNoise

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
POSITION_STD = 1e-3
HEADING_STD = math.radians(0.1)
DRAWS = 2000
#: Relative error allowed on a sample standard deviation of DRAWS draws (6 standard errors).
STD_TOLERANCE = 0.1


def pose_errors(noise, position, heading, normal, count):
    """Draw ``count`` measurements; return (position errors, heading angles, headings)."""
    sigma = np.cross(normal, heading)
    errors, angles, headings = [], [], []
    for _ in range(count):
        measured, turned = noise.perturb(position, heading, normal)
        errors.append(measured - position)
        angles.append(math.atan2(turned @ sigma, turned @ heading))
        headings.append(turned)
    return np.array(errors), np.array(angles), np.array(headings)


def test_draws_have_the_standard_deviations_asked_for_in_the_tangent_plane():
    noise = OdometryNoise(POSITION_STD, HEADING_STD, seed=7)
    normal = np.array([1.0, 2.0, 2.0]) / 3.0
    heading = np.array([2.0, -1.0, 0.0]) / math.sqrt(5.0)
    position = np.array([0.3, -4.0, 2.5])
    errors, angles, headings = pose_errors(noise, position, heading, normal, DRAWS)
    np.testing.assert_allclose(errors @ normal, 0.0, atol=1e-15)
    for axis in (heading, np.cross(normal, heading)):
        assert np.std(errors @ axis) == pytest.approx(POSITION_STD, rel=STD_TOLERANCE)
        assert abs(np.mean(errors @ axis)) < 6 * POSITION_STD / math.sqrt(DRAWS)
    assert np.std(angles) == pytest.approx(HEADING_STD, rel=STD_TOLERANCE)
    assert np.max(np.abs(angles)) <= MAX_SIGMAS * HEADING_STD * (1 + 1e-12)
    np.testing.assert_allclose(np.linalg.norm(headings, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(headings @ normal, 0.0, atol=1e-15)


def test_the_seed_repeats_the_draws_and_zero_noise_is_none():
    draws = [pose_errors(OdometryNoise(1e-3, 1e-3, seed=3), np.zeros(3), np.array(
        [1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 5)[0] for _ in range(2)]
    np.testing.assert_array_equal(draws[0], draws[1])
    assert not OdometryNoise(0.0, 0.0, 1).enabled
    measured, turned = OdometryNoise(0.0, 0.0, 1).perturb(
        np.ones(3), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(measured, np.ones(3))


@pytest.mark.parametrize('std', [-1e-3, math.nan, math.inf, 2.0])
def test_bad_standard_deviations_are_refused(std):
    with pytest.raises(InvalidParameterError):
        OdometryNoise(std, 0.0, 0)


def test_huge_coordinates_stay_finite():
    noise = OdometryNoise(1.0, math.pi, seed=1)
    measured, turned = noise.perturb(np.full(3, 1e307), np.array([1.0, 0.0, 0.0]),
                                     np.array([0.0, 0.0, 1.0]))
    assert np.all(np.isfinite(measured)) and np.all(np.isfinite(turned))


@pytest.mark.ros
def test_simulator_publishes_noisy_odom_and_its_ground_truth(start_executable):
    start = (0.5, -0.25, 0.0)
    simulator = start_executable(
        'simulator', '--ros-args', '--params-file',
        os.path.join(REPO_ROOT, 'config', 'flat.yaml'), '-p',
        f'initial_position:={list(start)}', '-p', 'initial_heading:=[0.0, 1.0, 0.0]', '-p',
        f'odom_position_noise:={POSITION_STD}', '-p', f'odom_heading_noise:={HEADING_STD}',
        '-p', 'odom_noise_seed:=11')
    probe = Probe(topics=('odom',))
    truth = []
    probe.node.create_subscription(Odometry, 'ground_truth',
                                   lambda m: truth.append(OdomSample(m, 0.2)), RELIABLE)
    try:
        probe.watch(simulator)
        probe.spin_until(lambda: len(probe.odom) >= 400 and len(truth) >= 400,
                         '400 odom and ground_truth messages')
    finally:
        probe.close()
    by_stamp = {s.stamp_ns: s for s in truth}
    pairs = [(s, by_stamp[s.stamp_ns]) for s in probe.odom if s.stamp_ns in by_stamp]
    assert len(pairs) >= 300
    for _, true in pairs:  # at rest at the start: the truth is the start pose exactly
        np.testing.assert_array_equal(true.position, start)
        np.testing.assert_allclose(true.heading, [0.0, 1.0, 0.0], atol=1e-15)
    errors = np.array([m.position - t.position for m, t in pairs])
    angles = np.array([math.atan2(-m.heading[0], m.heading[1]) for m, _ in pairs])
    assert np.all(np.isfinite(errors)) and np.all(errors[:, 2] == 0.0)
    for axis in (0, 1):
        assert np.std(errors[:, axis]) == pytest.approx(POSITION_STD, rel=0.2)
    assert np.std(angles) == pytest.approx(HEADING_STD, rel=0.2)
    # The rates are not noisy.
    assert all(m.rolling_rate == 0.0 and m.steering_rate == 0.0 for m, _ in pairs)
