"""The bag format (docs/design.md §13): rosbag2's message definitions and QoS YAML, a bag that three independent readers
agree on, and a bag whose writer was killed, read up to its last complete chunk."""

from __future__ import annotations

import io
import math
import os
import random
import re
import select
import signal
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from geometry_msgs.msg import PoseStamped
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.duration import Duration, Infinite
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.serialization import deserialize_message, serialize_message

from auv_bringup.bag_definitions import message_definition, type_hash
from auv_bringup.bag_errors import BagError
from auv_bringup.bag_qos import qos_from_yaml, qos_to_yaml
from auv_bringup.bag_reader import BagReader, TruncatedBagWarning, channels, read_messages
from auv_bringup.bag_writer import BagWriter
from auv_common import interface, qos
from auv_common.messages import clock_message, joint_state_message, laser_scan_message, odometry_message

from conftest import REPO

DELIMITER = "\n" + "=" * 80 + "\nMSG: "
STEP_NS = 20_000_000  # the lockstep period, 0.02 s
TYPES = {
    interface.CLOCK: "rosgraph_msgs/msg/Clock",
    interface.ODOMETRY: "nav_msgs/msg/Odometry",
    interface.ACTUATORS: "sensor_msgs/msg/JointState",
    interface.SONAR: "sensor_msgs/msg/LaserScan",
    interface.PATH: "nav_msgs/msg/Path",
}
QOS = {interface.CLOCK: qos.CLOCK, interface.ODOMETRY: qos.LOCKSTEP, interface.ACTUATORS: qos.LOCKSTEP,
       interface.SONAR: qos.LOCKSTEP, interface.PATH: qos.LATCHED}


def msg_file(package: str, name: str) -> str:
    return (Path(get_package_share_directory(package)) / "msg" / f"{name}.msg").read_text()


def dependencies_in(definition: str) -> list[str]:
    return re.findall(r"^MSG: (\S+)$", definition, flags=re.MULTILINE)


def one_line(error: pytest.ExceptionInfo) -> str:
    text = str(error.value)
    assert text and "\n" not in text
    return text


# ------------------------------------------------------------------------------------------------------------
# message definitions

def test_odometry_definition_holds_each_dependency_once_in_rosbag2_order():
    definition = message_definition("nav_msgs/msg/Odometry")
    assert definition.startswith(msg_file("nav_msgs", "Odometry") + DELIMITER)
    expected = ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
                "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
                "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time"]
    # rosbag2: sorted dependencies (a std::set), depth first, each once
    assert dependencies_in(definition) == expected
    for name in expected:
        assert definition.count(f"{DELIMITER}{name}\n") == 1
    assert "/msg/" not in "".join(dependencies_in(definition))


def test_pose_stamped_definition_is_the_msg_files_joined_as_rosbag2_joins_them():
    def part(package: str, name: str) -> str:
        return f"{DELIMITER}{package}/{name}\n{msg_file(package, name)}"

    expected = (msg_file("geometry_msgs", "PoseStamped") + part("geometry_msgs", "Pose")
                + part("geometry_msgs", "Point") + part("geometry_msgs", "Quaternion")
                + part("std_msgs", "Header") + part("builtin_interfaces", "Time"))
    assert message_definition("geometry_msgs/msg/PoseStamped") == expected
    assert message_definition("geometry_msgs/PoseStamped") == expected  # the short name resolves the same


