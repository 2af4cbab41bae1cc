"""
The live graph from outside: its nodes started as processes, and a node that watches them.

``processes`` is plain Python (subprocess, no rclpy): the environment that keeps every process
on this machine, starting, checking and stopping them (the demo, the soak and the benches
start their graphs with it); ``watcher`` is the demo's rclpy node.
"""
