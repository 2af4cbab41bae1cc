"""
The robot model's node parameters, shared by the command bridge and the planner.

The command bridge always declares them; the planner declares them only with
``phase_time: auto``, to choose the phase time the robot's limits allow
(:func:`rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`). One YAML file
with these parameters under ``/**`` therefore configures both. docs/command_bridge.md lists them.
"""

import math
from typing import Dict, Optional, Tuple

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN
from rolling_disk_ros.core.planning.maneuver import PHASE_TIME_RANGE
from rolling_disk_ros.core.robot.parameters import MagnetModel, RobotParameters
from rolling_disk_ros.ros.parameters import declare_parameters, NodeParameter

#: The value of ``phase_time`` that asks for the shortest feasible phase time.
AUTO = 'auto'

#: Robot parameters (not ``disk_radius``, which every node declares itself).
ROBOT_PARAMETERS = (
    NodeParameter('mass', 2.0, 'robot mass m', 'kg', 1e-3, 1e4, read_only=True),
    NodeParameter('wheel_inertia', 0.0,
                  'wheel inertia I_a about its axle (0.0: solid disk m r^2 / 2)', 'kg m^2',
                  0.0, 1e3, read_only=True),
    NodeParameter('steer_inertia', 0.0,
                  'inertia I_s about the surface normal (0.0: solid disk m r^2 / 4)', 'kg m^2',
                  0.0, 1e3, read_only=True),
    NodeParameter('friction_coefficient', 0.5, 'static friction coefficient mu of the tread',
                  '', 1e-3, 10.0, read_only=True),
    NodeParameter('kinetic_friction_coefficient', 0.0,
                  'kinetic friction coefficient mu_k while slipping, at most the static one '
                  '(0.0: equal to friction_coefficient)', '', 0.0, 10.0, read_only=True),
    NodeParameter('rolling_resistance_arm', 0.002,
                  'rolling-resistance lever arm f of the contact force', 'm', 0.0, 1.0,
                  read_only=True),
    NodeParameter('contact_patch_radius', 0.005,
                  'contact patch radius for the pivot-scrub torque (2/3) mu F_c a', 'm', 0.0,
                  1.0, read_only=True),
    NodeParameter('friction_smoothing_rate', 0.01,
                  'rate w_e of the smooth sign tanh(w / w_e) of both resistances', 'rad/s',
                  1e-6, 1e3, read_only=True),
    NodeParameter('friction_compensation', 1.0,
                  "share of the rolling resistance and pivot scrub the bridge's torque law "
                  'compensates (1.0: all; below 1 the law stays dissipative while the real '
                  'contact force is at least this share of the believed one)', '', 0.0, 1.0,
                  read_only=True),
    NodeParameter('gravity', (0.0, 0.0, -9.81), 'gravity vector in the odom frame', 'm/s^2',
                  read_only=True),
    NodeParameter('max_wheel_torque', 6.0, 'wheel torque limit', 'N m', 1e-6, 1e4,
                  read_only=True),
    NodeParameter('max_steer_torque', 2.0, 'steering torque limit', 'N m', 1e-6, 1e4,
                  read_only=True),
    NodeParameter('max_magnet_force', 60.0, 'largest magnet pull', 'N', 1e-6, 1e6,
                  read_only=True),
    NodeParameter('magnet_gain', 20.0,
                  'magnet model F = F_sat tanh(k I^2 / F_sat): gain k', 'N/A^2', 1e-9, 1e9,
                  read_only=True),
    NodeParameter('magnet_saturation_force', 100.0,
                  'magnet model: saturation force F_sat (> max_magnet_force)', 'N', 1e-6, 1e7,
                  read_only=True),
    NodeParameter('safety_factor', 1.25, 'safety factor SF on the required magnet force', '',
                  1.0, 100.0, read_only=True),)

#: The ros2_control effort controller that takes the torques (command bridge, and the
#: simulator with ``model: dynamic``).
CONTROLLER_NAME = NodeParameter('controller_name', 'effort_controller',
                                'ros2_control controller; torques go to '
                                '<controller_name>/commands', read_only=True)
