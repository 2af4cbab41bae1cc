"""Simulate, plan and drive a magnetic-adhesion rolling disk robot with ROS 2."""