def test_same_package_types_and_bounded_arrays_are_dependencies_primitives_are_not():
    # "DiagnosticStatus[] status" and "KeyValue[] values" name types of the same package
    assert dependencies_in(message_definition("diagnostic_msgs/msg/DiagnosticArray")) == [
        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue", "std_msgs/Header", "builtin_interfaces/Time"]
    # "FloatingPointRange[<=1] floating_point_range"; "string name", "bool read_only false" are primitive
    assert dependencies_in(message_definition("rcl_interfaces/msg/ParameterDescriptor")) == [
        "rcl_interfaces/FloatingPointRange", "rcl_interfaces/IntegerRange"]
    assert dependencies_in(message_definition("sensor_msgs/msg/LaserScan")) == [
        "std_msgs/Header", "builtin_interfaces/Time"]


def test_every_field_type_form_resolves(tmp_path, monkeypatch):
    share = tmp_path / "share"
    (share / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (share / "ament_index" / "resource_index" / "packages" / "bagtest_msgs").write_text("")
    (share / "bagtest_msgs" / "msg").mkdir(parents=True)
    thing = ("# a comment naming geometry_msgs/Pose is not a field\n"
             "Header header\n"
             "  wstring wide\n"
             "string<=10 bounded_string\n"
             "string<=4[<=3] bounded_strings\n"
             "int32[<=5] bounded_ints\n"
             "float64[36] covariance\n"
             "byte b\nchar c\nuint64 u\n"
             "uint8 CONSTANT=3\n"
             "Other[3] fixed_others\n"
             "Other[] others\n"
             "builtin_interfaces/msg/Time with_msg_namespace\n"
             "builtin_interfaces/Duration[<=2] durations\n")
    (share / "bagtest_msgs" / "msg" / "Thing.msg").write_text(thing)
    (share / "bagtest_msgs" / "msg" / "Other.msg").write_text("bool flag\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}{os.pathsep}{os.environ['AMENT_PREFIX_PATH']}")
    definition = message_definition("bagtest_msgs/msg/Thing")
    assert dependencies_in(definition) == ["bagtest_msgs/Other", "builtin_interfaces/Duration",
                                           "builtin_interfaces/Time", "std_msgs/Header"]
    assert definition.startswith(thing + DELIMITER + "bagtest_msgs/Other\nbool flag\n" + DELIMITER)


def test_unknown_types_are_a_one_line_bag_error():
    for name in ("no_such_msgs/msg/Thing", "nav_msgs/msg/NoSuchType", "Odometry"):
        with pytest.raises(BagError) as error:
            message_definition(name)
        assert name.split("/")[-1] in one_line(error)


# ------------------------------------------------------------------------------------------------------------
# QoS YAML

@pytest.mark.parametrize("name", ["LOCKSTEP", "CLOCK", "LATCHED", "DIAGNOSTICS"])
def test_project_profiles_round_trip_through_rosbag2_yaml(name):
    profile = getattr(qos, name)
    text = qos_to_yaml(profile)
    assert qos_from_yaml(text) == profile
    (entry,) = yaml.safe_load(text)
    assert list(entry) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                           "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    # Jazzy (metadata version 8): rmw's integer enums, {sec, nsec} durations
    assert (entry["history"], entry["depth"]) == (1, profile.depth)
    assert entry["reliability"] == 1 and entry["durability"] == int(profile.durability)
    assert entry["deadline"] == {"sec": 0, "nsec": 0} and entry["avoid_ros_namespace_conventions"] is False
    assert not text.endswith("\n")  # as yaml-cpp's Dump


def test_other_profiles_round_trip_including_durations():
    profile = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=0, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE, deadline=Duration(seconds=1, nanoseconds=5),
                         lifespan=Infinite, liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                         liveliness_lease_duration=Duration(seconds=2.5), avoid_ros_namespace_conventions=True)
    assert qos_from_yaml(qos_to_yaml(profile)) == profile
    assert qos_from_yaml(qos_to_yaml(qos_profile_sensor_data)) == qos_profile_sensor_data
    (entry,) = yaml.safe_load(qos_to_yaml(profile))
    assert entry["deadline"] == {"sec": 1, "nsec": 5}
    assert entry["lifespan"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE


def test_qos_as_recorded_by_rosbag2_jazzy_and_by_later_and_earlier_versions():
    jazzy = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
             "  deadline:\n    sec: 9223372036\n    nsec: 854775807\n"
             "  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n"
             "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
             "  avoid_ros_namespace_conventions: false")
    profile = qos_from_yaml(jazzy)
    assert profile.history == HistoryPolicy.UNKNOWN and profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.deadline == Infinite and profile.liveliness == LivelinessPolicy.AUTOMATIC
    named = jazzy.replace("history: 3", "history: keep_last").replace("depth: 0", "depth: 7") \
        .replace("reliability: 1", "reliability: best_effort").replace("durability: 2", "durability: transient_local")
    profile = qos_from_yaml(named)  # metadata version 9 (Kilted) writes enum names
    assert (profile.history, profile.depth) == (HistoryPolicy.KEEP_LAST, 7)
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    foxy = jazzy.replace("sec: 9223372036\n    nsec: 854775807", "sec: 2147483647\n    nsec: 4294967295")
    assert qos_from_yaml(foxy).lifespan == Infinite  # Fast-DDS's old "infinite", as rosbag2 reads it


@pytest.mark.parametrize("text", ["", "[]", "- history: 1", ": bad: [", "- {history: 99, depth: 1}",
                                  "just a string"])
def test_malformed_qos_is_a_one_line_bag_error(text):
    with pytest.raises(BagError) as error:
        qos_from_yaml(text)
    assert "offered_qos_profiles" in one_line(error)


# ------------------------------------------------------------------------------------------------------------
# a bag with real messages, read three ways

def lockstep_messages(steps: int, sonar_every: int = 25) -> list[tuple[str, object, int]]:
    """(topic, message, t_ns) as the recorder sees them: the path once, then /clock, /auv/odom, /auv/actuators
    every step and a scan every 0.5 s (with +inf for no return)."""
    path = PathMsg()
    path.header.frame_id = interface.WORLD_FRAME
    for north, east in ((10.0, 0.0), (10.0, 30.0)):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = north, east
        path.poses.append(pose)
    out: list[tuple[str, object, int]] = [(interface.PATH, path, 0)]
    for k in range(steps):
        t = k * STEP_NS
        x = [0.02 * k, 0.001 * k, 0.5, 0.01, 0.1 * math.sin(k), 1.0, 0.0, 0.01, 0.001, -0.002]
        out.append((interface.CLOCK, clock_message(t), t))
        out.append((interface.ODOMETRY, odometry_message(x, t), t))
        out.append((interface.ACTUATORS, joint_state_message(120.0, 0.01 * k, -0.02, t,
                                                             effort=(8.5, 0.1 * k, -0.3)), t))
        if k % sonar_every == 0:
            ranges = [math.inf] * 61
            ranges[30] = 40.0 - 0.02 * k
            out.append((interface.SONAR, laser_scan_message(ranges, t, math.radians(3.0), 0.5, 100.0, 0.5), t))
    return out


def write_bag(path: Path, messages: list[tuple[str, object, int]], **writer_options) -> list[tuple]:
    """Writes the messages; returns the expected (topic, type, cdr, log time, publish time) in written order."""
    written = []
    with BagWriter(path, **writer_options) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, QOS[topic])
        for topic, message, t in messages:
            data = serialize_message(message)
            writer.write(topic, data, t, t + 1000)
            written.append((topic, TYPES[topic], data, t, t + 1000))
    return written


