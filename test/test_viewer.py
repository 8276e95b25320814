"""The live Foxglove view (issue 19, docs/design.md §16): the frame tree's geometry against the guidance's own
path errors, what MissionView sends and drops, and, through real processes and a WebSocket client that speaks
the protocol (test/foxglove_client.py): a paced run served completely, clients that come and go while a lockstep
run goes on undisturbed (its odometry the direct runtime's, byte for byte), a replayed bag served the same way,
a port in use as one line, and the shipped layout resolving every path it plots."""

from __future__ import annotations

import base64
import json
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import foxglove
import numpy as np
import pytest
import websockets
from diagnostic_msgs.msg import DiagnosticStatus
from foxglove.messages import FrameTransforms, SceneUpdate
from foxglove_client import Capture, collect, connect_and_leave, decoder, free_port, wait_until_serving
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from auv_bringup.bag_reader import BagReader
from auv_bringup.direct import run_direct
from auv_bringup.scenario import load_scenario
from auv_bringup.viewer_layout import LAYOUT_NAME, layout_text
from auv_bringup.viewer_scene import (
    ENU_ROOT,
    ENU_TO_NED,
    Trail,
    body_transform,
    fan_entity,
    leg_transforms,
    sonar_transform,
)
from auv_bringup.viewer_settings import FIN_LIMIT_TOPIC, RELAYED_TOPICS, SCENE_TOPIC, TF_TOPIC, ViewerSettings
from auv_bringup.viewer_view import MissionView
from auv_common import interface
from auv_common.geometry import quaternion_from_pitch_yaw
from auv_common.messages import diagnostics_message, odometry_message
from auv_guidance.path import Leg, path_errors

from conftest import PAPER_SCENARIO, PARAMS_FILE, REPO, next_domain_id
from test_graph import launch_command
from test_runtimes import mission_file, odometry

LAYOUT_FILE = REPO / "docs" / "foxglove" / LAYOUT_NAME
VIEW_TOPICS = set(RELAYED_TOPICS) | {TF_TOPIC, SCENE_TOPIC, FIN_LIMIT_TOPIC}


def rotation(q) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w): the textbook formula, not the project's."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _sdk_decoder(cls):
    schema = cls.get_schema()
    return decoder({"encoding": "protobuf", "schemaName": schema.name,
                    "schema": base64.b64encode(schema.data).decode()})


def _tf(payload: bytes):
    return _sdk_decoder(FrameTransforms)(payload)


def sdk_scene(payload: bytes):
    return _sdk_decoder(SceneUpdate)(payload)


def sdk_decoded(message):
    """A foxglove-sdk message as protobuf decodes it from its own schema (the SDK's objects hide their fields)."""
    return _sdk_decoder(type(message))(message.encode())


# -- geometry, no process ---------------------------------------------------------------------------------------

def test_the_enu_root_shows_north_as_y_east_as_x_and_depth_as_down():
    r = rotation(ENU_TO_NED.rotation)
    assert (ENU_TO_NED.parent, ENU_TO_NED.child) == (ENU_ROOT, interface.WORLD_FRAME)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-15)   # north is ENU's y
    np.testing.assert_allclose(r @ [0, 1, 0], [1, 0, 0], atol=1e-15)   # east is ENU's x
    np.testing.assert_allclose(r @ [0, 0, 1], [0, 0, -1], atol=1e-15)  # depth is down



