"""
The simulator node: the rolling disk on its surface, driven by timed acceleration commands.

Subscribes ``cmd_accel`` (geometry_msgs/AccelStamped: u1 = accel.angular.y, u2 =
accel.angular.z, each from its header.stamp) and ``initialpose``
(geometry_msgs/PoseWithCovarianceStamped: reset onto the surface at rest). Publishes ``odom``
(nav_msgs/Odometry, true body twist in base_link), ``pose`` (geometry_msgs/PoseStamped),
``joint_states`` (sensor_msgs/JointState), ``surface_description`` (std_msgs/String, latched
JSON of the surface), ``/tf`` (tf2_msgs/TFMessage: odom -> base_link, with ``publish_tf``
where tf2_msgs is installed), ``markers`` (visualization_msgs/MarkerArray: the surface mesh,
latched, the disk and its heading) and, with ``publish_clock``, ``/clock``; sim time then
waits for the planner's feedback commands announced on ``cmd_accel_until``
(rosgraph_msgs/Clock, :mod:`rolling_disk_ros.core.control.command_pacing`).
The physics is :class:`~rolling_disk_ros.core.control.schedule.CommandSchedule`; with ``model:
dynamic`` it is :class:`~rolling_disk_ros.ros.plant.DynamicPlant` instead (torques and magnet
current in, stick, slip and lift-off, a ``contact`` status on ``/diagnostics``).
docs/simulator.md has the full contract.
"""

import sys
import time
from typing import Dict, List, Optional

from geometry_msgs.msg import AccelStamped, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rolling_disk_ros.bags.surface_json import surface_to_json, SURFACE_TOPIC
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError, \
    StateDomainError
from rolling_disk_ros.core.base.limits import check_position, MotionLimits
from rolling_disk_ros.core.control.command_pacing import CommandPacing
from rolling_disk_ros.core.control.schedule import CommandSchedule, NS_PER_S
from rolling_disk_ros.core.model.braking import braking_commands
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import project_pose
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import checked_command, diagonal_covariance, \
    pose_to_core, set_time, StateMessages, valid_stamp_ns
from rolling_disk_ros.ros.log_throttle import LogThrottle
from rolling_disk_ros.ros.markers import MARKER_PARAMETERS, SimulatorMarkers
from rolling_disk_ros.ros.parameters import BASE_FRAME_ID, COMMAND_HORIZON, \
    declare_parameters, declare_surface, DISK_RADIUS, MAX_ACCELERATION, NodeParameter, \
    ODOM_FRAME_ID, POSE_COVARIANCE, TWIST_COVARIANCE
from rolling_disk_ros.ros.plant import DYNAMIC, DynamicPlant, KINEMATIC, MODEL
from rolling_disk_ros.ros.runner import run_node
from rolling_disk_ros.ros.tracking_conversions import noisy_odometry, ODOMETRY_NOISE, \
    odometry_noise
from rolling_disk_ros.ros.transforms import OdometryBroadcaster, PUBLISH_TF
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

#: Rates below this [rad/s] with a zero input count as at rest (no timeout braking needed).
REST_RATE = 1e-9
#: In flat-out mode (real_time_factor 0) one timer tick integrates for at most this [s] of
#: wall time before returning to the executor (to take in commands).
FLAT_OUT_BUDGET = 0.005
#: With publish_clock, the paced simulator wakes up this often [s, wall clock]; each wake-up
#: advances sim time by whole physics steps to where the real-time factor puts it.
SIM_TICK = 0.002
#: While a lockstep waits for the bridge, /clock is repeated this often [s, wall clock], so that
#: a node that joined late (and missed it) gets the time and can answer.
CLOCK_REPEAT = 0.05
#: Paced mode gives up catching up (and re-anchors its wall clock) when behind by this [s] of
#: wall time; the real-time factor achieved is then below the one asked for.
MAX_LAG = 0.1

