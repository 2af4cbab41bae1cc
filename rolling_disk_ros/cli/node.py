"""
``rolling-disk node NAME [--ros-args ...]``: start a node, as ``ros2 run`` does.

``rolling-disk node simulator --ros-args --params-file config/flat.yaml`` runs the same
``main()`` with the same arguments as ``ros2 run rolling_disk_ros simulator --ros-args
--params-file config/flat.yaml`` after a colcon build, and returns its exit code.
"""

import argparse
import importlib

#: The package's nodes (modules of rolling_disk_ros.nodes with a main()).
NODES = ('simulator', 'planner', 'command_bridge')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the node name; everything after it (``--ros-args ...``) goes to the node."""
    parser.add_argument('name', choices=NODES, help='the node to run')
    parser.set_defaults(accepts_extra=True)


def run(args: argparse.Namespace) -> int:
    """Run the node's main() with the pass-through arguments; return its exit code."""
    module = importlib.import_module(f'rolling_disk_ros.nodes.{args.name}')
    return int(module.main([args.name, *args.extra]) or 0)
