"""The body twist of core.kinematics against finite differences of the integrated frame."""

import numpy as np
import pytest

from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.frames import body_frame
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.model.kinematics import body_twist
from rolling_disk_ros.core.surfaces import make_surface

RADIUS = 0.2
#: Central-difference step [s]; the O(h^2) error is then about 1e-9.
STEP = 1e-4
TOLERANCE = 1e-7
#: Smallest |geodesic torsion| [1/m] at the test states off the plane and the sphere.
MIN_TORSION = 0.05


def _frame(surface, state):
    return body_frame(state.heading, surface.normal(state.position))


def _vee(skew):
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


@pytest.mark.parametrize('kind, params, position, heading', [
    ('sphere', {'radius': 2.0}, (0.0, 0.0, 2.0), (1.0, 0.0, 0.0)),
    ('sphere', {'radius': 1.5, 'center': (0.3, -0.2, 0.1)}, (0.3, -0.2, 1.6), (0.6, 0.8, 0.0)),
    ('plane', {'normal': (0.0, 1.0, 1.0)}, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    # Where the geodesic torsion sigma^T N gamma is not zero (asserted below): headings between
    # the principal directions of an ellipsoid and of a torus.
    ('ellipsoid', {'semi_axes': (2.0, 1.5, 1.0)}, (1.2, 0.7, 0.6), (1.0, 0.5, 0.0)),
    ('ellipsoid', {'semi_axes': (1.0, 3.0, 0.5), 'center': (0.2, 0.0, -0.1)},
     (0.7, -1.5, 0.1), (-0.4, 1.0, 1.0)),
    ('torus', {'major_radius': 2.0, 'minor_radius': 0.6}, (2.3, 0.4, 0.5), (0.3, 1.0, 0.8)),
    ('torus', {'major_radius': 1.5, 'minor_radius': 0.5, 'center': (0.1, -0.2, 0.3)},
     (-0.2, 1.7, 0.0), (1.0, 0.0, 1.0)),
])
def test_body_twist_matches_frame_derivative(kind, params, position, heading):
    surface = make_surface(kind, params)
    x = surface.project(np.array(position))
    n = surface.normal(x)
    gamma = np.array(heading) - (np.array(heading) @ n) * n
    gamma /= np.linalg.norm(gamma)
    # A generic motion, rolling and steering at once with accelerations, sampled at
    # t - h, t and t + h along one trajectory.
    start = DiskState(x, gamma, 3.0, 0.7)
    s0 = integrate_segment(surface, RADIUS, start, 1.3, -0.4, 0.37 - STEP)
    s1 = integrate_segment(surface, RADIUS, start, 1.3, -0.4, 0.37)
    s2 = integrate_segment(surface, RADIUS, start, 1.3, -0.4, 0.37 + STEP)
    rotation = _frame(surface, s1)
    derivative = (_frame(surface, s2) - _frame(surface, s0)) / (2.0 * STEP)
    expected_angular = _vee(rotation.T @ derivative)
    expected_linear = rotation.T @ (s2.position - s0.position) / (2.0 * STEP)
    angular, linear = body_twist(surface, RADIUS, s1)
    if kind in ('ellipsoid', 'torus'):
        # The torsion term -v tau_g of the roll rate about gamma is really exercised.
        n, shape = surface.normal_and_shape_operator(s1.position)
        torsion = float(np.cross(n, s1.heading) @ shape @ s1.heading)
        assert abs(torsion) > MIN_TORSION
        assert abs(expected_angular[0]) > 100 * TOLERANCE
    np.testing.assert_allclose(angular, expected_angular, atol=TOLERANCE)
    np.testing.assert_allclose(linear, expected_linear, atol=TOLERANCE)


def test_sphere_closed_form():
    # On a sphere of radius R: kappa_n = 1/R along every tangent, geodesic torsion 0.
    surface = make_surface('sphere', {'radius': 2.0})
    state = DiskState(np.array([0.0, 0.0, 2.0]), np.array([0.0, 1.0, 0.0]), 5.0, 0.25)
    angular, linear = body_twist(surface, RADIUS, state)
    np.testing.assert_allclose(angular, [0.0, RADIUS * 5.0 / 2.0, 0.25], atol=1e-15)
    np.testing.assert_allclose(linear, [RADIUS * 5.0, 0.0, 0.0], atol=1e-15)
