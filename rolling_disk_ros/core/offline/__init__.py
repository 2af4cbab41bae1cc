"""
The closed loops run without ROS, as the live graph runs them.

The kinematic loop, the loop through the bridge's law and the dynamic plant, and the live
graph's timing (planner ticks, bridge periods, odometry) reproduced offline.
"""
