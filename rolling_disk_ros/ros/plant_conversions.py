"""
Messages of the simulator's dynamic plant (``model: dynamic``) to core types and back.

Inputs, each refused with a ValueError naming the reason (the node logs it and keeps the
input it holds):

- ``<controller_name>/commands`` (std_msgs/Float64MultiArray): [tau_roll, tau_steer] in N m,
  the command bridge's output (the order of its ``joints``: rolling joint, steering joint);
- ``magnet/current`` (std_msgs/Float64): coil current [A];
- ``disturbance`` (geometry_msgs/WrenchStamped): force [N] on the contact point, in ``odom``.

Outputs: ``nav_msgs/Odometry`` with the true body twist of a possibly slipping disk
(:func:`rolling_disk_ros.core.model.kinematics.contact_twist`) and the ``contact`` status
(diagnostic_msgs/DiagnosticStatus) of a
:class:`~rolling_disk_ros.core.robot.contact_dynamics.ContactReport`.
"""

import math
from typing import Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rolling_disk_ros.core.model.kinematics import contact_twist
from rolling_disk_ros.core.robot.contact_dynamics import ContactReport, DETACHED, DynamicState, \
    SLIP, STICK
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.ros.conversions import ns_to_time, pose_from_core
from std_msgs.msg import Float64, Float64MultiArray

#: Largest |torque| accepted [N m]: the upper end of the bridge's torque limit parameters.
MAX_INPUT_TORQUE = 1e4
#: Largest |coil current| accepted [A]; beyond it a message is taken for garbage.
MAX_INPUT_CURRENT = 1e6
#: Largest |disturbance force| accepted [N].
MAX_INPUT_FORCE = 1e6
#: diagnostic_msgs/DiagnosticStatus level of each contact mode.
MODE_LEVELS = {STICK: DiagnosticStatus.OK, SLIP: DiagnosticStatus.WARN,
               DETACHED: DiagnosticStatus.ERROR}


def torques_from_message(msg: Float64MultiArray) -> Tuple[float, float]:
    """
    (tau_roll, tau_steer) [N m] of the bridge's torque message.

    Raises
    ------
    ValueError
        Not exactly two values, a non-finite one, or one beyond :data:`MAX_INPUT_TORQUE`.

    """
    values = [float(v) for v in msg.data]
    if len(values) != 2:
        raise ValueError(f'{len(values)} values {values}, expected 2: [tau_roll, tau_steer]')
    if not all(math.isfinite(v) and abs(v) <= MAX_INPUT_TORQUE for v in values):
        raise ValueError(f'torques {values} N m not finite or beyond {MAX_INPUT_TORQUE:g} N m')
    return values[0], values[1]


def current_from_message(msg: Float64) -> float:
    """
    Coil current [A] of a ``magnet/current`` message.

    Raises
    ------
    ValueError
        Non-finite or beyond :data:`MAX_INPUT_CURRENT`.

    """
    current = float(msg.data)
    if not (math.isfinite(current) and abs(current) <= MAX_INPUT_CURRENT):
        raise ValueError(f'current {current} A not finite or beyond {MAX_INPUT_CURRENT:g} A')
    return current


def force_from_wrench(msg: WrenchStamped) -> np.ndarray:
    """
    Force [N], shape (3,), of a ``disturbance`` message (its torque is not used).

    Raises
    ------
    ValueError
        Non-finite or beyond :data:`MAX_INPUT_FORCE` in magnitude.

    """
    f = msg.wrench.force
    force = np.array([f.x, f.y, f.z], dtype=float)
    if not (np.all(np.isfinite(force)) and np.linalg.norm(force) <= MAX_INPUT_FORCE):
        raise ValueError(f'force {force.tolist()} N not finite or beyond {MAX_INPUT_FORCE:g} N')
    return force


def wrench_from_force(force: Sequence[float], stamp_ns: int, frame_id: str) -> WrenchStamped:
    """Return a ``disturbance`` message: force [N], shape (3,), in ``frame_id``, no torque."""
    msg = WrenchStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(c) for c in force)
    return msg


def odometry_from_dynamic_state(surface: Surface, state: DynamicState, velocity: np.ndarray,
                                stamp_ns: int, frame_id: str, child_frame_id: str) -> Odometry:
    """
    ``nav_msgs/Odometry`` of a dynamic state: contact-point pose, true body twist.

    Parameters
    ----------
    surface : Surface
        The surface M.
    state : DynamicState
        The state (its heading and steering rate).
    velocity : ndarray, shape (3,)
        True tangent velocity of the contact point in odom [m/s] (slip included).
    stamp_ns : int
        Stamp [ns].
    frame_id, child_frame_id : str
        ``odom`` and ``base_link``.

    """
    msg = Odometry()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose = pose_from_core(state.position, state.heading,
                                   surface.normal(state.position))
    angular, linear = contact_twist(surface, state.position, state.heading, velocity,
                                    state.steering_rate)
    twist = msg.twist.twist
    twist.angular.x, twist.angular.y, twist.angular.z = (float(c) for c in angular)
    twist.linear.x, twist.linear.y, twist.linear.z = (float(c) for c in linear)
    return msg


def contact_status(name: str, report: ContactReport, hardware_id: str,
                   note: str = '') -> DiagnosticStatus:
    """
    Return the ``contact`` status: message ``<mode>[: note]``, the report's forces as values.

    Values: ``normal_force`` F_c [N], ``traction`` |f| [N] (demanded while sticking, mu_k F_c
    while slipping), ``friction_limit`` mu_s F_c [N], ``slip_speed`` |v_s| [m/s].
    """
    message = f'{report.mode}: {note}' if note else report.mode
    status = DiagnosticStatus(level=MODE_LEVELS[report.mode], name=name,
                              message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=key, value=f'{float(value):.9g}') for key, value in (
        ('normal_force', report.normal_force), ('traction', report.traction),
        ('friction_limit', report.friction_limit), ('slip_speed', report.slip_speed))]
    return status
