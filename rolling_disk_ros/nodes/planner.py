"""
The planner node: rest-to-rest maneuvers to goal poses, sent as timed commands.

Subscribes ``goal_pose`` (geometry_msgs/PoseStamped, goal heading = the pose's x axis) and
``odom``. For each goal it plans with :func:`rolling_disk_ros.core.planning.maneuver.plan_maneuver`
from the state on ``odom`` and publishes the whole schedule ahead on ``cmd_accel`` (one
AccelStamped per input switch, stamped with its switch time, then a zero command), the planned
motion on ``plan`` (nav_msgs/Path), ``plan_trajectory`` (trajectory_msgs/JointTrajectory) and
``markers`` (the path and the goal, visualization_msgs/MarkerArray), and the goal's progress
on ``goal_status`` (action_msgs/GoalStatusArray) and ``goal_result`` (std_msgs/String, JSON).
Plans are computed on a worker thread, so that the executor keeps serving odometry, /clock and
new goals meanwhile. With ``control: feedback`` the schedule goes out period by period at
``control_rate`` instead, corrected towards the plan by
:func:`rolling_disk_ros.core.control.feedback_schedule.feedback_commands` (the tracking error on
``tracking_error``, geometry_msgs/Vector3Stamped; until when more commands follow on
``cmd_accel_until``, rosgraph_msgs/Clock, so that the simulator's sim time waits for them), with
final corrections at rest. The
``get_plan`` service (nav_msgs/srv/GetPlan) plans with the same function without executing,
served by a node of its own (``planner_get_plan``) on a thread of its own. docs/planner.md has
the full contract.
"""

from collections import deque
from dataclasses import dataclass, field
import itertools
import json
import math
import sys
import threading
import time
from typing import Callable, Deque, Dict, List, Optional, Tuple
import uuid

from action_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import AccelStamped, PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import check_plan, check_position, MotionLimits, \
    PlanLimitError
from rolling_disk_ros.core.control.feedback_schedule import AccelerationObserver, feedback_commands
from rolling_disk_ros.core.control.rest_average import RestAverage
from rolling_disk_ros.core.control.schedule import NS_PER_S, plan_commands, plan_path, \
    predict
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.feasibility.phase_time import shortest_feasible_phase_time
from rolling_disk_ros.core.model.braking import braking_accelerations, braking_time
from rolling_disk_ros.core.model.command_timeline import Command
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import load_general_integrator
from rolling_disk_ros.core.planning.corrections import correction_target
from rolling_disk_ros.core.planning.goal_errors import goal_errors, GoalErrors
from rolling_disk_ros.core.planning.maneuver import PATHS, Plan, plan_maneuver, project_pose
from rolling_disk_ros.core.planning.tracking_errors import TrackingError
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import accel_command, goal_status_array, \
    joint_trajectory_from_plan, ns_to_time, path_from_samples, pose_to_core, \
    state_from_odometry, valid_stamp_ns
from rolling_disk_ros.ros.goal_client import stamp_key, STATUS_NAMES
from rolling_disk_ros.ros.log_throttle import LogThrottle
from rolling_disk_ros.ros.markers import MARKERS_TOPIC, plan_markers
from rolling_disk_ros.ros.parameters import BASE_FRAME_ID, COMMAND_HORIZON, \
    declare_parameter, declare_parameters, declare_surface, DISK_RADIUS, MAX_ACCELERATION, \
    MAX_ROLL_RATE, MAX_STEER_RATE, NodeParameter, ODOM_FRAME_ID
from rolling_disk_ros.ros.robot import declare_phase_time, declare_robot, PHASE_TIME_MARGIN
from rolling_disk_ros.ros.runner import run_node
from rolling_disk_ros.ros.tracking_conversions import tracking_error_message
from rosgraph_msgs.msg import Clock as ClockMessage
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

#: How many goals goal_status lists (the most recent ones).
STATUS_HISTORY = 10
#: Brakings tried before a disk that does not come to rest aborts the goal.
MAX_BRAKINGS = 3
#: Window over which the real-time factor of odom is measured [s, wall clock].
RATE_WINDOW = 0.3
#: The real-time factor estimate is clamped to [1, this].
MAX_REAL_TIME_FACTOR = 1e3
#: Wall time [s] a receiver needs per command of a schedule published at once (it takes in a
#: few hundred messages a second on a busy machine): added to command_lead_time per command.
COMMAND_INTAKE_TIME = 0.005
#: Period of the steady-clock watchdog (odometry timeout, goals waiting for odometry) [s].
WATCHDOG_PERIOD = 0.05
#: Longest span of odometry time [s] over which the disk's motion is predicted for a braking
#: (the prediction integrates (4)-(7); its cost grows with the span times the rates). Past it,
#: or from odometry that is stale, off the surface or faster than the motion limits, the state
#: counts as unknown and a zero command replaces the schedule instead of a braking.
MAX_PREDICTION_TIME = 10.0
#: Consecutive odometry messages (distinct stamps) at rest before a goal starts: a single one
#: may be the instant a bang-bang phase of another schedule passes through zero (the dead plan
#: of a killed planner still running in the simulator).
REST_SAMPLES = 2
#: Longest part of a foreign frame_id shown in a rejection [characters].
MAX_FRAME_SHOWN = 40
#: The values of the ``control`` parameter.
FEEDBACK = 'feedback'
OPEN_LOOP = 'open_loop'
CONTROLS = (FEEDBACK, OPEN_LOOP)
#: Most control periods one feedback tick catches up on (a node stalled longer skips ahead).
MAX_TICKS_PER_CALL = 10
#: Longest wait for a get_plan query under way when the node is destroyed [s].
QUERY_STOP_TIMEOUT = 5.0

