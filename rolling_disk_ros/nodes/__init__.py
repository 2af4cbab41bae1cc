"""The package's ROS 2 nodes: simulator, planner and command_bridge (thin, over the core)."""
