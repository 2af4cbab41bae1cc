"""
Open rosbag2 bags (MCAP or SQLite3), ours or ``ros2 bag record``'s, with one-line errors.

A bag is a directory holding ``metadata.yaml`` and its storage files; a single ``.mcap`` or
``.db3`` file is accepted too. Messages are decoded with the ROS 2 Jazzy type store of
``rosbags``, extended with the definitions the bag embeds, so any bag written on Iron or later
decodes without a ROS install. A recording that was never closed (the recorder killed: an
MCAP file without its summary and footer, and perhaps without ``metadata.yaml``) is recovered
into a temporary bag (:mod:`rolling_disk_ros.bags.recovery`): every message of its complete
chunks, and :attr:`Bag.recovery` says what was kept::

    with open_bag('run1') as bag:
        for topic, stamp_ns, msg in bag.messages(['/odom']):
            print(stamp_ns, msg.pose.pose.position.x)
"""

from dataclasses import dataclass
from pathlib import Path
import tempfile
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Tuple

from rolling_disk_ros.bags.msgdef import types_from_msgdef
from rolling_disk_ros.bags.recovery import is_closed_mcap, recover_mcap, Recovery, RecoveryError
from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

#: Suffixes of single storage files that can be read without their directory.
STORAGE_SUFFIXES = ('.mcap', '.db3')
#: raw_messages reports progress every this many messages.
PROGRESS_EVERY = 2000

ProgressCallback = Callable[[int, int], None]


class BagError(RuntimeError):
    """A bag is missing, unrecoverable, corrupt, or not a rosbag2 bag; the message is one line."""


@dataclass(frozen=True)
class TopicSummary:
    """
    One topic of a bag.

    Attributes
    ----------
    name : str
        Absolute topic name, e.g. ``/odom``.
    msgtype : str
        ROS type name, e.g. ``nav_msgs/msg/Odometry``.
    count : int
        Messages on the topic according to the bag's metadata.
    offered_qos : tuple of rosbags.interfaces.Qos
        QoS profiles of the publishers the recorder saw.

    """

    name: str
    msgtype: str
    count: int
    offered_qos: tuple


def _closed(path: Path) -> bool:
    try:
        return is_closed_mcap(path)
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {_one_line(exc)}') from None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