PARAMETERS = (
    DISK_RADIUS,
    NodeParameter('goal_position_tolerance', 1e-3,
                  'largest position error on odom for SUCCEEDED', 'm', 0.0, 1e3),
    NodeParameter('goal_heading_tolerance', 1.745e-3,
                  'largest heading error on odom for SUCCEEDED', 'rad', 0.0, math.pi),
    NodeParameter('rest_rate_tolerance', 1e-6,
                  'largest |w_r|, |w_s| that counts as at rest (to start, and to succeed)',
                  'rad/s', 0.0, 1e3),
    NodeParameter('surface_tolerance', 0.01,
                  'largest distance of a goal from the surface that is projected, not rejected',
                  'm', 0.0, 1e3),
    NodeParameter('odom_timeout', 1.0,
                  'abort when odom stops for this long (steady clock, so it also fires when '
                  '/clock stops with the simulator)', 's', 1e-3, 3600.0),
    NodeParameter('settle_time', 0.1,
                  'margin after the last phase before the end state is checked', 's', 0.0,
                  60.0),
    NodeParameter('command_lead_time', 0.5,
                  'wall-clock margin from publishing commands to the first taking effect; '
                  'under sim time it is scaled by the real-time factor seen on odom', 's', 0.0,
                  60.0),
    NodeParameter('brake_deceleration', 20.0,
                  'largest |u1| and |u2| when braking to rest for a preempting goal',
                  'rad/s^2', 1e-3, 1e6),
    NodeParameter('path', 'geodesic',
                  'rolling path: geodesic (shortest, pure rolling) or plane_section (the '
                  "paper's section of the surface, steered while rolling)", read_only=True),
    NodeParameter('section_segments', 200,
                  'with path plane_section: commands per half of the rolling phase (the end '
                  'error falls as their number squared: 7e-5 m on the cylinder example at 200)',
                  '', 1, 2000, read_only=True),
    NodeParameter('control', FEEDBACK,
                  "open_loop: the paper's schedule, sent once; feedback: corrected commands at "
                  'control_rate towards the plan, then final corrections', read_only=True),
    NodeParameter('control_rate', 50.0, 'rate of the feedback commands', 'Hz', 1.0, 1e3,
                  read_only=True),
    NodeParameter('control_lead_time', 0.05,
                  'feedback: margin from computing a command to its taking effect (in sim '
                  "seconds under sim time: the simulator's sim time waits for the commands)",
                  's', 0.0, 10.0),
    NodeParameter('control_settle_time', 2.0,
                  'feedback: how long the loop keeps regulating towards the goal after the '
                  "plan's end, before braking to rest", 's', 0.0, 60.0),
    NodeParameter('max_corrections', 2,
                  'feedback: new maneuvers planned from where the disk rests outside the goal '
                  'tolerances, at most', '', 0, 100),
    MAX_ROLL_RATE,
    MAX_STEER_RATE,
    MAX_ACCELERATION,
    COMMAND_HORIZON,
    ODOM_FRAME_ID,
    BASE_FRAME_ID,
)


@dataclass(eq=False)
class Goal:
    """One goal and where it is in its life: waiting for rest, executing, finished."""

    uuid: bytes
    stamp_ns: int
    position: np.ndarray
    heading: np.ndarray
    received_wall: float
    status: int = GoalStatus.STATUS_EXECUTING
    plan: Optional[Plan] = None
    start_ns: int = 0
    end_ns: int = 0
    commands: List[Command] = field(default_factory=list)
    rest_after_ns: int = 0
    brakings: int = 0
    planning: bool = False
    tracker: Optional[Tracker] = None
    observer: Optional[AccelerationObserver] = None
    next_tick_ns: int = 0
    control_end_ns: int = 0
    corrections: int = 0
    peak_position_error: float = 0.0
    peak_heading_error: float = 0.0
    last_error: Optional[TrackingError] = None

    @property
    def id_hex(self) -> str:
        """Return the goal id as 32 hex digits."""
        return self.uuid.hex()


