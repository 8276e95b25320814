"""``auv-replay``: publishes a recorded bag with its original timing, scaled, and /clock (docs/design.md §12).

    auv-replay BAG [--rate R] [--topics T ...] [--loop] [--no-clock] [--wait S] [--view [PORT]]
    auv-replay BAG --export-view OUT.mcap

Each message goes out as the CDR bytes it was recorded as (``Publisher.publish(bytes)``), on a publisher of
the type its schema names and of the QoS its channel offered (``offered_qos_profiles``: reliability,
durability and queue depth; an unknown history or depth 0, as rosbag2 records some publishers, gives a
queue of :data:`DEFAULT_DEPTH`). A message logged at t is published at wall time t0 + (t - t_first) / R.

/clock: the bag's log time, which the recorder keeps in simulation time. Before the first message of each
new log time, a rosgraph_msgs/Clock with that time; while waiting for the next message, ticks at
:data:`CLOCK_RATE` on the wall clock with the bag time reached so far (never past the next message). The bag's
own /clock messages are not published: the generated clock replaces them. When all topics play they are
left out (the other messages carry the same times); when ``--topics`` names /clock they set the pace, so that
``--topics /clock`` plays the bag's clock: every recorded tick at its time, once (and the wall-clock ticks
between them). ``--no-clock`` publishes no generated /clock (the recorded one, as recorded, if ``--topics``
names it).

A pass ends with the bag's last message: a bag recorded by the recorder ends at its mission's last /clock.

Before playing it waits (at most ``--wait`` S, default :data:`MATCH_TIMEOUT`) for every publisher to match
a subscriber, and at the end (at most :data:`ACK_TIMEOUT`) for reliable subscribers to acknowledge what was
sent. A keep-last queue is never deeper than the messages its topic has in the bag (the generated clock's
than the distinct log times played: it ticks at least once at each), which drops nothing within a pass and
mostly lets the acknowledgements come at once: Fast DDS sends a heartbeat, which is what a subscriber
acknowledges, with every sample once a writer's history is full, and otherwise only every 3 s. A queue
deeper than what it would ever hold kept every replay of a topic with few messages (the sonar of a short
bag) waiting its full ACK_TIMEOUT past the bag's end; now one in a few still does (measured: a topic whose
last messages come in a burst), never longer.

``--view [PORT]`` also serves what it plays to Foxglove (:class:`~auv_bringup.viewer_view.MissionView`, the live
view's own code fed the bag's messages as they are published), so that a recorded mission looks as it did
live; a port in use is one line and exit 2.

``--export-view OUT.mcap`` plays nothing: it writes what ``--view`` would serve, every message at the bag's
own rates, into a Foxglove-ready MCAP (the bag's topics, the frame tree, the scene), which Foxglove opens with
the shipped layout, 3-D panel included.

``--loop`` plays the bag again and again (the clock jumps back at each start) until Ctrl-C.

Exit codes: 0 when the bag has been played; 2 on bad input, with one line on stderr: a missing or
unreadable file, a file that is not MCAP, a topic named by --topics that the bag does not hold, a selected
topic of a message type that is not installed (leave it out with --topics); a truncated bag (its writer was
killed) is played up to its last complete chunk after one line saying so, and then also exits 2;
130 on Ctrl-C (143 on SIGTERM).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NoReturn

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_bringup import dds_profile
from auv_bringup.bag_errors import BagError
from auv_bringup.bag_qos import qos_from_yaml
from auv_bringup.bag_reader import BagMessage, BagReader
from auv_bringup.message_types import message_class
from auv_bringup.viewer_settings import port_argument
from auv_common import interface
from auv_common.ament import ensure_own_prefix

EXIT_OK, EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 130, 143
MATCH_TIMEOUT = 2.0   # s (wall): longest wait for subscribers before playing
ACK_TIMEOUT = 2.0     # s (wall): longest wait at the end for reliable subscribers to acknowledge
CLOCK_RATE = 100.0    # Hz (wall): /clock ticks between messages
DEFAULT_DEPTH = 100   # queue of a publisher whose recorded history is unknown (as the project's LOCKSTEP)
PROG = "auv-replay"
EXPORT_SCENE_PERIOD = 0.5  # s (simulated): --export-view writes the whole scene at most this often


class ReplayError(Exception):
    """Bad input; the message is one line."""


class _Terminated(Exception):
    """SIGTERM."""


# ------------------------------------------------------------------------------------------------------------
# what to play (no rclpy beyond QoS)

@dataclass(frozen=True)
class Track:
    """One topic to play: its type, the class that publishes it, the QoS to offer."""

    topic: str
    type_name: str
    message_class: type
    qos: QoSProfile


def publisher_qos(offered_yaml: str) -> tuple[QoSProfile, str | None]:
    """(the profile to publish with, a warning or None) from a channel's ``offered_qos_profiles``.

    Reliability, durability and the depth of a keep-last queue come from the offer; what the offer leaves
    unknown or to the system's default becomes reliable, volatile, keep-last :data:`DEFAULT_DEPTH`.
    """
    warning = None
    try:
        offered = qos_from_yaml(offered_yaml)
    except BagError as exc:
        offered = QoSProfile(depth=DEFAULT_DEPTH, history=HistoryPolicy.UNKNOWN)
        warning = f"{exc}; publishing reliable, volatile, depth {DEFAULT_DEPTH}"
    if offered.history == HistoryPolicy.KEEP_ALL:
        history, depth = HistoryPolicy.KEEP_ALL, offered.depth
    elif offered.history == HistoryPolicy.KEEP_LAST and offered.depth > 0:
        history, depth = HistoryPolicy.KEEP_LAST, offered.depth
    else:
        history, depth = HistoryPolicy.KEEP_LAST, DEFAULT_DEPTH
    reliability = offered.reliability
    if reliability not in (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT):
        reliability = ReliabilityPolicy.RELIABLE
    durability = offered.durability
    if durability not in (DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL):
        durability = DurabilityPolicy.VOLATILE
    return QoSProfile(history=history, depth=depth, reliability=reliability, durability=durability), warning


def no_deeper_than(profile: QoSProfile, messages: int) -> QoSProfile:
    """``profile`` with a keep-last queue no deeper than ``messages`` (at least 1): it holds all the same."""
    if profile.history != HistoryPolicy.KEEP_LAST or profile.depth <= messages:
        return profile
    return QoSProfile(history=profile.history, depth=max(1, messages), reliability=profile.reliability,
                      durability=profile.durability)


def fitted_queues(tracks: list[Track], messages: Iterable[BagMessage]) -> tuple[list[Track], int]:
    """(the tracks with queues no deeper than their messages, the number of distinct log times) of one pass."""
    counts = dict.fromkeys((track.topic for track in tracks), 0)
    times = set()
    for message in messages:
        counts[message.topic] += 1
        times.add(message.log_time_ns)
    return [replace(track, qos=no_deeper_than(track.qos, counts[track.topic])) for track in tracks], len(times)


def select_tracks(bag: Path, channels: dict[str, tuple[str, str]], topics: list[str] | None,
                  clock: bool) -> tuple[list[Track], list[str]]:
    """(the tracks to play, warning lines) from the bag's {topic: (type, QoS YAML)}; ReplayError on bad input."""
    if topics is not None:
        missing = [topic for topic in dict.fromkeys(topics) if topic not in channels]
        if missing:
            held = ", ".join(sorted(channels)) or "none"
            raise ReplayError(f"{bag}: no topic {', '.join(missing)} in the bag (it holds: {held})")
    wanted = list(channels) if topics is None else list(dict.fromkeys(topics))
    # the recorded /clock is replaced by the generated one; it is played (as the pace of the generated clock,
    # or with --no-clock as recorded) only if asked for
    if topics is None:
        wanted = [topic for topic in wanted if topic != interface.CLOCK]
    tracks, warnings = [], []
    for topic in wanted:
        type_name, offered = channels[topic]
        try:
            cls = message_class(type_name)
        except LookupError as exc:
            raise ReplayError(f"{bag}: {topic}: {exc}; leave the topic out with --topics") from None
        profile, warning = publisher_qos(offered)
        if warning:
            warnings.append(f"{topic}: {warning}")
        tracks.append(Track(topic, type_name, cls, profile))
    return tracks, warnings


