"""The live view: the graph's messages in, Foxglove channels out (docs/design.md §16).

:class:`MissionView` is fed each message as the CDR bytes that went over the wire (a ``raw=True``
subscription of the ``viewer`` node, or a bag's message in ``auv-replay --view``) with the wall-clock time,
and serves, on a foxglove-sdk context:

- every recorded topic but /clock under its own name, as the CDR it came as with its ``ros2msg`` schema
  (the very definition the recorder writes into a bag), so that a Foxglove layout names the same topics
  live and in a bag;
- ``/tf`` (``foxglove.FrameTransforms``): world (ENU) -> world_ned -> base_link_frd -> sonar_frd, and
  world_ned -> leg_<k> for every leg of the path;
- ``/viewer/scene`` (``foxglove.SceneUpdate``): the waypoint path and the active leg, the vehicle's trail,
  its hull, the sonar's fan and returns, the avoidance offset;
- ``/viewer/fin_limit`` (JSON): ±δ_max, once known and then every :data:`STATIC_PERIOD`, for the fin plots.

It never waits and never buffers: a channel sends about ``publish_rate`` messages per wall-clock second at
most (at least :data:`SLACK` of a period apart), the latest one when it may (the rest are dropped; the SDK
also drops a slow client's oldest), so that in lockstep, where the graph runs many times faster than real
time, the view costs the loop little. The scene goes out in parts, each when it changed: the trail in chunks
(a new point re-sends its chunk), the fan with each scan, the path with a leg switch, the offset while it is
not zero. What a late client must have -- the static frames, the path, the obstacles, the whole scene -- is
sent again every :data:`STATIC_PERIOD`. Log times are simulation time: a message's own stamp where it has one, else the
latest simulation time seen.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import foxglove
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import LaserScan

from auv_bringup import viewer_scene as scene
from auv_bringup.bag_definitions import message_definition
from auv_bringup.cdr import decode
from auv_bringup.message_types import stamp_ns
from auv_bringup.report_settings import hull_from_values, number
from auv_common import interface
from auv_common.fields import spec, validate
from auv_model.hull import HullSettings

TF_TOPIC = "/tf"
SCENE_TOPIC = "/viewer/scene"
FIN_LIMIT_TOPIC = "/viewer/fin_limit"
# a channel sends again once SLACK of its period has passed: a poll a little early (timer jitter) must not
# skip a frame, which it would with exactly one period between sends
SLACK = 0.9
STATIC_PERIOD = 1.0  # s (wall): the static frames, the latched topics and the hull, again for late clients
# every topic the recorder records but /clock (the view's time, not a picture)
RELAYED_TOPICS = {topic: type_name for topic, type_name in interface.RECORDED_TOPICS.items()
                  if topic != interface.CLOCK}
# sent as they come: rare, and each one counts (a contact, the path, a moving obstacle's place); /diagnostics is
# throttled per status name, but a status that is not OK, a contact's and "mission complete" are never held
UNTHROTTLED = frozenset({interface.PATH, interface.OBSTACLES, interface.CONTACT})
EVERY_ONE = frozenset(UNTHROTTLED | {interface.DIAGNOSTICS})  # the topics of which a reader must keep every sample
LATCHED = (interface.PATH, interface.OBSTACLES)
_STAMPED = frozenset(interface.RECORDED_TOPICS) - {interface.CLOCK, interface.DIAGNOSTICS}
OK = DiagnosticStatus.OK
FIN_LIMIT_SCHEMA = {"type": "object", "title": "fin limit",
                    "properties": {"upper": {"type": "number", "description": "δ_max, rad"},
                                   "lower": {"type": "number", "description": "−δ_max, rad"}}}


@dataclass(frozen=True)
class ViewerSettings:
    """The viewer node's parameters: where it serves, and how much it sends."""

    host: str = spec("127.0.0.1", "", "", "address the Foxglove WebSocket server listens on (0.0.0.0: every "
                     "interface)")
    port: int = spec(8765, "", "", "TCP port of the Foxglove WebSocket server (Foxglove's default)", minimum=1,
                     maximum=65535)
    publish_rate: float = spec(30.0, "", "Hz", "most messages a channel sends per wall-clock second; the rest are "
                               "dropped (the view never slows the loop)", minimum=1.0, maximum=1000.0)
    trail_spacing: float = spec(0.5, "", "m", "distance between the points of the vehicle's trail",
                                minimum=0.01, maximum=100.0)
    trail_length: int = spec(20000, "", "", "points of the trail kept (the oldest go first)", minimum=2,
                             maximum=1_000_000)

    def __post_init__(self) -> None:
        validate(self)
        if not self.host.strip():
            raise ValueError("'host' is empty")


