"""
The dynamic plant's message conversions and the bags' contact series, without a ROS graph.

References are independent: the body twist of a slipping disk on a sphere of radius R written
out here (the frame follows the normal x / R, so it turns at n x v / R), the kinematic
body twist when nothing slips, hand-built diagnostic statuses.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rolling_disk_ros.bags.contact import contact_data, contact_sample
from rolling_disk_ros.cli.main import main
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.kinematics import body_twist, contact_twist
from rolling_disk_ros.core.robot.contact_dynamics import ContactReport, DynamicState
from rolling_disk_ros.core.surfaces import make_surface
from rolling_disk_ros.ros.plant_conversions import contact_status, current_from_message, \
    force_from_wrench, odometry_from_dynamic_state, torques_from_message
from std_msgs.msg import Float64, Float64MultiArray

R_SPHERE = 2.0


def test_slipping_twist_on_a_sphere_is_n_cross_v_over_r():
    surface = make_surface('sphere', {'radius': R_SPHERE})
    x = np.array([0.0, 0.0, R_SPHERE])
    gamma = np.array([1.0, 0.0, 0.0])
    v = np.array([0.3, -0.7, 0.0])            # sideways slip included
    state = DynamicState(x, gamma, 2.0, 0.25, v - 0.2 * 2.0 * gamma)
    odom = odometry_from_dynamic_state(surface, state, v, 7, 'odom', 'base_link')
    n = x / R_SPHERE
    sigma = np.cross(n, gamma)
    omega = np.cross(n, v) / R_SPHERE + 0.25 * n
    t = odom.twist.twist
    np.testing.assert_allclose([t.angular.x, t.angular.y, t.angular.z],
                               [omega @ gamma, omega @ sigma, omega @ n], atol=1e-15)
    np.testing.assert_allclose([t.linear.x, t.linear.y, t.linear.z],
                               [v @ gamma, v @ sigma, 0.0], atol=1e-15)
    assert (odom.header.frame_id, odom.child_frame_id, odom.header.stamp.nanosec) == \
        ('odom', 'base_link', 7)


@pytest.mark.parametrize('kind, params, x', [
    ('torus', {'major_radius': 2.0, 'minor_radius': 0.5}, (2.5, 0.0, 0.0)),
    ('ellipsoid', {'semi_axes': (1.0, 2.0, 3.0)}, (1.0, 0.0, 0.0)),
])
def test_without_slip_the_twist_is_the_kinematic_one(kind, params, x):
    surface = make_surface(kind, params)
    x = np.asarray(x, dtype=float)
    n = surface.normal(x)
    gamma = np.cross(n, [0.3, 0.4, 0.5])
    gamma /= np.linalg.norm(gamma)
    state = DiskState(x, gamma, 3.0, -0.5)
    angular, linear = contact_twist(surface, x, gamma, 0.2 * 3.0 * gamma, -0.5)
    reference = body_twist(surface, 0.2, state)
    np.testing.assert_allclose(angular, reference[0], atol=1e-14)
    np.testing.assert_allclose(linear, reference[1], atol=1e-14)


def test_inputs_are_validated():
    assert torques_from_message(Float64MultiArray(data=[0.5, -0.25])) == (0.5, -0.25)
    for data in ([1.0], [1.0, 2.0, 3.0], [math.nan, 0.0], [0.0, -math.inf], [2e4, 0.0]):
        with pytest.raises(ValueError):
            torques_from_message(Float64MultiArray(data=data))
    assert current_from_message(Float64(data=-1.5)) == -1.5
    for value in (math.nan, math.inf, 1e7):
        with pytest.raises(ValueError):
            current_from_message(Float64(data=value))
    wrench = WrenchStamped()
    wrench.wrench.force.x, wrench.wrench.force.z = 3.0, -4.0
    np.testing.assert_array_equal(force_from_wrench(wrench), [3.0, 0.0, -4.0])
    wrench.wrench.force.y = math.nan
    with pytest.raises(ValueError):
        force_from_wrench(wrench)


def test_contact_status_round_trips_through_the_bag_reader():
    report = ContactReport('slip', 12.5, 5.0, 6.25, 0.125)
    status = contact_status('simulator: contact', report, '/effort_controller/commands')
    assert status.level == DiagnosticStatus.WARN and status.message == 'slip'
    other = DiagnosticStatus(name='command_bridge: actuation', message='ok')
    mode, values = contact_sample(DiagnosticArray(status=[other, status]))
    assert mode == 1
    assert values == {'normal_force': 12.5, 'traction': 5.0, 'friction_limit': 6.25,
                      'slip_speed': 0.125}
    detached = contact_status('simulator: contact', ContactReport('detached', -3.0, 0.0, 0.0,
                                                                  0.0), '', 'lifted off')
    assert detached.message == 'detached: lifted off'
    assert detached.level == DiagnosticStatus.ERROR
    assert contact_sample(DiagnosticArray(status=[other])) is None


def test_contact_events_are_the_changes_of_mode():
    def sample(mode):
        return mode, {'slip_speed': float(mode)}
    modes = [1, 0, 0, 1, 2]
    data = contact_data([0.3, 0.1, 0.2, 0.4, 0.5], [sample(m) for m in modes])
    assert data.events() == [{'time': 0.1, 'mode': 'stick'}, {'time': 0.3, 'mode': 'slip'},
                             {'time': 0.5, 'mode': 'detached'}]
    np.testing.assert_array_equal(data.values['slip_speed'], [0, 0, 1, 1, 2])
    assert math.isnan(data.values['traction'][0])
    assert contact_data([], []) is None
    status = DiagnosticStatus(name='simulator: contact', message='stick',
                              values=[KeyValue(key='traction', value='nan')])
    assert math.isnan(contact_sample(DiagnosticArray(status=[status]))[1]['traction'])


def test_demo_refuses_the_dynamic_model_without_the_bridge(capsys):
    assert main(['demo', '--model', 'dynamic', '--no-bridge']) == 2
    assert 'needs the command bridge' in capsys.readouterr().err
