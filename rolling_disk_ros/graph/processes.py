"""
Starting a graph's nodes as processes that talk only to this machine, and stopping them.

Every process gets :func:`localhost_environment`: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
a ``ROS_DOMAIN_ID`` of its own unless one is set, none of the variables that would send
discovery elsewhere (:data:`UNSAFE_VARIABLES`), and this package on ``PYTHONPATH``. A
:class:`Process` runs in a session of its own (a Ctrl-C at the terminal reaches only the
launcher), its output in ``LOG_DIR/NAME.log`` (or discarded); it stops with SIGINT (a clean
shutdown, a closed bag) and, after :data:`STOP_TIMEOUT`, SIGKILL to its process group.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
from typing import Dict, Iterable, List, Mapping, Optional, Sequence

#: Environment variables that would send discovery elsewhere than this machine.
UNSAFE_VARIABLES = ('ROS_LOCALHOST_ONLY', 'ROS_STATIC_PEERS', 'ROS_DISCOVERY_SERVER',
                    'FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: Wall seconds a process gets to exit after SIGINT before it is killed.
STOP_TIMEOUT = 20.0
#: The name of the recorder's process: :func:`stop_graph` stops it first.
RECORDER = 'recorder'


class GraphError(RuntimeError):
    """A graph cannot go on (a process exited, it did not come up in time); one-line message."""


def localhost_environment() -> Dict[str, str]:
    """Return the environment for a graph's processes: localhost discovery, own domain."""
    env = dict(os.environ)
    for name in UNSAFE_VARIABLES:
        env.pop(name, None)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    env['PYTHONUNBUFFERED'] = '1'
    package_root = str(Path(__file__).resolve().parent.parent.parent)
    env['PYTHONPATH'] = os.pathsep.join(
        [package_root] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return env


def keep_on_this_machine(env: Mapping[str, str]) -> None:
    """
    Give this process's own environment the discovery range and domain of ``env``.

    The middleware reads them when rclpy creates a context, so call this before
    ``rclpy.init``; the variables of :data:`UNSAFE_VARIABLES` are removed too.
    """
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    for name in UNSAFE_VARIABLES:
        os.environ.pop(name, None)


def cli_argv(*args: str) -> List[str]:
    """Return the command line of ``rolling-disk ARGS`` run by this Python."""
    return [sys.executable, '-m', 'rolling_disk_ros.cli.main', *args]


def node_argv(name: str, ros_args: Sequence[str]) -> List[str]:
    """Return ``rolling-disk node NAME --ros-args ROS_ARGS`` (as ``ros2 run`` starts it)."""
    return cli_argv('node', name, '--ros-args', *ros_args)


def record_argv(bag: Path, config: Path, topics: Iterable[str] = ()) -> List[str]:
    """Return ``rolling-disk record -o BAG --params-file CONFIG TOPICS``."""
    return cli_argv('record', '-o', str(bag), '--params-file', str(config), *topics)


def parameter_overlay(values: Mapping[str, Mapping[str, object]]) -> Dict[str, object]:
    """
    Return a parameter file's document of ``{section: {name: value}}``, empty sections left out.

    A section is a node's (``/**/planner``): a node-specific section of a config beats a
    ``-p`` override, so a launcher's own settings go in a second file of such sections.
    """
    return {node: {'ros__parameters': dict(v)} for node, v in values.items() if v}


class Process:
    """A background process of a graph, its output in a log file (or discarded)."""

    def __init__(self, name: str, argv: List[str], env: Mapping[str, str],
                 log_dir: Optional[Path]) -> None:
        self.name = name
        #: ``LOG_DIR/NAME.log``; None when the output is discarded (``log_dir`` None).
        self.log_path = None if log_dir is None else Path(log_dir) / f'{name}.log'
        self._interrupted = False
        if self.log_path is None:
            self.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          env=dict(env), start_new_session=True)
            return
        with open(self.log_path, 'wb') as log:
            self.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log,
                                          stderr=subprocess.STDOUT, env=dict(env),
                                          start_new_session=True)

    @property
    def pid(self) -> int:
        """Return its process id."""
        return self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        """Return its exit code (negative: the signal that ended it), None while it runs."""
        return self.popen.poll()

    def running(self) -> bool:
        """Whether it has not exited yet."""
        return self.popen.poll() is None

    def last_line(self) -> str:
        """Return the last line of its log (why it stopped, usually)."""
        if self.log_path is None:
            return '(output discarded)'
        lines = self.log_path.read_text(errors='replace').strip().splitlines()
        return lines[-1] if lines else '(no output)'

    def interrupt(self) -> None:
        """Send SIGINT once, if it runs (a second one could interrupt its shutdown)."""
        if self.running() and not self._interrupted:
            self.popen.send_signal(signal.SIGINT)
            self._interrupted = True

    def wait(self, timeout: float = STOP_TIMEOUT) -> Optional[int]:
        """Wait up to ``timeout`` s, then SIGKILL its process group; return the exit code."""
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()
        return self.popen.returncode

    def stop(self, timeout: float = STOP_TIMEOUT) -> Optional[int]:
        """SIGINT, wait, then SIGKILL its process group; return the exit code."""
        self.interrupt()
        return self.wait(timeout)


def stop_all(processes: Iterable[Process], timeout: float = STOP_TIMEOUT) -> List[Optional[int]]:
    """SIGINT every process at once, then wait for each (SIGKILL after ``timeout``); codes."""
    processes = list(processes)
    for process in processes:
        process.interrupt()
    return [process.wait(timeout) for process in processes]


def stop_graph(processes: Mapping[str, Process],
               timeout: float = STOP_TIMEOUT) -> Dict[str, Optional[int]]:
    """
    Stop a graph's processes one after the other, the :data:`RECORDER` first; return the codes.

    The recorder goes first, so that its bag closes with what the others published until then.
    """
    order = sorted(processes, key=lambda name: name != RECORDER)
    return {name: processes[name].stop(timeout) for name in order}


def check_running(processes: Mapping[str, Process], hints: Mapping[str, str]) -> None:
    """
    Raise :class:`GraphError` naming the first process that exited, with its last log line.

    ``hints`` (by process name) end the message: what to do about that process.
    """
    for name, process in processes.items():
        if not process.running():
            raise GraphError(f'{name} exited with code {process.returncode}: '
                             f'{process.last_line()} (log: {process.log_path}'
                             f'{hints.get(name, "")})')