PARAMETERS = (
    DISK_RADIUS,
    MODEL,
    NodeParameter('initial_position', (0.0, 0.0, 0.0),
                  'start contact point, in odom (initialpose resets it while running)', 'm',
                  read_only=True),
    NodeParameter('initial_heading', (1.0, 0.0, 0.0),
                  'start heading (projected onto the tangent plane)', nonzero=True,
                  read_only=True),
    NodeParameter('surface_tolerance', 0.01,
                  'largest distance of initial_position or an initialpose from the surface '
                  'that is projected onto it', 'm', 0.0, 1e3, read_only=True),
    NodeParameter('update_rate', 1000.0,
                  'physics rate: how often the state and /clock advance in sim time (the '
                  'integration is exact between command switches whatever this is; in real '
                  'time the node wakes only at publish times and inputs)', 'Hz', 1.0, 1e4,
                  read_only=True),
    NodeParameter('publish_rate', 100.0, 'rate of odom, pose and joint_states', 'Hz',
                  0.1, 1e4, read_only=True),
    NodeParameter('cmd_timeout', 0.5,
                  'with no command pending and none received for this long, brake to rest '
                  '(0 disables)', 's', 0.0, 3600.0),
    NodeParameter('brake_deceleration', 20.0,
                  'largest |u1| and |u2| when braking after cmd_timeout', 'rad/s^2', 1e-3, 1e6),
    MAX_ACCELERATION,
    COMMAND_HORIZON,
    NodeParameter('publish_clock', False,
                  'own the time: advance sim time in physics steps and publish /clock (then '
                  'run the other nodes with use_sim_time:=true)', read_only=True),
    NodeParameter('real_time_factor', 1.0,
                  'sim seconds per wall second with publish_clock (0: as fast as possible)', '',
                  0.0, 1e3, read_only=True),
    NodeParameter('command_lockstep_timeout', 1.0,
                  "with publish_clock: sim time does not pass the planner's latest command while "
                  'more are announced on cmd_accel_until, waiting at most this wall time for '
                  'the next (0: no lockstep with the planner)', 's', 0.0, 3600.0,
                  read_only=True),
    ODOM_FRAME_ID,
    BASE_FRAME_ID,
    NodeParameter('joint_names', ('roll_joint', 'steer_joint'),
                  'names of the rolling and steering joints in joint_states', read_only=True),
    PUBLISH_TF,
    POSE_COVARIANCE,
    TWIST_COVARIANCE,
) + MARKER_PARAMETERS + ODOMETRY_NOISE