@pytest.fixture
def sample(tmp_path):
    messages = lockstep_messages(100)  # 2 s of simulation
    path = tmp_path / "sample.mcap"
    written = write_bag(path, messages)
    return path, messages, written


def assert_same_fields(decoded, original, where: str = "msg") -> None:
    """Walks the rclpy message's fields; the decoded object (any reader's) must hold equal values."""
    for name in original.get_fields_and_field_types():
        value, other = getattr(original, name), getattr(decoded, name)
        if hasattr(value, "get_fields_and_field_types"):
            assert_same_fields(other, value, f"{where}.{name}")
        elif isinstance(value, (str, bytes, int, float, bool)):
            assert other == value, f"{where}.{name}: {other!r} != {value!r}"
        else:  # sequences and arrays: of messages or of numbers
            assert len(other) == len(value), f"{where}.{name}: length {len(other)} != {len(value)}"
            for i, (a, b) in enumerate(zip(other, value, strict=True)):
                if hasattr(b, "get_fields_and_field_types"):
                    assert_same_fields(a, b, f"{where}.{name}[{i}]")
                else:
                    assert a == b, f"{where}.{name}[{i}]: {a!r} != {b!r}"


def on_the_wire(messages) -> dict[tuple[str, int], object]:
    """{(topic, t): message as rclpy reads it back} -- float32 fields hold float32 values only after the trip."""
    return {(topic, t): deserialize_message(serialize_message(message), type(message))
            for topic, message, t in messages}