def relay_schema(type_name: str) -> foxglove.Schema:
    """A relayed topic's schema: the ``ros2msg`` definition, as the recorder writes it into a bag."""
    return foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())


class MissionView:
    """The channels of the view on ``context``, and what it remembers of the mission to draw it."""

    def __init__(self, settings: ViewerSettings, context: foxglove.Context,
                 topics: Mapping[str, str] = RELAYED_TOPICS, broadcast_time: Callable[[int], None] | None = None,
                 complete_scene_period: float | None = None) -> None:
        """``complete_scene_period``: send every scene whole, at most once a period (a file's: a viewer that
        seeks shows a topic's last message, which must hold the whole scene); None: in parts, each when it
        changed (a live view's)."""
        self.settings, self.broadcast_time = settings, broadcast_time
        self.complete_scene_period = complete_scene_period
        self.context = context  # held: the SDK drops a context's channels with the last reference to it
        self.interval = SLACK / settings.publish_rate
        self.topics = dict(topics)
        self.channels = {topic: foxglove.Channel(topic, schema=relay_schema(type_name), message_encoding="cdr",
                                                 context=context)
                         for topic, type_name in self.topics.items()}
        self.tf = FrameTransformsChannel(TF_TOPIC, context=context)
        self.scene = SceneUpdateChannel(SCENE_TOPIC, context=context)
        self.fin_limit_channel = foxglove.Channel(FIN_LIMIT_TOPIC, schema=FIN_LIMIT_SCHEMA, context=context)
        self.time_ns = 0                                  # the latest simulation time seen
        self.pending: dict[str, tuple[str, bytes]] = {}   # key -> (topic, the latest message not yet sent)
        self.sent_wall: dict[str, float] = {}             # key -> when it was last sent (key: a topic, or
                                                          # /diagnostics#<status name>)
        self.latched: dict[str, bytes] = {}               # the latest path and obstacles, for late clients
        self.static_wall = -STATIC_PERIOD
        self.scene_wall = -1.0
        self.dirty: set[str] = set()      # the scene's parts to send again: "path", "hull", "fan", "avoidance"
        self.dirty_trail: set[int] = set()  # and the trail's chunks
        self.deleted: list[str] = []      # entities to delete with the next scene
        self.waypoints: list[tuple[float, float, float]] = []
        self.legs: list[scene.Transform] = []
        self.active_leg: int | None = None
        self.along_track = 0.0
        self.offset = (0.0, 0.0)
        self.trail = scene.Trail(settings.trail_spacing, settings.trail_length)
        self.hull: HullSettings | None = None
        self.fin_limit: float | None = None
        self.fan: scene.SceneEntity | None = None
        self.sent = dict.fromkeys(self.topics, 0)          # messages relayed per topic (diagnostics, tests)
        self.rejected: dict[str, int] = {}                 # per topic: messages the pictures could not use

    # -- input ---------------------------------------------------------------------------------------------
    def on_message(self, topic: str, cdr: bytes, now: float) -> None:
        """One message of ``topic`` as CDR, at wall-clock ``now`` (s)."""
        if topic == interface.CLOCK:
            self.time_ns = max(self.time_ns, stamp_ns(cdr, self.topics.get(topic, "rosgraph_msgs/msg/Clock")))
            return
        if topic not in self.channels:
            return
        if topic in UNTHROTTLED:
            self._send(topic, cdr)
            return
        key = topic
        if topic == interface.DIAGNOSTICS:
            key = self._status_key(cdr)
            if key is None:
                self._send(topic, cdr)
                return
        if now - self.sent_wall.get(key, -1e9) >= self.interval:
            self.pending.pop(key, None)
            self.sent_wall[key] = now
            self._send(topic, cdr)
        else:
            self.pending[key] = (topic, cdr)

    def _status_key(self, cdr: bytes) -> str | None:
        """The throttling key of a /diagnostics message (its first status's name); None for one never held."""
        try:
            statuses = decode(cdr, DiagnosticArray).status
        except ValueError:
            return None
        if not statuses or any(s.level != OK or s.name == interface.CONTACT_STATUS
                               or s.message == interface.MISSION_COMPLETE for s in statuses):
            return None
        return f"{interface.DIAGNOSTICS}#{statuses[0].name}"

    def flush(self, now: float) -> None:
        """Sends what is due: the held latest messages, the scene, and every STATIC_PERIOD the static part."""
        for key, (topic, cdr) in list(self.pending.items()):
            if now - self.sent_wall.get(key, -1e9) >= self.interval:
                del self.pending[key]
                self.sent_wall[key] = now
                self._send(topic, cdr)
        if now - self.static_wall >= STATIC_PERIOD:
            self.static_wall = now
            self._send_static()
        period = self.interval if self.complete_scene_period is None else self.complete_scene_period
        if (self.dirty or self.dirty_trail or self.deleted) and now - self.scene_wall >= period:
            self.scene_wall = now
            if self.complete_scene_period is not None:
                self.dirty, self.dirty_trail = {"path", "hull", "fan", "avoidance"}, set(self.trail.chunks())
            update = scene.scene_update(self._entities(), self.deleted, self.time_ns)
            self.dirty, self.dirty_trail, self.deleted = set(), set(), []
            self.scene.log(update, log_time=self.time_ns)
        if self.broadcast_time is not None:
            self.broadcast_time(self.time_ns)

    # -- output --------------------------------------------------------------------------------------------
    def _send(self, topic: str, cdr: bytes) -> None:
        stamp = stamp_ns(cdr, self.topics[topic]) if topic in _STAMPED else 0
        if stamp > self.time_ns:
            self.time_ns = stamp
        log_time = stamp if stamp > 0 else self.time_ns
        self.channels[topic].log(cdr, log_time=log_time)
        self.sent[topic] += 1
        if topic in LATCHED:
            self.latched[topic] = cdr
        handler = self._HANDLERS.get(topic)
        if handler is not None:
            try:
                handler(self, cdr, log_time)
            except (ValueError, IndexError, AttributeError):  # a short, foreign or non-finite message: relayed as
                self.rejected[topic] = self.rejected.get(topic, 0) + 1  # it came, drawn from nothing

    def _send_static(self) -> None:
        transforms = [scene.ENU_TO_NED, scene.BODY_TO_SONAR, *self.legs]
        self.tf.log(scene.frame_transforms(transforms, self.time_ns), log_time=self.time_ns)
        for topic, cdr in self.latched.items():
            self.channels[topic].log(cdr, log_time=self.time_ns)
        self._send_fin_limit()
        self.dirty |= {"path", "hull", "fan", "avoidance"}  # the whole scene, for a client that joined
        self.dirty_trail |= set(self.trail.chunks())

    def _send_fin_limit(self) -> None:
        if self.fin_limit is not None:
            self.fin_limit_channel.log({"upper": self.fin_limit, "lower": -self.fin_limit}, log_time=self.time_ns)

    def _entities(self) -> list[scene.SceneEntity]:
        t, dirty = self.time_ns, self.dirty
        entities = scene.trail_entities(self.trail, sorted(self.dirty_trail), t)
        if "path" in dirty and self.waypoints:
            entities += scene.path_entities(self.waypoints, self.active_leg, t)
        if "hull" in dirty and self.hull is not None:
            entities.append(scene.hull_entity(self.hull, t))
        if "fan" in dirty and self.fan is not None:
            entities.append(self.fan)
        if "avoidance" in dirty and self.active_leg is not None and 1 <= self.active_leg < len(self.waypoints):
            start, end = self.waypoints[self.active_leg - 1], self.waypoints[self.active_leg]
            length = sum((b - a) ** 2 for a, b in zip(start, end, strict=True)) ** 0.5
            entities.append(scene.avoidance_entity(self.active_leg, length, self.along_track, *self.offset, t))
        return entities

    # -- what the pictures need of each topic --------------------------------------------------------------
    def _on_odometry(self, cdr: bytes, t_ns: int) -> None:
        pose = decode(cdr, Odometry).pose.pose
        p, q = pose.position, pose.orientation
        if not all(map(math.isfinite, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))):
            raise ValueError("a non-finite pose")
        body = scene.body_transform((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        self.tf.log(scene.frame_transforms([body], t_ns), log_time=t_ns)
        changed, dropped = self.trail.add((p.x, p.y, p.z))
        self.dirty_trail |= changed
        self.deleted += [f"trail/{n}" for n in dropped]

    def _on_path(self, cdr: bytes, _t_ns: int) -> None:
        msg = decode(cdr, Path)
        self.waypoints = [(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in msg.poses]
        self.legs = scene.leg_transforms(self.waypoints)
        self.static_wall = -STATIC_PERIOD  # the new leg frames go out with the next flush
        self.dirty |= {"path", "avoidance"}

    def _on_path_error(self, cdr: bytes, _t_ns: int) -> None:
        msg = decode(cdr, PoseStamped)
        leg = msg.header.frame_id.removeprefix("leg_")
        active_leg = int(leg) if leg.isdigit() else None
        if active_leg != self.active_leg:
            self.active_leg = active_leg
            self.dirty |= {"path", "avoidance"}
        self.along_track = msg.pose.position.x
        if any(self.offset):  # the bar abreast of the vehicle moves with it
            self.dirty.add("avoidance")

    def _on_avoidance(self, cdr: bytes, _t_ns: int) -> None:
        point = decode(cdr, PointStamped).point
        offset = (point.y, point.z)
        if offset != self.offset:
            self.offset = offset
            self.dirty.add("avoidance")

    def _on_sonar(self, cdr: bytes, t_ns: int) -> None:
        msg = decode(cdr, LaserScan)
        self.fan = scene.fan_entity(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max, t_ns)
        self.dirty.add("fan")

    def _on_diagnostics(self, cdr: bytes, _t_ns: int) -> None:
        if self.hull is not None and self.fin_limit is not None:
            return  # all the view reads of them
        for status in decode(cdr, DiagnosticArray).status:
            values = {v.key: v.value for v in status.values}
            if status.name == interface.SIMULATOR_STATUS and self.hull is None:
                self.hull = hull_from_values(values, "hull_")
                if self.hull is not None:
                    self.dirty.add("hull")
            elif status.name == interface.CONTROLLER_STATUS and self.fin_limit is None:
                limit = number(values.get("fin_limit", "nan"))
                self.fin_limit = limit if limit == limit and limit > 0.0 else None
                self._send_fin_limit()

    _HANDLERS: dict[str, Callable[[MissionView, bytes, int], None]] = {
        interface.ODOMETRY: _on_odometry, interface.PATH: _on_path, interface.PATH_ERROR: _on_path_error,
        interface.AVOIDANCE: _on_avoidance, interface.SONAR: _on_sonar,
        interface.DIAGNOSTICS: _on_diagnostics}


def serve(settings: ViewerSettings, name: str) -> tuple[foxglove.Context, object]:
    """A foxglove-sdk WebSocket server on its own context; ConnectionError (one line) if it cannot listen."""
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name=name, host=settings.host, port=settings.port, context=context,
                                       capabilities=[foxglove.Capability.Time])
    except RuntimeError as exc:
        reason = str(exc).removeprefix("FoxgloveError: ")
        raise ConnectionError(f"cannot serve the view on {settings.host}:{settings.port}: {reason}") from None
    return context, server


def view_url(host: str, port: int) -> str:
    return f"ws://{host}:{port}"

