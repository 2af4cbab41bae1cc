r"""
``rolling-disk record``: record topics into a rosbag2 bag (MCAP, metadata version 9).

Examples::

    rolling-disk record -o run1                      # everything the package's nodes publish
    rolling-disk record -o run2 odom cmd_accel --duration 30
    rolling-disk record -o run3 --all --params-file config/sphere.yaml \
        --ros-args -r __ns:=/robot1

Stops on Ctrl-C, SIGTERM or after ``--duration`` and always leaves a bag that opens; flushes
the bag to disk every second, so a recorder killed with SIGKILL loses at most that (the reader
recovers the rest, see :mod:`rolling_disk_ros.bags.recovery`).
"""

import argparse
from pathlib import Path
import signal
import sys
import time

from rolling_disk_ros.cli.arguments import finite_float, parameter_assignment
from rolling_disk_ros.config_files import read_parameters
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.surfaces import surface_kinds

#: Seconds between two looks at the graph for new topics.
DISCOVERY_PERIOD = 0.25
#: Longest wait of one executor turn [s]; bounds the reaction to a stop request.
SPIN_TIMEOUT = 0.05
#: On stop, keep taking queued messages until a wait this long [s] brings none ...
DRAIN_QUIET = 0.2
#: ... but no longer than this [s].
DRAIN_MAX = 10.0
#: Seconds between two flushes of the bag to disk: what a killed recorder can lose at most.
FLUSH_PERIOD = 1.0
#: What --help says about crashes (measured with bench/bench_record.py --kill, docs/bags.md).
CRASH_NOTE = (
    'Ctrl-C, SIGTERM and --duration close the bag (exit code 0). The bag is flushed to disk '
    f'every {FLUSH_PERIOD:g} s (MCAP: the chunk being filled is closed and synced; SQLite3: '
    'a commit) and metadata.yaml is written at the start, so a recorder killed with SIGKILL '
    'or a power cut loses at most the last second and what the middleware still queued '
    '(measured: 1 to 30 messages of 100 Hz odometry, 0.01 to 0.30 s); analyze and the reader '
    'recover the rest, every message of the complete chunks.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``record``."""
    parser.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record, relative to the namespace (default: everything '
                        "the package's nodes publish)")
    parser.add_argument('-o', '--output', required=True, help='bag directory to create')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic')
    parser.add_argument('--duration', type=finite_float, metavar='S',
                        help='stop after S seconds (wall clock)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                        help='storage plugin (default mcap, as ros2 bag on Jazzy)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='stamp messages with /clock time instead of the receive time')
    parser.add_argument('--surface', choices=surface_kinds(),
                        help="store this surface in the bag's metadata (for analyze)")
    parser.add_argument('--param', type=parameter_assignment, action='append', default=[],
                        metavar='NAME=VALUE', help='surface parameter, repeatable')
    parser.add_argument('--params-file', help='ROS 2 parameter file whose surface.* to store')
    parser.epilog = CRASH_NOTE
    parser.set_defaults(accepts_extra=True)


def _fail(message: str) -> int:
    print(f'rolling-disk record: {message}', file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Record until stopped; return 0, or 2 for bad arguments."""
    from rolling_disk_ros.bags.analysis import DISK_RADIUS_KEY
    from rolling_disk_ros.bags.surface_json import (CUSTOM_DATA_KEY, surface_from_options,
                                                    surface_to_json)
    if args.all and args.topics:
        return _fail('give topics or --all, not both')
    if args.duration is not None and args.duration <= 0.0:
        return _fail(f'--duration must be > 0, got {args.duration}')
    output = Path(args.output)
    if output.exists():
        return _fail(f'{output} exists already; choose a new bag name')
    try:
        surface = surface_from_options(args.surface, args.param, args.params_file)
    except (InvalidParameterError, OSError) as exc:
        return _fail(str(exc))
    custom_data = {CUSTOM_DATA_KEY: surface_to_json(surface)} if surface else {}
    if args.params_file:
        radius = read_parameters(Path(args.params_file)).get('disk_radius')
        if radius is not None:
            custom_data[DISK_RADIUS_KEY] = repr(float(radius))
    ros_args = list(args.extra)
    if ros_args and ros_args[0] != '--ros-args':
        return _fail(f'unrecognized arguments: {" ".join(ros_args)}')
    return record(output, args.topics or None, args.all, args.duration, args.storage,
                  args.use_sim_time, custom_data, ros_args)


def record(output, topics, record_all, duration, storage, use_sim_time, custom_data,
           ros_args) -> int:
    """Run the recorder node until a signal or the duration; always close the bag."""
    stop = []
    previous = {sig: signal.signal(sig, lambda *_: stop.append(True))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from rosbags.rosbag2 import StoragePlugin

    from rolling_disk_ros.bags.recorder import Recorder

    rclpy.init(args=['rolling-disk-record', *ros_args],
               signal_handler_options=SignalHandlerOptions.NO)
    recorder = None
    try:
        recorder = Recorder(
            output, topics, record_all, custom_data,
            StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3,
            parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)])
        executor = SingleThreadedExecutor()
        executor.add_node(recorder)
        start = time.monotonic()
        next_discovery = start
        next_flush = start + FLUSH_PERIOD
        while not stop:
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if now >= next_discovery:
                recorder.discover()
                recorder.report_matches()
                next_discovery = now + DISCOVERY_PERIOD
            if now >= next_flush:
                recorder.flush()
                next_flush = now + FLUSH_PERIOD
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        # Take what was published before the stop and is still queued: until every topic is
        # caught up with the stop, or a wait of DRAIN_QUIET brought nothing (a wait, not the
        # time since the last message: a recorder starved of CPU has its queues full when it
        # runs again), or DRAIN_MAX passed.
        stop_ns = time.time_ns()
        drain_end = time.monotonic() + DRAIN_MAX
        while time.monotonic() < drain_end and not recorder.caught_up(stop_ns):
            taken = recorder.total
            waited = time.monotonic()
            executor.spin_once(timeout_sec=DRAIN_QUIET)
            waited = time.monotonic() - waited
            if recorder.total == taken and waited >= DRAIN_QUIET:
                break
    finally:
        if recorder is not None:
            recorder.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(f'wrote {output}: {recorder.total} messages on {len(recorder.counts)} topics',
          file=sys.stderr)
    for name, count in sorted(recorder.counts.items()):
        print(f'  {name}: {count}', file=sys.stderr)
    return 0
