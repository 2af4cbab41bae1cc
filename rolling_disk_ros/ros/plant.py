"""
The simulator's dynamic plant (``model: dynamic``): the disk driven by torques and a magnet.

With ``model: dynamic`` the simulator node does not take ``cmd_accel``; it holds the last
wheel and steering torques on ``<controller_name>/commands`` (std_msgs/Float64MultiArray, the
command bridge's output), the last coil current on ``magnet/current`` (std_msgs/Float64,
turned into a pull by the magnet model) and the last force on ``disturbance``
(geometry_msgs/WrenchStamped, odom frame, on the contact point), and integrates
:class:`~rolling_disk_ros.core.robot.contact_dynamics.DynamicModel`, in which the contact sticks,
slips or detaches. Nothing received yet means zero torque, zero current and no disturbance.

Robot parameters have the command bridge's names
(:data:`~rolling_disk_ros.ros.robot.ROBOT_PARAMETERS`), so one parameter file configures both.
``plant.<name>`` (declared by the simulator only, for the physical ones in
:data:`PLANT_OVERRIDES`) overrides ``<name>`` for the simulated robot:
the robot as it really is, against the bridge's belief (``plant.mass: 2.4`` with ``mass: 2.0``
is a robot heavier than the bridge thinks).

The contact mode goes to ``/diagnostics`` as the status ``<node>: contact`` at every publish
time and on every change. A detached robot stops (it has fallen) until ``initialpose`` puts
it back. With ``publish_clock`` and ``lockstep_period``, sim time waits at every multiple of
the period for the bridge's torques and current computed at that instant, so that a run
through the live graph is as exact as the bridge's rate allows.
"""

import dataclasses
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.robot.contact_dynamics import DETACHED, dynamic_state_from, \
    DynamicInputs, DynamicModel, DynamicState, STICK
from rolling_disk_ros.core.robot.parameter_specs import robot_parameters
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import joint_state, ns_to_time
from rolling_disk_ros.ros.parameters import declare_parameters, NodeParameter
from rolling_disk_ros.ros.plant_conversions import contact_status, current_from_message, \
    force_from_wrench, odometry_from_dynamic_state, torques_from_message
from rolling_disk_ros.ros.robot import CONTROLLER_NAME, effort_interface, EFFORT_JOINTS, \
    ROBOT_PARAMETERS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

#: The simulator's ``model`` values: the paper's kinematic model, or the contact dynamics.
KINEMATIC, DYNAMIC = 'kinematic', 'dynamic'
MODEL = NodeParameter('model', KINEMATIC,
                      f"'{KINEMATIC}': timed accelerations on cmd_accel, no slip; '{DYNAMIC}': "
                      "torques and magnet current (the command bridge's output), with stick, "
                      'slip and lift-off', read_only=True)
#: Prefix of the simulator-only overrides of the robot parameters.
PLANT_PREFIX = 'plant.'
#: The robot parameters a ``plant.`` override exists for (the physics; not the bridge's limits
#: or safety factor, which the plant does not have).
PLANT_OVERRIDES = ('mass', 'wheel_inertia', 'steer_inertia', 'friction_coefficient',
                   'kinetic_friction_coefficient', 'rolling_resistance_arm',
                   'contact_patch_radius', 'friction_smoothing_rate', 'gravity', 'magnet_gain',
                   'magnet_saturation_force')
PARAMETERS = (
    *ROBOT_PARAMETERS,
    CONTROLLER_NAME,
    EFFORT_JOINTS,
    NodeParameter('lockstep_period', 0.0,
                  'with publish_clock: sim time stops at every multiple of this until the '
                  "torques and magnet current for that instant arrived (set it to the bridge's "
                  '1 / publish_rate; 0: free-running)', 's', 0.0, 10.0, read_only=True),
    NodeParameter('lockstep_timeout', 1.0,
                  'wall time a lockstep waits for the inputs before going on with the held ones '
                  '(not before the first torques and current arrived: that wait has no limit)',
                  's', 1e-3, 3600.0, read_only=True),
)
#: Throttle period of the refused-input logs [s].
LOG_THROTTLE = 1.0
#: Throttle period of the log while the lockstep waits for the bridge's first inputs [s].
STARTUP_LOG_THROTTLE = 5.0