def test_our_reader_returns_the_written_bytes_and_times_in_log_time_order(sample):
    path, _, written = sample
    got = list(read_messages(path))
    assert [tuple(m) for m in got] == sorted(written, key=lambda m: m[3])  # stable: ties in written order
    reader = BagReader(path)
    assert not reader.truncated and reader.problem is None and reader.message_count == len(written)
    reader.close()
    odometry = [m for m in got if m.topic == interface.ODOMETRY]
    assert deserialize_message(odometry[50].data, Odometry).pose.pose.position.x == pytest.approx(1.0)


def test_topic_filter(sample):
    path, _, written = sample
    got = list(read_messages(path, topics=[interface.SONAR, interface.CLOCK, "/no/such/topic"]))
    assert [tuple(m) for m in got] == [m for m in written if m[0] in (interface.SONAR, interface.CLOCK)]


def test_mcap_ros2_decoder_reads_every_field(sample):
    from mcap_ros2.decoder import DecoderFactory

    path, messages, _ = sample
    with open(path, "rb") as f:
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    originals = on_the_wire(messages)
    assert len(decoded) == len(originals) == len(messages)
    for schema, channel, message, value in decoded:
        assert schema.name == TYPES[channel.topic] and message.publish_time == message.log_time + 1000
        assert_same_fields(value, originals[channel.topic, message.log_time], channel.topic)
    scan = next(value for _, channel, _, value in decoded if channel.topic == interface.SONAR)
    assert math.isinf(scan.ranges[0]) and scan.ranges[30] == 40.0


def test_rosbags_reads_every_field_and_the_qos(sample):
    from rosbags.highlevel import AnyReader

    path, messages, _ = sample
    with AnyReader([path]) as reader:  # rosbags 0.11 opens a single .mcap file, without metadata.yaml
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        for connection in reader.connections:
            (offered,) = connection.ext.offered_qos_profiles
            expected = QOS[connection.topic]
            assert (offered.history.value, offered.depth, offered.reliability.value, offered.durability.value) == (
                int(expected.history), expected.depth, int(expected.reliability), int(expected.durability))
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
        # rosbags hashes the definitions it parsed from the bag: the same RIHS01 hash as rosidl's
        hashes = {c.topic: reader.typestore.hash_rihs01(c.msgtype) for c in reader.connections}
    assert hashes == {topic: type_hash(type_name) for topic, type_name in TYPES.items()}
    assert all(re.fullmatch(r"RIHS01_[0-9a-f]{64}", value) for value in hashes.values())
    originals = on_the_wire(messages)
    assert len(got) == len(originals) == len(messages)
    for topic, t, value in got:
        assert_same_fields(value, originals[topic, t], topic)


def test_bag_is_rosbag2_shaped_header_schemas_channels_statistics_indexes(sample):
    path, messages, _ = sample
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2" and header.library.startswith("auv-pathfollow")
    assert {s.name for s in summary.schemas.values()} == set(TYPES.values())
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg" and schema.data.decode() == message_definition(schema.name)
    assert len(summary.channels) == len(TYPES)
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        assert summary.schemas[channel.schema_id].name == TYPES[channel.topic]
        assert qos_from_yaml(channel.metadata["offered_qos_profiles"]) == QOS[channel.topic]
        assert channel.metadata["topic_type_hash"] == type_hash(TYPES[channel.topic]) != ""
    assert summary.statistics.message_count == len(messages)
    assert summary.statistics.chunk_count == len(summary.chunk_indexes) >= 2
    assert all(index.message_index_offsets for index in summary.chunk_indexes)
    assert channels(path) == {topic: (TYPES[topic], qos_to_yaml(QOS[topic])) for topic in TYPES}


def test_messages_written_out_of_order_come_back_in_log_time_order_finished_or_not(tmp_path):
    # late messages (t = 0 and 0.1 s, written after t = 1.2 s) land in a later chunk than those they precede
    times = [k * STEP_NS for k in range(60)] + [5 * STEP_NS, 0] + [k * STEP_NS for k in range(60, 120)]
    path = tmp_path / "late.mcap"
    written = write_bag(path, [(interface.CLOCK, clock_message(t), t) for t in times], chunk_size=600)
    assert [tuple(m) for m in read_messages(path)] == sorted(written, key=lambda m: m[3])
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    late = next(ci for ci in summary.chunk_indexes[1:] if ci.message_start_time == 0)
    cut = late.chunk_start_offset + late.chunk_length  # right after the chunk with the late messages
    reader, got = read_cut(tmp_path, data, cut)
    assert reader.truncated and got == complete_messages(data, summary, cut)
    assert got[:3] == [written[0], written[61], written[1]] and got == sorted(got, key=lambda m: m[3])


