"""The live view: the graph's messages in, Foxglove channels out (docs/design.md §16).

:class:`MissionView` is fed each message as the CDR bytes that went over the wire (a ``raw=True``
subscription of the ``viewer`` node, or a bag's message in ``auv-replay --view``) with the wall-clock time,
and serves, on a foxglove-sdk context:

- every recorded topic but /clock under its own name, as the CDR it came as with its ``ros2msg`` schema
  (the very definition the recorder writes into a bag), so that a Foxglove layout names the same topics
  live and in a bag;
- ``/tf`` (``foxglove.FrameTransforms``): world (ENU) -> world_ned -> base_link_frd -> sonar_frd (the body
  levelled: the fan is horizontal), and world_ned -> leg_<k> for every leg of the path;
- ``/viewer/scene`` (``foxglove.SceneUpdate``): the waypoint path and the active leg, the vehicle's trail
  (entities ``trail/<n>``), its hull, the sonar's fan and returns, the avoidance offset;
- ``/viewer/fin_limit`` (JSON): ±δ_max, once known and then every :data:`STATIC_PERIOD`, for the fin plots.

It never waits and never buffers: a channel (a /diagnostics status name counts as one) sends at most about
``publish_rate`` messages per wall-clock second (at least :data:`SLACK` of a period apart), the latest one
when it may; the rest are dropped, and the SDK drops a slow client's oldest. A status whose level or message
changed, a contact, the path and the obstacles are always sent. So in lockstep, where the graph runs many
times faster than real time, the view costs the loop little. The scene goes out in parts, each when it
changed: the trail in chunks (a new point re-sends its chunk), the fan with each scan, the path with a leg
switch, the offset while it is not zero; whole when a client subscribes to it (:class:`JoinListener`). The
static frames, the path and the obstacles go out again every :data:`STATIC_PERIOD`. Log times are simulation
time: a message's own stamp where it has one, else the latest simulation time seen. Time that goes back (a
looping replay, a viewer left running into the next mission) starts the view afresh.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import foxglove
from diagnostic_msgs.msg import DiagnosticArray
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import LaserScan

from auv_bringup import viewer_scene as scene
from auv_bringup.bag_definitions import message_definition
from auv_bringup.cdr import decode
from auv_bringup.message_types import stamp_ns
from auv_bringup.report_settings import hull_from_values, real_value
from auv_bringup.viewer_settings import (
    FIN_LIMIT_TOPIC,
    LATCHED,
    RELAYED_TOPICS,
    SCENE_TOPIC,
    TF_TOPIC,
    UNTHROTTLED,
    ViewerSettings,
)
from auv_common import interface
from auv_model.hull import HullSettings

# a channel sends again once SLACK of its period has passed: a poll a little early (timer jitter) must not
# skip a frame, which it would with exactly one period between sends
SLACK = 0.9
STATIC_PERIOD = 1.0   # s (wall): the static frames, the latched topics and the fin limit, again for late clients
RESTART_BACK = 1_000_000_000  # ns: time going back by more than this is a new mission (or a replay's new pass)
SCENE_PARTS = frozenset({"path", "hull", "fan", "avoidance"})
_STAMPED = frozenset(interface.RECORDED_TOPICS) - {interface.CLOCK, interface.DIAGNOSTICS}
FIN_LIMIT_SCHEMA = {"type": "object", "title": "fin limit",
                    "properties": {"upper": {"type": "number", "description": "δ_max, rad"},
                                   "lower": {"type": "number", "description": "−δ_max, rad"}}}


def relay_schema(type_name: str) -> foxglove.Schema:
    """A relayed topic's schema: the ``ros2msg`` definition, as the recorder writes it into a bag."""
    return foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())


