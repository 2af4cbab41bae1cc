"""
The closed loops run without ROS, as the live graph runs them.

The kinematic loop, the loop through the bridge's law and the dynamic plant, the live graph's
timing (planner ticks, bridge periods, odometry) reproduced offline, and the planner node's goal
life itself driven offline (:mod:`~rolling_disk_ros.core.offline.goal_loop`: odometry, control
ticks and plans handed to :class:`~rolling_disk_ros.core.control.goal_life.GoalLife`, its
commands applied to a plant), so that offline and live agree by construction.
"""
