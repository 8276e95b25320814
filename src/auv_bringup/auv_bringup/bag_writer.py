"""A crash-safe writer of rosbag2-compatible MCAP bags (docs/design.md §13).

What Jazzy's ``ros2 bag play`` needs from a single ``.mcap`` file, and what :class:`BagWriter` writes:

- the header profile ``ros2``;
- one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data =
  :func:`~auv_bringup.bag_definitions.message_definition` (the text rosbag2_cpp's
  ``LocalMessageDefinitionSource`` builds from ``share/<pkg>/msg/*.msg``);
- one Channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` = the YAML that
  rosbag2_storage writes for bag metadata version 8 (Jazzy): integer enums and ``{sec, nsec}`` durations
  (:mod:`auv_bringup.bag_qos`), and ``topic_type_hash`` (the type's RIHS01 hash,
  :func:`~auv_bringup.bag_definitions.type_hash`);
- chunks with message indexes, chunk indexes and a Statistics record (the ``mcap`` Writer's defaults).

Times are whatever the caller gives; in this project, simulation time in nanoseconds (docs/design.md §10).

Crash safety: a chunk goes to the operating system as soon as it is complete, so a recorder that is killed
loses at most the chunk in progress (:data:`CHUNK_SIZE` bounds that to under a second of simulation).
:class:`~auv_bringup.bag_reader.BagReader` reads such a file up to its last complete chunk and says that it is
truncated.

References: the MCAP format specification and its ros2 profile (mcap.dev/spec).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import IO

from mcap.writer import LIBRARY_IDENTIFIER, Writer
from rclpy.qos import QoSProfile

from auv_bringup.bag_definitions import full_type_name, message_definition, type_hash
from auv_bringup.bag_errors import BagError
from auv_bringup.bag_qos import qos_from_yaml, qos_to_yaml

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
# The header's library names the module this writer lived in, auv_bringup.bag, as every bag written so far
# does: kept so that the same input still makes the same bytes.
LIBRARY = f"auv-pathfollow auv_bringup.bag; {LIBRARY_IDENTIFIER}"

# Uncompressed bytes after which a chunk is closed and written. The recorder's stream is ~52 kB per simulated
# second (measured: /auv/odom 50 Hz x ~750 B with the record overhead, /auv/actuators and /clock at 50 Hz, a
# scan at 2 Hz), so a 32 KiB chunk completes about every 0.65 s of simulation -- the most a killed recorder
# loses -- and still compresses well (zstd: ~9 kB per simulated second on disk). A slower stream completes
# chunks less often; a writer that needs a bound in time calls flush_chunk() on its own schedule.
CHUNK_SIZE = 32 * 1024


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

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """An MCAP metadata record (``name``, string keys and values), indexed in the summary."""
        self._check_open()
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})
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
