"""Rosbag2-compatible MCAP bags (SPEC §13): message definitions, a crash-safe writer, a tolerant reader, QoS YAML.

What Jazzy's ``ros2 bag play`` needs from a single ``.mcap`` file, and what :class:`BagWriter` writes:

- the header profile ``ros2``;
- one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data = :func:`message_definition`
  (the text rosbag2_cpp's ``LocalMessageDefinitionSource`` builds from ``share/<pkg>/msg/*.msg``);
- one Channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` = the YAML that
  rosbag2_storage writes for bag metadata version 8 (Jazzy): integer enums and ``{sec, nsec}`` durations,
  and ``topic_type_hash`` (the type's RIHS01 hash, :func:`type_hash`);
- chunks with message indexes, chunk indexes and a Statistics record (the ``mcap`` Writer's defaults).

Times are whatever the caller gives; in this project, simulation time in nanoseconds (SPEC §10).

Crash safety: a chunk goes to the operating system as soon as it is complete, so a recorder that is killed
loses at most the chunk in progress (:data:`CHUNK_SIZE` bounds that to under a second of simulation).
:class:`BagReader` reads such a file up to its last complete chunk and says that it is truncated.

References: the MCAP format specification and its ros2 profile (mcap.dev/spec); ros2/rosbag2 (Jazzy):
``rosbag2_cpp/message_definitions/local_message_definition_source.cpp``, ``rosbag2_storage/src/qos.cpp``.
"""

from __future__ import annotations

import heapq
import io
import json
import os
import re
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import IO, Iterable, Iterator, NamedTuple

import yaml
import zstandard
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Schema
from mcap.writer import LIBRARY_IDENTIFIER, Writer
from rclpy.duration import Duration, Infinite
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
LIBRARY = f"auv-pathfollow auv_bringup.bag; {LIBRARY_IDENTIFIER}"

# Uncompressed bytes after which a chunk is closed and written. The recorder's stream is ~52 kB per simulated
# second (measured: /auv/odom 50 Hz x ~750 B with the record overhead, /auv/actuators and /clock at 50 Hz, a
# scan at 2 Hz), so a 32 KiB chunk completes about every 0.65 s of simulation -- the most a killed recorder
# loses -- and still compresses well (zstd: ~9 kB per simulated second on disk). A slower stream completes
# chunks less often; a writer that needs a bound in time calls flush_chunk() on its own schedule.
CHUNK_SIZE = 32 * 1024

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")    # opcode, body length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_NANOSECONDS = 1_000_000_000


class BagError(ValueError):
    """A bag that cannot be written or read; the message is one line and names the file."""


class TruncatedBagWarning(UserWarning):
    """The bag's writer did not finish it (killed, crashed, disk full); what was complete has been read."""


# ------------------------------------------------------------------------------------------------------------
# message definitions

# As rosbag2_cpp: the first token of each line is a field type ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"). Lines
# that start with '#' do not match, nor do bounded strings ("string<=8 s"), which are primitive anyway.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)
# rosbag2's list, plus wstring (which rosbag2 would look up as a message and fail on).
PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                             "int32", "uint32", "int64", "uint64", "string", "wstring"})
_MAX_DEPTH = 50  # rosbag2's ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
_DELIMITER = "=" * 80


