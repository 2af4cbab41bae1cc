"""
Recording runs into rosbag2 bags, reading them back, and their metrics and figures.

``surface_json`` is plain Python (the simulator uses it too); ``reader``, ``analysis`` and
``figures`` need rosbags, numpy and matplotlib but no ROS graph; ``recorder`` needs rclpy.
"""