# ------------------------------------------------------------------------------------------------------------
# timing (no rclpy)

@dataclass(frozen=True)
class Timeline:
    """Bag time <-> wall time for one pass: bag time ``start_ns`` is played at wall time ``start_wall``."""

    rate: float
    start_ns: int
    start_wall: float

    def wall_at(self, t_ns: int) -> float:
        return self.start_wall + (t_ns - self.start_ns) * 1e-9 / self.rate

    def bag_at(self, wall: float) -> int:
        return self.start_ns + int((wall - self.start_wall) * self.rate * 1e9)


def play_pass(messages: Iterable[BagMessage], rate: float, publish: Callable[[BagMessage], None],
              publish_clock: Callable[[int], None] | None, now: Callable[[], float] = time.monotonic,
              sleep: Callable[[float], None] = time.sleep) -> int:
    """Publishes one pass of ``messages`` (in log-time order) on their schedule; returns how many."""
    timeline = None
    last_clock = -1
    count = 0
    tick = 1.0 / CLOCK_RATE
    for message in messages:
        t_ns = message.log_time_ns
        if timeline is None:
            timeline = Timeline(rate, t_ns, now())
        deadline = timeline.wall_at(t_ns)
        while (remaining := deadline - now()) > 0:
            sleep(min(remaining, tick))
            if publish_clock is not None:
                reached = timeline.bag_at(now())
                if last_clock < reached < t_ns:
                    publish_clock(reached)
                    last_clock = reached
        if publish_clock is not None and t_ns > last_clock:
            publish_clock(t_ns)
            last_clock = t_ns
        publish(message)
        count += 1
    return count