class Bag:
    """An open rosbag2 bag; use :func:`open_bag`, preferably as a context manager."""

    def __init__(self, path: Path) -> None:
        self.path = path
        #: What was recovered when an MCAP recording was never closed (None: it was).
        self.recovery: Optional[Recovery] = None
        #: Whether the recording was closed (False: recovered, or SQLite3 read alone).
        self.closed = True
        self._recovered: Optional[tempfile.TemporaryDirectory] = None
        if not path.exists():
            raise BagError(f'{path}: no such bag (neither a directory nor a file)')
        if path.is_file() and path.suffix not in STORAGE_SUFFIXES:
            hint = ' (a ROS 1 bag: convert it with rosbags-convert)' * (path.suffix == '.bag')
            raise BagError(f'{path}: not a rosbag2 bag or storage file{hint}')
        has_metadata = path.is_dir() and (path / 'metadata.yaml').is_file()
        self._info = self._read_metadata() if has_metadata else {}
        storage = self._storage_files()
        if path.is_dir() and not has_metadata and not storage:
            raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml)')
        # The recorder writes a first metadata.yaml with no files; closing lists them.
        closed = path.is_file() or has_metadata and self._info.get('files') != []
        mcaps = [p for p in storage if p.suffix == '.mcap']
        readable = path
        if mcaps and not (closed and all(map(_closed, mcaps))):
            readable = self._recover(mcaps)
            self.closed = False
        elif path.is_dir() and not closed:
            readable = storage[0]  # SQLite3 never closed: its committed messages, alone
            self.closed = False
        try:
            self._reader = Reader(readable)
            self._reader.open()
        except Exception as exc:  # noqa: B902 - rosbags, sqlite3, struct, yaml errors alike
            self._remove_recovered()
            raise BagError(f'{path}: cannot open bag: {_one_line(exc)}') from None
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._register_embedded_types(self._reader.connections)

    def _storage_files(self) -> List[Path]:
        """Return the storage files: the metadata's list, else every .mcap / .db3 in the bag."""
        if self.path.is_file():
            return [self.path]
        listed = [self.path / name for name in self._info.get('relative_file_paths') or ()]
        if listed and all(p.is_file() for p in listed):
            return listed
        return sorted(p for p in self.path.iterdir() if p.suffix in STORAGE_SUFFIXES)

    def _recover(self, mcaps: List[Path]) -> Path:
        """Rebuild the unclosed recording in a temporary bag; return that bag's path."""
        self._recovered = tempfile.TemporaryDirectory(prefix='rolling_disk_recovered_')
        target = Path(self._recovered.name) / 'bag'
        try:
            self.recovery = recover_mcap(mcaps, target, self._info.get('custom_data') or {})
        except (RecoveryError, OSError) as exc:
            self._remove_recovered()
            raise BagError(f'{self.path}: the recording was not closed (recorder killed?) and '
                           f'nothing is recoverable: {_one_line(exc)}') from None
        with open(target / 'metadata.yaml', encoding='utf-8') as stream:
            self._info = dict(yaml.safe_load(stream)['rosbag2_bagfile_information'])
        return target

    def _remove_recovered(self) -> None:
        if self._recovered is not None:
            self._recovered.cleanup()
            self._recovered = None

    def _read_metadata(self) -> dict:
        try:
            with open(self.path / 'metadata.yaml', encoding='utf-8') as stream:
                document = yaml.safe_load(stream)
        except (OSError, yaml.YAMLError) as exc:
            raise BagError(f'{self.path}: unreadable metadata.yaml: {_one_line(exc)}') from None
        return dict(document.get('rosbag2_bagfile_information', {}))

    def _register_embedded_types(self, connections: Iterable[Connection]) -> None:
        """Add the types the bag defines but the Jazzy store lacks (custom messages)."""
        types = {}
        for connection in connections:
            if (connection.msgtype in self._typestore.types
                    or connection.msgdef.format != MessageDefinitionFormat.MSG):
                continue
            try:
                types.update(types_from_msgdef(connection.msgtype, connection.msgdef.data))
            except Exception:  # noqa: B902 - an unparsable definition only prevents decoding
                continue
        if types:
            try:
                self._typestore.register(types)
            except Exception:  # noqa: B902 - conflicting definitions: keep the store as is
                pass

    @property
    def storage(self) -> str:
        """Return the storage id: ``mcap`` or ``sqlite3``."""
        if self.path.is_file():
            return 'mcap' if self.path.suffix == '.mcap' else 'sqlite3'
        return self._info.get('storage_identifier', '')

    @property
    def version(self) -> Optional[int]:
        """Return the metadata format number (9 on Jazzy); None for a bare storage file."""
        return self._info.get('version')

    @property
    def custom_data(self) -> Dict[str, str]:
        """Return the bag's custom_data key-value pairs (empty if none)."""
        return dict(self._info.get('custom_data') or {})

    @property
    def ros_distro(self) -> Optional[str]:
        """Return the ros_distro the bag was written with (``rosbags`` for ours)."""
        return self._reader.ros_distro

    @property
    def message_count(self) -> int:
        """Return the number of messages in the bag."""
        return self._reader.message_count

    @property
    def start_ns(self) -> int:
        """Return the receive time of the first message [ns]."""
        return self._reader.start_time

    @property
    def end_ns(self) -> int:
        """Return the receive time just after the last message [ns]."""
        return self._reader.end_time

    @property
    def topics(self) -> Dict[str, TopicSummary]:
        """Return the topics by absolute name."""
        summaries: Dict[str, TopicSummary] = {}
        for connection in self._reader.connections:
            previous = summaries.get(connection.topic)
            count = connection.msgcount + (previous.count if previous else 0)
            qos = tuple(getattr(connection.ext, 'offered_qos_profiles', ()))
            summaries[connection.topic] = TopicSummary(
                connection.topic, connection.msgtype, count,
                (previous.offered_qos if previous else ()) + qos)
        return summaries

    def can_decode(self, msgtype: str) -> bool:
        """Whether messages of this type can be decoded."""
        return msgtype in self._typestore.types

    def raw_messages(self, topics: Optional[Iterable[str]] = None,
                     progress: Optional[ProgressCallback] = None
                     ) -> Iterator[Tuple[Connection, int, bytes]]:
        """
        Yield ``(connection, receive time [ns], CDR bytes)`` in storage order.

        ``topics`` restricts to those absolute names (default: all). ``progress(done, total)`` is
        called every few thousand messages and at the end.

        Raises
        ------
        BagError
            If the storage is truncated or corrupt.

        """
        wanted = None if topics is None else set(topics)
        connections = [c for c in self._reader.connections
                       if wanted is None or c.topic in wanted]
        if not connections:
            return
        total = sum(c.msgcount for c in connections)
        done = 0
        try:
            for connection, stamp, data in self._reader.messages(connections=connections):
                yield connection, stamp, data
                done += 1
                if progress is not None and done % PROGRESS_EVERY == 0:
                    progress(done, total)
        except BagError:
            raise
        except Exception as exc:  # noqa: B902 - a truncated storage fails in many ways
            raise BagError(f'{self.path}: bag is truncated or corrupt after {done} messages: '
                           f'{_one_line(exc)}') from None
        if progress is not None:
            progress(done, max(done, total))

    def messages(self, topics: Optional[Iterable[str]] = None,
                 progress: Optional[ProgressCallback] = None
                 ) -> Iterator[Tuple[str, int, object]]:
        """
        Yield ``(topic, receive time [ns], decoded message)``; undecodable types are skipped.

        Raises
        ------
        BagError
            If the storage is truncated or a message does not decode as its type.

        """
        for connection, stamp, data in self.raw_messages(topics, progress):
            if self.can_decode(connection.msgtype):
                yield connection.topic, stamp, self.decode(data, connection.msgtype,
                                                           connection.topic)

    def decode(self, data: bytes, msgtype: str, topic: str = '') -> object:
        """
        Deserialize one CDR message of a type :meth:`can_decode` accepts.

        Raises
        ------
        BagError
            If the bytes do not decode as that type.

        """
        try:
            return self._typestore.deserialize_cdr(data, msgtype)
        except Exception as exc:  # noqa: B902 - serde raises several kinds
            raise BagError(f'{self.path}: a {msgtype} message on {topic} does not decode: '
                           f'{_one_line(exc)}') from None

    def close(self) -> None:
        """Close the storage files (and remove a recovered copy)."""
        if self._reader.is_open:
            self._reader.close()
        self._remove_recovered()

    def __enter__(self) -> 'Bag':
        """Return the open bag."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Close the bag."""
        self.close()


def open_bag(path: object) -> Bag:
    """
    Open a bag directory (or a single ``.mcap`` / ``.db3`` file) for reading.

    Raises
    ------
    BagError
        Missing path, not a rosbag2 bag, recording never closed, unreadable or truncated storage.

    """
    return Bag(Path(str(path)))