class SimulatorNode(Node):
    """Integrates the disk exactly under timed commands and publishes its state."""

    def __init__(self) -> None:
        super().__init__('simulator')
        self._surface = declare_surface(self)
        p = declare_parameters(self, PARAMETERS, on_change=self._apply_parameters)
        self._apply_parameters(p)
        self._radius = float(p['disk_radius'])
        self._odom_frame = str(p['odom_frame_id'])
        self._base_frame = str(p['base_frame_id'])
        self._joint_names = tuple(p['joint_names'])
        if len(self._joint_names) != 2:
            raise InvalidParameterError('joint_names', list(self._joint_names),
                                        'two names: [rolling joint, steering joint]')
        self._surface_tolerance = float(p['surface_tolerance'])
        self._publish_clock = bool(p['publish_clock'])
        self._real_time_factor = float(p['real_time_factor'])
        if self._publish_clock and self.get_parameter('use_sim_time').value:
            raise InvalidParameterError('use_sim_time', True,
                                        'false while publish_clock is true: the simulator '
                                        'owns /clock and must not follow it')
        try:
            x0, gamma0 = project_pose(self._surface, p['initial_position'],
                                      p['initial_heading'], 'initial', self._surface_tolerance)
        except PlanningError as error:
            raise InvalidParameterError('initial_position/initial_heading',
                                        [list(p['initial_position']),
                                         list(p['initial_heading'])], str(error)) from None
        self._step_ns = max(1, round(NS_PER_S / float(p['update_rate'])))
        self._publish_period_ns = max(1, round(NS_PER_S / float(p['publish_rate'])))
        start_ns = 0 if self._publish_clock else self.get_clock().now().nanoseconds
        if p['model'] not in (KINEMATIC, DYNAMIC):
            raise InvalidParameterError('model', p['model'], f'{KINEMATIC} | {DYNAMIC}')
        # The dynamic plant stands in for the schedule (see rolling_disk_ros/ros/plant.py).
        self._plant = DynamicPlant(self, self._surface, self._radius, DiskState(x0, gamma0),
                                   start_ns, self._step_ns) if p['model'] == DYNAMIC else None
        self._schedule = self._plant or CommandSchedule(
            self._surface, self._radius, DiskState(x0, gamma0), start_ns)
        self._next_publish_ns = start_ns
        # Timeout bookkeeping: the latest of each received command's arrival and stamp.
        self._last_command_ns: Optional[int] = None
        self._timeout_handled = True
        self._refused = 0
        self._throttle = LogThrottle()

        self._odom_pub = self.create_publisher(Odometry, 'odom', qos.STREAM,
                                               event_callbacks=qos.QUIET_PUBLISHER)
        # With odometry noise, odom is measured and ground_truth the state itself.
        self._noise = odometry_noise(p)
        self._truth_pub = self.create_publisher(
            Odometry, 'ground_truth', qos.STREAM, event_callbacks=qos.QUIET_PUBLISHER) \
            if self._noise is not None else None
        self._pose_pub = self.create_publisher(PoseStamped, 'pose', qos.STREAM,
                                               event_callbacks=qos.QUIET_PUBLISHER)
        self._joint_pub = self.create_publisher(JointState, 'joint_states', qos.STREAM,
                                                event_callbacks=qos.QUIET_PUBLISHER)
        self._clock_pub = self.create_publisher(
            Clock, '/clock', qos.CLOCK, event_callbacks=qos.QUIET_PUBLISHER) \
            if self._publish_clock else None
        self._clock_message = Clock()
        self._covariances = (diagonal_covariance(p['pose_covariance_diagonal']),
                             diagonal_covariance(p['twist_covariance_diagonal']))
        self._messages = StateMessages(self._surface, self._radius, self._odom_frame,
                                       self._base_frame, self._joint_names, *self._covariances)
        self._markers = SimulatorMarkers(self, self._surface, self._radius, x0, start_ns,
                                         self._odom_frame, p)
        self._tf = OdometryBroadcaster(self, bool(p['publish_tf']))
        # The surface, latched, so that a bag of the run says what it was recorded on.
        self.create_publisher(String, SURFACE_TOPIC, qos.LATCHED,
                              event_callbacks=qos.QUIET_PUBLISHER).publish(
            String(data=surface_to_json(self._surface)))
        # Lockstep with the planner's feedback (sim time only): see core/control/command_pacing.py.
        self._pacing_timeout = float(p['command_lockstep_timeout'])
        self._pacing = CommandPacing(self._pacing_timeout) \
            if self._publish_clock and self._pacing_timeout > 0.0 else None
        if self._plant is None:
            self.create_subscription(AccelStamped, 'cmd_accel', self._on_command, qos.COMMANDS)
        elif self._pacing is not None:  # the bridge carries them out; their stamps pace time
            self.create_subscription(AccelStamped, 'cmd_accel', self._on_paced_command,
                                     qos.COMMANDS)
        if self._pacing is not None:
            self.create_subscription(Clock, 'cmd_accel_until', self._on_command_until,
                                     qos.STREAM)
        self.create_subscription(PoseWithCovarianceStamped, 'initialpose', self._on_initial_pose,
                                 qos.STREAM)
        if self._publish_clock:
            self._wall_origin = time.monotonic()
            self._sim_origin_ns = start_ns
            if self._plant is not None:
                # The state at the start, before the clock: a lockstep waits at t = 0 for
                # inputs the bridge computes from it.
                self._advance(start_ns)
            self._publish_time(start_ns)
            period = 1e-4 if self._real_time_factor == 0.0 else SIM_TICK
            self.create_timer(period, self._on_sim_tick)
            timing = 'as fast as possible' if self._real_time_factor == 0.0 \
                else f'{self._real_time_factor:g} x real time'
            timing = f'sim time on /clock, {timing}'
        else:
            # Between command switches the integration is exact whatever the step, and the
            # schedule applies commands (and the timeout brakes) at their own times: in real
            # time the node only needs to wake up when a state is due.
            self.create_timer(self._publish_period_ns / NS_PER_S, self._on_real_tick)
            if self._plant is not None:
                self._plant.before_input = self._catch_up
            timing = 'real time'
        self.get_logger().info(
            f'{self._surface.describe()}, disk radius {self._radius:g} m, start '
            f'{x0.round(6).tolist()} heading {gamma0.round(6).tolist()}, {timing}')

    def _apply_parameters(self, p: Dict[str, object]) -> None:
        """Take the parameters that may change while the node runs (``ros2 param set``)."""
        self._cmd_timeout_ns = round(float(p['cmd_timeout']) * NS_PER_S)
        self._brake_deceleration = float(p['brake_deceleration'])
        self._limits = MotionLimits(max_acceleration=float(p['max_acceleration']))
        self._horizon_ns = round(float(p['command_horizon']) * NS_PER_S)

    # -- time ------------------------------------------------------------------------------

    def _on_real_tick(self) -> None:
        # The states due by now; the state itself then waits for the next one (or an input).
        self._publish_due(self.get_clock().now().nanoseconds)

    def _catch_up(self) -> None:
        """In real time, advance to now (before taking in an input)."""
        if not self._publish_clock:
            self._advance(self.get_clock().now().nanoseconds)

    def _on_sim_tick(self) -> None:
        now = time.monotonic()
        sim_ns = self._schedule.time_ns
        if self._real_time_factor == 0.0:
            # Whole physics steps up to the next publish time per round: the state is exact
            # whatever the stride, and each round publishes (odom and /clock) once.
            stride = max(1, self._publish_period_ns // self._step_ns) * self._step_ns
            deadline = now + FLAT_OUT_BUDGET
            while time.monotonic() < deadline:
                limit = self._lockstep_limit(sim_ns)
                if limit is not None and limit <= sim_ns:
                    self._repeat_time(sim_ns, now)
                    return
                sim_ns = sim_ns + stride if limit is None else min(sim_ns + stride, limit)
                self._advance(sim_ns)
                self._publish_time(sim_ns)
            return
        target = self._sim_origin_ns + round(
            (now - self._wall_origin) * self._real_time_factor * NS_PER_S)
        limit = self._lockstep_limit(sim_ns)
        if limit is not None:
            target = min(target, limit)
            if limit <= sim_ns:
                self._repeat_time(sim_ns, now)
        steps = (target - sim_ns) // self._step_ns
        if steps <= 0:
            return
        if steps * self._step_ns > MAX_LAG * self._real_time_factor * NS_PER_S:
            # Too far behind: do one step and re-anchor instead of racing to catch up.
            steps = 1
            self._wall_origin = now
            self._sim_origin_ns = sim_ns + self._step_ns
        sim_ns += steps * self._step_ns
        self._advance(sim_ns)
        self._publish_time(sim_ns)

    def _lockstep_limit(self, sim_ns: int) -> Optional[int]:
        """How far sim time may go (None: any): the bridge's inputs, the planner's commands."""
        limits = [] if self._plant is None else [self._plant.lockstep_limit(sim_ns)]
        if self._pacing is not None:
            limits.append(self._pacing.limit(time.monotonic()))
            if self._pacing.take_timeout():
                self.get_logger().warning(
                    f'lockstep: no command within {self._pacing_timeout:g} s of wall time '
                    f'at t = {sim_ns / NS_PER_S:.3f} s though more were announced on '
                    'cmd_accel_until; going on without them')
        limits = [limit for limit in limits if limit is not None]
        return min(limits) if limits else None

    def _publish_time(self, stamp_ns: int) -> None:
        set_time(self._clock_message.clock, stamp_ns)
        self._clock_pub.publish(self._clock_message)
        self._clock_wall = time.monotonic()

    def _repeat_time(self, stamp_ns: int, now: float) -> None:
        """Repeat /clock (and the state) while a lockstep waits, for late joiners."""
        if now - self._clock_wall >= CLOCK_REPEAT:
            self._publish_state()
            self._publish_time(stamp_ns)

    def _advance(self, now_ns: int) -> None:
        """Integrate to ``now_ns``, publishing the state at every publish time on the way."""
        self._publish_due(now_ns)
        self._integrate_safely_to(now_ns)

    def _publish_due(self, now_ns: int) -> None:
        """Integrate to each publish time up to ``now_ns`` and publish the state there."""
        while self._next_publish_ns <= now_ns:
            self._integrate_safely_to(self._next_publish_ns)
            self._publish_state()
            self._next_publish_ns += self._publish_period_ns

    def _integrate_to(self, t_ns: int) -> None:
        """Advance the schedule, braking to rest at the command timeout if it falls before."""
        if not self._timeout_handled and self._cmd_timeout_ns > 0:
            deadline = self._last_command_ns + self._cmd_timeout_ns
            if deadline <= t_ns:
                self._schedule.advance(deadline)
                self._timeout_handled = True
                self._brake()
        self._schedule.advance(t_ns)

    def _integrate_safely_to(self, t_ns: int) -> None:
        """:meth:`_integrate_to`, stopping the disk at rest if it would leave the domain."""
        try:
            self._integrate_to(t_ns)
        except StateDomainError as error:
            # Only sustained extreme commands get here (each one is within max_acceleration).
            state = self._schedule.state
            self._schedule.reset(state.at_rest())
            self._timeout_handled = True
            if self._throttle.due('domain'):
                self.get_logger().error(
                    f'{error}: stopped at rest at {state.position.round(6).tolist()}, pending '
                    'commands dropped')
            self._schedule.advance(t_ns)

    def _brake(self) -> None:
        state = self._schedule.state
        moving = max(abs(state.rolling_rate), abs(state.steering_rate)) > REST_RATE
        if not moving and self._schedule.command == (0.0, 0.0):
            return
        commands = braking_commands(state.rolling_rate, state.steering_rate,
                                    self._brake_deceleration, self._brake_deceleration,
                                    self._schedule.time_ns)
        for stamp_ns, u1, u2 in commands:
            self._schedule.push(stamp_ns, u1, u2)
        self.get_logger().warning(
            f'no command for {self._cmd_timeout_ns / NS_PER_S:g} s: braking to rest in '
            f'{(commands[-1][0] - commands[0][0]) / NS_PER_S:.3g} s')

    # -- inputs ----------------------------------------------------------------------------

    def _on_command(self, msg: AccelStamped) -> None:
        if msg.header.frame_id not in ('', self._base_frame):
            if self._throttle.due('cmd_accel frame'):
                self.get_logger().error(
                    f'cmd_accel in frame {msg.header.frame_id!r} ignored: commands are in '
                    f'{self._base_frame!r}')
            return
        self._catch_up()
        now_ns = self._schedule.time_ns
        try:
            stamp_ns, u1, u2 = checked_command(msg, now_ns, self._limits, self._horizon_ns)
        except ValueError as error:
            self._refused += 1
            if self._throttle.due('cmd_accel'):
                self.get_logger().error(f'cmd_accel ignored: {error}; keeping the current '
                                        f'input ({self._refused} refused so far)')
            return
        if stamp_ns == 0:
            stamp_ns = now_ns
        late_ns = self._schedule.push(stamp_ns, u1, u2)
        if late_ns > 0 and self._throttle.due('late'):
            self.get_logger().warning(
                f'cmd_accel stamped {late_ns / NS_PER_S:.6f} s in the past: applied from its '
                'arrival')
        self._last_command_ns = max(now_ns, stamp_ns)
        self._timeout_handled = False
        if self._pacing is not None:
            self._pacing.command(stamp_ns, time.monotonic())

    def _on_paced_command(self, msg: AccelStamped) -> None:
        """Take a command's stamp only (dynamic model: the bridge carries it out)."""
        try:
            stamp_ns = valid_stamp_ns(msg.header.stamp)
        except ValueError:
            return  # the bridge refuses it too
        self._pacing.command(stamp_ns or self._schedule.time_ns, time.monotonic())

    def _on_command_until(self, msg: Clock) -> None:
        """Take the planner's announcement: more commands follow until this stamp."""
        try:
            until_ns = valid_stamp_ns(msg.clock)
        except ValueError as error:
            if self._throttle.due('cmd_accel_until'):
                self.get_logger().error(f'cmd_accel_until ignored: {error}')
            return
        self._pacing.until(until_ns, time.monotonic())

    def _on_initial_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id not in ('', self._odom_frame):
            if self._throttle.due('initialpose frame'):
                self.get_logger().error(f'initialpose in frame {msg.header.frame_id!r} '
                                        f'ignored: poses are in {self._odom_frame!r}')
            return
        try:
            position, heading = pose_to_core(msg.pose.pose)
            check_position('initial pose position', position)
            x, gamma = project_pose(self._surface, position, heading, 'initial pose',
                                    self._surface_tolerance)
        except (ValueError, PlanningError) as error:
            if self._throttle.due('initialpose'):
                self.get_logger().error(f'initialpose ignored: {error}')
            return
        self._catch_up()
        old = self._schedule.state
        self._schedule.reset(DiskState(x, gamma, 0.0, 0.0, old.roll_angle, old.steer_angle))
        self._timeout_handled = True
        self.get_logger().info(f'reset to {x.round(6).tolist()} heading '
                               f'{gamma.round(6).tolist()}, at rest')
        self._publish_state()

    # -- outputs ---------------------------------------------------------------------------

    def _publish_state(self) -> None:
        state = self._schedule.state
        stamp_ns = self._schedule.time_ns
        try:
            if self._plant is not None:
                odom = self._plant.odometry(stamp_ns, self._odom_frame, self._base_frame,
                                            *self._covariances)
                joints = self._plant.joint_state(stamp_ns, self._joint_names)
                self._plant.publish_contact(stamp_ns)
            else:
                self._messages.update(state, stamp_ns)
                odom, joints = self._messages.odom, self._messages.joints
            truth, odom = odom, odom if self._noise is None else noisy_odometry(odom, self._noise)
            pose = self._messages.pose if odom is self._messages.odom else \
                PoseStamped(header=odom.header, pose=odom.pose.pose)
        except ValueError as error:
            if self._throttle.due('publish'):
                self.get_logger().error(str(error))
            return
        if self._truth_pub is not None:
            self._truth_pub.publish(truth)
        self._odom_pub.publish(odom)
        self._tf.publish(odom)
        self._markers.publish(state, stamp_ns)
        self._pose_pub.publish(pose)
        self._joint_pub.publish(joints)


def main(args: Optional[List[str]] = None) -> int:
    """Run the simulator node (``ros2 run rolling_disk_ros simulator``)."""
    return run_node(SimulatorNode, 'simulator', args)


if __name__ == '__main__':
    sys.exit(main())
