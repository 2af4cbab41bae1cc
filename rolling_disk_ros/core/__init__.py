"""
ROS-free numerical core: surfaces, dynamics (4)-(7), integration, planning, actuation.

Nothing in this package imports rclpy or any ROS message package; a test proves it.
Inputs and outputs are numpy arrays and small frozen dataclasses.
"""

# Importing the modules of the extra surface kinds registers them with make_surface.
from rolling_disk_ros.core import implicit, quadrics, torus  # noqa: F401, I100
