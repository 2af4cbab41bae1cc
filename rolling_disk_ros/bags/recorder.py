"""
A recorder node writing serialized messages, as they arrive, into a rosbag2 MCAP bag.

What ``ros2 bag record`` does, in the pip environment: raw (CDR) subscriptions, no
deserialization, straight into a ``rosbags`` writer in MCAP storage with metadata version 9,
each topic with its message definition, RIHS01 type hash and the QoS its publishers offer.

Nothing is lost at 1 kHz: every subscription is reliable (unless a publisher only offers best
effort) with a deep queue, so the middleware buffers what the executor has not taken yet, and
a callback does nothing but append bytes to the current MCAP chunk. Topics are discovered
from the graph, including ones that appear after recording started. :meth:`Recorder.close`
always writes the summary and ``metadata.yaml``, so a stopped recording is a valid bag.

Crashes: ``metadata.yaml`` is written early (custom_data included) and :meth:`Recorder.flush`,
called every second by ``rolling-disk record``, puts the chunk being filled on disk, so a
recorder killed with SIGKILL (or a power cut) loses at most the last second; the reader
recovers the rest (:mod:`rolling_disk_ros.bags.recovery`).
"""

import importlib
import json
import os
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Set, Tuple

from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rolling_disk_ros.core.base.units import NS_PER_S
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import String
import yaml

#: Topics the package's nodes publish (relative to the namespace unless absolute): the default.
DEFAULT_TOPICS = (
    'odom', 'pose', 'joint_states', 'cmd_accel', 'plan', 'plan_trajectory', 'goal_pose',
    'goal_status', 'goal_result', 'initialpose', 'effort_controller/commands',
    'magnet/current', 'magnet/force', 'e_stop', 'surface_description', '/diagnostics', '/clock',
    'markers', '/tf', 'tracking_error', 'ground_truth', 'disturbance',
)
#: Messages the middleware buffers per topic while the executor is busy (10 s at 1 kHz).
QUEUE_DEPTH = 10000
#: rosbag2 metadata version written (what Jazzy's ros2 bag writes).
BAG_VERSION = 9
#: A topic with no message while the others had this many each (per subscription) is quiet.
QUIET_TURNS = 3
#: The recorder's node name.
NODE_NAME = 'rolling_disk_recorder'
#: Private latched topic: JSON {topic: publishers matched by the recorder's subscription}.
MATCHED_TOPIC = '~/matched'


def _qos_time(duration) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), NS_PER_S)
    return QosTime(sec, nsec)


