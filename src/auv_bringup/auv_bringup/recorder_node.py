"""The ``recorder`` node: every topic of the graph into one rosbag2-compatible MCAP file (docs/design.md §10, §13).

It runs in a process of its own, as rosbag2's recorder does, and subscribes to each recorded topic with
``raw=True``, so what it writes is exactly the CDR that went over the wire.

Times: every message is logged in simulation time, so that a bag's time range is its mission's, from the
first /clock to the last (in a launcher run: 0 to the mission's end). Log time and publish time are the same.
A /clock message is logged at the time it carries; any other message at the simulation time when it was
received -- the value of the last /clock received before it, looked up by the middleware's reception stamp,
i.e. what a sim-time clock read on its arrival, however late the callback runs. So:

- a message that arrives before the first /clock (the transient-local path and obstacles, the nodes'
  start-up heartbeats) is held back and written when the first /clock comes, at that /clock's time, before
  it and in the order the messages came; one received before the first /clock but handled after it gets
  the same time. Its header stamp is never used: a heartbeat's is the publisher's wall clock. Should no
  /clock ever come (the graph never started), the held messages are written at 0 when the file is finished;
- a message that arrives after the last /clock (the shutdown heartbeats and statuses) is logged at the last
  simulation time, so nothing extends the bag past the mission's end;
- a message of a topic stamped in simulation time (:data:`SIMULATION_STAMPED`) is logged no earlier than its
  stamp, and one stamped ahead of every /clock received is held until that /clock comes (:class:`LogTimes`):
  a /clock the middleware lost and sent again must not pull the other topics' log times back.

/clock is subscribed to as the time base even when it is not recorded; ``use_sim_time`` plays no part.

Crash safety: :class:`~auv_bringup.bag_writer.BagWriter` writes each chunk as soon as it is complete, and the
recorder also closes the chunk in progress once per wall-clock second, so a recorder killed with SIGKILL
leaves a file readable up to its last complete chunk (at most about a second lost). What is held back
before the first /clock is in memory only: a recorder killed before time starts leaves a bag with no
messages. SIGINT and SIGTERM stop it gracefully: it keeps recording until its subscriptions have been quiet
for a moment (at most :data:`DRAIN_LIMIT`), then finishes the file (summary, footer).

/diagnostics, once per wall-clock second: the message count per topic, and ``ready`` = whether every
recorded topic's subscription has matched at least one publisher (``unmatched`` lists those that have not).
"""

from __future__ import annotations

import bisect
import heapq
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile

from auv_bringup.bag_errors import BagError
from auv_bringup.bag_steps import RECORDING_METADATA, StepLedger
from auv_bringup.bag_writer import BagWriter
from auv_bringup.message_types import message_class, stamp_ns
from auv_common import interface, qos
from auv_common.fields import spec
from auv_common.messages import diagnostics_message
from auv_common.node_main import EXIT_OK, end_node, main_for
from auv_common.parameters import ConfigurationError, declare_dataclasses

FLUSH_PERIOD = 1.0         # s (wall): the chunk in progress is closed at least this often
DIAGNOSTICS_PERIOD = 1.0   # s (wall)
# The subscriptions queue deeper than the publishers (LOCKSTEP keeps 100): the loop does not wait for the
# recorder, so a recorder that falls behind for a moment must buffer, not lose, what it has not written.
QUEUE_DEPTH = 5000
BATCH = 100                # messages a callback takes from its subscription at most
DRAIN_QUIET = 0.2          # s (wall) without a message after SIGINT/SIGTERM before the file is finished
DRAIN_LIMIT = 10.0         # s (wall) at most between the signal and finishing the file
_CLOCK_TYPE = interface.RECORDED_TOPICS[interface.CLOCK]


@dataclass(frozen=True)
class RecorderSettings:
    """What to record and where."""

    output: str = spec("", "", "", "the .mcap file to write (required; an existing file is replaced)")
    topics: tuple[str, ...] = spec(tuple(interface.RECORDED_TOPICS), "", "",
                                   "topics to record, each one of auv_common.interface.RECORDED_TOPICS "
                                   "(default: all of them)")

    def __post_init__(self) -> None:
        if not self.output:
            raise ValueError("parameter 'output' is required: the .mcap file to write")
        if not self.topics:
            raise ValueError("parameter 'topics' is empty: nothing to record")
        unknown = [topic for topic in self.topics if topic not in interface.RECORDED_TOPICS]
        if unknown:
            raise ValueError(f"parameter 'topics': {', '.join(repr(t) for t in unknown)} not recordable "
                             f"(known: {', '.join(interface.RECORDED_TOPICS)})")