def test_a_bag_without_chunks_from_another_writer_is_read(tmp_path):
    path = tmp_path / "plain.mcap"
    data = serialize_message(clock_message(5))
    with open(path, "wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("rosgraph_msgs/msg/Clock", "ros2msg",
                                        message_definition("rosgraph_msgs/msg/Clock").encode())
        channel = writer.register_channel("/clock", "cdr", schema, {"offered_qos_profiles": ""})
        for t in (30, 10, 20):
            writer.add_message(channel, t, data, t)
        writer.finish()
    assert [(m.topic, m.type_name, m.log_time_ns) for m in read_messages(path)] == [
        ("/clock", "rosgraph_msgs/msg/Clock", t) for t in (10, 20, 30)]


# ------------------------------------------------------------------------------------------------------------
# the writer

def test_at_the_recorders_rate_a_chunk_reaches_the_file_within_a_second_of_simulation(tmp_path):
    path = tmp_path / "live.mcap"
    messages = lockstep_messages(5 * 50)  # 5 s
    with BagWriter(path) as writer:
        for topic, type_name in TYPES.items():
            writer.add_topic(topic, type_name, QOS[topic])
        last_second = 0
        for topic, message, t in messages:
            writer.write(topic, serialize_message(message), t)
            if t // interface.NANOSECONDS > last_second:  # at each whole second, read what is on disk
                last_second = t // interface.NANOSECONDS
                with BagReader(path) as reader:  # the writer is still open: no footer yet
                    assert reader.truncated
                    newest = max((m.log_time_ns for m in reader.messages()), default=-1)
                assert t - newest <= interface.NANOSECONDS, f"at t = {t} ns the file ends at {newest} ns"


def test_a_complete_chunk_is_on_disk_at_once_even_when_it_is_smaller_than_the_file_buffer(tmp_path):
    path = tmp_path / "small-chunks.mcap"
    with BagWriter(path, chunk_size=300) as writer:
        writer.add_topic(interface.CLOCK, "rosgraph_msgs/msg/Clock", qos.CLOCK)
        seen = []
        for k in range(40):
            writer.write(interface.CLOCK, serialize_message(clock_message(k * STEP_NS)), k * STEP_NS)
            with BagReader(path) as reader:
                seen.append(reader.message_count)
    # each chunk (a few hundred bytes, far less than Python's 8 KiB file buffer) is readable right after the
    # write that completed it: after message k, exactly the messages of the chunks that mcap's own reader of
    # the finished file says end at or before it (up to the next-to-last message: the last chunk may be
    # completed by close instead)
    data = path.read_bytes()
    with open(path, "rb") as f:
        chunks = [chunk_log_times(data, ci) for ci in make_reader(f).get_summary().chunk_indexes]
    assert len(chunks) >= 5
    assert seen[:39] == [sum(len(times) for times in chunks if max(times) <= k * STEP_NS) for k in range(39)], seen


def test_flush_chunk_puts_what_was_written_on_disk(tmp_path):
    path = tmp_path / "flush.mcap"
    writer = BagWriter(path)
    writer.add_topic(interface.CLOCK, "rosgraph_msgs/msg/Clock", qos.CLOCK)
    for k in range(3):
        writer.write(interface.CLOCK, serialize_message(clock_message(k)), k)
    with BagReader(path) as reader:
        assert reader.message_count == 0  # still in the open chunk
    writer.flush_chunk()
    writer.flush_chunk()  # an empty chunk is not written
    with BagReader(path) as reader:
        assert reader.truncated and [m.log_time_ns for m in reader.messages()] == [0, 1, 2]
    writer.write(interface.CLOCK, serialize_message(clock_message(3)), 3)
    writer.close()
    writer.close()
    with BagReader(path) as reader:
        assert not reader.truncated and [m.log_time_ns for m in reader.messages()] == [0, 1, 2, 3]
    with open(path, "rb") as f:
        assert make_reader(f).get_summary().statistics.chunk_count == 2