def bag_qos(profile: QoSProfile) -> Qos:
    """Convert an rclpy QoS profile (as the graph reports it) to the rosbags metadata form."""
    return Qos(
        QosHistory[profile.history.name],
        int(profile.depth),
        QosReliability[profile.reliability.name],
        QosDurability[profile.durability.name],
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness[profile.liveliness.name],
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """
    Return the subscription QoS matching every offer, as rosbag2 adapts it, with a deep queue.

    Reliable unless some publisher is best effort; transient local only if every publisher
    is (so latched topics recorded late still deliver their last message).
    """
    reliable = all(p.reliability != ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def write_early_metadata(writer: Writer) -> None:
    """
    Write a first ``metadata.yaml`` into a just opened bag: format, storage, custom_data.

    It has no topics and an empty ``files`` list (what marks it as written early: a closed bag
    lists its files); :meth:`rosbags.rosbag2.Writer.close` replaces it with the full one. If
    the recorder is killed, the reader recovers the messages from the storage and keeps this
    file's custom_data (the surface).
    """
    information = {
        'version': BAG_VERSION,
        'storage_identifier': writer.storage_plugin.name.lower(),
        'relative_file_paths': [writer.storage.path.name],
        'duration': {'nanoseconds': 0},
        'starting_time': {'nanoseconds_since_epoch': 0},
        'message_count': 0,
        'topics_with_message_count': [],
        'compression_format': '',
        'compression_mode': '',
        'files': [],
        'custom_data': dict(writer.custom_data) or None,
        'ros_distro': 'rosbags',
    }
    writer.metapath.write_text(yaml.safe_dump({'rosbag2_bagfile_information': information}),
                               encoding='utf-8')


def message_class(msgtype: str) -> type:
    """Return the Python class of a ROS type name such as ``nav_msgs/msg/Odometry``."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class Recorder(Node):
    """
    Subscribe raw to the chosen topics and write every message into an MCAP bag.

    Parameters
    ----------
    output : Path
        The bag directory to create (must not exist).
    topics : iterable of str, optional
        Topic names, relative ones resolved in the node's namespace. None with
        ``record_all=False`` means :data:`DEFAULT_TOPICS`.
    record_all : bool
        Record every topic in the graph (hidden ones excluded), as ``ros2 bag record -a``.
    custom_data : mapping of str to str
        Stored in the bag's ``metadata.yaml`` (custom_data).
    storage : StoragePlugin
        MCAP (default, as Jazzy) or SQLITE3.

    """

    def __init__(self, output: Path, topics: Optional[Iterable[str]] = None,
                 record_all: bool = False, custom_data: Optional[Mapping[str, str]] = None,
                 storage: StoragePlugin = StoragePlugin.MCAP, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self._record_all = record_all
        names = DEFAULT_TOPICS if topics is None else tuple(topics)
        self._wanted: Set[str] = set() if record_all else {
            self.resolve_topic_name(name) for name in names}
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(Path(output), version=BAG_VERSION, storage_plugin=storage)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        write_early_metadata(self._writer)
        self._raw_subscriptions: Dict[str, object] = {}
        self._skipped: Set[str] = set()
        self.counts: Dict[str, int] = {}
        #: Per topic: send time [ns, system clock] of the last message written, and the
        #: number of messages written (all topics) when it was.
        self._latest: Dict[str, Tuple[int, int]] = {}
        #: Messages written, all topics.
        self.total = 0
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self._matched_pub = self.create_publisher(String, MATCHED_TOPIC, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._matched: Dict[str, int] = {}

    def report_matches(self) -> Dict[str, int]:
        """
        Publish on :data:`MATCHED_TOPIC` how many publishers each subscription has matched.

        Matching is what delivers messages; a topic can be in the graph before its publishers
        have matched the recorder (discovery under load), so a launcher that must not lose the
        first messages waits on this rather than on the graph.
        """
        matched = {name: sub.get_publisher_count()
                   for name, sub in self._raw_subscriptions.items()}
        if matched != self._matched:
            self._matched = matched
            self._matched_pub.publish(String(data=json.dumps(matched, sort_keys=True)))
        return matched

    def _wants(self, name: str) -> bool:
        if name == self._matched_pub.topic_name:
            return False
        if self._record_all:
            return not any(part.startswith('_') for part in name.split('/'))
        return name in self._wanted

    def discover(self) -> List[str]:
        """Subscribe to wanted topics that appeared in the graph; return the new ones."""
        added = []
        for name, types in self.get_topic_names_and_types():
            if name in self._raw_subscriptions or name in self._skipped or not self._wants(name):
                continue
            if self._subscribe(name, types):
                added.append(name)
        return added

    def _subscribe(self, name: str, types: Sequence[str]) -> bool:
        msgtype = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{name} has several types {list(types)}; '
                                      f'recording {msgtype}')
        if msgtype not in self._typestore.types:
            self.get_logger().warning(f'not recording {name}: no definition of {msgtype}')
            self._skipped.add(name)
            return False
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'not recording {name}: cannot import {msgtype}')
            self._skipped.add(name)
            return False
        publishers = [p for p in self.get_publishers_info_by_topic(name)
                      if p.topic_type == msgtype]
        offered = [p.qos_profile for p in publishers]
        hashes = {str(p.topic_type_hash) for p in publishers if p.topic_type_hash}
        rihs01 = hashes.pop() if len(hashes) == 1 else self._typestore.hash_rihs01(msgtype)
        msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
        connection = self._writer.add_connection(
            name, msgtype, msgdef=msgdef, rihs01=rihs01,
            offered_qos_profiles=[bag_qos(p) for p in offered])
        self.counts[name] = 0
        writer = self._writer
        counts = self.counts
        latest = self._latest
        clock = self.get_clock()
        use_sim_time = self._use_sim_time

        def on_message(data: bytes, info: dict) -> None:
            stamp = clock.now().nanoseconds if use_sim_time else info['received_timestamp']
            writer.write(connection, stamp, data)
            counts[name] += 1
            self.total += 1
            latest[name] = (info['source_timestamp'], self.total)

        self._raw_subscriptions[name] = self.create_subscription(
            cls, name, on_message, subscription_qos(offered), raw=True)
        self.get_logger().info(f'recording {name} ({msgtype})')
        return True

    def caught_up(self, since_ns: int) -> bool:
        """
        Whether every topic's queue is taken up to messages sent at ``since_ns`` [ns] or later.

        A topic counts as caught up once a message it sent at or after ``since_ns`` was
        written, or when it had none while the others had many (each of its turns in the
        executor would have brought one): counted in messages, not seconds, so a recorder
        starved of CPU does not take a backlog for silence.
        """
        quiet_after = QUIET_TURNS * max(1, len(self._raw_subscriptions))
        return all(sent >= since_ns or self.total - written > quiet_after
                   for sent, written in self._latest.values())

    def flush(self) -> None:
        """
        Make every message written so far survive a crash of this process or of the machine.

        MCAP: close the chunk being filled (when it holds messages), hand it to the OS and
        have the OS write it to disk; SQLite3: commit. A killed recorder then loses only what
        came after the last flush. This reaches into the storage writers of rosbags 0.11
        (``McapWriter.chunk``, ``close_chunk``, ``bio``; ``Sqlite3Writer.conn``); the crash tests
        in test/test_bags.py fail if rosbags changes them.
        """
        storage = self._writer.storage
        if storage is None:
            return
        if hasattr(storage, 'close_chunk'):
            if storage.chunk.msgs:
                storage.close_chunk()
            storage.bio.flush()
            os.fsync(storage.bio.fileno())
        else:
            storage.conn.commit()

    def close(self) -> None:
        """Stop writing: write the MCAP summary and metadata.yaml (idempotent)."""
        for subscription in self._raw_subscriptions.values():
            self.destroy_subscription(subscription)
        self._raw_subscriptions.clear()
        if self._writer.storage is not None:
            self._writer.close()

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close()
        super().destroy_node()