#: Its joints, in the order of the torque array.
EFFORT_JOINTS = NodeParameter('joints', ('roll_joint', 'steer_joint'),
                              'the effort controller joints: [rolling joint, steering joint]',
                              read_only=True)

#: Smallest unused fraction of every limit that ``phase_time: auto`` keeps.
PHASE_TIME_MARGIN = NodeParameter(
    'phase_time_margin', DEFAULT_PLAN_MARGIN,
    'with phase_time auto: smallest unused fraction of the magnet and torque limits to keep',
    '', 0.0, 0.99, read_only=True)


def robot_parameters(values: Dict[str, object], disk_radius: float) -> RobotParameters:
    """Build the robot model from declared values (raises InvalidParameterError)."""
    p = values
    return RobotParameters(
        mass=p['mass'], disk_radius=disk_radius,
        friction_coefficient=p['friction_coefficient'], gravity=p['gravity'],
        max_wheel_torque=p['max_wheel_torque'], max_steer_torque=p['max_steer_torque'],
        max_magnet_force=p['max_magnet_force'],
        magnet=MagnetModel(p['magnet_gain'], p['magnet_saturation_force']),
        safety_factor=p['safety_factor'], wheel_inertia=p['wheel_inertia'] or None,
        steer_inertia=p['steer_inertia'] or None,
        rolling_resistance_arm=p['rolling_resistance_arm'],
        contact_patch_radius=p['contact_patch_radius'],
        friction_smoothing_rate=p['friction_smoothing_rate'],
        kinetic_friction_coefficient=p['kinetic_friction_coefficient'] or None,
        friction_compensation=p['friction_compensation'])


def effort_interface(values: Dict[str, object]) -> Tuple[str, Tuple[str, str]]:
    """
    Return the torque topic ``<controller_name>/commands`` and the joints, from the values.

    Raises
    ------
    InvalidParameterError
        ``joints`` not two distinct non-empty names, or an empty ``controller_name``.

    """
    joints = tuple(values['joints'])
    if len(joints) != 2 or len(set(joints)) != 2 or not all(joints):
        raise InvalidParameterError('joints', list(joints),
                                    'two distinct names: [rolling joint, steering joint]')
    controller = str(values['controller_name']).strip('/')
    if not controller:
        raise InvalidParameterError('controller_name', values['controller_name'],
                                    'a non-empty controller name')
    return f'{controller}/commands', (joints[0], joints[1])


def declare_robot(node: Node, disk_radius: float) -> RobotParameters:
    """Declare :data:`ROBOT_PARAMETERS` on ``node`` and build the robot model."""
    return robot_parameters(declare_parameters(node, ROBOT_PARAMETERS), disk_radius)


def declare_phase_time(node: Node) -> Optional[float]:
    """
    Declare ``phase_time``: a number of seconds, or ``auto`` (returned as None).

    The parameter is dynamically typed (a double or the string 'auto'), so ``phase_time:
    auto`` in a YAML file and ``-p phase_time:=auto`` both work.

    Raises
    ------
    InvalidParameterError
        Anything else than 'auto' or a finite number in the planner's
        :data:`~rolling_disk_ros.core.planning.maneuver.PHASE_TIME_RANGE`.

    """
    low, high = PHASE_TIME_RANGE
    allowed = f"a floating-point number in [{low:g}, {high:g}] s, or '{AUTO}'"
    descriptor = ParameterDescriptor(
        description="length T of each of the three phases [s], or 'auto': the shortest T "
                    'that keeps phase_time_margin of the robot limits (robot parameters as '
                    'the command bridge)',
        additional_constraints=allowed, read_only=True, dynamic_typing=True)
    value = node.declare_parameter('phase_time', 2.0, descriptor).value
    if value == AUTO:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and \
            math.isfinite(value) and low <= value <= high:
        return float(value)
    raise InvalidParameterError('phase_time', value, allowed)
