"""
Recover the messages of an MCAP file its writer never closed (recorder killed, power lost).

A closed MCAP file ends with a summary (schemas, channels, chunk indexes, statistics) and a
footer; ``rolling-disk record`` and ``ros2 bag record`` write them, and ``metadata.yaml``, when
they stop. A killed recorder leaves the data section only, possibly cut inside its last record.
The data section is enough: it holds every schema, channel and message, in chunks (records
grouped and optionally compressed). What ``ros2 bag reindex`` does for rosbag2, done here for
MCAP with ``rosbags``: :func:`recover_mcap` reads the records in file order up to the first
incomplete (or corrupt) one, and writes every message of the complete chunks into a new,
closed bag. Nothing of an incomplete chunk is kept (its checksum cannot be verified).

Record layout (MCAP specification, https://mcap.dev/spec): opcode (1 byte), length (uint64
little-endian), body; strings and byte arrays are prefixed with a uint32 length.
"""

from binascii import crc32
from dataclasses import dataclass
import io
from pathlib import Path
import struct
from typing import BinaryIO, Dict, Iterable, Mapping, Optional, Tuple

from rolling_disk_ros.bags.msgdef import types_from_msgdef
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_typestore, Stores

#: First and last 8 bytes of every MCAP file.
MAGIC = b'\x89MCAP0\r\n'
#: Size of the footer record (opcode, length, two offsets and a CRC) [bytes].
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
#: MCAP opcodes read here.
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END = (
    0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F)
#: Chunk compressions read (those rosbag2 and rosbags write).
COMPRESSIONS = ('', 'lz4', 'zstd')
#: rosbag2 metadata version of recovered bags (what Jazzy writes).
BAG_VERSION = 9
#: Type hash written for a type neither the Jazzy store nor the bag's own definition gives.
UNKNOWN_TYPE_HASH = 'RIHS01_' + '0' * 64

_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_MESSAGE_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')


class RecoveryError(ValueError):
    """The file is not an MCAP file of the ros2 profile, or holds no complete record."""


@dataclass(frozen=True)
class Recovery:
    """
    What :func:`recover_mcap` kept and dropped.

    Attributes
    ----------
    messages : int
        Messages written into the recovered bag.
    chunks : int
        Complete chunks read.
    kept_bytes : int
        Bytes of the source files up to the end of their last complete record.
    lost_bytes : int
        Bytes after that (the incomplete last record: a chunk still being written).

    """

    messages: int
    chunks: int
    kept_bytes: int
    lost_bytes: int

    def describe(self) -> str:
        """Return one line saying what was recovered."""
        lost = (f'; the last {self.lost_bytes} bytes (an incomplete chunk) are lost'
                if self.lost_bytes else '')
        return f'recovered {self.messages} messages in {self.chunks} complete chunks{lost}'


def is_closed_mcap(path: Path) -> bool:
    """Whether an MCAP file ends with its footer (so its writer closed it)."""
    with open(path, 'rb') as stream:
        size = stream.seek(0, io.SEEK_END)
        if size < 2 * len(MAGIC) + FOOTER_SIZE:
            return False
        stream.seek(size - len(MAGIC) - FOOTER_SIZE)
        tail = stream.read()
    return tail[0] == OP_FOOTER and tail.endswith(MAGIC)


class _Body:
    """Cursor over the bytes of one record."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.offset = 0

    def take(self, size: int) -> bytes:
        if self.offset + size > len(self.data):
            raise RecoveryError('record shorter than its fields')
        chunk = self.data[self.offset:self.offset + size]
        self.offset += size
        return chunk

    def unpack(self, layout: struct.Struct) -> Tuple[int, ...]:
        return layout.unpack(self.take(layout.size))

    def string(self) -> str:
        return self.take(self.unpack(_U32)[0]).decode()

    def rest(self) -> bytes:
        return self.data[self.offset:]


def _records(stream: BinaryIO) -> Iterable[Tuple[int, bytes]]:
    """Yield (opcode, body) of the complete records from the stream's position on."""
    position = stream.tell()
    size = stream.seek(0, io.SEEK_END)
    stream.seek(position)
    while True:
        head = stream.read(9)
        if len(head) < 9:
            return
        opcode, length = head[0], _U64.unpack(head[1:])[0]
        if length > size - stream.tell():
            return
        yield opcode, stream.read(length)


def _decompress(data: bytes, compression: str) -> bytes:
    if compression == '':
        return data
    if compression == 'lz4':
        from lz4.frame import decompress
        return decompress(data)
    try:
        from compression import zstd
    except ImportError:
        from backports import zstd
    return zstd.decompress(data)


