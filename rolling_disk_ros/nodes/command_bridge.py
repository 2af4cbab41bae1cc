"""
The command bridge node: from timed (u1, u2) commands to motor torques and a magnet setpoint.

Subscribes ``cmd_accel`` (geometry_msgs/AccelStamped: u1 = accel.angular.y, u2 =
accel.angular.z, each from its header.stamp), ``odom`` (nav_msgs/Odometry: the state) and
``e_stop`` (std_msgs/Bool, reliable + transient local). Publishes at ``publish_rate`` while
configured: ``<controller_name>/commands`` (std_msgs/Float64MultiArray, [wheel torque,
steering torque] in N m, in ``joints`` order, for ros2_control's JointGroupEffortController),
``magnet/current`` (std_msgs/Float64, A), ``magnet/force`` (geometry_msgs/WrenchStamped in
base_link, force.z = -F: the pull towards the surface; stamped with the odometry it was
computed from) and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, on every change of
status and every ``diagnostic_period``). The physics is
:mod:`rolling_disk_ros.core.robot.actuation`; docs/command_bridge.md has the full contract and the
fail-safe behaviour.

A managed (lifecycle) node: every parameter is declared and checked at construction (a bad
one stops the node at start-up); ``on_configure`` creates the topics and the output timer,
``on_cleanup`` destroys them (unconfigured: nothing is published). Inactive, it brakes the
robot to rest and holds it there (the holding torque against gravity, the holding magnet
setpoint for the current orientation) and refuses commands; active, it drives.
:func:`~rolling_disk_ros.core.robot.actuation.brake_and_hold` (through
:class:`~rolling_disk_ros.core.control.wheel_integral.WheelIntegral`, with integral action on the
wheel when ``wheel_integral_gain`` > 0, as the law while driving) is also the output while idle and
after the watchdog; an e-stop, lost odometry and a shutdown give zero torque. With
``autostart`` (the default) it configures and activates itself at start-up. Transitions come
through the standard ``~/change_state`` service.
"""

import math
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.control.bridge_status import bridge_status, OK, WARN
from rolling_disk_ros.core.control.schedule import NS_PER_S
from rolling_disk_ros.core.control.wheel_integral import WheelIntegral
from rolling_disk_ros.core.model.command_timeline import CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import project_pose
from rolling_disk_ros.core.robot.actuation import actuate_ahead, Actuation, hold, \
    hold_without_state
from rolling_disk_ros.core.robot.parameter_specs import robot_parameters
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import checked_command, ns_to_time, \
    state_from_odometry, valid_stamp_ns
from rolling_disk_ros.ros.lifecycle import refuse_unavailable_transitions
from rolling_disk_ros.ros.log_throttle import LogThrottle
from rolling_disk_ros.ros.parameters import BASE_FRAME_ID, COMMAND_HORIZON, \
    declare_parameter, declare_parameters, declare_surface, DISK_RADIUS, MAX_ACCELERATION, \
    NodeParameter, ODOM_FRAME_ID
from rolling_disk_ros.ros.robot import CONTROLLER_NAME, effort_interface, EFFORT_JOINTS, \
    ROBOT_PARAMETERS
from rolling_disk_ros.ros.runner import run_node
from std_msgs.msg import Bool, Float64, Float64MultiArray

SUCCESS = TransitionCallbackReturn.SUCCESS

#: Configure and activate at start-up (false: wait for ``change_state``, unconfigured).
AUTOSTART = NodeParameter('autostart', True,
                          'configure and activate at start-up (false: start unconfigured and '
                          'wait for the lifecycle change_state service)', read_only=True)