class PlannerNode(Node):
    """Plans rest-to-rest maneuvers and watches them happen on odom."""

    def __init__(self) -> None:
        super().__init__('planner')
        self._surface = declare_surface(self)
        p = declare_parameters(self, PARAMETERS, on_change=self._apply_parameters)
        self._radius = float(p['disk_radius'])
        self._path = str(p['path'])
        self._section_segments = int(p['section_segments'])
        if self._path not in PATHS:
            raise InvalidParameterError('path', self._path, ' | '.join(PATHS))
        self._control = str(p['control'])
        if self._control not in CONTROLS:
            raise InvalidParameterError('control', self._control, ' | '.join(CONTROLS))
        self._control_period_ns = max(1, round(NS_PER_S / float(p['control_rate'])))
        # None: phase_time auto, the shortest T the robot's limits allow (docs/command_bridge.md).
        self._phase_time = declare_phase_time(self)
        self._robot = None if self._phase_time is not None \
            else declare_robot(self, self._radius)
        self._phase_time_margin = None if self._robot is None \
            else float(declare_parameter(self, PHASE_TIME_MARGIN))
        self._apply_parameters(p)
        self._odom_frame = str(p['odom_frame_id'])
        self._base_frame = str(p['base_frame_id'])

        self._odom: Optional[Tuple[DiskState, int]] = None
        self._odom_wall: Optional[float] = None
        self._throttle = LogThrottle()
        self._rest_samples = 0  # consecutive odometry messages at rest, up to now
        self._rest_average = RestAverage()  # their mean pose (feedback: corrections, check)
        # Planning runs on a worker thread (one at a time), off the executor: odometry, /clock,
        # goals and status are served meanwhile. Its results come back through a guard
        # condition, and every goal and node state is only touched on the executor's thread.
        self._worker: Optional[threading.Thread] = None
        self._planned: Deque[Tuple[Goal, Optional[Plan], Optional[Tracker], str,
                                   Optional[Exception]]] = deque()
        self._planned_signal = self.create_guard_condition(self._on_planned)
        # Real-time factor seen on odom: (wall time, stamp) of a reference message, estimate
        # (None until measured; in real time it is 1 by definition).
        self._rate_reference: Optional[Tuple[float, int]] = None
        self._real_time_factor: Optional[float] = \
            None if self.get_parameter('use_sim_time').value else 1.0
        self._active: Optional[Goal] = None
        # The schedule last sent (it may still run after its goal ended).
        self._sent: List[Command] = []
        self._history: Dict[bytes, Goal] = {}

        self._cmd_pub = self.create_publisher(AccelStamped, 'cmd_accel', qos.COMMANDS)
        self._path_pub = self.create_publisher(Path, 'plan', qos.LATCHED)
        self._markers_pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, qos.MARKERS)
        self._trajectory_pub = self.create_publisher(JointTrajectory, 'plan_trajectory',
                                                     qos.LATCHED)
        self._status_pub = self.create_publisher(GoalStatusArray, 'goal_status',
                                                 qos.GOAL_STATUS)
        self._result_pub = self.create_publisher(String, 'goal_result', qos.RESULTS)
        self._error_pub = self._until_pub = None
        if self._control == FEEDBACK:
            self._error_pub = self.create_publisher(Vector3Stamped, 'tracking_error',
                                                    qos.STREAM)
            self._until_pub = self.create_publisher(ClockMessage, 'cmd_accel_until', qos.STREAM)
            self.create_timer(self._control_period_ns / NS_PER_S, self._on_control)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.STREAM)
        self.create_subscription(PoseStamped, 'goal_pose', self._on_goal, qos.STREAM)
        # get_plan is served by a node of its own (same namespace, no parameters) spun on a
        # thread of its own: a query, even a slow one, never holds up odometry or goals (whose
        # plans are computed on the worker thread), and the planner keeps the single-threaded
        # executor (a MultiThreadedExecutor costs it 3.7 times the CPU, with odom at 100 Hz).
        self._query_node = Node(f'{self.get_name()}_get_plan', namespace=self.get_namespace(),
                                context=self.context, use_global_arguments=False,
                                start_parameter_services=False)
        self._query_node.create_service(GetPlan, 'get_plan', self._on_get_plan)
        self._query_executor = SingleThreadedExecutor(context=self.context)
        self._query_executor.add_node(self._query_node)
        self._query_thread = threading.Thread(target=self._serve_queries, name='get_plan',
                                              daemon=True)
        self._query_thread.start()
        self.create_timer(WATCHDOG_PERIOD, self._on_watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{self._surface.describe()}, disk radius {self._radius:g} m, phase time '
            + (f'{self._phase_time:g} s' if self._phase_time is not None else
               f'auto (margin {self._phase_time_margin:g})')
            + f', control {self._control}; waiting for goals on goal_pose')

    def _apply_parameters(self, p: Dict[str, object]) -> None:
        """Take the parameters that may change while the node runs (``ros2 param set``)."""
        self._position_tolerance = float(p['goal_position_tolerance'])
        self._heading_tolerance = float(p['goal_heading_tolerance'])
        self._rest_tolerance = float(p['rest_rate_tolerance'])
        self._surface_tolerance = float(p['surface_tolerance'])
        self._odom_timeout = float(p['odom_timeout'])
        self._settle_ns = round(float(p['settle_time']) * NS_PER_S)
        self._lead_ns = round(float(p['command_lead_time']) * NS_PER_S)
        self._brake_deceleration = float(p['brake_deceleration'])
        self._limits = MotionLimits(float(p['max_roll_rate']), float(p['max_steer_rate']),
                                    float(p['max_acceleration']))
        self._horizon_ns = round(float(p['command_horizon']) * NS_PER_S)
        self._control_lead_ns = round(float(p['control_lead_time']) * NS_PER_S)
        self._control_settle_ns = round(float(p['control_settle_time']) * NS_PER_S)
        self._max_corrections = int(p['max_corrections'])

    # -- inputs ----------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        try:
            state = state_from_odometry(msg, self._radius)
            stamp_ns = valid_stamp_ns(msg.header.stamp)
        except ValueError as error:
            if self._throttle.due('odom'):
                self.get_logger().error(f'odom ignored: {error}')
            return
        now_ns = self.get_clock().now().nanoseconds
        if now_ns > 0 and stamp_ns - now_ns > self._horizon_ns:
            if self._throttle.due('odom stamp'):
                self.get_logger().error(
                    f'odom ignored: stamped {(stamp_ns - now_ns) / NS_PER_S:.6g} s ahead of the '
                    'clock of this node, more than command_horizon')
            return
        restarted = self._odom is not None and stamp_ns < self._odom[1]
        if max(abs(state.rolling_rate), abs(state.steering_rate)) > self._rest_tolerance:
            self._rest_samples = 0
            self._rest_average.reset()
        elif self._odom is None or stamp_ns != self._odom[1]:
            self._rest_samples += 1
            self._rest_average.add(state)
        self._odom = (state, stamp_ns)
        self._odom_wall = time.monotonic()
        if restarted:
            self.get_logger().warning('odom time went backwards: the simulator restarted')
            # The new simulator does not run the schedule sent (an executor still running it,
            # a command bridge, gets the replacement when the goal is aborted).
            self._sent = []
            if self._active is not None and self._active.commands:
                self._finish(self._active, GoalStatus.STATUS_ABORTED,
                             'odometry time went backwards during the maneuver (the '
                             'simulator restarted)')
        self._estimate_real_time_factor(self._odom_wall, stamp_ns)
        self._update()
        if self._control == FEEDBACK:
            # Each odometry sends the periods it brings within reach: under sim time the
            # simulator waits for them (cmd_accel_until), and its clock, on which the timer
            # runs, may stand still meanwhile.
            self._on_control()

    def _estimate_real_time_factor(self, wall: float, stamp_ns: int) -> None:
        """Track odom seconds per wall second over windows of RATE_WINDOW s (at least 1)."""
        reference = self._rate_reference
        if reference is None or stamp_ns < reference[1]:
            self._rate_reference = (wall, stamp_ns)
        elif wall - reference[0] >= RATE_WINDOW:
            if self.get_parameter('use_sim_time').value:
                rate = (stamp_ns - reference[1]) / NS_PER_S / (wall - reference[0])
                self._real_time_factor = min(max(rate, 1.0), MAX_REAL_TIME_FACTOR)
            self._rate_reference = (wall, stamp_ns)

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            stamp_ns, bad_stamp = valid_stamp_ns(msg.header.stamp), ''
        except ValueError as error:  # the goal is known by its arrival time then
            stamp_ns, bad_stamp = 0, str(error)
        stamp_ns = stamp_ns or self.get_clock().now().nanoseconds
        goal = Goal(uuid.uuid4().bytes, stamp_ns, np.zeros(3), np.zeros(3), time.monotonic())
        if bad_stamp:
            self._reject(goal, bad_stamp)
            return
        frame = msg.header.frame_id
        if frame == '':
            self.get_logger().warning(f'goal_pose has an empty frame_id: taken as '
                                      f'{self._odom_frame!r}')
        elif frame != self._odom_frame:
            shown = frame if len(frame) <= MAX_FRAME_SHOWN else frame[:MAX_FRAME_SHOWN] + '...'
            self._reject(goal, f'unknown frame {shown!r}: goals must be in '
                               f'{self._odom_frame!r}')
            return
        try:
            position, heading = pose_to_core(msg.pose)
            check_position('goal position', position)
            goal.position, goal.heading = project_pose(
                self._surface, position, heading, 'goal', self._surface_tolerance)
        except (ValueError, PlanningError) as error:
            self._reject(goal, str(error))
            return
        previous = self._active
        braking = previous is not None and (previous.commands or self._pending(previous))
        if previous is not None:
            # The new goal's braking replaces what is pending of the old one's schedule.
            self._finish(previous, GoalStatus.STATUS_CANCELED,
                         f'preempted by goal {goal.id_hex}', replace=False)
            goal.rest_after_ns = previous.rest_after_ns  # a braking under way goes on
        self._active = goal
        self._history[goal.uuid] = goal
        self.get_logger().info(
            f'goal {goal.id_hex}: {goal.position.round(6).tolist()} heading '
            f'{goal.heading.round(6).tolist()}')
        if braking:
            self._brake(goal, self._loop_brake_ns(previous))
        self._publish_status()
        self._update()

    def _on_get_plan(self, request: GetPlan.Request,
                     response: GetPlan.Response) -> GetPlan.Response:
        """
        Plan from ``start`` to ``goal`` without executing: the path the goal would follow.

        An empty start (frame_id '' and a zero quaternion) is the latest odometry. The
        tolerance is the largest distance of start and goal from the surface that is
        projected (0: ``surface_tolerance``). The path is stamped as if the plan started now
        (with the command lead); a request that cannot be planned gets an empty path, and the
        reason is logged.
        """
        response.plan.header.frame_id = self._odom_frame
        response.plan.header.stamp = ns_to_time(max(self._now_ns(), 0))
        try:
            tolerance = float(request.tolerance)
            if not (math.isfinite(tolerance) and tolerance >= 0.0):
                raise ValueError(f'tolerance {tolerance!r} m: a finite number >= 0')
            tolerance = tolerance or self._surface_tolerance
            x0, gamma0 = self._query_start(request.start, tolerance)
            xf, gammaf = self._query_pose(request.goal, 'goal', tolerance)
            plan, note = self._planning(x0, gamma0, xf, gammaf, tolerance)()
            self._check_plan(plan)
        except (ValueError, PlanningError) as error:
            self.get_logger().error(f'get_plan: no plan: {error}')
            return response
        except Exception as error:  # noqa: B902 - a bug in the core: say it, answer empty
            self.get_logger().error(f'get_plan: no plan: internal error '
                                    f'{type(error).__name__}: {error}')
            return response
        response.plan = path_from_samples(self._surface, *plan_path(plan),
                                          self._command_base_ns(), self._odom_frame)
        phases = ', '.join(f'{p.kind} {p.angle:.6g} rad' for p in plan.phases) or 'none'
        self.get_logger().info(f'get_plan: {len(plan.phases)} phases ({phases}), '
                               f'{plan.duration:g} s' + (f'; {note}' if note else ''))
        return response

    def _serve_queries(self) -> None:
        """Run on the query thread: spin the get_plan node until shutdown."""
        try:
            self._query_executor.spin()
        except Exception:  # noqa: B902 - a signal shut the context down: the process stops
            if self.context.ok():
                raise

    def destroy_node(self) -> None:
        """Stop the get_plan thread and node, then destroy the planner."""
        self._query_executor.shutdown()
        self._query_thread.join(QUERY_STOP_TIMEOUT)
        self._query_node.destroy_node()
        super().destroy_node()

    def _query_start(self, start: PoseStamped,
                     tolerance: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return a query's start: the latest odometry for an empty one, else the pose."""
        q = start.pose.orientation
        if start.header.frame_id or any((q.x, q.y, q.z, q.w)):
            return self._query_pose(start, 'start', tolerance)
        odom, odom_wall = self._odom, self._odom_wall
        if odom is None or odom_wall is None:
            raise ValueError('an empty start is the latest odometry, and none has arrived')
        if time.monotonic() - odom_wall > self._odom_timeout:
            raise ValueError(f'an empty start is the latest odometry, and none has arrived '
                             f'for {self._odom_timeout:g} s (odom_timeout)')
        return odom[0].position, odom[0].heading

    def _query_pose(self, msg: PoseStamped, what: str,
                    tolerance: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return a query's pose on the surface (frame odom or empty); ValueError if not."""
        frame = msg.header.frame_id
        if frame not in ('', self._odom_frame):
            shown = frame if len(frame) <= MAX_FRAME_SHOWN else frame[:MAX_FRAME_SHOWN] + '...'
            raise ValueError(f'{what} in unknown frame {shown!r}: poses must be in '
                             f'{self._odom_frame!r}')
        position, heading = pose_to_core(msg.pose)
        check_position(f'{what} position', position)
        return project_pose(self._surface, position, heading, what, tolerance)

    # -- goal life -------------------------------------------------------------------------

    def _update(self) -> None:
        """Start the active goal once the disk is at rest; check it after its last phase."""
        goal = self._active
        if goal is None or self._odom is None:
            return
        state, stamp_ns = self._odom
        if goal.plan is None:
            if stamp_ns < goal.rest_after_ns or self._real_time_factor is None:
                return  # braking, or sim time whose pace is not measured yet
            if self._odom_wall < goal.received_wall:
                return  # odometry from before the goal may be stale (a stopped simulator)
            if goal.planning:
                return  # its plan is being computed
            if max(abs(state.rolling_rate), abs(state.steering_rate)) <= self._rest_tolerance:
                if self._rest_samples < REST_SAMPLES:
                    return  # at rest for a moment only, maybe
                if self._worker is None or not self._worker.is_alive():
                    self._plan(goal, self._rest_state(state))
                # else: the plan of an ended goal is still computing; this one starts after
            elif goal.brakings >= MAX_BRAKINGS:
                self._finish(goal, GoalStatus.STATUS_ABORTED,
                             f'the disk does not come to rest after {goal.brakings} brakings '
                             f'(rates {state.rolling_rate:.3g}, {state.steering_rate:.3g} '
                             'rad/s)')
            else:
                self._brake(goal)
        elif goal.tracker is not None:
            self._update_feedback(goal, state, stamp_ns)
        elif stamp_ns >= goal.end_ns + self._settle_ns:
            errors = goal_errors(state, goal.position, goal.heading)
            if errors.within(self._position_tolerance, self._heading_tolerance,
                             self._rest_tolerance):
                self._finish(goal, GoalStatus.STATUS_SUCCEEDED, 'reached the goal', errors,
                             state)
            else:
                self._finish(goal, GoalStatus.STATUS_ABORTED,
                             'ended outside the goal tolerances '
                             f'({self._position_tolerance:g} m, {self._heading_tolerance:g} '
                             f'rad, {self._rest_tolerance:g} rad/s)', errors, state)

    def _update_feedback(self, goal: Goal, state: DiskState, stamp_ns: int) -> None:
        """Feedback: after the loop's end and a braking, succeed, correct or abort at rest."""
        if goal.next_tick_ns <= goal.control_end_ns:
            return  # the loop still runs (:meth:`_on_control`)
        if stamp_ns < goal.rest_after_ns:
            return  # braking
        if max(abs(state.rolling_rate), abs(state.steering_rate)) > self._rest_tolerance or \
                self._rest_samples < REST_SAMPLES:
            if stamp_ns <= goal.rest_after_ns + self._settle_ns:
                return  # settle_time after a braking to come to rest, before another one
            if goal.brakings < MAX_BRAKINGS:
                self._brake(goal)
            else:
                self._finish(goal, GoalStatus.STATUS_ABORTED,
                             f'the disk does not come to rest after {goal.brakings} brakings '
                             f'(rates {state.rolling_rate:.3g}, {state.steering_rate:.3g} '
                             'rad/s)')
            return
        if stamp_ns < goal.rest_after_ns + self._settle_ns:
            return  # at rest: the odometry of settle_time is averaged (_rest_state)
        state = self._rest_state(state)
        errors = goal_errors(state, goal.position, goal.heading)
        if errors.within(self._position_tolerance, self._heading_tolerance,
                         self._rest_tolerance):
            self._finish(goal, GoalStatus.STATUS_SUCCEEDED, 'reached the goal', errors, state)
            return
        outside = (f'ended outside the goal tolerances ({self._position_tolerance:g} m, '
                   f'{self._heading_tolerance:g} rad, {self._rest_tolerance:g} rad/s)')
        if goal.corrections >= self._max_corrections:
            reason = outside + (f' after {goal.corrections} corrections'
                                if goal.corrections else '')
            self._finish(goal, GoalStatus.STATUS_ABORTED, reason, errors, state)
            return
        goal.corrections += 1
        self._publish_result(goal, f'correction {goal.corrections} of at most '
                             f'{self._max_corrections}: {outside}',
                             self._result_errors(goal, errors, state))
        self.get_logger().info(f'goal {goal.id_hex}: correction {goal.corrections}, '
                               f'position error {errors.position:.3e} m, heading error '
                               f'{errors.heading:.3e} rad')
        # The next odometry at rest plans it (:meth:`_update`), from where the disk is.
        goal.plan, goal.tracker, goal.commands, goal.brakings = None, None, [], 0

    def _rest_state(self, state: DiskState) -> DiskState:
        """
        Return the pose at rest to plan and check from: ``state`` (the latest odometry).

        In feedback, the mean of the odometry since the disk came to rest
        (:mod:`rolling_disk_ros.core.control.rest_average`: noise averaged out), when there is one.
        """
        mean = self._rest_average.mean() if self._control == FEEDBACK else None
        return state if mean is None else mean

    def _on_control(self) -> None:
        """Feedback tick: send the corrected commands of every period now within reach."""
        goal = self._active
        if goal is None or goal.tracker is None or self._odom is None or \
                goal.next_tick_ns > goal.control_end_ns:
            return
        now_ns = self._now_ns()
        # The plan's first period goes out at once (from the disk at rest, the prediction to
        # it is exact), so that under sim time the simulator waits at its start for the rest.
        reach_ns = max(max(now_ns, self._odom[1]) + self._control_lead_ns, goal.start_ns)
        late_ns = max(now_ns, self._odom[1]) - goal.next_tick_ns
        if late_ns > 0:  # stalled: the periods already begun are lost (the next tick's
            # command carries the plan's input in force then, so a missed switch heals)
            goal.next_tick_ns += -(-late_ns // self._control_period_ns) * \
                self._control_period_ns
        state, state_ns = self._odom
        bias = goal.observer.update(state, state_ns, self._sent)
        first_tick_ns = goal.next_tick_ns
        for _ in range(MAX_TICKS_PER_CALL):
            if goal.next_tick_ns > reach_ns or goal.next_tick_ns > goal.control_end_ns:
                break
            tick_ns = goal.next_tick_ns
            try:
                tick = feedback_commands(goal.tracker, self._surface, self._radius, state,
                                         state_ns, self._sent, goal.start_ns,
                                         tick_ns, self._control_period_ns, bias)
            except (ValueError, FloatingPointError) as error:
                self._finish(goal, GoalStatus.STATUS_ABORTED, f'feedback failed: {error}')
                return
            self._send(tick.commands)
            goal.next_tick_ns += self._control_period_ns
            self._record_error(goal, tick.error, tick_ns)
        if goal.next_tick_ns > goal.control_end_ns:
            # The loop ends: brake from where its commands end, rest, then the end check
            # (_update_feedback); cmd_accel_until then announces the braking's last command.
            self._brake(goal, self._loop_brake_ns(goal, ended=True))
        elif goal.next_tick_ns != first_tick_ns:
            # More commands follow, up to the loop's end: later than each of them and than
            # the start of its braking (at most one period after the last tick).
            self._publish_until(goal.control_end_ns + 2 * self._control_period_ns)

    def _loop_brake_ns(self, goal: Optional[Goal], ended: bool = False) -> Optional[int]:
        """
        Return when to brake a feedback loop that is running (or, ``ended``, ends now).

        Its last command holds from its stamp until a braking replaces it, so the braking
        starts where the commands sent end (the next tick; after the control lead if that is
        later), not after the command lead of a whole schedule (which would hold the last
        correction for seconds under sim time). None: no loop runs (the default braking time).
        """
        if goal is None or goal.tracker is None or goal.next_tick_ns <= goal.start_ns or \
                (goal.next_tick_ns > goal.control_end_ns and not ended):
            return None
        return max(goal.next_tick_ns, self._now_ns() + self._control_lead_ns,
                   (self._odom[1] if self._odom is not None else 0) + self._control_lead_ns)

    def _publish_until(self, stamp_ns: int) -> None:
        """
        Announce how far the commands go on (feedback: ``cmd_accel_until``).

        Sim time does not pass the latest command received while a later time is announced
        (:mod:`rolling_disk_ros.core.control.command_pacing`): while the loop runs, its end; when
        it ends (or a braking replaces it), the stamp of the last command sent, so that sim time
        runs freely once that command has arrived.
        """
        if self._until_pub is not None:
            self._until_pub.publish(ClockMessage(clock=ns_to_time(max(stamp_ns, 0))))

    def _record_error(self, goal: Goal, error: TrackingError, stamp_ns: int) -> None:
        """Publish the tracking error and keep its peak and latest for goal_result."""
        goal.last_error = error
        goal.peak_position_error = max(goal.peak_position_error, error.position)
        goal.peak_heading_error = max(goal.peak_heading_error, abs(error.heading))
        try:
            self._error_pub.publish(tracking_error_message(error, stamp_ns, self._base_frame))
        except ValueError as failure:
            if self._throttle.due('tracking_error'):
                self.get_logger().error(f'tracking_error not published: {failure}')

    def _command_base_ns(self, count: int = 1) -> int:
        """
        Return the stamp for ``count`` new commands: now (or the latest odom) + the lead.

        The lead grows by COMMAND_INTAKE_TIME per command beyond the first: a receiver takes in
        a few hundred messages a second, so a long schedule (a plane section has hundreds of
        commands) must start late enough for its last commands to arrive before their stamps.
        """
        odom_ns = self._odom[1] if self._odom is not None else 0
        lead_ns = self._lead_ns + round(max(count - 1, 0) * COMMAND_INTAKE_TIME * NS_PER_S)
        return max(self.get_clock().now().nanoseconds, odom_ns) + round(
            lead_ns * (self._real_time_factor or 1.0))

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _pending(self, goal: Goal) -> bool:
        """Whether commands of the goal's schedule (or of the last sent) are still to come."""
        now_ns = self._now_ns()
        return any(c[0] > now_ns for c in itertools.chain(goal.commands, self._sent))

    def _brake(self, goal: Goal, brake_ns: Optional[int] = None) -> None:
        """Bring the disk to rest before ``goal`` (see :meth:`_replace_schedule`)."""
        goal.brakings += 1
        rest_ns = self._replace_schedule(f'before goal {goal.id_hex}', brake_ns)
        if rest_ns is not None:
            goal.rest_after_ns = rest_ns

    def _replace_schedule(self, why: str, brake_ns: Optional[int] = None) -> Optional[int]:
        """
        Replace whatever is pending of the schedule sent, by the replacement rule.

        From a known state: brake to rest from the state predicted at t_b (``brake_ns``, by
        default now + lead; one command stamped t_b cancels everything sent from t_b on, then a
        zero command). From an unknown state: one zero command stamped now, which cancels every
        pending command. In feedback, cmd_accel_until then announces the last command.

        Returns
        -------
        int or None
            The stamp [ns] from which the disk is at rest; None when the state is unknown.

        """
        commands, unknown = self._braking_commands(brake_ns)
        if commands is None:
            now_ns = self._now_ns()
            self._send([(now_ns, 0.0, 0.0)])
            self._publish_until(now_ns)
            self._sent = []  # nothing to predict from: the state is unknown
            self.get_logger().warning(f'zero command from t = {now_ns / NS_PER_S:.3f} s '
                                      f'{why}: {unknown}')
            return None
        self._send(commands)
        self._publish_until(commands[-1][0])
        return commands[-1][0]

    def _braking_commands(self, brake_ns: Optional[int] = None
                          ) -> Tuple[Optional[List[Command]], str]:
        """
        Commands braking the disk to rest from its predicted state, or (None, why not).

        The braking starts at ``brake_ns`` (default: now + lead). Both rates decelerate
        uniformly to zero together (:mod:`rolling_disk_ros.core.model.braking`), at most
        ``brake_deceleration`` (and ``max_acceleration``), slower if needed so that the braking
        ends within ``command_horizon``.
        """
        if self._odom is None or self._odom_wall is None:
            return None, 'no odometry'
        if time.monotonic() - self._odom_wall > self._odom_timeout:
            return None, f'no odometry for more than {self._odom_timeout:g} s'
        state, stamp_ns = self._odom
        brake_ns = self._command_base_ns() if brake_ns is None else brake_ns
        span = (brake_ns - stamp_ns) / NS_PER_S
        if not 0.0 <= span <= MAX_PREDICTION_TIME:
            return None, (f'the latest odometry is {span:.6g} s from the braking time, more '
                          f'than {MAX_PREDICTION_TIME:g} s of prediction')
        if abs(state.rolling_rate) > self._limits.max_roll_rate or \
                abs(state.steering_rate) > self._limits.max_steer_rate:
            return None, (f'odometry rates {state.rolling_rate:.6g}, {state.steering_rate:.6g} '
                          'rad/s exceed max_roll_rate / max_steer_rate')
        try:
            project_pose(self._surface, state.position, state.heading, 'odometry',
                         self._surface_tolerance)
            # StateDomainError (a ValueError): the commands sent would drive the rates beyond
            # the simulation's domain (a feedback loop gone unstable); not a crash.
            predicted = predict(self._surface, self._radius, state, stamp_ns, self._sent,
                                brake_ns)
        except (ValueError, PlanningError) as error:
            return None, str(error)
        if not (math.isfinite(predicted.rolling_rate) and
                math.isfinite(predicted.steering_rate)):
            return None, 'the predicted rates are not finite'
        deceleration = min(self._brake_deceleration, self._limits.max_acceleration)
        duration = braking_time(predicted.rolling_rate, predicted.steering_rate, deceleration,
                                deceleration)
        room = max((self._horizon_ns - (brake_ns - self._now_ns())) / NS_PER_S, 1e-3)
        if duration > room:
            self.get_logger().warning(f'braking in {room:.6g} s (faster than '
                                      f'brake_deceleration) to end within command_horizon')
            duration = room
        if self._control == FEEDBACK and duration > 0.0:
            # A braking shorter than a control period could fall between two ticks of a
            # command bridge, which samples the commands (its torques would never brake).
            duration = max(duration, self._control_period_ns / NS_PER_S)
        if duration == 0.0:
            commands = [(brake_ns, 0.0, 0.0)]
        else:
            duration_ns = max(1, math.ceil(duration * NS_PER_S))
            u1, u2 = braking_accelerations(predicted.rolling_rate, predicted.steering_rate,
                                           duration_ns / NS_PER_S)
            commands = [(brake_ns, u1, u2), (brake_ns + duration_ns, 0.0, 0.0)]
        self.get_logger().info(
            f'braking from {predicted.rolling_rate:.6g}, {predicted.steering_rate:.6g} rad/s '
            f'in {duration:.3g} s')
        return commands, ''

    def _plan(self, goal: Goal, state: DiskState) -> None:
        """
        Plan the goal from ``state`` (at rest) on the worker thread; :meth:`_on_planned` goes on.

        Planning can take seconds (a numerical geodesic on a torus). A goal that ends meanwhile
        (preempted by a new goal, or aborted) has its plan dropped when it arrives; Python
        cannot stop the computation, so the next goal's planning starts after it.
        """
        goal.planning = True
        target, direction = goal.position, 'forward'
        if goal.corrections:  # roll whichever way turns less, or only turn (docs/tracking.md)
            target = correction_target(self._surface, state, goal.position, goal.heading,
                                       self._position_tolerance)
            direction = 'shorter'
        compute = self._planning(state.position, state.heading, target, goal.heading,
                                 self._surface_tolerance, direction)
        self._worker = threading.Thread(target=self._plan_on_worker, args=(goal, compute),
                                        name=f'plan {goal.id_hex}', daemon=True)
        self._worker.start()

    def _planning(self, x0: np.ndarray, gamma0: np.ndarray, xf: np.ndarray, gammaf: np.ndarray,
                  tolerance: float,
                  direction: str = 'forward') -> Callable[[], Tuple[Plan, str]]:
        """
        Return the planning of a maneuver, to be run later: ``() -> (plan, note)``.

        Goals (on the worker) and ``get_plan`` queries plan with it, so a query gives the plan
        the goal would execute. What it reads is taken now (parameters may change meanwhile).
        """
        surface, radius, path, segments = (self._surface, self._radius, self._path,
                                           self._section_segments)
        if self._robot is None:
            phase_time = self._phase_time

            def compute() -> Tuple[Plan, str]:
                return plan_maneuver(surface, radius, x0, gamma0, xf, gammaf, phase_time,
                                     tolerance, path, segments, direction), ''
            return compute
        robot, margin, limits = self._robot, self._phase_time_margin, self._limits

        def compute_auto() -> Tuple[Plan, str]:
            phase_time, plan, load = shortest_feasible_phase_time(
                robot, surface, x0, gamma0, xf, gammaf, margin, surface_tolerance=tolerance,
                path=path, section_segments=segments, limits=limits, direction=direction)
            return plan, (f'phase_time auto: T = {phase_time:.6g} s (margin '
                          f'{load.min_margin:.3g}, peak torques '
                          f'{load.peak_wheel_torque:.4g} / {load.peak_steer_torque:.4g} '
                          f'N m, magnet {load.peak_magnet_force:.4g} N)')
        return compute_auto

    def _check_plan(self, plan: Plan) -> None:
        """
        Refuse a plan beyond the motion limits or the command horizon.

        Raises
        ------
        PlanLimitError
            With the limit and the plan's value.

        """
        check_plan(plan.segments, self._limits)
        lead = self._lead_ns * (self._real_time_factor or 1.0) / NS_PER_S
        if plan.duration + lead > self._horizon_ns / NS_PER_S:
            raise PlanLimitError(
                f'the plan lasts {plan.duration:.6g} s, which with the command lead '
                f'({lead:.3g} s) is more than command_horizon = '
                f'{self._horizon_ns / NS_PER_S:g} s')

    def _plan_on_worker(self, goal: Goal, compute: Callable[[], Tuple[Plan, str]]) -> None:
        """Run on the worker thread: compute, queue the outcome, wake the executor."""
        try:
            plan, note = compute()
            # The tracker integrates the plan's reference (0.1 to 0.4 s): here, off the executor,
            # and so is the import of the integrator its ticks' predictions may need.
            tracker = None
            if self._control == FEEDBACK:
                tracker = Tracker(self._surface, self._radius, plan, limits=self._limits)
                load_general_integrator()
            self._planned.append((goal, plan, tracker, note, None))
        except Exception as error:  # noqa: B902 - every failure becomes the goal's reason
            self._planned.append((goal, None, None, '', error))
        try:
            self._planned_signal.trigger()
        except Exception:  # noqa: B902 - the node was destroyed meanwhile (shutdown)
            pass

    def _on_planned(self) -> None:
        """Take the plans computed on the worker thread: check and send, or abort, or drop."""
        while self._planned:
            goal, plan, tracker, note, error = self._planned.popleft()
            goal.planning = False
            if goal is not self._active:
                self.get_logger().info(f'plan of goal {goal.id_hex} dropped: the goal ended '
                                       'while it was computed')
                continue
            if note:
                self.get_logger().info(note)
            try:
                if error is not None:
                    raise error
                self._check_plan(plan)
            except (ValueError, PlanningError) as failure:
                self._finish(goal, GoalStatus.STATUS_ABORTED, f'cannot plan: {failure}')
                continue
            except Exception as failure:  # noqa: B902 - a bug in the core: say it, go on
                self._finish(goal, GoalStatus.STATUS_ABORTED,
                             f'cannot plan: internal error {type(failure).__name__}: '
                             f'{failure}')
                continue
            goal.plan, goal.tracker = plan, tracker
            self._execute(goal)
        self._update()  # a goal that waited for the worker starts now

    def _execute(self, goal: Goal) -> None:
        """Send the planned schedule, the plan messages and EXECUTING."""
        plan = goal.plan
        goal.start_ns = self._command_base_ns(1 if goal.tracker is not None
                                              else len(plan.segments) + 1)
        goal.end_ns = goal.start_ns + round(plan.duration * NS_PER_S)
        goal.commands = plan_commands(plan.segments, goal.start_ns)
        if goal.tracker is not None:
            # Feedback: the commands go out period by period (_on_control), from the start.
            goal.observer = AccelerationObserver()
            goal.next_tick_ns = goal.start_ns
            goal.control_end_ns = goal.end_ns + self._control_settle_ns
            goal.rest_after_ns = goal.control_end_ns
        elif goal.commands:
            self._send(goal.commands)
        path = path_from_samples(self._surface, *plan_path(plan), goal.start_ns,
                                 self._odom_frame)
        self._path_pub.publish(path)
        self._markers_pub.publish(plan_markers(self._surface, self._radius, path,
                                               goal.position, goal.heading))
        self._trajectory_pub.publish(joint_trajectory_from_plan(plan, goal.start_ns,
                                                                self._base_frame))
        phases = ', '.join(f'{p.kind} {p.angle:.6g} rad' for p in plan.phases) or 'none'
        self.get_logger().info(f'goal {goal.id_hex}: {len(plan.phases)} phases ({phases}), '
                               f'{plan.duration:g} s from t = {goal.start_ns / NS_PER_S:.3f} s')
        self._publish_result(goal, 'executing', extra={
            'control': self._control, 'corrections': goal.corrections,
            'plan_start': goal.start_ns / NS_PER_S, 'plan_duration': plan.duration,
            'phases': [{'kind': p.kind, 'start': p.start, 'duration': p.duration,
                        'angle': p.angle, 'peak_rate': p.peak_rate} for p in plan.phases]})

    def _send(self, commands: List[Command]) -> None:
        """Publish timed commands in time order; the first replaces what was sent from then."""
        first = commands[0][0]
        kept = [c for c in self._sent if c[0] < first]
        if self._odom is not None:
            # Of the commands before the latest odometry only the one in force matters.
            odom_ns = self._odom[1]
            before = [c for c in kept if c[0] <= odom_ns]
            kept = before[-1:] + [c for c in kept if c[0] > odom_ns]
        self._sent = kept + list(commands)
        for stamp_ns, u1, u2 in commands:
            self._cmd_pub.publish(accel_command(u1, u2, stamp_ns, self._base_frame))

    def _on_watchdog(self) -> None:
        goal = self._active
        if goal is None:
            return
        since = max(self._odom_wall or 0.0, goal.received_wall)
        if time.monotonic() - since > self._odom_timeout:
            what = 'during the maneuver' if goal.plan is not None else 'before the start'
            # The state is unknown: a zero command replaces what is pending of the schedule
            # (an executor still running it, a command bridge, must not carry it out).
            self._finish(goal, GoalStatus.STATUS_ABORTED,
                         f'no odometry on odom for {self._odom_timeout:g} s {what} '
                         '(simulator or robot stopped?)')

    # -- outputs ---------------------------------------------------------------------------

    def _reject(self, goal: Goal, reason: str) -> None:
        self._history[goal.uuid] = goal
        self._finish(goal, GoalStatus.STATUS_ABORTED, f'rejected: {reason}')

    def _finish(self, goal: Goal, status: int, reason: str,
                errors: Optional[GoalErrors] = None, state: Optional[DiskState] = None,
                replace: bool = True) -> None:
        """
        End a goal: status, result, log; replace its pending schedule unless it succeeded.

        A goal that ends ABORTED or CANCELED while commands of its schedule are still to come
        (a dead plan) gets them replaced (:meth:`_replace_schedule`), so that neither the
        simulator nor a command bridge carries them out; ``replace=False`` when the caller
        brakes instead (preemption).
        """
        goal.status = status
        active = self._active is goal
        if active:
            self._active = None
        if active and replace and status != GoalStatus.STATUS_SUCCEEDED and \
                self._pending(goal):
            self._replace_schedule(f'for the dead plan of goal {goal.id_hex}',
                                   self._loop_brake_ns(goal))
        detail = ''
        if errors is not None:
            detail = (f': position error {errors.position:.3e} m, heading error '
                      f'{errors.heading:.3e} rad ({math.degrees(errors.heading):.3e} deg), '
                      f'rates {errors.rolling_rate:.1e}, {errors.steering_rate:.1e} rad/s')
        text = f'goal {goal.id_hex} {STATUS_NAMES[status]}: {reason}{detail}'
        if status == GoalStatus.STATUS_SUCCEEDED:
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        self._publish_result(goal, reason, self._result_errors(goal, errors, state))
        self._publish_status()

    def _result_errors(self, goal: Goal, errors: Optional[GoalErrors],
                       state: Optional[DiskState]) -> Dict[str, object]:
        """Return the goal_result fields of the end errors and, in feedback, of tracking."""
        extra: Dict[str, object] = {}
        if errors is not None and state is not None:
            extra = {'position_error': errors.position, 'heading_error': errors.heading,
                     'heading_error_deg': math.degrees(errors.heading),
                     'rolling_rate': state.rolling_rate, 'steering_rate': state.steering_rate,
                     'final_position': state.position.tolist(),
                     'final_heading': state.heading.tolist()}
        if self._control == FEEDBACK:
            extra['control'] = FEEDBACK
            extra['corrections'] = goal.corrections
            extra['peak_tracking_error'] = {'position': goal.peak_position_error,
                                            'heading': goal.peak_heading_error}
            error = goal.last_error
            if error is not None:
                extra['last_tracking_error'] = {'along': error.along, 'cross': error.cross,
                                                'position': error.position,
                                                'heading': error.heading}
        return extra

    def _publish_result(self, goal: Goal, reason: str,
                        extra: Optional[Dict[str, object]] = None) -> None:
        result: Dict[str, object] = {
            'goal_id': goal.id_hex, 'goal_stamp': stamp_key(goal.stamp_ns),
            'status': STATUS_NAMES[goal.status], 'reason': reason,
            'goal_position': goal.position.tolist(), 'goal_heading': goal.heading.tolist()}
        result.update(extra or {})
        try:
            text = json.dumps(result, allow_nan=False)
        except ValueError:  # never a NaN or inf on a topic: keep the fields that are finite
            text = json.dumps({k: v for k, v in result.items() if k in (
                'goal_id', 'goal_stamp', 'status', 'reason')})
            self.get_logger().error(f'goal {goal.id_hex}: non-finite numbers left out of '
                                    'goal_result')
        self._result_pub.publish(String(data=text))

    def _publish_status(self) -> None:
        recent = list(self._history.values())[-STATUS_HISTORY:]
        self._history = {g.uuid: g for g in recent}
        self._status_pub.publish(goal_status_array(
            [(g.uuid, g.stamp_ns, g.status) for g in recent]))


def main(args: Optional[List[str]] = None) -> int:
    """Run the planner node (``ros2 run rolling_disk_ros planner``)."""
    return run_node(PlannerNode, 'planner', args)


if __name__ == '__main__':
    sys.exit(main())