def test_the_sonar_frame_is_the_body_levelled_so_the_fan_is_drawn_horizontal_where_it_was_cast():
    """The scan is cast in the horizontal plane at the heading (auv_sonar.sonar): sonar_frd's x is the heading
    in the horizontal, its z straight down, at any pitch; at zero pitch it is the body frame."""
    for pitch, yaw in ((0.0, 0.3), (0.25, -2.0), (-0.4, 1.2)):
        body = body_transform((1.0, 2.0, 3.0), quaternion_from_pitch_yaw(pitch, yaw))
        sonar = sonar_transform(body.rotation)
        assert (sonar.parent, sonar.child, sonar.translation) == (interface.BODY_FRAME, interface.SONAR_FRAME,
                                                                  (0.0, 0.0, 0.0))
        world = rotation(body.rotation) @ rotation(sonar.rotation)
        np.testing.assert_allclose(world @ [1, 0, 0], [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)
        np.testing.assert_allclose(world @ [0, 0, 1], [0.0, 0.0, 1.0], atol=1e-12)


def test_a_leg_frame_takes_the_guidances_path_errors_back_to_the_position():
    """A point of leg k's frame at (x_e, y_e, z_e) is where the guidance computes those errors: legs that turn,
    climb and dive, checked against auv_guidance.path, not against the viewer's own formula."""
    waypoints = [(0.0, 0.0, 0.0), (30.0, 10.0, 5.0), (20.0, 40.0, -3.0), (-10.0, 40.0, -3.0)]
    rng = np.random.default_rng(7)
    for k, frame in enumerate(leg_transforms(waypoints), start=1):
        leg = Leg.between(k, waypoints[k - 1], waypoints[k])
        assert (frame.parent, frame.child) == (interface.WORLD_FRAME, f"leg_{k}")
        for position in rng.uniform(-50, 50, size=(5, 3)):
            e = path_errors(leg, position, 0.0, 0.0)
            back = rotation(frame.rotation) @ [e.along_track, e.cross_track, e.vertical] + frame.translation
            np.testing.assert_allclose(back, position, atol=1e-9)


def test_the_trail_keeps_a_point_per_spacing_in_chunks_and_drops_the_oldest_chunk():
    trail = Trail(spacing=1.0, length=4)
    trail.CHUNK = 2
    changes = [trail.add((0.3 * k, 0.0, 0.0)) for k in range(20)]
    kept = [k for k, (changed, _) in enumerate(changes) if changed]
    assert kept == [0, 4, 8, 12, 16]                             # one point per metre
    # point n is in chunk n // 2; a chunk's first point closes the one before; beyond 4 + 2 points a chunk goes
    assert [changes[k] for k in kept] == [({0}, []), ({0}, []), ({0, 1}, []), ({1}, []), ({1, 2}, [])]
    assert [p[0] for p in trail.points] == pytest.approx([0.0, 1.2, 2.4, 3.6, 4.8])
    for k in range(20, 40):
        changed, dropped = trail.add((0.3 * k, 0.0, 0.0))
        if dropped:
            assert dropped == [trail.first // 2 - 1] and trail.first // 2 - 1 not in changed
    assert 4 <= len(trail.points) <= 6 and trail.first % 2 == 0
    joined = [p for n in trail.chunks() for p in trail.chunk(n)[:-1]] + [trail.points[-1]]
    assert joined == trail.points                                 # the chunks cover the trail, joined end to end


def test_the_fan_draws_a_ray_to_each_return_and_its_outline_at_the_maximum_range():
    ranges = [math.inf, 10.0, -math.inf, 20.0, math.inf]
    fan = sdk_decoded(fan_entity(ranges, -math.pi / 2, math.pi / 4, 100.0, 1_500_000_000))
    outline, rays = fan.lines
    assert fan.frame_id == interface.SONAR_FRAME and (fan.timestamp.seconds, fan.timestamp.nanos) == (1, 500_000_000)
    assert len(outline.points) == len(ranges) + 2
    assert all(math.hypot(p.x, p.y) == pytest.approx(100.0) for p in outline.points[1:-1])
    ends = [(round(p.x, 9), round(p.y, 9)) for p in rays.points[1::2]]
    assert ends == [(round(10 * math.cos(-math.pi / 4), 9), round(10 * math.sin(-math.pi / 4), 9)),
                    (round(20 * math.cos(math.pi / 4), 9), round(20 * math.sin(math.pi / 4), 9))]


# -- MissionView, no process: what it sends, read back from an MCAP sink on its context ---------------------------

def _view_to_file(tmp_path: Path, feed) -> dict[str, list[tuple[int, bytes]]]:
    """Runs ``feed(view)`` on a MissionView whose context writes an MCAP file; topic -> [(log time, payload)]."""
    from mcap.reader import make_reader

    context = foxglove.Context()
    path = tmp_path / "view.mcap"
    writer = foxglove.open_mcap(path, context=context)
    feed(MissionView(ViewerSettings(publish_rate=10.0), context))
    writer.close()
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def test_the_view_sends_a_channel_at_most_publish_rate_times_a_second_the_latest_when_it_may(tmp_path):
    odometry_cdr = [serialize_message(odometry_message([0.02 * k] + [0.0] * 9, 20_000_000 * k)) for k in range(50)]
    contact = serialize_message(diagnostics_message(5, interface.CONTACT_STATUS, "contact", [("contacts", 1)]))
    steps = [serialize_message(diagnostics_message(k, interface.GUIDANCE_STATUS, "", [("leg", 1)]))
             for k in range(50)]
    beats = [serialize_message(diagnostics_message(k, "heartbeat/sonar", "alive", ())) for k in range(50)]
    warnings = [serialize_message(diagnostics_message(k, interface.SIMULATOR_STATUS, "rejected commands", (),
                                                      level=DiagnosticStatus.WARN)) for k in range(50)]

    def feed(view: MissionView) -> None:
        for k, cdr in enumerate(odometry_cdr):  # 50 odometries within 0.049 s of wall time
            for topic, message in ((interface.ODOMETRY, cdr), (interface.DIAGNOSTICS, contact),
                                   (interface.DIAGNOSTICS, steps[k]), (interface.DIAGNOSTICS, beats[k]),
                                   (interface.DIAGNOSTICS, warnings[k] if k >= 10 else None)):
                if message is not None:
                    view.on_message(topic, message, 100.0 + 0.001 * k)
        view.flush(100.05)   # too early: 0.09 s (SLACK of the period) between two sends at 10 Hz
        view.flush(100.09)   # the latest one goes: jitter of a tenth of a period does not skip a frame
        view.flush(100.3)    # nothing new to send

    sent = _view_to_file(tmp_path, feed)
    odometries = sent[interface.ODOMETRY]
    assert [payload for _, payload in odometries] == [odometry_cdr[0], odometry_cdr[-1]]
    assert [t for t, _ in odometries] == [0, 49 * 20_000_000]           # logged at their stamps
    statuses = [payload for _, payload in sent[interface.DIAGNOSTICS]]
    assert statuses.count(contact) == 50                                  # every contact
    assert [m for m in statuses if m in steps] == [steps[0], steps[-1]]   # a node's status: the latest, per name
    assert [m for m in statuses if m in beats] == [beats[0], beats[-1]]
    # a status that turns to a warning is sent when it turns (after its OK step), then throttled like any other
    assert [m for m in statuses if m in warnings] == [warnings[10], warnings[-1]]
    bodies = [t for _, payload in sent[TF_TOPIC] for t in _tf(payload).transforms
              if t.child_frame_id == interface.BODY_FRAME]
    assert [t.translation.x for t in bodies] == [0.0, pytest.approx(0.98)]  # a frame for each odometry sent


def test_a_malformed_or_non_finite_message_is_relayed_as_it_came_and_drawn_from_nothing(tmp_path):
    good = serialize_message(odometry_message([1.0] + [0.0] * 9, 20_000_000))
    nan = serialize_message(odometry_message([math.nan] + [0.0] * 9, 40_000_000))
    views = []

    def feed(view: MissionView) -> None:
        views.append(view)
        # NaN, cut short, empty, another encapsulation (rclpy raises RMWError, not ValueError, on it)
        for k, cdr in enumerate((good, nan, good[:30], b"\x00\x01\x00\x00", b"\x00\x07" + bytes(60))):
            view.on_message(interface.ODOMETRY, cdr, 100.0 + k)
        view.on_message(interface.DIAGNOSTICS, b"\x00\x07" + bytes(60), 106.0)

    sent = _view_to_file(tmp_path, feed)
    assert len(sent[interface.ODOMETRY]) == 5 and len(sent[interface.DIAGNOSTICS]) == 1  # relayed as they came
    bodies = [t for _, p in sent[TF_TOPIC] for t in _tf(p).transforms if t.child_frame_id == interface.BODY_FRAME]
    assert len(bodies) == 1 and views[0].trail.points == [(1.0, 0.0, 0.0)]
    assert views[0].rejected == {interface.ODOMETRY: 4}


def test_time_going_back_starts_the_view_afresh_and_a_whole_scene_holds_every_chunk_of_the_trail(tmp_path):
    """A looping replay or a viewer left running into the next mission: the old trail is deleted, the clients
    told to clear (on_restart); in a file (complete scenes) every scene message holds the whole trail."""
    restarts = []

    def odometry(t_s: float, north: float) -> bytes:
        return serialize_message(odometry_message([north] + [0.0] * 9, round(t_s * 1e9)))

    def feed(view: MissionView) -> None:
        view.on_restart = lambda: restarts.append(view.time_ns)
        for k in range(600):  # 600 m at 1 m/s, a point per metre: three chunks of 250
            view.on_message(interface.ODOMETRY, odometry(float(k), float(k)), float(k))
            view.flush(float(k))
        view.on_message(interface.ODOMETRY, odometry(0.0, 0.0), 600.0)  # the next pass, from the start
        view.flush(600.0)

    context = foxglove.Context()
    path = tmp_path / "view.mcap"
    writer = foxglove.open_mcap(path, context=context)
    feed(MissionView(ViewerSettings(publish_rate=1000.0, trail_spacing=1.0), context, complete_scene_period=0.5))
    writer.close()
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        scenes = [sdk_scene(m.data) for _, c, m in make_reader(stream).iter_messages(log_time_order=False)
                  if c.topic == SCENE_TOPIC]  # in the order written: the new pass's are logged at its time, 0
    assert restarts == [0]
    whole = [{e.id for e in u.entities if e.id.startswith("trail/")} for u in scenes[:-1]]
    assert whole[-1] == {"trail/0", "trail/1", "trail/2"} and all(ids for ids in whole[1:])
    last = scenes[-1]
    assert {d.id for d in last.deletions} == {"trail/0", "trail/1", "trail/2"}  # the old pass's trail goes
    assert [len(e.lines[0].points) if e.lines else 0 for e in last.entities if e.id.startswith("trail/")] == [0]


# -- through the graph ---------------------------------------------------------------------------------------------

def _environment() -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def _decoded(capture: Capture) -> dict[str, list[tuple[int, object]]]:
    """Every message the client received, decoded with its channel's advertised schema (any failure raises)."""
    decoders = {c["topic"]: decoder(c) for c in capture.channels.values()}
    out: dict[str, list[tuple[int, object]]] = {}
    for topic, log_time, payload in capture.messages:
        out.setdefault(topic, []).append((log_time, decoders[topic](payload)))
    return out


def _bag_odometry(bag: Path) -> dict[int, Odometry]:
    return {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec: m
            for m in (deserialize_message(cdr, Odometry) for cdr in odometry(bag))}


def _check_frames_and_pose(decoded: dict, bag: Path) -> int:
    """The frame tree reaches the ENU root from the sonar and from every leg; every body frame served is the
    recorded odometry's pose at its stamp, to the bit. Returns how many body frames were checked."""
    parents: dict[str, str] = {}
    bodies = []
    for _, message in decoded[TF_TOPIC]:
        for t in message.transforms:
            parents[t.child_frame_id] = t.parent_frame_id
            if t.child_frame_id == interface.BODY_FRAME:
                bodies.append(t)
    with BagReader(bag) as reader:
        path_cdr = next(reader.messages([interface.PATH])).data
    legs = len(_path_waypoints(path_cdr)) - 1
    for frame in [interface.SONAR_FRAME] + [interface.leg_frame(k) for k in range(1, legs + 1)]:
        chain = [frame]
        while chain[-1] in parents and len(chain) < 10:
            chain.append(parents[chain[-1]])
        assert chain[-1] == ENU_ROOT, (frame, chain)
    assert parents[interface.SONAR_FRAME] == interface.BODY_FRAME
    assert parents[interface.BODY_FRAME] == interface.WORLD_FRAME
    recorded = _bag_odometry(bag)
    for t in bodies:
        pose = recorded[t.timestamp.seconds * 1_000_000_000 + t.timestamp.nanos].pose.pose
        assert (t.translation.x, t.translation.y, t.translation.z) == (pose.position.x, pose.position.y,
                                                                       pose.position.z)
        assert (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w) == (
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w)
    return len(bodies)


def _path_waypoints(cdr: bytes) -> list[list[float]]:
    from nav_msgs.msg import Path as PathMessage

    return [[p.pose.position.x, p.pose.position.y, p.pose.position.z]
            for p in deserialize_message(cdr, PathMessage).poses]


@pytest.fixture(scope="module")
def paced_run(tmp_path_factory):
    """The paper mission, MPC+SMC, at real time with --view (the issue's command, cut to 8 s), and a client that
    connects as soon as the view serves and reads it until the run ends."""
    tmp_path = tmp_path_factory.mktemp("paced")
    port, bag = free_port(), tmp_path / "paced.mcap"
    command = launch_command(PAPER_SCENARIO, "mpc_smc", bag, "--realtime", "1", "--max-time", "8", "--view",
                             str(port))
    return (*_watched(command, port, 90.0), bag)


def _watched(command: list[str], port: int, seconds: float) -> tuple[int, str, str, Capture]:
    """Runs ``command``, which serves a view on ``port``, and reads the view until the server closes (at most
    ``seconds``); (exit code, stdout, stderr, what the client received). The process group is killed if left."""
    process = subprocess.Popen(command, env=_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, start_new_session=True)
    try:
        wait_until_serving(port, 60.0)
        capture = collect(f"ws://127.0.0.1:{port}", seconds)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, 9)
            process.wait()
    return process.returncode, out, err, capture


def test_a_paced_run_with_view_is_served_completely_and_decodes_with_its_advertised_schemas(paced_run):
    code, out, err, capture, bag = paced_run
    assert code == 0, err[-2000:]
    assert "live view on ws://127.0.0.1:" in out and capture.closed
    assert capture.server_info["op"] == "serverInfo" and "time" in capture.server_info["capabilities"]
    assert capture.topics() == VIEW_TOPICS
    with BagReader(bag) as reader:
        schemas = {topic: definition for topic, (_, definition) in _bag_schemas(reader).items()}
    for topic in RELAYED_TOPICS:  # the very definition the recorder writes into a bag
        channel = capture.channel(topic)
        assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == (
            "cdr", "ros2msg", RELAYED_TOPICS[topic])
        if topic in schemas:
            assert channel["schema"] == schemas[topic], topic
    for topic, name in ((TF_TOPIC, "foxglove.FrameTransforms"), (SCENE_TOPIC, "foxglove.SceneUpdate")):
        assert (capture.channel(topic)["encoding"], capture.channel(topic)["schemaName"]) == ("protobuf", name)
    decoded = _decoded(capture)  # every message decodes
    assert {interface.ODOMETRY, interface.SONAR, interface.PATH, interface.OBSTACLES, interface.SETPOINT,
            interface.ACTUATORS, TF_TOPIC, SCENE_TOPIC, FIN_LIMIT_TOPIC} <= set(decoded)
    assert _check_frames_and_pose(decoded, bag) >= 100                   # 8 s at up to 30 frames/s
    entities = {e.id: e for _, update in decoded[SCENE_TOPIC] for e in update.entities}
    assert {"path", "active_leg", "trail/0", "hull", "sonar_fan", "avoidance"} <= set(entities)
    recorded = {(m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z)
                for m in _bag_odometry(bag).values()}
    trail = entities["trail/0"].lines[0].points
    assert len(trail) >= 5 and all((p.x, p.y, p.z) in recorded for p in trail)  # the vehicle's own track
    limit = decoded[FIN_LIMIT_TOPIC][-1][1]
    assert limit == {"upper": pytest.approx(math.radians(25)), "lower": pytest.approx(-math.radians(25))}
    # the view's clock is the mission's: to the end, never backwards
    assert capture.times == sorted(capture.times) and capture.times[-1] >= 8_000_000_000 - 100_000_000
    # at real time, the view is not far behind: the last odometry it served is within its send period of the end
    assert max(t for t, _ in decoded[interface.ODOMETRY]) >= 8_000_000_000 - 100_000_000


def _bag_schemas(reader: BagReader) -> dict[str, tuple[str, str]]:
    from mcap.reader import make_reader

    with open(reader.path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return {channel.topic: (summary.schemas[channel.schema_id].name,
                            summary.schemas[channel.schema_id].data.decode())
            for channel in summary.channels.values()}


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    """A short mission (test_runtimes') in lockstep with --view, in the composed runtime (every node in one
    process, the viewer in its own), while one client watches and another connects and disconnects again and
    again; and the same mission in the direct runtime."""
    tmp_path = tmp_path_factory.mktemp("lockstep")
    scenario, port, bag = mission_file(tmp_path), free_port(), tmp_path / "viewed.mcap"
    launcher = subprocess.Popen(launch_command(scenario, "mpc_smc", bag, "--view", str(port), "--runtime", "composed"),
                                env=_environment(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    visits: list[dict] = []
    stop = threading.Event()

    def come_and_go() -> None:
        while not stop.is_set() and launcher.poll() is None:
            try:
                visits.append(connect_and_leave(f"ws://127.0.0.1:{port}"))
            except (OSError, TimeoutError, websockets.WebSocketException):  # the server stopping under it
                pass

    try:
        wait_until_serving(port, 60.0)
        visitor = threading.Thread(target=come_and_go)
        visitor.start()
        capture = collect(f"ws://127.0.0.1:{port}", 120.0)
        out, err = launcher.communicate(timeout=120)
    finally:
        stop.set()
        if launcher.poll() is None:
            os.killpg(launcher.pid, 9)
            launcher.wait()
    visitor.join(timeout=10)
    direct = tmp_path / "direct.mcap"
    run_direct(load_scenario(scenario), "mpc_smc", PARAMS_FILE, [], bag=direct, log=lambda line: None)
    return launcher.returncode, out, err, capture, visits, bag, direct


def test_clients_that_come_and_go_do_not_disturb_a_lockstep_run(lockstep_run):
    code, out, err, capture, visits, bag, direct = lockstep_run
    assert code == 0 and "mission complete" in out, err[-2000:]
    assert len(visits) >= 20 and all(v["op"] == "serverInfo" for v in visits)
    # a client that leaves is no error of the viewer's (16 lines of an AttributeError each time, before)
    viewer_log = (bag.with_suffix(".d") / "logs" / "viewer.log").read_text()
    assert "Error" not in viewer_log and "Traceback" not in viewer_log, viewer_log[-2000:]
    assert odometry(bag) == odometry(direct)  # the run is the one without any viewer, to the bit
    decoded = _decoded(capture)
    assert _check_frames_and_pose(decoded, bag) >= 20
    # in lockstep the view drops frames to keep up
    assert 0 < len(decoded[interface.ODOMETRY]) < len(odometry(bag))
    # the sphere beside the second leg is avoided: the shifted target line is drawn in the frame of its leg
    drawn = [e for _, update in decoded[SCENE_TOPIC] for e in update.entities if e.id == "avoidance" and e.lines]
    # (the predictive rule may begin to move away on the first leg, which the obstacle follows closely)
    assert drawn and interface.leg_frame(2) in {e.frame_id for e in drawn}
    assert {e.frame_id for e in drawn} <= {interface.leg_frame(1), interface.leg_frame(2)}
    assert all(abs(e.lines[0].points[0].y) > 0.1 for e in drawn)


def test_a_replayed_bag_is_served_the_same_way(lockstep_run, tmp_path):
    bag = lockstep_run[5]
    port = free_port()
    code, out, err, capture = _watched([sys.executable, "-m", "auv_bringup.replay", str(bag), "--rate", "16",
                                        "--view", str(port)], port, 60.0)
    assert code == 0 and f"serving the view on ws://127.0.0.1:{port}" in out, err
    assert capture.topics() == VIEW_TOPICS and capture.closed
    decoded = _decoded(capture)
    assert _check_frames_and_pose(decoded, bag) >= 10
    assert decoded[interface.PATH] and decoded[interface.OBSTACLES] and decoded[SCENE_TOPIC]


def test_a_bag_exported_with_its_view_opens_with_the_frames_and_a_whole_scene_in_every_message(lockstep_run,
                                                                                                  tmp_path):
    from mcap.reader import make_reader

    bag, out = lockstep_run[5], tmp_path / "view.mcap"
    command = [sys.executable, "-m", "auv_bringup.replay", str(bag), "--export-view", str(out)]
    done = subprocess.run(command, env=_environment(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and f"to {out}" in done.stdout, done.stderr
    channels = {c["topic"]: c for c in _file_channels(out)}
    with BagReader(bag) as reader:
        held = {m.topic for m in reader.messages([t for t in RELAYED_TOPICS if t in reader.channels()])}
    assert set(channels) == held | {TF_TOPIC, SCENE_TOPIC, FIN_LIMIT_TOPIC}  # a file has the channels written to
    with open(out, "rb") as stream:
        messages = [(channel.topic, message) for _, channel, message in make_reader(stream).iter_messages()]
    recorded = odometry(bag)
    assert [m.data for topic, m in messages if topic == interface.ODOMETRY] == recorded  # every one, unchanged
    capture = Capture(channels={k: c for k, c in enumerate(channels.values())},
                      messages=[(topic, m.log_time, m.data) for topic, m in messages])
    decoded = _decoded(capture)
    assert _check_frames_and_pose(decoded, bag) == len(recorded)         # a body frame for every odometry
    scenes = [update for _, update in decoded[SCENE_TOPIC]]
    assert len(scenes) >= 40 and all({"path", "hull", "trail/0"} <= {e.id for e in u.entities} for u in scenes[1:])
    for bad, line in (([str(bag)], "that is the bag itself"), (["x.mcap", "--view"], "not with --view or --loop")):
        refused = subprocess.run([sys.executable, "-m", "auv_bringup.replay", str(bag), "--export-view", *bad],
                                 env=_environment(), capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and line in refused.stderr and len(refused.stderr.splitlines()) == 1


def _file_channels(path: Path) -> list[dict]:
    """An MCAP file's channels as the protocol advertises them (topic, encodings, schema as text or base64)."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    out = []
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        text = schema.data.decode() if schema.encoding != "protobuf" else base64.b64encode(schema.data).decode()
        out.append({"topic": channel.topic, "encoding": channel.message_encoding, "schemaName": schema.name,
                    "schemaEncoding": schema.encoding, "schema": text})
    return out


def test_a_view_port_in_use_is_one_line_and_exit_2(tmp_path):
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        scenario = mission_file(tmp_path)
        launched = subprocess.run(launch_command(scenario, "mpc_smc", tmp_path / "x.mcap", "--view", str(port)),
                                  env=_environment(), capture_output=True, text=True, timeout=120)
        assert launched.returncode == 2 and not (tmp_path / "x.mcap").exists()
        assert launched.stderr.strip().splitlines() == [
            f"auv-launch: --view: cannot serve the view on 127.0.0.1:{port}: Address already in use (another "
            f"viewer? choose a port: --view PORT)"]
        viewer = subprocess.run([sys.executable, "-m", "auv_bringup.viewer_node", "--ros-args", "-p",
                                 f"port:={port}"], env=_environment(), capture_output=True, text=True, timeout=60)
        assert viewer.returncode == 2 and len(viewer.stderr.strip().splitlines()) == 1, viewer.stderr
        assert f"viewer: configuration error: parameter 'port': cannot serve the view on 127.0.0.1:{port}: " \
               f"Failed to bind port: Address already in use" in viewer.stderr
    direct = subprocess.run(launch_command(scenario, "mpc_smc", tmp_path / "y.mcap", "--view", "--runtime",
                                           "direct"), env=_environment(), capture_output=True, text=True, timeout=60)
    assert direct.returncode == 2 and direct.stderr.strip() == (
        "auv-launch: --view needs the graph's transport: use --runtime processes or composed")


# -- the layout ----------------------------------------------------------------------------------------------------

def _paths(node) -> list[str]:
    """Every plotted message path of the layout."""
    if isinstance(node, dict):
        found = [node["value"]] if isinstance(node.get("value"), str) and node["value"].startswith("/") else []
        return found + [p for value in node.values() for p in _paths(value)]
    if isinstance(node, list):
        return [p for value in node for p in _paths(value)]
    return []


def _resolve(message, path: str) -> float:
    """``a.b[2].c`` of a decoded message (attributes, dict keys, indices) -> the number it names."""
    value = message
    for part in path.replace("]", "").replace("[", ".").split("."):
        value = value[int(part)] if part.isdigit() else (value[part] if isinstance(value, dict)
                                                          else getattr(value, part))
    assert isinstance(value, (int, float)) and not isinstance(value, bool), (path, value)
    return value


def test_the_shipped_layout_is_the_builders_and_every_path_resolves_in_a_bag_or_the_view(paced_run):
    assert LAYOUT_FILE.read_text(encoding="utf-8") == layout_text(), \
        "docs/foxglove/auv-pathfollow.json is stale: python -m auv_bringup.viewer_layout docs/foxglove/" + LAYOUT_NAME
    layout = json.loads(LAYOUT_FILE.read_text(encoding="utf-8"))
    _, _, _, capture, bag = paced_run
    decoded = _decoded(capture)
    with BagReader(bag) as reader:
        schemas = _bag_schemas(reader)
        latest = {}
        for message in reader.messages([t for t in schemas if t != interface.CLOCK]):
            latest[message.topic] = message
    from mcap_ros2._dynamic import generate_dynamic

    paths = _paths(layout)
    assert len(paths) == 18
    for path in paths:
        topic, field = path.split(".", 1)
        if topic in schemas:   # a bag's topic: decoded from the bag with the bag's own schema
            name, text = schemas[topic]
            _resolve(generate_dynamic(name, text)[name](latest[topic].data), field)
        else:                  # the view's own
            assert topic == FIN_LIMIT_TOPIC, path
            _resolve(decoded[topic][-1][1], field)
    three_d = layout["content"]["items"][0]["content"]["config"]
    assert set(three_d["topics"]) <= VIEW_TOPICS and three_d["fixedFrame"] == ENU_ROOT
    assert three_d["followTf"] == interface.BODY_FRAME