# ------------------------------------------------------------------------------------------------------------
# the command

class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + error
        self.exit(EXIT_BAD_INPUT, f"{PROG}: {message} (see {PROG} --help)\n")


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = _Parser(prog=PROG, description="Publishes a recorded bag with its original timing (scaled) and /clock.")
    parser.add_argument("bag", metavar="BAG", type=Path, help="the .mcap file (as auv-launch --bag records it)")
    parser.add_argument("--rate", type=float, default=1.0, metavar="R", help="play R times as fast (default 1)")
    parser.add_argument("--topics", nargs="+", metavar="T", help="play only these topics (default: all)")
    parser.add_argument("--loop", action="store_true", help="play again from the start until Ctrl-C")
    parser.add_argument("--no-clock", action="store_true", help="publish no /clock")
    parser.add_argument("--view", type=port_argument, nargs="?", const=0, metavar="PORT",
                        help="also serve the replay to Foxglove on PORT (default: the viewer's, 8765), as the live "
                             "view does (docs/design.md §16)")
    parser.add_argument("--export-view", type=Path, metavar="OUT.mcap",
                        help="play nothing: write the view of the bag (its topics, the frame tree, the scene) into "
                             "OUT.mcap, which Foxglove opens with docs/foxglove/auv-pathfollow.json, 3-D panel and all")
    parser.add_argument("--wait", type=float, default=MATCH_TIMEOUT, metavar="S",
                        help=f"wait at most S wall seconds for subscribers before playing (default {MATCH_TIMEOUT:g})")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.rate) and args.rate > 0):
        parser.error(f"--rate {args.rate:g}: must be a positive number")
    if args.export_view is not None and (args.view is not None or args.loop):
        parser.error("--export-view plays nothing: not with --view or --loop")
    if not (math.isfinite(args.wait) and args.wait >= 0):
        parser.error(f"--wait {args.wait:g}: must be a non-negative number of seconds")
    return args