def test_writer_rejects_misuse_with_one_line_errors(tmp_path):
    path = tmp_path / "misuse.mcap"
    with BagWriter(path) as writer:
        writer.add_topic(interface.CLOCK, "rosgraph_msgs/msg/Clock", qos.CLOCK)
        writer.add_topic(interface.CLOCK, "rosgraph_msgs/Clock", qos_to_yaml(qos.CLOCK))  # the same again: fine
        for call in (lambda: writer.add_topic(interface.CLOCK, "nav_msgs/msg/Odometry", qos.LOCKSTEP),
                     lambda: writer.add_topic("/x", "no_such_msgs/msg/X", qos.LOCKSTEP),
                     lambda: writer.add_topic("/y", "nav_msgs/msg/Odometry", "not: [qos"),
                     lambda: writer.write("/not/added", b"\x00\x01\x00\x00", 0),
                     lambda: writer.write(interface.CLOCK, clock_message(0), 0),
                     lambda: writer.write(interface.CLOCK, b"\x00\x01\x00\x00", -1)):
            with pytest.raises(BagError) as error:
                call()
            one_line(error)
    with pytest.raises(BagError):
        writer.write(interface.CLOCK, b"\x00\x01\x00\x00", 0)
    with pytest.raises(BagError) as error:
        BagWriter(tmp_path / "no" / "such" / "dir.mcap")
    one_line(error)


def test_an_exception_inside_the_with_block_still_finishes_the_bag(tmp_path):
    path = tmp_path / "interrupted.mcap"
    with pytest.raises(KeyboardInterrupt):
        with BagWriter(path) as writer:
            writer.add_topic(interface.CLOCK, "rosgraph_msgs/msg/Clock", qos.CLOCK)
            writer.write(interface.CLOCK, serialize_message(clock_message(7)), 7)
            raise KeyboardInterrupt
    with BagReader(path) as reader:
        assert not reader.truncated and reader.message_count == 1


# ------------------------------------------------------------------------------------------------------------
# truncated bags and files that are not bags

@pytest.fixture(scope="module")
def chunked(tmp_path_factory):
    """A finished bag of several chunks, its bytes, what was written, and its chunk index."""
    path = tmp_path_factory.mktemp("chunked") / "chunked.mcap"
    written = write_bag(path, lockstep_messages(40, sonar_every=10), chunk_size=2048)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) >= 5
    return path.read_bytes(), written, summary


def complete_messages(data: bytes, summary, cut: int) -> list[tuple]:
    """Oracle: the messages of the chunks lying wholly before byte ``cut``, read by mcap's StreamReader from
    each chunk record alone, in file order and then stably by log time."""
    found = []
    for ci in sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset):
        if ci.chunk_start_offset + ci.chunk_length > cut:
            break
        records = StreamReader(io.BytesIO(data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]),
                               skip_magic=True).records
        try:
            for record in records:
                if type(record).__name__ == "Message":
                    channel = summary.channels[record.channel_id]
                    found.append((channel.topic, summary.schemas[channel.schema_id].name, record.data,
                                  record.log_time, record.publish_time))
        except EndOfFile:
            pass
    return sorted(found, key=lambda m: m[3])


def chunk_log_times(data: bytes, ci) -> list[int]:
    """The log times of the messages in one chunk, read by mcap's StreamReader from the chunk record alone."""
    records = StreamReader(io.BytesIO(data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]),
                           skip_magic=True).records
    times = []
    try:
        for record in records:
            if type(record).__name__ == "Message":
                times.append(record.log_time)
    except EndOfFile:
        pass
    return times


def checked_time_range(path: Path) -> tuple[int, int]:
    """(first, last) log time of a finished bag as its Statistics record gives them, after checking that the
    Statistics record and every chunk index hold the range and count of the log times of the messages they
    cover (a viewer's timeline and a player's duration come from these records, not from the messages)."""
    data = path.read_bytes()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    starts, ends, count = [], [], 0
    for ci in summary.chunk_indexes:
        times = chunk_log_times(data, ci)
        assert times and (ci.message_start_time, ci.message_end_time) == (min(times), max(times)), ci
        starts.append(ci.message_start_time)
        ends.append(ci.message_end_time)
        count += len(times)
    statistics = summary.statistics
    assert statistics.message_count == count and statistics.chunk_count == len(summary.chunk_indexes)
    assert (statistics.message_start_time, statistics.message_end_time) == (min(starts), max(ends))
    return statistics.message_start_time, statistics.message_end_time


