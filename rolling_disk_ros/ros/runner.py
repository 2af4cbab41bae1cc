"""
Running a node from ``main()``: spin, shut down cleanly, turn bad parameters into one line.

``run_node(SimulatorNode, args)`` is what every node's ``main`` does: initialise rclpy with the
command-line arguments (``--ros-args ...``), build the node, spin until Ctrl-C or an external
shutdown, then destroy it (the Jazzy pattern). A parameter refused at start-up
(:class:`~rolling_disk_ros.core.errors.InvalidParameterError`) is printed as one line
``<program>: invalid <parameter>: <value> (allowed: ...)`` on stderr, without a traceback, and
the exit code is 1.
"""

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rolling_disk_ros.core.errors import InvalidParameterError

#: Exit code of a node refused at start-up.
EXIT_BAD_PARAMETER = 1


def run_node(factory: Callable[[], Node], program: str,
             args: Optional[List[str]] = None) -> int:
    """Initialise rclpy, build ``factory()``, spin it; return the process exit code."""
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except InvalidParameterError as error:
        print(f'{program}: {error}', file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # Ctrl-C shuts the context down under a running callback, whose next publish fails.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