class MissionView:
    """The channels of the view on ``context``, and what it remembers of the mission to draw it."""

    def __init__(self, settings: ViewerSettings, context: foxglove.Context,
                 broadcast_time: Callable[[int], None] | None = None, complete_scene_period: float | None = None,
                 on_restart: Callable[[], None] | None = None) -> None:
        """``complete_scene_period``: send every scene whole, at most once a period (a file's: a viewer that
        seeks shows a topic's last message, which must hold the whole scene); None: in parts, each when it
        changed (a live view's). ``on_restart``: called when time goes back (the server's clear_session)."""
        self.settings, self.broadcast_time, self.on_restart = settings, broadcast_time, on_restart
        self.complete_scene_period = complete_scene_period
        self.context = context  # held: the SDK drops a context's channels with the last reference to it
        self.interval = SLACK / settings.publish_rate
        self.channels = {topic: foxglove.Channel(topic, schema=relay_schema(type_name), message_encoding="cdr",
                                                 context=context)
                         for topic, type_name in RELAYED_TOPICS.items()}
        self.tf = FrameTransformsChannel(TF_TOPIC, context=context)
        self.scene = SceneUpdateChannel(SCENE_TOPIC, context=context)
        self.fin_limit_channel = foxglove.Channel(FIN_LIMIT_TOPIC, schema=FIN_LIMIT_SCHEMA, context=context)
        self.latched: dict[str, bytes] = {}               # the latest path and obstacles, for late clients
        self.waypoints: list[tuple[float, float, float]] = []
        self.legs: list[scene.Transform] = []
        self.hull: HullSettings | None = None
        self.fin_limit: float | None = None
        self.joined = False  # a client subscribed to the scene: send it whole (set from the server's thread)
        self.sent = dict.fromkeys(RELAYED_TOPICS, 0)          # messages relayed per topic (diagnostics, tests)
        self.rejected: dict[str, int] = {}                 # per topic: messages the pictures could not use
        self.static_wall = -math.inf
        self._start_mission()

    def _start_mission(self) -> None:
        """What belongs to one mission: forgotten when time goes back."""
        self.time_ns = 0                                  # the latest simulation time seen
        self.pending: dict[str, tuple[str, bytes]] = {}   # key -> (topic, the latest message not yet sent)
        self.sent_wall: dict[str, float] = {}             # key -> when it was last sent (a topic, or
                                                          # /diagnostics#<status name>)
        self.statuses: dict[str, tuple[bytes, str]] = {}  # status name -> (level, message) last sent
        self.scene_wall = self.broadcast_wall = -math.inf
        self.dirty: set[str] = set(SCENE_PARTS)           # the scene's parts to send again
        self.dirty_trail: set[int] = set()                # and the trail's chunks
        self.deleted: list[str] = []                      # entities to delete with the next scene
        self.active_leg: int | None = None
        self.along_track = 0.0
        self.offset = (0.0, 0.0)
        self.trail = scene.Trail(self.settings.trail_spacing, self.settings.trail_length)
        self.fan: scene.SceneEntity | None = None

    def _restart(self, t_ns: int) -> None:
        old_trail = [f"trail/{n}" for n in self.trail.chunks()]
        self._start_mission()
        self.deleted, self.time_ns = old_trail, t_ns
        self.static_wall = -math.inf  # the frames, the path and the obstacles at once, at the new time
        if self.on_restart is not None:
            self.on_restart()

    def _advance(self, t_ns: int) -> None:
        """The simulation time is now at least ``t_ns``; far behind the latest, a new mission."""
        if t_ns < self.time_ns - RESTART_BACK:
            self._restart(t_ns)
        elif t_ns > self.time_ns:
            self.time_ns = t_ns

    # -- input ---------------------------------------------------------------------------------------------
    def on_message(self, topic: str, cdr: bytes, now: float) -> None:
        """One message of ``topic`` as CDR, at wall-clock ``now`` (s)."""
        if topic == interface.CLOCK:
            self._advance(stamp_ns(cdr, interface.RECORDED_TOPICS[interface.CLOCK]))
            return
        if topic not in self.channels:
            return
        if topic in UNTHROTTLED:
            self._send(topic, cdr)
            return
        key, always = topic, False
        if topic == interface.DIAGNOSTICS:
            key, always = self._status_key(cdr)
        if always or now - self.sent_wall.get(key, -math.inf) >= self.interval:
            self.pending.pop(key, None)
            self.sent_wall[key] = now
            self._send(topic, cdr)
        else:
            self.pending[key] = (topic, cdr)

    def _status_key(self, cdr: bytes) -> tuple[str, bool]:
        """(the throttling key of a /diagnostics message: its first status's name, whether it must go now): a
        contact's, and one whose level or message is not what was last sent under its name, must."""
        try:
            statuses = decode(cdr, DiagnosticArray).status
        except Exception:  # noqa: BLE001 -- malformed, or not CDR at all: relayed as it came, never held
            return interface.DIAGNOSTICS, True
        if not statuses:
            return interface.DIAGNOSTICS, True
        changed = False
        for s in statuses:
            if s.name == interface.CONTACT_STATUS or self.statuses.get(s.name) != (s.level, s.message):
                self.statuses[s.name] = (s.level, s.message)
                changed = True
        return f"{interface.DIAGNOSTICS}#{statuses[0].name}", changed

    def flush(self, now: float) -> None:
        """Sends what is due: the held latest messages, the scene, and every STATIC_PERIOD the static part."""
        for key, (topic, cdr) in list(self.pending.items()):
            if now - self.sent_wall.get(key, -math.inf) >= self.interval:
                del self.pending[key]
                self.sent_wall[key] = now
                self._send(topic, cdr)
        if now - self.static_wall >= STATIC_PERIOD:
            self.static_wall = now
            self._send_static()
        if self.joined:
            self.joined = False
            self._whole_scene()
        period = self.interval if self.complete_scene_period is None else self.complete_scene_period
        if (self.dirty or self.dirty_trail or self.deleted) and now - self.scene_wall >= period:
            self.scene_wall = now
            if self.complete_scene_period is not None:
                self._whole_scene()
            update = scene.scene_update(self._entities(), self.deleted, self.time_ns)
            self.dirty, self.dirty_trail, self.deleted = set(), set(), []
            self.scene.log(update, log_time=self.time_ns)
        if self.broadcast_time is not None and now - self.broadcast_wall >= self.interval:
            self.broadcast_wall = now
            self.broadcast_time(self.time_ns)

    # -- output --------------------------------------------------------------------------------------------
    def _send(self, topic: str, cdr: bytes) -> None:
        stamp = stamp_ns(cdr, RELAYED_TOPICS[topic]) if topic in _STAMPED else 0
        if topic == interface.ODOMETRY:  # the loop's time, as /clock: the one that may go back (a new mission)
            self._advance(stamp)
        elif stamp > self.time_ns:  # a latched message stamped 0 that comes late is no new mission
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
            except Exception:  # noqa: BLE001 -- a short, foreign or non-finite message: relayed as it came,
                self.rejected[topic] = self.rejected.get(topic, 0) + 1  # drawn from nothing, and counted

    def _send_static(self) -> None:
        transforms = [scene.ENU_TO_NED, *self.legs]
        self.tf.log(scene.frame_transforms(transforms, self.time_ns), log_time=self.time_ns)
        for topic, cdr in self.latched.items():
            self.channels[topic].log(cdr, log_time=self.time_ns)
        self._send_fin_limit()

    def _whole_scene(self) -> None:
        self.dirty |= SCENE_PARTS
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
            length = math.dist(self.waypoints[self.active_leg - 1], self.waypoints[self.active_leg])
            entities.append(scene.avoidance_entity(self.active_leg, length, self.along_track, *self.offset, t))
        return entities

    # -- what the pictures need of each topic --------------------------------------------------------------
    def _on_odometry(self, cdr: bytes, t_ns: int) -> None:
        pose = decode(cdr, Odometry).pose.pose
        p, q = pose.position, pose.orientation
        if not all(map(math.isfinite, (p.x, p.y, p.z, q.x, q.y, q.z, q.w))):
            raise ValueError("a non-finite pose")
        body = scene.body_transform((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        self.tf.log(scene.frame_transforms([body, scene.sonar_transform(body.rotation)], t_ns), log_time=t_ns)
        changed, dropped = self.trail.add((p.x, p.y, p.z))
        self.dirty_trail = (self.dirty_trail | changed) - set(dropped)
        self.deleted += [f"trail/{n}" for n in dropped]

    def _on_path(self, cdr: bytes, _t_ns: int) -> None:
        msg = decode(cdr, Path)
        self.waypoints = [(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in msg.poses]
        self.legs = scene.leg_transforms(self.waypoints)
        self.static_wall = -math.inf  # the new leg frames go out with the next flush
        self.dirty |= {"path", "avoidance"}

    def _on_path_error(self, cdr: bytes, _t_ns: int) -> None:
        msg = decode(cdr, PoseStamped)
        active_leg = interface.leg_of_frame(msg.header.frame_id)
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
        self.fan = scene.fan_entity(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_max, t_ns,
                                    msg.header.frame_id or interface.SONAR_FRAME)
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
                limit = real_value(values, "fin_limit")
                self.fin_limit = limit if limit is not None and limit > 0.0 else None
                self._send_fin_limit()

    _HANDLERS: dict[str, Callable[[MissionView, bytes, int], None]] = {
        interface.ODOMETRY: _on_odometry, interface.PATH: _on_path, interface.PATH_ERROR: _on_path_error,
        interface.AVOIDANCE: _on_avoidance, interface.SONAR: _on_sonar,
        interface.DIAGNOSTICS: _on_diagnostics}


class JoinListener:
    """The server's listener (foxglove-sdk's ServerListener protocol): a client that subscribes to the scene
    gets it whole at the next flush. Called on the server's thread, so it only sets a flag."""

    def __init__(self) -> None:
        self.view: MissionView | None = None

    def on_subscribe(self, _client: object, channel: object) -> None:
        if self.view is not None and getattr(channel, "topic", None) == SCENE_TOPIC:
            self.view.joined = True

    def on_unsubscribe(self, _client: object, _channel: object) -> None:
        """Nothing to do; but the server calls it for every channel of a client that leaves, and logged an
        AttributeError for each (16 lines per disconnect) while the listener lacked it."""


def serve(settings: ViewerSettings, name: str, listener: JoinListener | None = None) -> tuple[foxglove.Context,
                                                                                              object]:
    """A foxglove-sdk WebSocket server on its own context; ConnectionError (one line) if it cannot listen."""
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name=name, host=settings.host, port=settings.port, context=context,
                                       capabilities=[foxglove.Capability.Time], server_listener=listener)
    except RuntimeError as exc:
        reason = str(exc).removeprefix("FoxgloveError: ")
        raise ConnectionError(f"cannot serve the view on {settings.host}:{settings.port}: {reason}") from None
    return context, server


def live_view(settings: ViewerSettings, name: str) -> tuple[MissionView, object]:
    """(a MissionView, its server): the server's time is the view's, a new mission clears the clients' state,
    and a client that subscribes to the scene gets it whole. ConnectionError if it cannot listen."""
    listener = JoinListener()
    context, server = serve(settings, name, listener)
    view = MissionView(settings, context, broadcast_time=server.broadcast_time, on_restart=server.clear_session)
    listener.view = view
    return view, server