class _Rewriter:
    """Writes the recovered schemas, channels and messages into a new bag."""

    def __init__(self, target: Path, custom_data: Mapping[str, str]) -> None:
        self.writer = Writer(target, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in custom_data.items():
            self.writer.set_custom_data(key, value)
        self.writer.open()
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.schemas: Dict[int, Tuple[str, str]] = {}
        self.channels: Dict[int, object] = {}
        self.by_key: Dict[Tuple[str, str, str], object] = {}
        self.messages = 0

    def _type_hash(self, msgtype: str, msgdef: str) -> str:
        if msgtype not in self.typestore.types:
            try:
                self.typestore.register(types_from_msgdef(msgtype, msgdef))
            except Exception:  # noqa: B902 - an unparsable definition: no hash to give
                return UNKNOWN_TYPE_HASH
        try:
            return self.typestore.hash_rihs01(msgtype)
        except Exception:  # noqa: B902 - a definition rosbags parses but cannot hash
            return UNKNOWN_TYPE_HASH

    def take(self, opcode: int, body: bytes) -> None:
        """Write one schema, channel or message record (others are ignored)."""
        cursor = _Body(body)
        if opcode == OP_SCHEMA:
            key = cursor.unpack(_U16)[0]
            name = cursor.string()
            cursor.string()  # the schema encoding: ros2msg or ros2idl, known from the data
            self.schemas[key] = (name, cursor.take(cursor.unpack(_U32)[0]).decode())
        elif opcode == OP_CHANNEL:
            key, schema_id = cursor.unpack(_U16)[0], cursor.unpack(_U16)[0]
            topic, encoding = cursor.string(), cursor.string()
            metadata = _Body(cursor.take(cursor.unpack(_U32)[0]))
            fields = {}
            while metadata.offset < len(metadata.data):
                name = metadata.string()
                fields[name] = metadata.string()
            self._add_channel(key, schema_id, topic, encoding, fields)
        elif opcode == OP_MESSAGE:
            channel_id, _sequence, log_time, _publish_time = cursor.unpack(_MESSAGE_HEAD)
            connection = self.channels.get(channel_id)
            if connection is None:
                raise RecoveryError(f'message on channel {channel_id}, never defined')
            self.writer.write(connection, log_time, cursor.rest())
            self.messages += 1

    def _add_channel(self, key: int, schema_id: int, topic: str, encoding: str,
                     fields: Mapping[str, str]) -> None:
        if schema_id not in self.schemas:
            raise RecoveryError(f'channel {topic} refers to schema {schema_id}, never defined')
        msgtype, msgdef = self.schemas[schema_id]
        qos_text = fields.get('offered_qos_profiles', '')
        identity = (topic, msgtype, qos_text)
        if identity not in self.by_key:
            self.by_key[identity] = self.writer.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=self._type_hash(msgtype, msgdef),
                serialization_format=encoding, offered_qos_profiles=parse_qos(qos_text))
        self.channels[key] = self.by_key[identity]

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def _recover_file(source: Path, rewriter: _Rewriter) -> Tuple[int, int, int]:
    """Copy the complete records of one file; return (chunks, kept bytes, file size)."""
    chunks = 0
    with open(source, 'rb') as stream:
        size = stream.seek(0, io.SEEK_END)
        stream.seek(0)
        if stream.read(len(MAGIC)) != MAGIC:
            raise RecoveryError('not an MCAP file (no magic)')
        kept = stream.tell()
        for opcode, body in _records(stream):
            if opcode == OP_HEADER:
                if _Body(body).string() != 'ros2':
                    raise RecoveryError('MCAP profile is not ros2')
            elif opcode == OP_CHUNK:
                cursor = _Body(body)
                _start, _end, raw_size, crc = cursor.unpack(_CHUNK_HEAD)
                compression = cursor.string()
                if compression not in COMPRESSIONS:
                    raise RecoveryError(f'unknown chunk compression {compression!r}')
                try:
                    data = _decompress(cursor.take(cursor.unpack(_U64)[0]), compression)
                except Exception:  # noqa: B902 - lz4 and zstd raise their own kinds
                    break
                if len(data) != raw_size or (crc and crc32(data) != crc):
                    break
                for inner_opcode, inner_body in _records(io.BytesIO(data)):
                    rewriter.take(inner_opcode, inner_body)
                chunks += 1
            elif opcode in (OP_FOOTER, OP_DATA_END):
                kept = size
                break
            else:
                rewriter.take(opcode, body)
            kept = stream.tell()
        if kept == len(MAGIC):
            raise RecoveryError('no complete record after the magic')
    return chunks, kept, size


def recover_mcap(sources: Iterable[Path], target: Path,
                 custom_data: Optional[Mapping[str, str]] = None) -> Recovery:
    """
    Write every message of the complete records of ``sources`` into a new bag ``target``.

    Parameters
    ----------
    sources : iterable of Path
        MCAP files, in recording order (unclosed or closed).
    target : Path
        The bag directory to create (metadata version 9, MCAP storage, closed).
    custom_data : mapping of str to str, optional
        custom_data of the new bag's metadata (the recorder writes it early, see
        :mod:`rolling_disk_ros.bags.recorder`).

    Raises
    ------
    RecoveryError
        A source is not a ros2 MCAP file, or holds nothing complete after its magic, or no
        message is complete.

    """
    rewriter = _Rewriter(target, custom_data or {})
    chunks = kept = lost = 0
    try:
        for source in sources:
            file_chunks, file_kept, size = _recover_file(Path(source), rewriter)
            chunks += file_chunks
            kept += file_kept
            lost += size - file_kept
    except (RecoveryError, UnicodeDecodeError, struct.error) as exc:
        rewriter.abort()
        raise RecoveryError(str(exc)) from None
    except Exception:
        rewriter.abort()
        raise
    if rewriter.messages == 0 and lost:
        rewriter.abort()
        raise RecoveryError(f'no complete chunk; its first {lost} bytes are cut')
    rewriter.close()
    return Recovery(rewriter.messages, chunks, kept, lost)
