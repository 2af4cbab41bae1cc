"""
The robot model's node parameters, shared by the command bridge, the planner and the simulator.

The command bridge and the simulator (``model: dynamic``) always declare them; the planner
declares them only with ``phase_time: auto``, to choose the phase time the robot's limits allow
(:func:`rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`). One YAML file
with these parameters under ``/**`` therefore configures them all. Their names, defaults,
ranges and the robot they build are :mod:`rolling_disk_ros.core.robot.parameter_specs` (no ROS);
this module declares them. docs/command_bridge.md lists them.
"""

import math
from typing import Dict, Optional, Tuple

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN
from rolling_disk_ros.core.planning.maneuver import PHASE_TIME_RANGE
from rolling_disk_ros.core.robot.parameter_specs import ROBOT_PARAMETER_SPECS, \
    robot_parameters
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.ros.parameters import declare_parameters, NodeParameter

#: The value of ``phase_time`` that asks for the shortest feasible phase time.
AUTO = 'auto'

#: The robot parameters (not ``disk_radius``, which every node declares itself), read-only:
#: :data:`~rolling_disk_ros.core.robot.parameter_specs.ROBOT_PARAMETER_SPECS` as node parameters.
ROBOT_PARAMETERS = tuple(NodeParameter(spec.name, spec.default, spec.description, spec.unit,
                                       spec.low, spec.high, read_only=True)
                         for spec in ROBOT_PARAMETER_SPECS)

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
