"""
QoS profiles of the package's topics (reference/ros2_ecosystem.md, section 4).

Everything is reliable, so rviz, rqt, ``ros2 topic echo`` and ``ros2 bag record`` (all
reliable by default) connect; status topics are also transient-local ("latched") so that a
late subscriber gets the last one.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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
#: /tf as tf2_ros's TransformBroadcaster publishes it (DynamicBroadcasterQoS).
TF = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE)
#: markers: every writer keeps its last MarkerArray (the surface mesh, the disk, the plan) for
#: late joiners such as an RViz started afterwards (its display set to Transient Local).
MARKERS = LATCHED