PARAMETERS = (
    DISK_RADIUS,
    *ROBOT_PARAMETERS,
    NodeParameter('cmd_timeout', 0.5,
                  'brake to rest and hold when no command is pending and none arrived for this '
                  'long; commands older than this on arrival are dropped', 's', 1e-3, 3600.0,
                  read_only=True),
    NodeParameter('brake_deceleration', 20.0,
                  'largest |u1| and |u2| when braking to rest with nothing commanded (idle, '
                  'watchdog, inactive)', 'rad/s^2', 1e-3, 1e6, read_only=True),
    NodeParameter('wheel_integral_gain', 0.0,
                  'integral action on the wheel: share of the torque left unbalanced (told by '
                  'the rolling rate measured against the one the law expects) cancelled per '
                  'output period, so that a robot heavier than believed is held and driven as '
                  "commanded (0.0: the law's torques alone)", '', 0.0, 1.0, read_only=True),
    NodeParameter('state_timeout', 0.5,
                  'odometry older than this is lost: zero torque, worst-case magnet force', 's',
                  1e-3, 3600.0, read_only=True),
    NodeParameter('magnet_lookahead', 0.05,
                  'the magnet already covers every command due within this time (coil rise '
                  'time)', 's', 0.0, 10.0, read_only=True),
    NodeParameter('command_lead', 0.0,
                  'torques published at time t are computed for the state predicted at '
                  't + command_lead from the latest odometry under the command in force '
                  '(half the output period, 0.5 / publish_rate, makes the held torques right '
                  'to second order; 0.0: the odometry as it is)', 's', 0.0, 1.0,
                  read_only=True),
    NodeParameter('surface_tolerance', 0.05,
                  'odometry farther than this from the surface is refused', 'm', 0.0, 1e3,
                  read_only=True),
    EFFORT_JOINTS,
    CONTROLLER_NAME,
    NodeParameter('publish_rate', 100.0, 'rate of torques and magnet setpoint', 'Hz', 1.0,
                  1e4, read_only=True),
    NodeParameter('diagnostic_period', 1.0,
                  '/diagnostics period (also published on every change of status)', 's', 0.01,
                  3600.0, read_only=True),
    ODOM_FRAME_ID,
    BASE_FRAME_ID,
)
#: Bounds on the commands; they may change while the node runs (``ros2 param set``).
LIMIT_PARAMETERS = (MAX_ACCELERATION, COMMAND_HORIZON)


