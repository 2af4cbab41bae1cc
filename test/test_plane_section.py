"""
The paper's plane-section path, followed with steering w_s = kappa_g v.

References: the reference notes' hyperboloid case (section 2.4: length 1.178067 m, steering
integral -0.347 rad, |kappa_g| up to 0.66 1/m), the cylinder's section written out as a curve
(a cos t, a sin t, z(t)) and measured by quadrature, and the closed forms on plane and sphere.
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.planning.plane_section import plane_section
from rolling_disk_ros.core.surfaces import make_surface
from scipy.integrate import quad

#: End-point accuracy of the steered roll (docs/surfaces.md).
FOLLOW_TOLERANCE = 1e-6


def hyperboloid_case():
    hyperboloid = make_surface('hyperboloid', {'semi_axes': (1.0, 1.0, 1.0)})
    x0 = np.array([1.0, 0.0, 0.0])
    xf = np.array([math.cosh(0.5) * math.cos(1.0), math.cosh(0.5) * math.sin(1.0),
                   math.sinh(0.5)])
    return hyperboloid, x0, xf


def test_hyperboloid_section_of_the_reference_notes():
    hyperboloid, x0, xf = hyperboloid_case()
    path, lengths, curvatures = plane_section(hyperboloid, x0, xf)
    assert path.length == pytest.approx(1.178067, abs=1e-6)
    assert np.trapezoid(curvatures, lengths) == pytest.approx(-0.347, abs=1e-3)
    assert np.abs(curvatures).max() == pytest.approx(0.66, abs=0.01)
    m = np.cross(hyperboloid.normal(x0), xf - x0)
    np.testing.assert_allclose(hyperboloid.phi(path.points), 0.0, atol=1e-12)
    np.testing.assert_allclose((path.points - x0) @ m, 0.0, atol=1e-12)


def test_steered_roll_follows_the_section_to_the_goal():
    hyperboloid, x0, xf = hyperboloid_case()
    r = 0.2
    plan = plan_maneuver(hyperboloid, r, x0, [0.0, 1.0, 0.0], xf, [0.0, 0.0, 1.0],
                         path='plane_section')
    assert plan.path.method == 'plane section'
    roll = plan.phases[1]
    assert roll.kind == 'roll'
    assert roll.angle == pytest.approx(1.178067 / r, abs=1e-5)
    trajectory = simulate(hyperboloid, r, plan.start, plan.segments)
    assert np.linalg.norm(trajectory.final.position - plan.goal_position) < FOLLOW_TOLERANCE
    assert np.linalg.norm(trajectory.final.heading - plan.goal_heading) < FOLLOW_TOLERANCE
    assert abs(trajectory.final.steering_rate) < 1e-12
    assert trajectory.max_residual < 1e-9
    # Longer than the geodesic, which needs no steering.
    geodesic = plan_maneuver(hyperboloid, r, x0, [0.0, 1.0, 0.0], xf, [0.0, 0.0, 1.0])
    assert geodesic.path.length < plan.path.length
    assert all(s.u2 == 0.0 for s in geodesic.segments[2:4])


def test_cylinder_section_length_by_quadrature():
    a = 1.0
    cylinder = make_surface('cylinder', {'radius': a})
    x0 = np.array([a, 0.0, 0.0])
    theta = 2.5
    xf = np.array([a * math.cos(theta), a * math.sin(theta), 1.5])
    path, _, _ = plane_section(cylinder, x0, xf)
    m = np.cross(cylinder.normal(x0), xf - x0)

    def speed(t):
        # On the plane m . (x - x0) = 0: z(t) = -(m_x a (cos t - 1) + m_y a sin t) / m_z.
        slope = (m[0] * a * math.sin(t) - m[1] * a * math.cos(t)) / m[2]
        return math.sqrt(a ** 2 + slope ** 2)

    length, _ = quad(speed, 0.0, theta, epsabs=1e-13, epsrel=1e-13)
    assert path.length == pytest.approx(length, abs=1e-9)


@pytest.mark.parametrize('kind, goal', [('plane', (5.0, 10.0, 0.0)),
                                        ('sphere', (math.sqrt(0.5), -math.sqrt(0.5), 0.0))])
def test_plane_and_sphere_use_the_closed_forms(kind, goal):
    surface = make_surface(kind, {})
    start = (0.0, 0.0, 0.0) if kind == 'plane' else (0.0, 0.0, 1.0)
    plans = [plan_maneuver(surface, 0.2, start, [0.0, 1.0, 0.0], goal, [1.0, 0.0, 0.0],
                           path=path) for path in ('geodesic', 'plane_section')]
    assert plans[0].segments == plans[1].segments
    assert plans[1].path.method == 'closed form'


def test_unknown_path_is_refused():
    with pytest.raises(InvalidParameterError) as caught:
        plan_maneuver(make_surface('plane', {}), 0.2, [0, 0, 0], [1, 0, 0], [1, 1, 0],
                      [1, 0, 0], path='spline')
    assert caught.value.name == 'path'


def test_goal_along_the_normal_or_off_the_section_is_an_error():
    hyperboloid, x0, _ = hyperboloid_case()
    with pytest.raises(PlanningError, match='normal'):
        plane_section(hyperboloid, x0, np.array([-1.0, 0.0, 0.0]))
    two_spheres = make_surface('implicit', {
        'phi': '(x**2 + y**2 + z**2 - 1)*((x - 2.5)**2 + y**2 + z**2 - 1)'})
    with pytest.raises(PlanningError, match='plane section'):
        plane_section(two_spheres, np.array([0.0, 0.0, 1.0]), np.array([1.5, 0.0, 0.0]))