def _split_type_name(type_name: str) -> tuple[str, str]:
    """("pkg", "Type") from "pkg/msg/Type" or "pkg/Type"."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise BagError(f"{type_name!r} is not a message type name (expected pkg/msg/Type)")


def full_type_name(type_name: str) -> str:
    """"pkg/msg/Type", the schema name rosbag2 writes, from "pkg/msg/Type" or "pkg/Type"."""
    package, name = _split_type_name(type_name)
    return f"{package}/msg/{name}"


@lru_cache(maxsize=None)
def _msg_text(package: str, name: str) -> str:
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"
    except (PackageNotFoundError, ValueError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        raise BagError(f"no definition of {package}/msg/{name}: package {package!r} is not in the ament index "
                       f"(is AMENT_PREFIX_PATH set?)") from None
    try:
        return path.read_bytes().decode("utf-8")  # as read by rosbag2: bytes, no newline translation
    except OSError:
        raise BagError(f"no definition of {package}/msg/{name}: {path} does not exist") from None


def _dependencies(text: str, package: str) -> list[str]:
    """The message types a .msg text refers to, as "pkg/Type", sorted (rosbag2 keeps them in a std::set)."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        type_name = match.group(1)
        if type_name in PRIMITIVE_TYPES:
            continue
        if "/" not in type_name:
            type_name = "std_msgs/Header" if type_name == "Header" else f"{package}/{type_name}"
        dep_package, dep_name = _split_type_name(type_name)
        found.add(f"{dep_package}/{dep_name}")
    return sorted(found)


@lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type ("nav_msgs/msg/Odometry"), byte for byte as rosbag2 writes it.

    The root .msg text, then, depth first in sorted order, each dependency not yet written as
    ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + its .msg text`` followed by its own new dependencies.
    """
    package, name = _split_type_name(type_name)
    seen: set[str] = set()

    def append(dep_package: str, dep_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"definition of {type_name} nests deeper than {_MAX_DEPTH} levels")
        text = _msg_text(dep_package, dep_name)
        parts = [text]
        for dependency in _dependencies(text, dep_package):
            if dependency not in seen:
                seen.add(dependency)
                parts.append(f"\n{_DELIMITER}\nMSG: {dependency}\n")
                parts.append(append(*dependency.split("/"), depth - 1))
        return "".join(parts)

    return append(package, name, _MAX_DEPTH)


@lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a type, which Jazzy's rosbag2 stores as ``topic_type_hash``; "" if none is installed.

    Read from the type description that rosidl installs beside the .msg (``share/<pkg>/msg/<Type>.json``).
    """
    package, name = _split_type_name(type_name)
    try:
        path = Path(get_package_share_directory(package)) / "msg" / f"{name}.json"
        hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        return next(str(entry["hash_string"]) for entry in hashes if entry.get("type_name") == f"{package}/msg/{name}")
    except (PackageNotFoundError, ValueError, OSError, AttributeError, KeyError, TypeError, StopIteration):
        return ""


# ------------------------------------------------------------------------------------------------------------
# QoS as rosbag2 writes it

