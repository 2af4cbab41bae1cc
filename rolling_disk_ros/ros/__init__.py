"""ROS 2 adapters: message conversions, node parameters, QoS profiles and the node runner."""