def subscription_qos(offered: QoSProfile) -> QoSProfile:
    """The publisher's profile with a deeper queue (QUEUE_DEPTH): compatible, and nothing is dropped in a burst."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(offered.depth, QUEUE_DEPTH),
                      reliability=offered.reliability, durability=offered.durability)


# ------------------------------------------------------------------------------------------------------------
# simulation time by reception time (no rclpy)

class ReceptionClock:
    """Simulation time by reception time: the value of the last /clock received at or before a given moment.

    The middleware stamps every sample with the wall time it was received; looking the simulation time up by
    that stamp, rather than reading the clock when a callback gets round to the message, keeps a log time
    right when the recorder runs behind the graph. Holds the last :data:`KEEP` ticks; a reception older than
    the oldest tick held (before the first /clock, or more than KEEP ticks behind) gets that tick's value.
    """

    KEEP = 4096

    def __init__(self) -> None:
        self._received: list[int] = []  # wall ns, in reception order
        self._values: list[int] = []    # simulation ns

    @property
    def latest(self) -> int | None:
        return self._values[-1] if self._values else None

    def add(self, received_ns: int, value_ns: int) -> None:
        if self._received and received_ns < self._received[-1]:
            received_ns = self._received[-1]  # keep the lookup sorted should two stamps tie out of order
        self._received.append(received_ns)
        self._values.append(value_ns)
        if len(self._values) > 2 * self.KEEP:
            del self._received[:-self.KEEP], self._values[:-self.KEEP]

    def at(self, received_ns: int) -> int | None:
        """Simulation time at wall time ``received_ns`` (0: unknown, take the latest); None before any /clock."""
        if not self._values:
            return None
        if received_ns <= 0:  # a middleware that does not stamp receptions: as of now
            return self._values[-1]
        index = bisect.bisect_right(self._received, received_ns) - 1
        return self._values[max(index, 0)]


# Topics whose header stamp is, by the interface contract, the simulation time the message answers (the lockstep
# loop, its diagnostics-free outputs, the contact marker): a message of these cannot have been sent before its
# stamp. /diagnostics is not among them (the recorder's own status is stamped with its last /clock, not with the
# step it answers), nor the heartbeats (stamped with their node's wall clock), nor /clock.
SIMULATION_STAMPED = frozenset(interface.RECORDED_TOPICS) - {interface.CLOCK, interface.DIAGNOSTICS,
                                                             interface.HEARTBEAT}


class LogTimes:
    """The log time of every message (the rules of this module's docstring), with no rclpy: a message is
    handed in with its reception stamp and, for a :data:`SIMULATION_STAMPED` topic, its header stamp, and
    comes back -- now or later -- as ``(topic, cdr, log time)`` to write, in the order to write them.

    A message of a simulation-stamped topic is logged no earlier than its stamp: its sender had the /clock
    of that time, so the recorder's not having it yet means that /clock is late (a sample the middleware lost
    and sent again, ~0.1 s to 3 s later, while the messages of the other topics came on time). Logged by the
    reception clock alone, every message of those seconds got the last /clock before the gap: a bag of
    issue 15's CI had its odometry of t = 15.02 ... 19.82 s all at 15.00 s. A message stamped ahead of every
    /clock received is held until a /clock of its time comes, and is then written at its stamp; one whose
    /clock never comes, at the last simulation time when the file is finished.
    """

    def __init__(self) -> None:
        self.clock = ReceptionClock()
        self.before_start: list[tuple[str, bytes]] = []  # (topic, CDR) of what came before the first /clock
        self.ahead: list[tuple[int, int, str, bytes]] = []  # heap: (stamp, arrival, topic, CDR) ahead of /clock
        self._arrivals = 0

    @property
    def held(self) -> int:
        return len(self.before_start) + len(self.ahead)

    def on_clock(self, received_ns: int, t_ns: int, cdr: bytes) -> list[tuple[str, bytes, int]]:
        """A /clock tick: what it releases (the messages held before the first /clock, at its time), itself,
        then the messages it releases that were stamped ahead (at their stamps)."""
        self.clock.add(received_ns, t_ns)
        out = [(topic, data, t_ns) for topic, data in self.before_start]
        self.before_start.clear()
        out.append((interface.CLOCK, cdr, t_ns))
        while self.ahead and self.ahead[0][0] <= t_ns:
            stamp, _, topic, data = heapq.heappop(self.ahead)
            out.append((topic, data, stamp))
        return out

    def on_message(self, topic: str, cdr: bytes, received_ns: int, stamp: int = 0) -> list[tuple[str, bytes, int]]:
        """Any other message, with its header stamp (used only for a simulation-stamped topic; 0: none)."""
        t_ns = self.clock.at(received_ns)
        if t_ns is None:
            self.before_start.append((topic, cdr))
            return []
        if stamp > t_ns and topic in SIMULATION_STAMPED:
            if stamp > self.clock.latest:  # its /clock has not come yet
                self._arrivals += 1
                heapq.heappush(self.ahead, (stamp, self._arrivals, topic, cdr))
                return []
            t_ns = stamp
        return [(topic, cdr, t_ns)]

    def finish(self) -> list[tuple[str, bytes, int]]:
        """What is still held when the file is finished: at the last simulation time (0 if time never started)."""
        t_ns = self.clock.latest or 0
        out = [(topic, data, t_ns) for topic, data in self.before_start]
        out += [(topic, data, t_ns) for _, _, topic, data in sorted(self.ahead)]
        self.before_start.clear()
        self.ahead.clear()
        return out


# ------------------------------------------------------------------------------------------------------------
# the node

# the node's parameters: (dataclass, name prefix), declared in this order; configure() checks what it can
# before the node starts -- auv-launch runs both
PARAMETER_GROUPS = ((RecorderSettings, ""),)


def configure(settings: RecorderSettings) -> dict[str, type]:
    """topic -> message class of each recorded topic (ConfigurationError if a type is not installed)."""
    try:
        return {topic: message_class(interface.RECORDED_TOPICS[topic]) for topic in settings.topics}
    except LookupError as exc:
        raise ConfigurationError(str(exc)) from None


class RecorderNode(Node):
    """Subscribes (raw) to the recorded topics and writes every message with :class:`BagWriter`."""

    def __init__(self, in_order: bool = False) -> None:
        """``in_order``: for the composed runtime's one EventsExecutor, whose callbacks cannot take the
        MessageInfo: each message is logged at the latest /clock taken before it, which is exact where every
        publisher is in this process (the executor takes the messages in the order they were published)."""
        super().__init__("recorder")
        self.in_order = in_order
        (self.settings,) = declare_dataclasses(self, *PARAMETER_GROUPS)
        classes = configure(self.settings)
        topics = list(dict.fromkeys(self.settings.topics))  # in the given order, each once
        types = {topic: interface.RECORDED_TOPICS[topic] for topic in topics}
        clock_class = message_class(interface.RECORDED_TOPICS[interface.CLOCK])

        self.path = Path(self.settings.output)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = BagWriter(self.path)
        except OSError as exc:
            raise ConfigurationError(f"parameter 'output': cannot create {self.path.parent} ({exc.strerror})") from None
        except BagError as exc:
            raise ConfigurationError(f"parameter 'output': {exc}") from None
        try:
            for topic in topics:
                self.writer.add_topic(topic, types[topic], qos.TOPIC_QOS[topic])
        except BagError as exc:
            self.writer.close()
            raise ConfigurationError(str(exc)) from None

        self.counts = dict.fromkeys(topics, 0)
        self.log_times = LogTimes()
        self.ledger = StepLedger(odometry_recorded=interface.ODOMETRY in topics)  # the bag's own count of its steps
        self.last_message_wall = time.monotonic()
        self.stop_requested_wall: float | None = None
        self.record_clock = interface.CLOCK in topics
        # /clock is the time base, subscribed to whether or not it is recorded
        on_clock = (lambda cdr: self.on_clock(cdr, {})) if in_order else self.on_clock
        self.clock_sub = self.create_subscription(clock_class, interface.CLOCK, on_clock,
                                                  subscription_qos(qos.TOPIC_QOS[interface.CLOCK]), raw=True)
        self.subscriptions_by_topic = {interface.CLOCK: self.clock_sub} if self.record_clock else {}
        for topic in topics:
            if topic != interface.CLOCK:
                self.subscriptions_by_topic[topic] = self.create_subscription(
                    classes[topic], topic, self._recorder_for(topic),
                    subscription_qos(qos.TOPIC_QOS[topic]), raw=True)
        self.diag_pub = self.create_publisher(DiagnosticArray, interface.DIAGNOSTICS, qos.DIAGNOSTICS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(FLUSH_PERIOD, self.on_flush, clock=wall)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics, clock=wall)
        self.create_timer(0.05, self.on_stop_check, clock=wall)
        self.get_logger().info(f"recording {len(topics)} topic(s) to {self.path}")

    # the message path: a callback records its message, then takes what else is already queued on the same
    # subscription (up to BATCH), which spares the executor's per-message overhead when the graph runs fast

    def on_clock(self, cdr: bytes, info: dict) -> None:
        t_ns = stamp_ns(cdr, _CLOCK_TYPE)
        self._write(self.log_times.on_clock(info.get("received_timestamp", 0), t_ns, cdr))
        self.ledger.on_clock(t_ns)
        if self.record_clock:
            self.counts[interface.CLOCK] += 1
            self.last_message_wall = time.monotonic()

    def _write(self, messages: list[tuple[str, bytes, int]]) -> None:
        write, record_clock = self.writer.write, self.record_clock
        for topic, cdr, t_ns in messages:
            if topic != interface.CLOCK or record_clock:
                write(topic, cdr, t_ns, t_ns)

    def _drain_clock(self) -> None:
        """Takes every /clock already received, so that the reception clock is up to date."""
        sub = self.clock_sub
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                self.on_clock(*taken)

    def _recorder_for(self, topic: str):
        write = self.writer.write
        counts = self.counts
        log_times = self.log_times
        type_name = interface.RECORDED_TOPICS[topic] if topic in SIMULATION_STAMPED else None
        on_step = self.ledger.on_odometry if topic == interface.ODOMETRY else None

        def record(cdr: bytes, info: dict) -> None:
            if not self.in_order:
                self._drain_clock()
            stamp = stamp_ns(cdr, type_name) if type_name else 0
            if on_step is not None:
                on_step(stamp)
            for _, data, t_ns in log_times.on_message(topic, cdr, info.get("received_timestamp", 0), stamp):
                write(topic, data, t_ns, t_ns)
            counts[topic] += 1

        if self.in_order:  # the executor takes each message itself; the latest /clock is this one's
            return lambda cdr: record(cdr, {})

        def on_message(cdr: bytes, info: dict) -> None:
            record(cdr, info)
            sub = self.subscriptions_by_topic[topic]
            with sub.handle:
                for _ in range(BATCH - 1):
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    record(*taken)
            self.last_message_wall = time.monotonic()

        return on_message

    def on_flush(self) -> None:
        self.writer.flush_chunk()

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the node's heartbeat carries (docs/design.md §10): the latest /clock received (-1: none yet)."""
        latest = self.log_times.clock.latest
        return ((interface.HEARTBEAT_ANSWERED, -1 if latest is None else latest),)

    def unmatched_topics(self) -> list[str]:
        return [topic for topic, sub in self.subscriptions_by_topic.items() if sub.get_publisher_count() < 1]

    def publish_diagnostics(self) -> None:
        unmatched = self.unmatched_topics()
        ready = not unmatched
        values: list[tuple[str, object]] = [("ready", ready), ("unmatched", " ".join(unmatched)),
                                            ("output", str(self.path)), ("messages", self.writer.message_count)]
        values += list(self.counts.items())
        self.diag_pub.publish(diagnostics_message(
            self.log_times.clock.latest or 0, interface.RECORDER_STATUS,
            "recording" if ready else "waiting for publishers",
            values, DiagnosticStatus.OK if ready else DiagnosticStatus.WARN))

    # stopping: a signal only asks; the timer finishes once the subscriptions are drained

    def request_stop(self) -> None:
        if self.stop_requested_wall is None:
            self.stop_requested_wall = time.monotonic()
        else:  # a second signal: stop now
            self.stop_requested_wall = time.monotonic() - DRAIN_LIMIT

    def on_stop_check(self) -> None:
        if self.stop_requested_wall is None:
            return
        now = time.monotonic()
        if now - self.last_message_wall >= DRAIN_QUIET or now - self.stop_requested_wall >= DRAIN_LIMIT:
            if now - self.last_message_wall < DRAIN_QUIET:
                self.get_logger().warning(f"messages still coming {DRAIN_LIMIT:g} s after the stop: the bag is "
                                          f"finished without the rest")
            end_node(self, EXIT_OK, f"recorder stopped: {self.writer.message_count} messages in {self.path}")

    def destroy_node(self) -> None:
        """Finishes the bag (summary and footer) on every way out of the node, then destroys it."""
        writer = getattr(self, "writer", None)
        if writer is not None:
            if getattr(self, "log_times", None) is not None:  # what is held: at the last simulation time
                self._write(self.log_times.finish())
                writer.add_metadata(RECORDING_METADATA, self.ledger.summary())
            writer.close()
        super().destroy_node()


def _recorder_stopping_on_signals() -> RecorderNode:
    """The node, with SIGINT and SIGTERM turned into a graceful stop instead of rclpy's immediate shutdown.

    rclpy's own handlers shut the context down and raise KeyboardInterrupt wherever the main thread is -- maybe
    in the middle of writing a message; these only set a flag that the node's timer acts on.
    Installed before the node is built: a signal that comes while it starts (it logs "recording" before
    the factory returns) is kept and acted on, rather than meeting rclpy's handler and an unfinished bag.
    """
    import rclpy.signals

    rclpy.signals.uninstall_signal_handlers()
    built: list[RecorderNode] = []
    early_signals: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        if built:
            built[0].request_stop()
        else:
            early_signals.append(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    node = RecorderNode()
    built.append(node)
    for _ in early_signals:
        node.request_stop()
    return node


def main() -> None:
    # the SingleThreadedExecutor: the callbacks take the MessageInfo (reception timestamps), which the
    # EventsExecutor of these wheels cannot pass (auv_common.node_main)
    main_for("recorder", _recorder_stopping_on_signals, executor_factory=SingleThreadedExecutor)


if __name__ == "__main__":
    main()