# The duration values that Foxy-era middlewares reported for "infinite"; rosbag2 reads them as infinite.
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}
_POLICIES = (("history", HistoryPolicy), ("reliability", ReliabilityPolicy), ("durability", DurabilityPolicy),
             ("liveliness", LivelinessPolicy))
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _duration_to_yaml(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(duration.nanoseconds, _NANOSECONDS)
    return {"sec": sec, "nsec": nsec}


def qos_to_yaml(profile: QoSProfile) -> str:
    """``offered_qos_profiles`` for one publisher: a one-entry YAML list, as rosbag2 (metadata version 8) writes.

    Enums are the rmw integers, durations ``{sec, nsec}`` (infinite = 9223372036 s 854775807 ns, as rmw
    reports it; 0 = the middleware's default).
    """
    entry = {
        "history": int(profile.history),
        "depth": int(profile.depth),
        "reliability": int(profile.reliability),
        "durability": int(profile.durability),
        "deadline": _duration_to_yaml(profile.deadline),
        "lifespan": _duration_to_yaml(profile.lifespan),
        "liveliness": int(profile.liveliness),
        "liveliness_lease_duration": _duration_to_yaml(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }
    # yaml-cpp's Dump, which rosbag2 uses, writes block style in insertion order and no final newline
    return yaml.safe_dump([entry], sort_keys=False, default_flow_style=False).rstrip("\n")


def _policy_from_yaml(key: str, enum: type, value: object):
    try:
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, int):
            return enum(value)
        return enum[str(value).upper()]  # metadata version 9 (after Jazzy) writes names: "keep_last"
    except (KeyError, ValueError):
        raise BagError(f"offered_qos_profiles: {key} {value!r} is not a {enum.__name__}") from None


def _duration_from_yaml(key: str, value: object) -> Duration:
    try:
        sec, nsec = int(value["sec"]), int(value["nsec"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        raise BagError(f"offered_qos_profiles: {key} {value!r} is not {{sec, nsec}}") from None
    total = sec * _NANOSECONDS + nsec
    if (sec, nsec) in _LEGACY_INFINITE or total >= Infinite.nanoseconds:
        return Infinite
    if total < 0:
        raise BagError(f"offered_qos_profiles: {key} {value!r} is negative")
    return Duration(nanoseconds=total)


def qos_from_yaml(text: str) -> QoSProfile:
    """The first profile of an ``offered_qos_profiles`` YAML text (integer or named enums); BagError if malformed."""
    try:
        entries = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagError(f"offered_qos_profiles is not YAML: {problem}") from None
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list) or not entries or not isinstance(entries[0], dict):
        raise BagError("offered_qos_profiles holds no profile (expected a list of mappings)")
    entry = entries[0]
    missing = [key for key, _ in _POLICIES if key not in entry]
    missing += [key for key in ("depth",) + _DURATIONS if key not in entry]
    if missing:
        raise BagError(f"offered_qos_profiles lacks {', '.join(missing)}")
    kwargs = {key: _policy_from_yaml(key, enum, entry[key]) for key, enum in _POLICIES}
    kwargs.update({key: _duration_from_yaml(key, entry[key]) for key in _DURATIONS})
    try:
        depth = int(entry["depth"])
    except (TypeError, ValueError):
        raise BagError(f"offered_qos_profiles: depth {entry['depth']!r} is not an integer") from None
    avoid_conventions = bool(entry.get("avoid_ros_namespace_conventions", False))
    return QoSProfile(depth=depth, avoid_ros_namespace_conventions=avoid_conventions, **kwargs)


# ------------------------------------------------------------------------------------------------------------
# writing

class BagWriter:
    """Writes a rosbag2-compatible MCAP file; every complete chunk is handed to the OS at once.

    ``add_topic`` each topic first, then ``write`` serialized CDR (``rclpy.serialization.serialize_message``, or
    the bytes of a ``raw=True`` subscription) with its log time. ``close`` (or leaving the ``with`` block)
    writes the summary and footer; a bag that is never closed is still readable up to its last complete chunk.
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = CHUNK_SIZE, fsync: bool = False) -> None:
        """``fsync``: also force each chunk to the disk (survives power loss, not only a killed process)."""
        if chunk_size <= 0:
            raise BagError(f"chunk_size must be positive, not {chunk_size}")
        self.path = Path(path)
        try:
            self._file: IO[bytes] = open(self.path, "wb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot write ({exc.strerror})") from None
        self._fsync = fsync
        self._writer = Writer(self._file, chunk_size=chunk_size)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, type)
        self._sequences: dict[int, int] = {}
        self._closed = False
        self.message_count = 0
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._sync()  # a reader can tell at once that this is an MCAP file

    def add_topic(self, topic: str, type_name: str, qos: QoSProfile | str) -> None:
        """Registers a topic: its type ("nav_msgs/msg/Odometry") and its publisher's QoS (profile or YAML)."""
        self._check_open()
        full = full_type_name(type_name)
        if topic in self._channels:
            if self._channels[topic][1] != full:
                raise BagError(f"{topic} was added as {self._channels[topic][1]}, not {full}")
            return
        if isinstance(qos, QoSProfile):
            qos_yaml = qos_to_yaml(qos)
        elif isinstance(qos, str):
            qos_yaml = qos
            try:
                qos_from_yaml(qos_yaml)  # reject what ros2 bag play could not read back
            except BagError as exc:
                raise BagError(f"{topic}: {exc}") from None
        else:
            raise BagError(f"{topic}: QoS must be a QoSProfile or offered_qos_profiles YAML, not {type(qos).__name__}")
        if full not in self._schemas:
            definition = message_definition(full).encode("utf-8")
            self._schemas[full] = self._writer.register_schema(full, SCHEMA_ENCODING, definition)
        channel_id = self._writer.register_channel(topic, MESSAGE_ENCODING, self._schemas[full],
                                                   {"offered_qos_profiles": qos_yaml,
                                                    "topic_type_hash": type_hash(full)})
        self._channels[topic] = (channel_id, full)
        self._sequences[channel_id] = 0

    def write(self, topic: str, cdr: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Appends one serialized message; ``publish_time_ns`` defaults to the log time."""
        self._check_open()
        try:
            channel_id = self._channels[topic][0]
        except KeyError:
            raise BagError(f"{topic} has not been added to {self.path.name} (add_topic first)") from None
        if not isinstance(cdr, (bytes, bytearray, memoryview)):
            raise BagError(f"{topic}: write takes serialized CDR bytes, not {type(cdr).__name__}")
        publish_time_ns = log_time_ns if publish_time_ns is None else publish_time_ns
        if not (0 <= log_time_ns < 2**64 and 0 <= publish_time_ns < 2**64):
            raise BagError(f"{topic}: times must be non-negative nanoseconds, not {log_time_ns}, {publish_time_ns}")
        before = self._file.tell()
        self._writer.add_message(channel_id, int(log_time_ns), bytes(cdr), int(publish_time_ns),
                                 sequence=self._sequences[channel_id] % 2**32)
        self._sequences[channel_id] += 1
        self.message_count += 1
        if self._file.tell() != before:  # the writer only touches the file when it completes a chunk
            self._sync()

    def flush_chunk(self) -> None:
        """Closes the chunk in progress (if it holds a message) and hands everything to the OS."""
        self._check_open()
        self._writer.flush()
        self._sync()

    def close(self) -> None:
        """Writes the last chunk, the summary (schemas, channels, statistics, indexes) and the footer."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._sync()
        finally:
            self._file.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _sync(self) -> None:
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"{self.path}: the bag is closed")


# ------------------------------------------------------------------------------------------------------------
# reading

class BagMessage(NamedTuple):
    topic: str
    type_name: str  # "pkg/msg/Type", as the schema names it ("" if the channel has no schema)
    data: bytes     # CDR
    log_time_ns: int
    publish_time_ns: int


@dataclass
class _Block:
    """A chunk (or a message outside any chunk) that is complete in the file."""
    offset: int           # of the record's body
    length: int
    is_chunk: bool
    start_time: int       # earliest log time of its messages
    channel_ids: set[int] = field(default_factory=set)
    message_count: int = 0


class _Unreadable(Exception):
    pass


def _chunk_payload(chunk: Chunk) -> bytes:
    """The records of a chunk, decompressed and checked against its CRC."""
    try:
        if chunk.compression == "zstd":
            data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            import lz4.frame  # optional: only bags from other writers use it

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise _Unreadable(f"unsupported chunk compression {chunk.compression!r}")
    except (zstandard.ZstdError, RuntimeError, ImportError) as exc:
        raise _Unreadable(f"chunk does not decompress ({exc})") from None
    if len(data) != chunk.uncompressed_size or (chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc):
        raise _Unreadable("chunk fails its size or CRC check")
    return data


def _records(data: bytes, start: int = 0) -> Iterator[tuple[int, int, int]]:
    """(opcode, body offset, body length) of the records in ``data``; _Unreadable if one is cut short."""
    position = start
    while position < len(data):
        if position + _RECORD_HEAD.size > len(data):
            raise _Unreadable("record header cut short")
        opcode, length = _RECORD_HEAD.unpack_from(data, position)
        body = position + _RECORD_HEAD.size
        if opcode == 0 or length > len(data) - body:
            raise _Unreadable("record cut short or invalid")
        yield opcode, body, length
        position = body + length


def _stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.replace("_", " ").title().replace(" ", "")
    except ValueError:
        return f"opcode-0x{opcode:02x}"


class BagReader:
    """Reads an MCAP bag, finished or not: a bag whose writer was killed is read up to its last complete chunk.

    The constructor scans the file (BagError if it is not MCAP or cannot be opened); ``truncated`` says whether
    the writer finished it, and ``problem`` is then a one-line description fit for printing.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        try:
            self._file: IO[bytes] = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot read ({exc.strerror})") from None
        self.profile = ""
        self.library = ""
        self.truncated = False
        self.problem: str | None = None
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._blocks: list[_Block] = []
        try:
            self._scan()
        except BaseException:
            self._file.close()
            raise

    # the scan: where the complete chunks are, and the schemas and channels they define

    def _scan(self) -> None:
        size = os.fstat(self._file.fileno()).st_size
        magic = self._file.read(len(MAGIC))
        if not magic:
            raise BagError(f"{self.path}: not an MCAP file (it is empty)")
        if magic != MAGIC[:len(magic)]:
            raise BagError(f"{self.path}: not an MCAP file (no MCAP magic at the start)")
        if len(magic) < len(MAGIC):
            return self._cut(size, "inside the leading magic")
        position = len(MAGIC)
        while True:
            if position == size:
                return self._cut(position, "before its footer")
            head = self._file.read(_RECORD_HEAD.size)
            if len(head) < _RECORD_HEAD.size:
                return self._cut(position, "inside a record header")
            opcode, length = _RECORD_HEAD.unpack(head)
            if position == len(MAGIC) and opcode != Opcode.HEADER:
                raise BagError(f"{self.path}: not an MCAP file (no header record after the magic)")
            body_offset = position + _RECORD_HEAD.size
            if opcode == 0:
                return self._cut(position, "at invalid data (opcode 0)")
            if length > size - body_offset:
                return self._cut(position, f"inside a {_opcode_name(opcode)} record")
            body = self._read_body(opcode, body_offset, length)
            try:
                self._scan_record(opcode, body, body_offset, length)
            except (_Unreadable, McapError, ValueError, struct.error, UnicodeDecodeError) as exc:
                return self._cut(position, f"at an unreadable {_opcode_name(opcode)} record ({exc})")
            position = body_offset + length
            if opcode == Opcode.FOOTER:
                if self._file.read(len(MAGIC)) != MAGIC:
                    return self._cut(position, "inside the closing magic")
                return None

    def _read_body(self, opcode: int, offset: int, length: int) -> bytes:
        wanted = (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK, Opcode.MESSAGE)
        if opcode in wanted:
            return self._file.read(length)
        self._file.seek(offset + length)  # indexes, statistics, attachments, metadata: not needed here
        return b""

    def _scan_record(self, opcode: int, body: bytes, offset: int, length: int) -> None:
        if opcode == Opcode.HEADER:
            header = Header.read(_stream(body))
            self.profile, self.library = header.profile, header.library
        elif self._register(opcode, body):
            pass
        elif opcode == Opcode.MESSAGE:
            channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(body)
            self._blocks.append(_Block(offset, length, False, log_time, {channel_id}, 1))
        elif opcode == Opcode.CHUNK:
            payload = _chunk_payload(Chunk.read(_stream(body)))
            block = _Block(offset, length, True, 2**64)
            for inner, inner_offset, inner_length in _records(payload):
                inner_body = payload[inner_offset:inner_offset + inner_length]
                if inner == Opcode.MESSAGE:
                    channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(inner_body)
                    block.channel_ids.add(channel_id)
                    block.start_time = min(block.start_time, log_time)
                    block.message_count += 1
                else:
                    self._register(inner, inner_body)
            if block.message_count:
                self._blocks.append(block)

    def _register(self, opcode: int, body: bytes) -> bool:
        """Keep a Schema or Channel record (found at the top level or inside a chunk); False for others."""
        if opcode == Opcode.SCHEMA:
            schema = Schema.read(_stream(body))
            self._schemas[schema.id] = schema
        elif opcode == Opcode.CHANNEL:
            channel = Channel.read(_stream(body))
            self._channels[channel.id] = channel
        else:
            return False
        return True

    def _cut(self, position: int, where: str) -> None:
        self.truncated = True
        chunks = sum(1 for block in self._blocks if block.is_chunk)
        self.problem = (f"{self.path}: truncated (the writer did not finish it): ends {where} at byte {position}; "
                        f"read {self.message_count} messages from {chunks} complete chunks")

    # what the bag holds

    @property
    def message_count(self) -> int:
        """Messages that can be read (all of them if the bag is not truncated)."""
        return sum(block.message_count for block in self._blocks)

    def channels(self) -> dict[str, tuple[str, str]]:
        """{topic: (type name "pkg/msg/Type", offered_qos_profiles YAML)} of the topics defined in what is readable."""
        result = {}
        for channel in self._channels.values():
            result[channel.topic] = (self._type_name(channel), channel.metadata.get("offered_qos_profiles", ""))
        return result

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """The readable messages (of ``topics``, if given) in log-time order; ties in the order written."""
        topic_set = None if topics is None else set(topics)
        wanted = {channel_id for channel_id, channel in self._channels.items()
                  if topic_set is None or channel.topic in topic_set}
        blocks = sorted((block for block in self._blocks if block.channel_ids & wanted),
                        key=lambda block: block.start_time)
        # k-way merge: a block is opened only once no message of it can precede the earliest one pending; ties
        # go by position in the file
        pending: list[tuple[int, int, int, BagMessage]] = []
        next_block = 0
        while next_block < len(blocks) or pending:
            while next_block < len(blocks) and (not pending or blocks[next_block].start_time <= pending[0][0]):
                block = blocks[next_block]
                for index, message in enumerate(self._load(block, wanted)):
                    heapq.heappush(pending, (message.log_time_ns, block.offset, index, message))
                next_block += 1
            if pending:
                yield heapq.heappop(pending)[3]

    def _load(self, block: _Block, wanted: set[int]) -> Iterator[BagMessage]:
        self._file.seek(block.offset)
        body = self._file.read(block.length)
        if block.is_chunk:
            payload = _chunk_payload(Chunk.read(_stream(body)))
            bodies = (payload[offset:offset + length] for opcode, offset, length in _records(payload)
                      if opcode == Opcode.MESSAGE)
        else:
            bodies = iter((body,))
        for message in bodies:
            channel_id, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(message)
            if channel_id in wanted:
                channel = self._channels[channel_id]
                yield BagMessage(channel.topic, self._type_name(channel), message[_MESSAGE_HEAD.size:], log_time,
                                 publish_time)

    def _type_name(self, channel: Channel) -> str:
        schema = self._schemas.get(channel.schema_id)
        return schema.name if schema is not None else ""

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def read_messages(path: str | os.PathLike, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """(topic, type_name, cdr, log_time_ns, publish_time_ns) of a bag in log-time order.

    Raises BagError at once for a file that is not MCAP; warns (TruncatedBagWarning, one line) for a bag whose
    writer did not finish, and then yields the messages of its complete chunks.
    """
    reader = BagReader(path)
    if reader.truncated:
        warnings.warn(reader.problem, TruncatedBagWarning, stacklevel=2)

    def generate() -> Iterator[BagMessage]:
        with reader:
            yield from reader.messages(topics)

    return generate()


def channels(path: str | os.PathLike) -> dict[str, tuple[str, str]]:
    """{topic: (type name, offered_qos_profiles YAML)} of a bag (of what is readable, if it is truncated)."""
    with BagReader(path) as reader:
        return reader.channels()
