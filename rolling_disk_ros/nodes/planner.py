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
import json
import math
import sys
import threading
import time
from typing import Callable, Deque, Dict, List, Optional, Tuple

from action_msgs.msg import GoalStatusArray
from geometry_msgs.msg import AccelStamped, PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import check_position, MotionLimits
from rolling_disk_ros.core.control.goal_life import GoalLife
from rolling_disk_ros.core.control.goal_outcome import Action, AnnounceUntil, CONTROLS, \
    FEEDBACK, Goal, GoalSettings, GoalTolerances, Log, PublishPlan, PublishResult, \
    PublishStatus, PublishTrackingError, RequestPlan, SendCommands
from rolling_disk_ros.core.control.goal_planning import ManeuverPlanner, PlanOutcome
from rolling_disk_ros.core.control.schedule import NS_PER_S, plan_path
from rolling_disk_ros.core.offline.goal_loop import PlannerSettings
from rolling_disk_ros.core.planning.maneuver import PATHS, project_pose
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

#: Period of the steady-clock watchdog (odometry timeout, goals waiting for odometry) [s].
WATCHDOG_PERIOD = 0.05
#: Longest part of a foreign frame_id shown in a rejection [characters].
MAX_FRAME_SHOWN = 40
#: Longest wait for a get_plan query under way when the node is destroyed [s].
QUERY_STOP_TIMEOUT = 5.0

#: The defaults, one definition for the node and the offline goal loop.
_DEFAULTS = PlannerSettings()

PARAMETERS = (
    DISK_RADIUS,
    NodeParameter('goal_position_tolerance', _DEFAULTS.goal_position_tolerance,
                  'largest position error on odom for SUCCEEDED', 'm', 0.0, 1e3),
    NodeParameter('goal_heading_tolerance', _DEFAULTS.goal_heading_tolerance,
                  'largest heading error on odom for SUCCEEDED', 'rad', 0.0, math.pi),
    NodeParameter('rest_rate_tolerance', _DEFAULTS.rest_rate_tolerance,
                  'largest |w_r|, |w_s| that counts as at rest (to start, and to succeed)',
                  'rad/s', 0.0, 1e3),
    NodeParameter('surface_tolerance', _DEFAULTS.surface_tolerance,
                  'largest distance of a goal from the surface that is projected, not rejected',
                  'm', 0.0, 1e3),
    NodeParameter('odom_timeout', _DEFAULTS.odom_timeout,
                  'abort when odom stops for this long (steady clock, so it also fires when '
                  '/clock stops with the simulator)', 's', 1e-3, 3600.0),
    NodeParameter('settle_time', _DEFAULTS.settle_time,
                  'margin after the last phase before the end state is checked', 's', 0.0,
                  60.0),
    NodeParameter('command_lead_time', _DEFAULTS.command_lead_time,
                  'wall-clock margin from publishing commands to the first taking effect; '
                  'under sim time it is scaled by the real-time factor seen on odom', 's', 0.0,
                  60.0),
    NodeParameter('brake_deceleration', _DEFAULTS.brake_deceleration,
                  'largest |u1| and |u2| when braking to rest for a preempting goal',
                  'rad/s^2', 1e-3, 1e6),
    NodeParameter('path', _DEFAULTS.path,
                  'rolling path: geodesic (shortest, pure rolling) or plane_section (the '
                  "paper's section of the surface, steered while rolling)", read_only=True),
    NodeParameter('section_segments', _DEFAULTS.section_segments,
                  'with path plane_section: commands per half of the rolling phase (the end '
                  'error falls as their number squared: 7e-5 m on the cylinder example at 200)',
                  '', 1, 2000, read_only=True),
    NodeParameter('control', FEEDBACK,
                  "open_loop: the paper's schedule, sent once; feedback: corrected commands at "
                  'control_rate towards the plan, then final corrections', read_only=True),
    NodeParameter('control_rate', _DEFAULTS.control_rate, 'rate of the feedback commands', 'Hz',
                  1.0, 1e3, read_only=True),
    NodeParameter('control_lead_time', _DEFAULTS.control_lead_time,
                  'feedback: margin from computing a command to its taking effect (in sim '
                  "seconds under sim time: the simulator's sim time waits for the commands)",
                  's', 0.0, 10.0),
    NodeParameter('control_settle_time', _DEFAULTS.control_settle_time,
                  'feedback: how long the loop keeps regulating towards the goal after the '
                  "plan's end, before braking to rest", 's', 0.0, 60.0),
    NodeParameter('max_corrections', _DEFAULTS.max_corrections,
                  'feedback: new maneuvers planned from where the disk rests outside the goal '
                  'tolerances, at most', '', 0, 100),
    MAX_ROLL_RATE,
    MAX_STEER_RATE,
    MAX_ACCELERATION,
    COMMAND_HORIZON,
    ODOM_FRAME_ID,
    BASE_FRAME_ID,
)