def _warn(text: str) -> None:
    print(f"{PROG}: warning: {text}", file=sys.stderr, flush=True)


_SIGNALLED: list[int] = []  # the signals that came, acted on at the next safe point (_check_signals)


def _on_signal(signum: int, _frame: object) -> None:
    """SIGINT and SIGTERM are noted, not raised where they land: an exception raised inside rclpy's publish
    can leave the publisher's handle held, and the node's teardown then waits for it for ever."""
    _SIGNALLED.append(signum)


def _check_signals() -> None:
    """Between two messages: KeyboardInterrupt for SIGINT, _Terminated for SIGTERM."""
    if _SIGNALLED:
        if _SIGNALLED[0] == signal.SIGTERM:
            raise _Terminated
        raise KeyboardInterrupt


def run(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    try:
        reader = BagReader(args.bag)
    except BagError as exc:
        raise ReplayError(str(exc)) from None
    with reader:
        if reader.truncated:
            _warn(f"{reader.problem}; playing what is readable")
        tracks, warnings = select_tracks(args.bag, reader.channels(), args.topics, clock=not args.no_clock)
        for warning in warnings:
            _warn(warning)
        topics = [track.topic for track in tracks]
        if not topics or reader.message_count == 0:
            print(f"{PROG}: {args.bag}: no messages to play", flush=True)
            return EXIT_BAD_INPUT if reader.truncated else EXIT_OK
        if args.export_view is not None:
            return export_view(reader, topics, args.bag, args.export_view)
        fitted, log_times = fitted_queues(tracks, reader.messages(topics))
        # only a pass that ends needs the fitted queues (they let the last acknowledgements come at once); a
        # looping replay keeps the recorded depths: with a queue exactly one pass deep its writers run full
        # from the second pass on, and in two fresh-clone suites a looping replay did not stop within 10 s
        # of SIGINT (never seen in the main checkout; the cause not pinned down)
        played = _play(reader, tracks, 1 << 30, args) if args.loop else _play(reader, fitted, log_times, args)
    print(f"{PROG}: played {played} messages from {args.bag}", flush=True)
    return EXIT_BAD_INPUT if reader.truncated else EXIT_OK


def _play(reader: BagReader, tracks: list[Track], log_times: int, args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock

    from auv_common import qos
    from auv_common.messages import clock_message

    # the short heartbeat (auv_bringup.dds_profile): the acknowledgements of the last messages come in ~0.1 s,
    # not ~3 s
    with dds_profile.for_this_process():
        try:
            rclpy.init(args=[], signal_handler_options=rclpy.SignalHandlerOptions.NO)  # our handlers: _on_signal
            node = rclpy.create_node("auv_replay")
        except Exception as exc:  # RCLError, e.g. for a ROS_DOMAIN_ID out of range
            reason = str(exc).split(", at /")[0].splitlines()[0]
            raise ReplayError(f"cannot start ROS 2: {reason}") from None
    view = server = None
    try:
        if args.view is not None:
            view, server = _serve_view(args.view)
        # the generated clock ticks at least once per distinct log time
        clock_pub = None if args.no_clock else node.create_publisher(Clock, interface.CLOCK,
                                                                     no_deeper_than(qos.CLOCK, log_times))
        # with the generated clock, a recorded /clock only sets the pace: play_pass publishes its time
        publishers = {track.topic: node.create_publisher(track.message_class, track.topic, track.qos)
                      for track in tracks if not (track.topic == interface.CLOCK and clock_pub is not None)}
        everyone = list(publishers.values()) + ([clock_pub] if clock_pub is not None else [])
        deadline = time.monotonic() + args.wait
        while time.monotonic() < deadline and any(pub.get_subscription_count() < 1 for pub in everyone):
            _check_signals()
            time.sleep(0.02)
        alone = [pub.topic_name for pub in everyone if pub.get_subscription_count() < 1]
        if alone and len(alone) < len(everyone):  # (a replay into nobody, for a viewer, is one the user chose)
            print(f"{PROG}: no subscriber of {', '.join(alone)} within --wait {args.wait:g} s: playing them all the "
                  f"same (a subscriber that matches later gets only what its topic keeps)", file=sys.stderr,
                  flush=True)

        def publish(message: BagMessage) -> None:
            _check_signals()
            if message.topic in publishers:
                publishers[message.topic].publish(message.data)
            if view is not None:
                now = time.monotonic()
                view.on_message(message.topic, message.data, now)
                view.flush(now)

        def publish_clock(t_ns: int) -> None:
            _check_signals()
            clock_pub.publish(clock_message(t_ns))

        topics = [track.topic for track in tracks]
        print(f"{PROG}: playing {args.bag}: {len(topics)} topic(s) at {args.rate:g}x"
              + (", looping" if args.loop else "") + ("" if clock_pub is None else ", with /clock"), flush=True)
        played = 0
        while True:
            played += play_pass(reader.messages(topics), args.rate, publish,
                                None if clock_pub is None else publish_clock)
            if not args.loop:
                break
        if view is not None:  # what is held back, and the last scene
            view.flush(time.monotonic() + 1.0)
        deadline = time.monotonic() + ACK_TIMEOUT
        for pub in everyone:
            pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
        return played
    finally:
        if server is not None:
            server.stop()
        node.destroy_node()
        rclpy.try_shutdown()


def export_view(reader: BagReader, topics: list[str], bag: Path, out: Path) -> int:
    """--export-view: the bag's messages through MissionView into an MCAP file, in simulation time, unthrottled
    at the bag's rates (``publish_rate`` per simulated second is above every topic's), the scene whole every
    :data:`EXPORT_SCENE_PERIOD` (a viewer that seeks shows each topic's last message), written by the SDK."""
    import foxglove

    from auv_bringup.viewer_settings import ViewerSettings
    from auv_bringup.viewer_view import MissionView

    if out.resolve() == bag.resolve():
        raise ReplayError(f"--export-view {out}: that is the bag itself")
    context = foxglove.Context()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        writer = foxglove.open_mcap(out, allow_overwrite=True, context=context)
    except (OSError, RuntimeError) as exc:
        raise ReplayError(f"--export-view {out}: cannot write it ({str(exc).removeprefix('FoxgloveError: ')})") \
            from None
    view = MissionView(ViewerSettings(publish_rate=1000.0), context, complete_scene_period=EXPORT_SCENE_PERIOD)
    count = 0
    try:
        for message in reader.messages(sorted(set(topics) | {interface.CLOCK})):
            _check_signals()  # Ctrl-C: the file is finished with what was written (130)
            seconds = message.log_time_ns * 1e-9  # the view's clock is the bag's: a period is simulated time
            view.on_message(message.topic, message.data, seconds)
            view.flush(seconds)
            count += 1
        view.flush(math.inf)
    finally:
        writer.close()
    print(f"{PROG}: wrote the view of {count} messages from {bag} to {out}", flush=True)
    return EXIT_BAD_INPUT if reader.truncated else EXIT_OK


def _serve_view(port: int):
    """(the MissionView, its server) for --view (port 0: the viewer's default); ReplayError (one line) if the
    port cannot be listened on."""
    from auv_bringup.viewer_settings import ViewerSettings, view_url
    from auv_bringup.viewer_view import live_view

    settings = ViewerSettings(port=port) if port else ViewerSettings()
    try:
        view, server = live_view(settings, PROG)
    except ConnectionError as exc:
        raise ReplayError(f"--view: {exc}") from None
    print(f"{PROG}: serving the view on {view_url(settings.host, server.port)}", flush=True)
    return view, server


def main(argv: list[str] | None = None) -> None:
    ensure_own_prefix()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)
    try:
        code = run(argv)
        _check_signals()  # one that came after the last message
    except ReplayError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    except _Terminated:
        print(f"{PROG}: terminated", file=sys.stderr)
        code = EXIT_TERMINATED
    sys.exit(code)


if __name__ == "__main__":
    main()
