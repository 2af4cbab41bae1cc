"""
Running a node from ``main()``: spin, shut down cleanly, turn bad start-up input into one line.

``run_node(SimulatorNode, 'simulator', args)`` is what every node's ``main`` does: initialise
rclpy with the command-line arguments (``--ros-args ...``), build the node, warn once about
parameter overrides addressed to it that it does not declare
(:func:`~rolling_disk_ros.ros.parameters.warn_undeclared`), spin until SIGINT, SIGTERM or an
external shutdown, then destroy it (the Jazzy pattern). Stopped by a signal, the node exits
with code 0 and no traceback (rclpy's handlers shut the context down for both signals; an
exception raised by a callback or the constructor because the context went away meanwhile is
part of that stop, not an error).

One line on stderr, no traceback, for what is wrong at start-up:

- a parameter refused (:class:`~rolling_disk_ros.core.base.errors.InvalidParameterError`):
  ``<program>: invalid <parameter>: <value> (allowed: ...)``, exit code
  :data:`EXIT_BAD_PARAMETER`;
- ROS arguments rcl cannot parse (``-r __ns:=//bad``) or a node name or namespace it refuses:
  ``<program>: invalid ROS arguments: ...``, exit code :data:`EXIT_BAD_ARGUMENTS`.
"""

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger_level, LoggingSeverity, set_logger_level
from rclpy.node import Node

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.ros.parameters import warn_undeclared

#: Exit code of a node refused at start-up for a parameter.
EXIT_BAD_PARAMETER = 1
#: Exit code for ROS arguments that cannot be parsed (argparse's code for bad usage).
EXIT_BAD_ARGUMENTS = 2
#: What rcl appends to a parse error after the useful part.
_RCL_DETAIL = '. Error:'


class RosArgumentsError(ValueError):
    """The ``--ros-args`` part of a command line is not valid; the message is one line."""


def _one_line(error: Exception) -> str:
    text = str(error).replace('failed to initialize rcl: ', '')
    return text.split(_RCL_DETAIL, 1)[0].splitlines()[0] if text else type(error).__name__


def init(args: Optional[List[str]] = None, **kwargs) -> None:
    """
    Initialise rclpy with ``args`` (and ``kwargs``); refuse a bad ``--ros-args`` in one line.

    Raises
    ------
    RosArgumentsError
        With rcl's reason in one line (``Couldn't parse remap rule: '-r __ns:=//bad'``).

    """
    # rcl logs its own two lines about a bad argument before it fails: the error says it all.
    level = get_logger_level('rcl')
    set_logger_level('rcl', LoggingSeverity.FATAL)
    try:
        rclpy.init(args=args, **kwargs)
    except RCLError as error:
        raise RosArgumentsError(f'invalid ROS arguments: {_one_line(error)}') from None
    finally:
        set_logger_level('rcl', level)


def create_node(factory: Callable[[], Node]) -> Node:
    """
    Return ``factory()``; a node name or namespace that rcl refuses raises RosArgumentsError.

    Raises
    ------
    RosArgumentsError
        The name or namespace (after remapping) is not valid.

    """
    try:
        return factory()
    except (InvalidNamespaceException, InvalidNodeNameException) as error:
        raise RosArgumentsError(f'invalid ROS arguments: {_one_line(error)}') from None


def run_node(factory: Callable[[], Node], program: str,
             args: Optional[List[str]] = None) -> int:
    """Initialise rclpy, build ``factory()``, spin it; return the process exit code."""
    command_line = list(sys.argv if args is None else args)
    try:
        init(args)
    except RosArgumentsError as error:
        print(f'{program}: {error}', file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    node = None
    try:
        node = create_node(factory)
        warn_undeclared(node, command_line)
        rclpy.spin(node)
    except InvalidParameterError as error:
        print(f'{program}: {error}', file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except RosArgumentsError as error:
        print(f'{program}: {error}', file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: B902 - see below
        # A signal shuts the context down under a running callback (or the constructor),
        # whose next call into rcl fails: that is the stop asked for, not an error.
        if rclpy.ok():
            raise
    finally:
        _close(node)
    return 0


def _close(node: Optional[Node]) -> None:
    """Destroy the node and shut rclpy down; a second Ctrl-C meanwhile does not interrupt."""
    while True:
        try:
            if node is not None:
                node.destroy_node()
                node = None
            rclpy.try_shutdown()
            return
        except KeyboardInterrupt:
            continue
