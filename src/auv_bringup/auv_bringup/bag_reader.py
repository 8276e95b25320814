"""A reader of MCAP bags that is tolerant of truncated files (docs/design.md §13).

A bag whose writer was killed, crashed or ran out of disk has no summary and no footer, and may end inside a
record; :class:`BagReader` reads such a file up to its last complete chunk and says that it is truncated
(:func:`read_messages` warns, :class:`TruncatedBagWarning`). It reads the bags of other writers too (zstd, lz4
or uncompressed chunks, messages outside any chunk); messages come in log-time order.

References: the MCAP format specification and its ros2 profile (mcap.dev/spec).
"""

from __future__ import annotations

import heapq
import io
import os
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, NamedTuple

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Metadata, Schema

from auv_bringup.bag_errors import BagError

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")    # opcode, body length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


class TruncatedBagWarning(UserWarning):
    """The bag's writer did not finish it (killed, crashed, disk full); what was complete has been read."""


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
        self._counts: dict[int, tuple[int, int]] = {}  # channel id -> (messages, latest log time)
        self.metadata: dict[str, dict[str, str]] = {}  # the metadata records, by name (the last of a name)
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
        wanted = (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.CHUNK, Opcode.MESSAGE, Opcode.METADATA)
        if opcode in wanted:
            return self._file.read(length)
        self._file.seek(offset + length)  # indexes, statistics, attachments: not needed here
        return b""

    def _scan_record(self, opcode: int, body: bytes, offset: int, length: int) -> None:
        if opcode == Opcode.HEADER:
            header = Header.read(_stream(body))
            self.profile, self.library = header.profile, header.library
        elif self._register(opcode, body):
            pass
        elif opcode == Opcode.METADATA:
            record = Metadata.read(_stream(body))
            self.metadata[record.name] = dict(record.metadata)
        elif opcode == Opcode.MESSAGE:
            channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(body)
            self._count(channel_id, log_time)
            self._blocks.append(_Block(offset, length, False, log_time, {channel_id}, 1))
        elif opcode == Opcode.CHUNK:
            payload = _chunk_payload(Chunk.read(_stream(body)))
            block = _Block(offset, length, True, 2**64)
            times: list[tuple[int, int]] = []  # counted once the whole chunk has been read
            for inner, inner_offset, inner_length in _records(payload):
                inner_body = payload[inner_offset:inner_offset + inner_length]
                if inner == Opcode.MESSAGE:
                    channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(inner_body)
                    times.append((channel_id, log_time))
                    block.channel_ids.add(channel_id)
                    block.start_time = min(block.start_time, log_time)
                    block.message_count += 1
                else:
                    self._register(inner, inner_body)
            if block.message_count:
                self._blocks.append(block)
                for channel_id, log_time in times:
                    self._count(channel_id, log_time)

    def _count(self, channel_id: int, log_time: int) -> None:
        count, last = self._counts.get(channel_id, (0, log_time))
        self._counts[channel_id] = (count + 1, max(last, log_time))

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

    def topic_counts(self) -> dict[str, tuple[int, int]]:
        """{topic: (readable messages, the latest log time among them)}, from the scan (nothing is decoded)."""
        result: dict[str, tuple[int, int]] = {}
        for channel_id, (count, last) in self._counts.items():
            channel = self._channels.get(channel_id)
            if channel is not None:
                before, latest = result.get(channel.topic, (0, last))
                result[channel.topic] = (before + count, max(latest, last))
        return result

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