class CommandBridgeNode(LifecycleNode):
    """Turns (u1, u2) into torques and a magnet setpoint, saturating, reporting, failing safe."""

    def __init__(self) -> None:
        super().__init__('command_bridge')
        autostart = declare_parameter(self, AUTOSTART)
        self._surface = declare_surface(self)
        p = declare_parameters(self, PARAMETERS)
        self._apply_limits(declare_parameters(self, LIMIT_PARAMETERS,
                                              on_change=self._apply_limits))
        self._robot = robot_parameters(p, float(p['disk_radius']))
        self._torque_topic, self._joints = effort_interface(p)
        self._cmd_timeout_ns = round(float(p['cmd_timeout']) * NS_PER_S)
        self._state_timeout_ns = round(float(p['state_timeout']) * NS_PER_S)
        self._lookahead_ns = round(float(p['magnet_lookahead']) * NS_PER_S)
        self._lead_ns = round(float(p['command_lead']) * NS_PER_S)
        self._brake_deceleration = float(p['brake_deceleration'])
        self._wheel = WheelIntegral(float(p['wheel_integral_gain']))
        self._surface_tolerance = float(p['surface_tolerance'])
        self._diagnostic_period_ns = round(float(p['diagnostic_period']) * NS_PER_S)
        self._odom_frame = str(p['odom_frame_id'])
        self._base_frame = str(p['base_frame_id'])
        self._period = 1.0 / float(p['publish_rate'])
        self._active = False
        self._stopping = False                       # shutting down: zero torque
        self._throttle = LogThrottle()
        # While configured: the publishers, the subscriptions and the output timer.
        self._outputs: List[Publisher] = []
        self._inputs: List[Subscription] = []
        self._timer: Optional[Timer] = None
        refuse_unavailable_transitions(self)
        if autostart and (self.trigger_configure() != SUCCESS
                          or self.trigger_activate() != SUCCESS):
            raise RuntimeError('command_bridge: the autostart transitions failed')

    # -- lifecycle -------------------------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Create the topics and the output timer; start with no command and no state."""
        self._queue = CommandTimeline()
        self._deadline_ns: Optional[int] = None      # commands are fresh until then
        self._state: Optional[DiskState] = None
        self._state_stamp_ns = 0
        self._state_arrival_ns = 0
        self._wheel.reset()
        self._e_stop = False
        self._rejected = 0
        self._last_status: Optional[Tuple[int, Tuple[str, ...]]] = None
        self._last_diagnostic_ns: Optional[int] = None
        self._warned_zero_stamp = False
        self._timer_fired = False

        self._torque_pub = self.create_publisher(Float64MultiArray, self._torque_topic,
                                                 qos.STREAM)
        self._current_pub = self.create_publisher(Float64, 'magnet/current', qos.STREAM)
        self._force_pub = self.create_publisher(WrenchStamped, 'magnet/force', qos.STREAM)
        self._diagnostic_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                     qos.STREAM)
        self._outputs = [self._torque_pub, self._current_pub, self._force_pub,
                         self._diagnostic_pub]
        # One message of each output, filled in and published at every output (publish
        # serialises at once, so reusing them is safe).
        self._torque_msg = Float64MultiArray(data=[0.0, 0.0])
        self._current_msg = Float64()
        self._wrench_msg = WrenchStamped()
        self._wrench_msg.header.frame_id = self._base_frame
        self._inputs = [
            self.create_subscription(AccelStamped, 'cmd_accel', self._on_command, qos.COMMANDS),
            self.create_subscription(Odometry, 'odom', self._on_odometry, qos.STREAM),
            self.create_subscription(Bool, 'e_stop', self._on_e_stop, qos.LATCHED)]
        self._timer = self.create_timer(self._period, self._on_timer)
        robot = self._robot
        self.get_logger().info(
            f'configured: {self._surface.describe()}; m {robot.mass:g} kg, r '
            f'{robot.disk_radius:g} m, mu {robot.friction_coefficient:g}, gravity '
            f'{robot.gravity.tolist()} m/s^2, limits {robot.max_wheel_torque:g} / '
            f'{robot.max_steer_torque:g} N m, magnet {robot.max_magnet_force:g} N; torques on '
            f'{self._torque_pub.topic_name} as {list(self._joints)}')
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drive: commands are taken from now on."""
        self._active = True
        self.get_logger().info('active: torques follow cmd_accel')
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Brake to rest and hold, magnet holding, queued commands dropped, new ones refused."""
        self._active = False
        self._queue.clear()
        self._deadline_ns = None
        self.get_logger().warning('inactive: braking to rest and holding, magnet holding, '
                                  'commands refused until activated')
        self._on_tick()
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy the topics and the timer: an unconfigured bridge publishes nothing."""
        self._destroy_entities()
        self.get_logger().info('unconfigured: nothing published')
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Leave zero torque and the holding magnet as the last outputs, then stop."""
        if self._timer is not None:
            self._active = False
            self._stopping = True
            self._queue.clear()
            self._deadline_ns = None
            self._on_tick()
        self._destroy_entities()
        self.get_logger().info('finalized: nothing published')
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured after a failed transition (nothing published)."""
        self._active = False
        self._destroy_entities()
        return SUCCESS

    def _destroy_entities(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        for subscription in self._inputs:
            self.destroy_subscription(subscription)
        for publisher in self._outputs:
            self.destroy_publisher(publisher)
        self._outputs, self._inputs, self._timer = [], [], None

    def _apply_limits(self, p: Dict[str, object]) -> None:
        """Take ``max_acceleration`` and ``command_horizon`` (at start-up and when set)."""
        self._limits = MotionLimits(max_acceleration=float(p['max_acceleration']))
        self._horizon_ns = round(float(p['command_horizon']) * NS_PER_S)

    # -- inputs ----------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _reject(self, reason: str) -> None:
        self._rejected += 1
        if self._throttle.due('cmd_accel'):
            self.get_logger().error(f'cmd_accel dropped: {reason}')

    def _on_command(self, msg: AccelStamped) -> None:
        if msg.header.frame_id not in ('', self._base_frame):
            self._reject(f'frame {msg.header.frame_id!r}, commands are in {self._base_frame!r}')
            return
        now_ns = self._now_ns()
        try:
            stamp_ns, u1, u2 = checked_command(msg, now_ns, self._limits, self._horizon_ns)
        except ValueError as error:
            self._reject(str(error))
            return
        if not self._active:
            self._reject('the bridge is inactive (lifecycle): activate it with change_state')
            return
        if self._e_stop:
            self._reject('e-stop engaged (publish false on e_stop to release)')
            return
        if stamp_ns == 0:
            stamp_ns = now_ns
            if not self._warned_zero_stamp:
                self.get_logger().warning('cmd_accel with a zero stamp: applied on arrival '
                                          '(shown once)')
                self._warned_zero_stamp = True
        if stamp_ns < now_ns - self._cmd_timeout_ns:
            self._reject(f'stamped {(now_ns - stamp_ns) / NS_PER_S:.3f} s in the past, more '
                         'than cmd_timeout (a sim time / wall time mix-up?)')
            return
        self._queue.push(stamp_ns, u1, u2, now_ns)
        fresh_until = max(stamp_ns, now_ns) + self._cmd_timeout_ns
        self._deadline_ns = fresh_until if self._deadline_ns is None \
            else max(self._deadline_ns, fresh_until)

    def _on_odometry(self, msg: Odometry) -> None:
        if msg.header.frame_id not in ('', self._odom_frame):
            if self._throttle.due('odom frame'):
                self.get_logger().error(f'odom in frame {msg.header.frame_id!r} ignored: poses '
                                        f'are in {self._odom_frame!r}')
            return
        try:
            stamp_ns = valid_stamp_ns(msg.header.stamp)
            state = state_from_odometry(msg, self._robot.disk_radius)
            x, gamma = project_pose(self._surface, state.position, state.heading, 'odometry',
                                    self._surface_tolerance)
        except (ValueError, PlanningError) as error:
            if self._throttle.due('odom'):
                self.get_logger().error(f'odom ignored: {error}')
            return
        self._state = DiskState(x, gamma, state.rolling_rate, state.steering_rate)
        self._state_stamp_ns = stamp_ns
        self._state_arrival_ns = self._now_ns()
        if not self._timer_fired:
            # Under sim time the timer waits for the clock to move, and a simulator in lockstep
            # holds it at t = 0 until it has outputs computed for its start state.
            self._on_tick()

    def _on_e_stop(self, msg: Bool) -> None:
        engaged = bool(msg.data)
        if engaged and not self._e_stop:
            self.get_logger().error('e-stop engaged: zero torque, magnet holding, commands '
                                    'dropped until released')
            self._queue.clear()
            self._deadline_ns = None
        elif self._e_stop and not engaged:
            self.get_logger().warning('e-stop released: torques resume with the next command')
        self._e_stop = engaged
        self._on_tick()

    # -- outputs ---------------------------------------------------------------------------

    def _on_timer(self) -> None:
        self._timer_fired = True
        self._on_tick()

    def _on_tick(self) -> None:
        try:
            self._tick()
        except Exception as error:  # noqa: B902 - a dead bridge would leave the last torque on
            if self._throttle.due('output'):
                self.get_logger().error(f'output failed ({error!r}): zero torque, full magnet')
            self._publish(None, self._now_ns())

    def _tick(self) -> None:
        now_ns = self._now_ns()
        state_age_ns = now_ns - self._state_arrival_ns
        have_state = self._state is not None and state_age_ns <= self._state_timeout_ns
        running = self._active and not self._e_stop and self._deadline_ns is not None \
            and now_ns <= self._deadline_ns
        if running and not have_state and self._state is not None:
            # The state was lost mid-maneuver (the estimator died): what is queued was planned
            # for a motion that is now unknown, so it must not resume when the state returns.
            self.get_logger().error(
                f'no odometry for more than {self._state_timeout_ns / NS_PER_S:g} s while '
                'commands were in force: queued commands dropped, zero torque, magnet at the '
                'worst-case holding force')
            self._queue.clear()
            self._deadline_ns = now_ns - 1
            running = False
        command = self._queue.in_force(now_ns) if running else (0.0, 0.0)
        if not have_state:
            self._wheel.reset()
            out = hold_without_state(self._robot)
            stamp_ns = now_ns
        elif running and not self._wheel.holds(command, self._state, self._period,
                                               self._brake_deceleration):
            start = min(max(self._state_stamp_ns, now_ns - self._state_timeout_ns), now_ns)
            upcoming = self._queue.between(start, now_ns + self._lookahead_ns)
            out = self._wheel.drive(
                self._robot, actuate_ahead(self._robot, self._surface, self._state, command,
                                           upcoming, self._lead(now_ns),
                                           self._lead_ns / NS_PER_S,
                                           self._wheel.traction(self._robot)),
                self._state, command, self._period, self._state_stamp_ns)
            stamp_ns = self._state_stamp_ns
        elif self._e_stop or self._stopping:
            self._wheel.reset()
            out = hold(self._robot, self._surface, self._state)
            stamp_ns = self._state_stamp_ns
        else:
            # Brake to rest and hold (with wheel_integral_gain, also a zero command at rest).
            out = self._wheel.hold(self._robot, self._surface, self._state, self._period,
                                   self._brake_deceleration, self._state_stamp_ns)
            stamp_ns = self._state_stamp_ns
        if running:
            self._queue.forget(now_ns - self._state_timeout_ns)
        if not all(math.isfinite(v) for v in (out.wheel_torque, out.steer_torque,
                                              out.magnet_force, out.magnet_current)) \
                and self._throttle.due('non-finite'):
            # Cannot happen with validated inputs; never let a NaN reach a motor.
            self.get_logger().error(f'non-finite output {out} replaced by zero torque and the '
                                    'full magnet force')
        self._publish(out, stamp_ns)
        self._report(out, now_ns, running, have_state, command)

    def _lead(self, now_ns: int) -> float:
        """How far past the odometry's stamp the torques are computed for [s] (command_lead)."""
        if self._lead_ns == 0:
            return 0.0
        return max(now_ns - self._state_stamp_ns + self._lead_ns, 0) / NS_PER_S

    def _publish(self, out: Optional[Actuation], stamp_ns: int) -> None:
        """Publish torques and magnet setpoint; None (or anything non-finite): the safe ones."""
        values = (math.nan,) if out is None else \
            (out.wheel_torque, out.steer_torque, out.magnet_force, out.magnet_current)
        if not all(math.isfinite(v) for v in values):
            force = self._robot.max_magnet_force
            values = (0.0, 0.0, force, self._robot.magnet.current(force))
        wheel, steer, force, current = values
        torques = self._torque_msg.data
        torques[0], torques[1] = wheel, steer
        self._torque_pub.publish(self._torque_msg)
        self._current_msg.data = float(current)
        self._current_pub.publish(self._current_msg)
        wrench = self._wrench_msg
        stamp = wrench.header.stamp
        stamp.sec, stamp.nanosec = divmod(max(int(stamp_ns), 0), NS_PER_S)
        wrench.wrench.force.z = -float(force)
        self._force_pub.publish(wrench)

    def _report(self, out: Actuation, now_ns: int, running: bool, have_state: bool,
                command: Sequence[float]) -> None:
        level, conditions, message = bridge_status(
            self._robot, out, e_stop=self._e_stop, active=self._active, running=running,
            have_state=have_state, state_seen=self._state is not None,
            commanded=self._deadline_ns is not None,
            state_timeout=self._state_timeout_ns / NS_PER_S,
            cmd_timeout=self._cmd_timeout_ns / NS_PER_S)
        changed = (level, conditions) != self._last_status
        due = self._last_diagnostic_ns is None or \
            now_ns - self._last_diagnostic_ns >= self._diagnostic_period_ns or \
            now_ns < self._last_diagnostic_ns
        if changed and self._last_status is not None:
            # rclpy wants one severity per call site.
            if level == OK:
                self.get_logger().info(message)
            elif level == WARN:
                self.get_logger().warning(message)
            else:
                self.get_logger().error(message)
        if not (changed or due):
            return
        self._last_status = (level, conditions)
        self._last_diagnostic_ns = now_ns
        since = 'never' if self._deadline_ns is None \
            else f'{(now_ns - (self._deadline_ns - self._cmd_timeout_ns)) / NS_PER_S:.6g}'
        state_age = 'never' if self._state is None \
            else f'{(now_ns - self._state_arrival_ns) / NS_PER_S:.6g}'
        values = {
            'wheel_torque': out.wheel_torque, 'steer_torque': out.steer_torque,
            'wheel_torque_demand': out.wheel_torque_demand,
            'steer_torque_demand': out.steer_torque_demand,
            'magnet_force': out.magnet_force, 'magnet_current': out.magnet_current,
            'required_magnet_force': out.required_magnet_force,
            'magnet_need': out.magnet_need,
            'holding_force': out.holding_force, 'contact_force': out.contact_force,
            'margin': out.margin, 'acceleration_scale': out.acceleration_scale,
            'u1': command[0], 'u2': command[1],
        }
        status = DiagnosticStatus(level=bytes([level]), name=f'{self.get_name()}: actuation',
                                  message=message, hardware_id=self._torque_pub.topic_name)
        status.values = [KeyValue(key=k, value=f'{v:.9g}') for k, v in values.items()]
        status.values += [KeyValue(key='time_since_command', value=since),
                          KeyValue(key='time_since_state', value=state_age),
                          KeyValue(key='e_stop', value=str(self._e_stop).lower()),
                          KeyValue(key='lifecycle',
                                   value='active' if self._active else 'inactive'),
                          KeyValue(key='rejected_commands', value=str(self._rejected))]
        array = DiagnosticArray(status=[status])
        array.header.stamp = ns_to_time(max(now_ns, 0))
        self._diagnostic_pub.publish(array)


def main(args: Optional[List[str]] = None) -> int:
    """Run the command bridge node (``ros2 run rolling_disk_ros command_bridge``)."""
    return run_node(CommandBridgeNode, 'command_bridge', args)


if __name__ == '__main__':
    sys.exit(main())