def declare_plant_robot(node: Node, disk_radius: float) -> Tuple[RobotParameters,
                                                                 Dict[str, object]]:
    """
    Declare the robot parameters and their ``plant.`` overrides; return the plant's robot.

    Returns
    -------
    robot : RobotParameters
        The simulated robot: each ``plant.<name>`` given, else ``<name>``.
    values : dict
        Every declared value of :data:`PARAMETERS` (by name).

    """
    values = declare_parameters(node, PARAMETERS)
    by_name = {spec.name: spec for spec in ROBOT_PARAMETERS}
    overrides = declare_parameters(node, (dataclasses.replace(
        by_name[name], name=PLANT_PREFIX + name, default=_as_default(values[name]),
        description=f"the simulated robot's {name} (default: {name}, the bridge's belief)")
        for name in PLANT_OVERRIDES))
    plant = dict(values)
    plant.update({name[len(PLANT_PREFIX):]: value for name, value in overrides.items()})
    try:
        return robot_parameters(plant, disk_radius), values
    except InvalidParameterError as error:
        name = PLANT_PREFIX + error.name if error.name in PLANT_OVERRIDES and \
            overrides[PLANT_PREFIX + error.name] != values[error.name] else error.name
        raise InvalidParameterError(name, error.value, error.allowed) from None


def _as_default(value: object) -> object:
    return tuple(value) if isinstance(value, (list, tuple)) else value


