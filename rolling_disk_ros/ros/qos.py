"""
QoS profiles of the package's topics (the ROS 2 tools' defaults: reliable, depth 10).

Everything is reliable, so rviz, rqt, ``ros2 topic echo`` and ``ros2 bag record`` (all
reliable by default) connect; status topics are also transient-local ("latched") so that a
late subscriber gets the last one.
"""

from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, \
    ReliabilityPolicy

#: Streams: odom, pose, joint_states, cmd_accel, goal_pose, initialpose.
STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
#: A whole command schedule is published at once: keep all of it (a plane_section plan has
#: about 4000 commands).
COMMANDS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: The last value of a state topic (goal_status, plan, plan_trajectory) for late joiners.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: goal_result keeps the last few outcomes for late joiners.
RESULTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as the simulator publishes it (rclpy's time source subscribes best effort, depth 1).
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
#: Liveliness lease of goal_status [s]: the middleware asserts it for the planner on its own
#: threads (so a long planning computation does not interrupt it), and a goal client is told
#: when it is missed: the planner is gone (killed, or its machine lost). Long enough that a
#: loaded machine does not miss it while the planner runs.
PLANNER_LEASE = 2.0
#: goal_status as the planner offers it: latched, with a liveliness lease.
GOAL_STATUS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         liveliness=LivelinessPolicy.AUTOMATIC,
                         liveliness_lease_duration=Duration(seconds=PLANNER_LEASE))
#: goal_status as a goal client follows it: told when the planner stops being alive (the lease
#: it requests must not be shorter than the one offered).
GOAL_STATUS_WATCH = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL,
                               liveliness=LivelinessPolicy.AUTOMATIC,
                               liveliness_lease_duration=Duration(seconds=PLANNER_LEASE))
#: /tf as tf2_ros's TransformBroadcaster publishes it (DynamicBroadcasterQoS).
TF = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE)
#: markers: every writer keeps its last MarkerArray (the surface mesh, the disk, the plan) for
#: late joiners such as an RViz started afterwards (its display set to Transient Local).
MARKERS = LATCHED

#: Event callbacks of the simulator's publishers: none. By default rclpy gives every publisher
#: two QoS-event handlers (incompatible QoS, incompatible type), and its executor checks each
#: one at every wake-up: a fifth of the simulator's idle CPU for a warning that the subscriber
#: with the incompatible QoS gives as well.
QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
