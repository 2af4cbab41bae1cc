"""Body frame and ROS quaternions (x, y, z, w) at hard angles, against scipy's Rotation."""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.model.frames import (body_frame, heading_from_quaternion,
                                                matrix_from_quaternion, pose_quaternion,
                                                quaternion_from_matrix)
from scipy.spatial.transform import Rotation

#: Round trips of rotation matrices and quaternions agree to a few ulps.
ROUND_TRIP = 4e-15
#: Two independent quaternion extractions agree to this.
AGREE = 1e-14


def random_axes(seed, count):
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    return axes / np.linalg.norm(axes, axis=1)[:, None]


AXES = [np.eye(3)[i] for i in range(3)] + list(random_axes(21, 5))
HARD_ANGLES = [0.0, 1e-8, -1e-8, 1e-15, math.pi / 2, math.pi - 1e-9, math.pi, -math.pi + 1e-9,
               math.pi + 1e-9]
HARD = [(axis, angle) for axis in AXES for angle in HARD_ANGLES]
RANDOM = [Rotation.from_quat(q).as_matrix()
          for q in np.random.default_rng(22).normal(size=(50, 4))]


def rotation(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis) * angle).as_matrix()


def assert_same_quaternion(q, reference):
    """Equal up to the sign, the only ambiguity of unit quaternions."""
    error = min(np.abs(q - reference).max(), np.abs(q + reference).max())
    assert error < AGREE, (q, reference)


def check_matrix(matrix):
    q = quaternion_from_matrix(matrix)
    assert q.shape == (4,)
    assert abs(np.linalg.norm(q) - 1.0) < ROUND_TRIP
    assert q[3] >= 0.0
    np.testing.assert_allclose(matrix_from_quaternion(q), matrix, rtol=0.0, atol=ROUND_TRIP)
    assert_same_quaternion(q, Rotation.from_matrix(matrix).as_quat())
    return q


@pytest.mark.parametrize('axis, angle', HARD)
def test_round_trip_at_hard_angles(axis, angle):
    matrix = rotation(axis, angle)
    q = check_matrix(matrix)
    # The quaternion of a rotation by angle about axis, computed directly.
    reference = np.append(math.sin(angle / 2) * axis, math.cos(angle / 2))
    assert_same_quaternion(q, reference)


@pytest.mark.parametrize('matrix', RANDOM)
def test_round_trip_of_random_rotations(matrix):
    check_matrix(matrix)


def test_identity_is_the_unit_quaternion():
    np.testing.assert_array_equal(quaternion_from_matrix(np.eye(3)), [0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize('k', range(3))
def test_half_turns_about_the_axes(k):
    # diag with +1 at k and -1 elsewhere is the exact half turn about axis k.
    matrix = -np.eye(3)
    matrix[k, k] = 1.0
    q = quaternion_from_matrix(matrix)
    expected = np.zeros(4)
    expected[k] = 1.0
    assert_same_quaternion(q, expected)
    np.testing.assert_array_equal(matrix_from_quaternion(q), matrix)


def test_tiny_rotation_keeps_its_angle():
    # A 1e-8 rad rotation must not be rounded to the identity.
    angle = 1e-8
    q = quaternion_from_matrix(rotation([0.0, 0.0, 1.0], angle))
    assert 2.0 * math.atan2(q[2], q[3]) == pytest.approx(angle, rel=1e-7)


def test_quaternion_to_matrix_normalises_and_matches_scipy():
    rng = np.random.default_rng(23)
    for q in rng.normal(size=(20, 4)) * 3.0:
        np.testing.assert_allclose(matrix_from_quaternion(q),
                                   Rotation.from_quat(q).as_matrix(), atol=1e-14)
        np.testing.assert_allclose(heading_from_quaternion(q),
                                   Rotation.from_quat(q).as_matrix()[:, 0], atol=1e-14)


@pytest.mark.parametrize('bad', [np.zeros(4), [np.nan, 0.0, 0.0, 1.0], [0.0, np.inf, 0.0, 1.0]])
def test_bad_quaternions_are_rejected(bad):
    with pytest.raises(ValueError):
        matrix_from_quaternion(bad)


def test_body_frame_is_gamma_sigma_n():
    rng = np.random.default_rng(24)
    for _ in range(20):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        raw = rng.normal(size=3)
        gamma = raw - (raw @ n) * n
        gamma /= np.linalg.norm(gamma)
        sigma = np.cross(n, gamma)
        frame = body_frame(gamma, n)
        np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-15)
        assert np.linalg.det(frame) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(frame[:, 1], sigma, atol=1e-16)
        q = pose_quaternion(gamma, n)
        rotated = Rotation.from_quat(q)
        np.testing.assert_allclose(rotated.apply([1.0, 0.0, 0.0]), gamma, atol=AGREE)
        np.testing.assert_allclose(rotated.apply([0.0, 0.0, 1.0]), n, atol=AGREE)
        np.testing.assert_allclose(heading_from_quaternion(q), gamma, atol=AGREE)


def test_flat_example_poses():
    # On z = 0 with heading +x the frame is the identity; heading -x is a half turn about z.
    n = np.array([0.0, 0.0, 1.0])
    np.testing.assert_array_equal(pose_quaternion(np.array([1.0, 0.0, 0.0]), n), [0, 0, 0, 1])
    assert_same_quaternion(pose_quaternion(np.array([-1.0, 0.0, 0.0]), n), [0.0, 0.0, 1.0, 0.0])
    heading = np.array([0.0, 1.0, 0.0])
    assert_same_quaternion(pose_quaternion(heading, n), [0.0, 0.0, 2 ** -0.5, 2 ** -0.5])