class DynamicPlant:
    """
    The dynamic model with its held inputs, stepped by the simulator node.

    It has what the node uses of :class:`~rolling_disk_ros.core.control.schedule.CommandSchedule`
    (``time_ns``, ``state``, ``advance``, ``reset``) plus the outputs of the dynamic model.
    """

    def __init__(self, node: Node, surface: Surface, disk_radius: float, state: DiskState,
                 time_ns: int, step_ns: int) -> None:
        self._node = node
        self._surface = surface
        self.robot, p = declare_plant_robot(node, disk_radius)
        torque_topic, _ = effort_interface(p)
        self._lockstep_ns = round(float(p['lockstep_period']) * NS_PER_S)
        if self._lockstep_ns % step_ns:
            raise InvalidParameterError(
                'lockstep_period', p['lockstep_period'],
                f'0 or a whole number of physics steps ({step_ns / NS_PER_S:g} s, '
                '1 / update_rate)')
        self._lockstep_timeout = float(p['lockstep_timeout'])
        self._model = DynamicModel(surface, self.robot)
        self._state = dynamic_state_from(state)
        self._time_ns = int(time_ns)
        self._inputs = DynamicInputs()
        #: Called before an input changes (the real-time node advances to the arrival first).
        self.before_input: Callable[[], None] = lambda: None
        self._received = [0, 0]                  # torque and current messages so far
        self._gate: Optional[Tuple[int, List[int], float]] = None  # (time, counts, wall)
        self._detached_note = ''
        self._status_name = f'{node.get_name()}: contact'
        self._hardware_id = node.resolve_topic_name(torque_topic)
        self._diagnostic_pub = node.create_publisher(DiagnosticArray, '/diagnostics',
                                                     qos.STREAM)
        node.create_subscription(Float64MultiArray, torque_topic, self._on_torques, qos.STREAM)
        node.create_subscription(Float64, 'magnet/current', self._on_current, qos.STREAM)
        node.create_subscription(WrenchStamped, 'disturbance', self._on_disturbance,
                                 qos.STREAM)
        robot = self.robot
        node.get_logger().info(
            f'dynamic model: m {robot.mass:g} kg, mu_s {robot.friction_coefficient:g}, mu_k '
            f'{robot.kinetic_friction_coefficient:g}, gravity {robot.gravity.tolist()} m/s^2; '
            f'torques from {self._hardware_id}, current from magnet/current'
            + (f', lockstep every {self._lockstep_ns / NS_PER_S:g} s'
               if self._lockstep_ns else ''))

    # -- what the simulator node steps ----------------------------------------------------

    @property
    def time_ns(self) -> int:
        """Time of the state [ns]."""
        return self._time_ns

    @property
    def state(self) -> DynamicState:
        """Return the current state."""
        return self._state

    def advance(self, t_ns: int) -> None:
        """Integrate under the held inputs to ``t_ns``; a detached robot stays where it fell."""
        duration_ns = int(t_ns) - self._time_ns
        if duration_ns <= 0:
            return
        start_ns = self._time_ns
        self._time_ns = int(t_ns)
        if self._lockstep_ns and self._time_ns % self._lockstep_ns == 0:
            # The clock is about to show this instant: inputs from now on are computed for it.
            self._gate = (self._time_ns, list(self._received), time.monotonic())
        if self._state.mode == DETACHED:
            return
        before = self._state.mode
        state, events = self._model.advance(self._state, self._inputs,
                                            duration_ns / NS_PER_S)
        finite = all(np.all(np.isfinite(v)) for v in (
            state.position, state.heading, state.slip_velocity,
            (state.rolling_rate, state.steering_rate, state.roll_angle, state.steer_angle)))
        if not finite:
            self._node.get_logger().error(
                'dynamic model produced a non-finite state: stopped where it was, as detached '
                '(publish initialpose to reset)')
            self._stop(f'numerical failure at t = {start_ns / NS_PER_S:.6f} s')
            return
        self._state = state
        for offset, mode in events:
            event_ns = start_ns + min(round(offset * NS_PER_S), duration_ns)
            self._on_mode_change(before, mode, event_ns)
            before = mode
        if state.mode == DETACHED:
            self._stop(f'lifted off at t = {self._time_ns / NS_PER_S:.6f} s')

    def reset(self, state: DiskState) -> None:
        """Put the disk at rest at ``state`` (initialpose), sticking, inputs kept."""
        detached = self._state.mode == DETACHED
        self._state = dynamic_state_from(state)
        self._detached_note = ''
        if detached:
            self._node.get_logger().info('contact: stick again after initialpose')
        self.publish_contact(self._time_ns)

    def lockstep_limit(self, sim_ns: int) -> Optional[int]:
        """
        Latest sim time [ns] the clock may advance to from ``sim_ns`` (None: no limit).

        At a multiple of ``lockstep_period`` it waits (returns ``sim_ns``) until a torque and a
        current message arrived after the clock got there, or ``lockstep_timeout`` passed. Until
        the first torque and the first current have arrived (the bridge starting up, however
        late), it waits without a timeout: going on would leave the robot without its motors and
        magnet from t = 0.
        """
        if not self._lockstep_ns:
            return None
        if sim_ns % self._lockstep_ns == 0:
            if self._gate is None or self._gate[0] != sim_ns:
                self._gate = (sim_ns, list(self._received), time.monotonic())
            _, counts, since = self._gate
            arrived = all(now > then for now, then in zip(self._received, counts))
            if not arrived:
                if not all(self._received):
                    self._node.get_logger().info(
                        f'lockstep: sim time waits at t = {sim_ns / NS_PER_S:.3f} s for the '
                        "bridge's first torques and current",
                        throttle_duration_sec=STARTUP_LOG_THROTTLE)
                    return sim_ns
                if time.monotonic() - since < self._lockstep_timeout:
                    return sim_ns
                self._node.get_logger().warning(
                    f'lockstep: no torques and current within {self._lockstep_timeout:g} s at '
                    f't = {sim_ns / NS_PER_S:.3f} s; going on with the held inputs',
                    throttle_duration_sec=LOG_THROTTLE)
        return (sim_ns // self._lockstep_ns + 1) * self._lockstep_ns

    # -- outputs --------------------------------------------------------------------------

    def odometry(self, stamp_ns: int, frame_id: str, child_frame_id: str,
                 pose_covariance: Optional[np.ndarray] = None,
                 twist_covariance: Optional[np.ndarray] = None) -> Odometry:
        """Odometry with the true contact velocity (zero once detached), covariances as given."""
        velocity = np.zeros(3) if self._state.mode == DETACHED \
            else self._model.velocity(self._state)
        msg = odometry_from_dynamic_state(self._surface, self._state, velocity, stamp_ns,
                                          frame_id, child_frame_id)
        if pose_covariance is not None:
            msg.pose.covariance = pose_covariance
        if twist_covariance is not None:
            msg.twist.covariance = twist_covariance
        return msg

    def joint_state(self, stamp_ns: int, names: Sequence[str]) -> JointState:
        """Wheel and steering joints: angles and rates."""
        return joint_state(self._state, stamp_ns, names)

    def publish_contact(self, stamp_ns: int, mode: Optional[str] = None) -> None:
        """Publish the ``contact`` status (``mode``: the one entered at ``stamp_ns``)."""
        report = self._model.report(self._state, self._inputs)
        if mode is not None and mode != report.mode:
            report = dataclasses.replace(report, mode=mode)
        array = DiagnosticArray(status=[contact_status(
            self._status_name, report, self._hardware_id,
            self._detached_note if report.mode == DETACHED else '')])
        array.header.stamp = ns_to_time(max(stamp_ns, 0))
        self._diagnostic_pub.publish(array)

    # -- internals ------------------------------------------------------------------------

    def _on_mode_change(self, before: str, mode: str, event_ns: int) -> None:
        if mode == before:
            return
        text = f'contact: {before} -> {mode} at t = {event_ns / NS_PER_S:.6f} s'
        if mode == STICK:
            self._node.get_logger().info(text, throttle_duration_sec=LOG_THROTTLE)
        else:
            self._node.get_logger().warning(text, throttle_duration_sec=LOG_THROTTLE)
        if mode == DETACHED:
            self._detached_note = f'lifted off at t = {event_ns / NS_PER_S:.6f} s'
        self.publish_contact(event_ns, mode)

    def _stop(self, note: str) -> None:
        """Stop a fallen robot: at rest where it left the surface, until initialpose."""
        if not self._detached_note:
            self._detached_note = note
        self._state = dataclasses.replace(
            self._state, rolling_rate=0.0, steering_rate=0.0, slip_velocity=np.zeros(3),
            mode=DETACHED)
        self._node.get_logger().error(
            f'contact: detached ({self._detached_note}): the robot has fallen; it stays '
            'there until initialpose resets it', throttle_duration_sec=LOG_THROTTLE)

    def _on_torques(self, msg: Float64MultiArray) -> None:
        try:
            wheel, steer = torques_from_message(msg)
        except ValueError as error:
            # One call site per reason: rclpy throttles each on its own.
            self._node.get_logger().error(f'torques ignored: {error}; keeping the held ones',
                                          throttle_duration_sec=LOG_THROTTLE)
            return
        self.before_input()
        self._inputs = dataclasses.replace(self._inputs, wheel_torque=wheel, steer_torque=steer)
        self._received[0] += 1

    def _on_current(self, msg: Float64) -> None:
        try:
            current = current_from_message(msg)
        except ValueError as error:
            self._node.get_logger().error(f'magnet/current ignored: {error}; keeping the held '
                                          'current', throttle_duration_sec=LOG_THROTTLE)
            return
        self.before_input()
        self._inputs = dataclasses.replace(self._inputs,
                                           magnet_force=self.robot.magnet.force(current))
        self._received[1] += 1

    def _on_disturbance(self, msg: WrenchStamped) -> None:
        frame = msg.header.frame_id
        odom = self._node.get_parameter('odom_frame_id').value
        if frame not in ('', odom):
            self._node.get_logger().error(f'disturbance ignored: frame {frame!r}, forces are in '
                                          f'{odom!r}', throttle_duration_sec=LOG_THROTTLE)
            return
        try:
            force = force_from_wrench(msg)
        except ValueError as error:
            self._node.get_logger().error(f'disturbance ignored: {error}; keeping the held one',
                                          throttle_duration_sec=LOG_THROTTLE)
            return
        self.before_input()
        self._inputs = dataclasses.replace(self._inputs, disturbance=force)