class PlannerNode(Node):
    """Plans rest-to-rest maneuvers and watches them happen on odom."""

    def __init__(self) -> None:
        super().__init__('planner')
        self._surface = declare_surface(self)
        p = declare_parameters(self, PARAMETERS, on_change=self._apply_parameters)
        self._radius = float(p['disk_radius'])
        path = str(p['path'])
        if path not in PATHS:
            raise InvalidParameterError('path', path, ' | '.join(PATHS))
        self._control = str(p['control'])
        if self._control not in CONTROLS:
            raise InvalidParameterError('control', self._control, ' | '.join(CONTROLS))
        control_period_ns = max(1, round(NS_PER_S / float(p['control_rate'])))
        # None: phase_time auto, the shortest T the robot's limits allow (docs/command_bridge.md).
        self._phase_time = declare_phase_time(self)
        robot = None if self._phase_time is not None \
            else declare_robot(self, self._radius)
        self._phase_time_margin = None if robot is None \
            else float(declare_parameter(self, PHASE_TIME_MARGIN))
        self._odom_frame = str(p['odom_frame_id'])
        self._base_frame = str(p['base_frame_id'])
        planner = ManeuverPlanner(self._surface, self._radius, path, int(p['section_segments']),
                                  self._phase_time, robot, self._phase_time_margin)
        # Every decision about the goals is the goal life's; this node turns messages into its
        # events and its actions into messages, and computes the plans it asks for.
        self._life = GoalLife(planner, self._settings(p), self._control, control_period_ns,
                              bool(self.get_parameter('use_sim_time').value))
        self._throttle = LogThrottle()
        # Planning runs on a worker thread (one at a time), off the executor: odometry, /clock,
        # goals and status are served meanwhile. Its results come back through a guard
        # condition, and the goal life is only touched on the executor's thread.
        self._planned: Deque[Tuple[Goal, Optional[PlanOutcome], Optional[Exception]]] = deque()
        self._planned_signal = self.create_guard_condition(self._on_planned)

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
            self.create_timer(control_period_ns / NS_PER_S, self._on_control)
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

    @staticmethod
    def _settings(p: Dict[str, object]) -> GoalSettings:
        """Return the goal life's settings from the parameters' values."""
        def ns(name: str) -> int:
            return round(float(p[name]) * NS_PER_S)
        return GoalSettings(
            GoalTolerances(float(p['goal_position_tolerance']),
                           float(p['goal_heading_tolerance']), float(p['rest_rate_tolerance'])),
            float(p['surface_tolerance']), float(p['odom_timeout']), ns('settle_time'),
            ns('command_lead_time'), float(p['brake_deceleration']),
            MotionLimits(float(p['max_roll_rate']), float(p['max_steer_rate']),
                         float(p['max_acceleration'])),
            ns('command_horizon'), ns('control_lead_time'), ns('control_settle_time'),
            int(p['max_corrections']))

    def _apply_parameters(self, p: Dict[str, object]) -> None:
        """Take the parameters that may change while the node runs (``ros2 param set``)."""
        self._life.settings = self._settings(p)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- inputs ----------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        try:
            state = state_from_odometry(msg, self._radius)
            stamp_ns = valid_stamp_ns(msg.header.stamp)
        except ValueError as error:
            if self._throttle.due('odom'):
                self.get_logger().error(f'odom ignored: {error}')
            return
        self._act(self._life.odometry(state, stamp_ns, self._now_ns(), time.monotonic_ns()))

    def _on_control(self) -> None:
        self._act(self._life.tick(self._now_ns(), time.monotonic_ns()))

    def _on_watchdog(self) -> None:
        self._act(self._life.watchdog(self._now_ns(), time.monotonic_ns()))

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            stamp_ns, bad_stamp = valid_stamp_ns(msg.header.stamp), ''
        except ValueError as error:  # the goal is known by its arrival time then
            stamp_ns, bad_stamp = 0, str(error)
        now_ns, wall_ns = self._now_ns(), time.monotonic_ns()
        goal = self._life.new_goal(stamp_ns or now_ns, wall_ns)
        frame = msg.header.frame_id
        if bad_stamp:
            reason = bad_stamp
        elif frame not in ('', self._odom_frame):
            shown = frame if len(frame) <= MAX_FRAME_SHOWN else frame[:MAX_FRAME_SHOWN] + '...'
            reason = f'unknown frame {shown!r}: goals must be in {self._odom_frame!r}'
        else:
            if frame == '':
                self.get_logger().warning(f'goal_pose has an empty frame_id: taken as '
                                          f'{self._odom_frame!r}')
            try:
                position, heading = pose_to_core(msg.pose)
            except ValueError as error:
                reason = str(error)
            else:
                self._act(self._life.goal(goal, position, heading, now_ns, wall_ns))
                return
        self._act(self._life.reject(goal, reason, now_ns, wall_ns))

    def _on_planned(self) -> None:
        """Hand the plans computed on the worker thread to the goal life."""
        while self._planned:
            goal, outcome, error = self._planned.popleft()
            self._act(self._life.planned(goal, outcome, error, self._now_ns(),
                                         time.monotonic_ns()))

    def _plan_on_worker(self, goal: Goal, compute: Callable[[], PlanOutcome]) -> None:
        """Run on the worker thread: compute, queue the outcome, wake the executor."""
        try:
            self._planned.append((goal, compute(), None))
        except Exception as error:  # noqa: B902 - every failure becomes the goal's reason
            self._planned.append((goal, None, error))
        try:
            self._planned_signal.trigger()
        except Exception:  # noqa: B902 - the node was destroyed meanwhile (shutdown)
            pass

    # -- get_plan --------------------------------------------------------------------------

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
        life = self._life
        try:
            tolerance = float(request.tolerance)
            if not (math.isfinite(tolerance) and tolerance >= 0.0):
                raise ValueError(f'tolerance {tolerance!r} m: a finite number >= 0')
            tolerance = tolerance or life.settings.surface_tolerance
            x0, gamma0 = self._query_start(request.start, tolerance)
            xf, gammaf = self._query_pose(request.goal, 'goal', tolerance)
            outcome = life.planner.planning(x0, gamma0, xf, gammaf, tolerance,
                                            life.settings.limits)()
            life.check_plan(outcome.plan)
        except (ValueError, PlanningError) as error:
            self.get_logger().error(f'get_plan: no plan: {error}')
            return response
        except Exception as error:  # noqa: B902 - a bug in the core: say it, answer empty
            self.get_logger().error(f'get_plan: no plan: internal error '
                                    f'{type(error).__name__}: {error}')
            return response
        plan, note = outcome.plan, outcome.note
        response.plan = path_from_samples(self._surface, *plan_path(plan),
                                          life.command_base_ns(self._now_ns()),
                                          self._odom_frame)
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
        return self._life.latest_odometry(time.monotonic_ns())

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

    # -- outputs ---------------------------------------------------------------------------

    def _act(self, actions: List[Action]) -> None:
        """Carry out the goal life's actions, in order."""
        for action in actions:
            if isinstance(action, SendCommands):
                for stamp_ns, u1, u2 in action.commands:
                    self._cmd_pub.publish(accel_command(u1, u2, stamp_ns, self._base_frame))
            elif isinstance(action, AnnounceUntil):
                self._until_pub.publish(ClockMessage(clock=ns_to_time(action.stamp_ns)))
            elif isinstance(action, PublishTrackingError):
                try:
                    self._error_pub.publish(tracking_error_message(
                        action.error, action.stamp_ns, self._base_frame))
                except ValueError as failure:
                    if self._throttle.due('tracking_error'):
                        self.get_logger().error(f'tracking_error not published: {failure}')
            elif isinstance(action, Log):
                if not action.throttle or self._throttle.due(action.throttle):
                    self._log(action)
            elif isinstance(action, PublishResult):
                self._publish_result(action.goal, action.reason, action.extra)
            elif isinstance(action, PublishStatus):
                self._status_pub.publish(goal_status_array(list(action.goals)))
            elif isinstance(action, PublishPlan):
                self._publish_plan(action)
            elif isinstance(action, RequestPlan):
                threading.Thread(target=self._plan_on_worker, args=(action.goal, action.compute),
                                 name=f'plan {action.goal.id_hex}', daemon=True).start()

    def _log(self, line: Log) -> None:
        # One call site per severity: rclpy refuses another severity from the same call site.
        if line.level == 'info':
            self.get_logger().info(line.text)
        elif line.level == 'warning':
            self.get_logger().warning(line.text)
        else:
            self.get_logger().error(line.text)

    def _publish_plan(self, action: PublishPlan) -> None:
        """Publish the plan's path, markers and joint trajectory."""
        goal = action.goal
        path = path_from_samples(self._surface, *plan_path(action.plan), action.start_ns,
                                 self._odom_frame)
        self._path_pub.publish(path)
        self._markers_pub.publish(plan_markers(self._surface, self._radius, path,
                                               goal.position, goal.heading))
        self._trajectory_pub.publish(joint_trajectory_from_plan(action.plan, action.start_ns,
                                                                self._base_frame))

    def _publish_result(self, goal: Goal, reason: str, extra: Dict[str, object]) -> None:
        result: Dict[str, object] = {
            'goal_id': goal.id_hex, 'goal_stamp': stamp_key(goal.stamp_ns),
            'status': STATUS_NAMES[goal.status], 'reason': reason,
            'goal_position': goal.position.tolist(), 'goal_heading': goal.heading.tolist()}
        result.update(extra)
        try:
            text = json.dumps(result, allow_nan=False)
        except ValueError:  # never a NaN or inf on a topic: keep the fields that are finite
            text = json.dumps({k: v for k, v in result.items() if k in (
                'goal_id', 'goal_stamp', 'status', 'reason')})
            self.get_logger().error(f'goal {goal.id_hex}: non-finite numbers left out of '
                                    'goal_result')
        self._result_pub.publish(String(data=text))


def main(args: Optional[List[str]] = None) -> int:
    """Run the planner node (``ros2 run rolling_disk_ros planner``)."""
    return run_node(PlannerNode, 'planner', args)


if __name__ == '__main__':
    sys.exit(main())