def random_cuts(data: bytes, summary, seed: int, header: int = 3, chunks: int = 9, index: int = 3) -> list[int]:
    """Seeded cut offsets spread over a finished bag: in its magic and header record (before the first chunk),
    among its chunks (the data section) and in its summary (schemas, channels, indexes, footer), sorted.
    Used by the auv-replay and auv-report tests: the regions come from mcap's own reader, not from ours."""
    rng = random.Random(seed)
    first_chunk = min(ci.chunk_start_offset for ci in summary.chunk_indexes)
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]  # the footer's first field
    assert 8 < first_chunk < summary_start < len(data)
    cuts = {rng.randrange(1, 8)}  # inside the leading magic
    cuts |= set(rng.sample(range(8, first_chunk), header - 1))
    cuts |= set(rng.sample(range(first_chunk, summary_start), chunks))
    cuts |= set(rng.sample(range(summary_start, len(data)), index))
    return sorted(cuts)


def read_cut(tmp_path: Path, data: bytes, cut: int, tail: bytes = b"") -> tuple[BagReader, list[tuple]]:
    path = tmp_path / f"cut-{cut}.mcap"
    path.write_bytes(data[:cut] + tail)
    with BagReader(path) as reader:
        return reader, [tuple(m) for m in reader.messages()]


@pytest.mark.parametrize("where", ["middle of the last chunk", "just after a complete chunk",
                                   "after a chunk and its message indexes", "before the first chunk ends",
                                   "right after the header", "inside the summary", "inside the closing magic"])
