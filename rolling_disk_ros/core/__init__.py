"""
ROS-free numerical core: surfaces, dynamics (4)-(7), integration, planning, actuation.

Nothing in this package imports rclpy or any ROS message package; a test proves it.
Inputs and outputs are numpy arrays and small frozen dataclasses.
"""
