"""Unit constants shared by the package (ROS stamps are integer nanoseconds)."""

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