def test_a_truncated_bag_yields_exactly_the_messages_of_its_complete_chunks(chunked, tmp_path, where):
    data, written, summary = chunked
    chunks = summary.chunk_indexes
    third = chunks[len(chunks) // 2]
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]  # the footer's first field
    cut = {
        "middle of the last chunk": chunks[-1].chunk_start_offset + chunks[-1].chunk_length // 2,
        "just after a complete chunk": third.chunk_start_offset + third.chunk_length,
        "after a chunk and its message indexes": chunks[len(chunks) // 2 + 1].chunk_start_offset,
        "before the first chunk ends": chunks[0].chunk_start_offset + chunks[0].chunk_length - 1,
        "right after the header": chunks[0].chunk_start_offset,
        "inside the summary": summary_start + 50,
        "inside the closing magic": len(data) - 3,
    }[where]
    reader, got = read_cut(tmp_path, data, cut)
    expected = complete_messages(data, summary, cut)
    assert got == expected and set(expected) <= set(written)
    if where in ("inside the summary", "inside the closing magic"):
        assert expected == written
    if where == "before the first chunk ends":
        assert expected == [] and reader.channels() == {}
    assert reader.truncated and reader.message_count == len(expected)
    assert "\n" not in reader.problem and f"cut-{cut}.mcap" in reader.problem and "truncated" in reader.problem
    if expected:
        assert set(reader.channels()) <= set(TYPES) and reader.profile == "ros2"
    with pytest.warns(TruncatedBagWarning):
        assert [tuple(m) for m in read_messages(tmp_path / f"cut-{cut}.mcap")] == expected


def test_every_cut_offset_reads_the_complete_chunks_and_never_raises(chunked, tmp_path):
    data, written, summary = chunked
    step = max(1, len(data) // 700)
    for cut in list(range(1, len(data), step)) + [9, len(data) - 1]:
        reader, got = read_cut(tmp_path, data, cut)
        assert reader.truncated, cut
        assert got == complete_messages(data, summary, cut), cut


def test_a_zero_filled_tail_after_a_crash_is_treated_as_truncation(chunked, tmp_path):
    data, written, summary = chunked
    chunk = summary.chunk_indexes[2]
    cut = chunk.chunk_start_offset + chunk.chunk_length
    reader, got = read_cut(tmp_path, data, cut, tail=bytes(4096))
    assert reader.truncated and got == complete_messages(data, summary, cut) != []


@pytest.mark.parametrize("content", [b"", random.Random(1).randbytes(5000), b"#!/bin/sh\necho not a bag\n",
                                     b"\x89MCAP0\r\nXXXXXXXXXXXXXXXXXX"], ids=["empty", "random", "text", "no-header"])
def test_a_file_that_is_not_mcap_is_a_one_line_bag_error(tmp_path, content):
    path = tmp_path / "not-a-bag.mcap"
    path.write_bytes(content)
    for call in (BagReader, read_messages, channels):
        with pytest.raises(BagError) as error:
            call(path)
        assert "not-a-bag.mcap" in one_line(error) and "not an MCAP file" in str(error.value)
    with pytest.raises(BagError) as error:
        BagReader(tmp_path / "missing.mcap")
    assert "missing.mcap" in one_line(error)


WRITER_PROCESS = r"""
import sys, time
from rclpy.serialization import serialize_message
from auv_bringup.bag_writer import BagWriter
from auv_common import interface, qos
from auv_common.messages import clock_message, odometry_message

writer = BagWriter(sys.argv[1])
writer.add_topic(interface.CLOCK, "rosgraph_msgs/msg/Clock", qos.CLOCK)
writer.add_topic(interface.ODOMETRY, "nav_msgs/msg/Odometry", qos.LOCKSTEP)
print("writing", flush=True)
k = 0
while True:
    t = k * 20_000_000
    writer.write(interface.CLOCK, serialize_message(clock_message(t)), t)
    writer.write(interface.ODOMETRY, serialize_message(odometry_message([float(k)] + [0.0] * 9, t)), t)
    k += 1
    time.sleep(0.001)
"""


def test_a_writer_killed_with_sigkill_leaves_a_bag_readable_up_to_its_last_complete_chunk(tmp_path):
    path = tmp_path / "killed.mcap"
    pythonpath = os.pathsep.join([str(REPO / "src" / "auv_common"), str(REPO / "src" / "auv_bringup"),
                                  os.environ.get("PYTHONPATH", "")])
    proc = subprocess.Popen([sys.executable, "-c", WRITER_PROCESS, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=dict(os.environ, PYTHONPATH=pythonpath))
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 30.0)
        assert ready and proc.stdout.readline() == b"writing\n", proc.stderr.read1().decode()
        time.sleep(1.0)
        assert proc.poll() is None, proc.stderr.read().decode()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = list(read_messages(path))
    assert len(caught) == 1 and issubclass(caught[0].category, TruncatedBagWarning)
    odometry = [m for m in got if m.topic == interface.ODOMETRY]
    assert len(odometry) >= 1
    # what is readable is a prefix of what was written: nothing lost in the middle, nothing half-read
    positions = [deserialize_message(m.data, Odometry).pose.pose.position.x for m in odometry]
    assert positions == [float(k) for k in range(len(odometry))]
    clock = [m.log_time_ns for m in got if m.topic == interface.CLOCK]  # a chunk may end between the two
    assert clock in ([k * STEP_NS for k in range(len(odometry))], [k * STEP_NS for k in range(len(odometry) + 1)])


def test_the_step_ledger_counts_what_a_recording_lacks():
    """auv_bringup.bag_steps: the steps from the first /clock to the last, and which lack their /clock or their
    odometry, as the recorder and the direct runtime keep them in a bag's metadata."""
    from auv_bringup.bag_steps import StepLedger, describe, recording_summary

    ledger = StepLedger()
    for k in (0, 1, 2, 4, 5):           # the tick of step 3 lost
        ledger.on_clock(k * STEP_NS)
    for k in (0, 1, 3, 4, 5):           # the odometry of step 2 lost
        ledger.on_odometry(k * STEP_NS)
    ledger.on_odometry(-7)              # before time started: no step of the run
    summary = recording_summary({"auv_pathfollow.recording": ledger.summary()})
    assert summary == {"step_ns": STEP_NS, "first_ns": 0, "last_ns": 5 * STEP_NS, "steps": 6, "missing_clock": 1,
                       "missing_odometry": 1, "missing_steps": 2}
    assert describe(summary) == "6 steps, 2 missing (no /clock: 1, no odometry: 1)"
    clock_only = StepLedger(odometry_recorded=False)
    for k in range(3):
        clock_only.on_clock(k * STEP_NS)
    assert clock_only.summary()["missing_odometry"] == "-1" and clock_only.summary()["missing_steps"] == "0"
    assert StepLedger().summary()["steps"] == "0" and recording_summary({}) is None
