"""A minimal client of Foxglove's WebSocket protocol (``foxglove.sdk.v1``, the subprotocol the pinned
foxglove-sdk server speaks), written from the protocol, not with the SDK: what the live view's tests see.

It connects, takes the server's ``serverInfo`` and ``advertise`` messages, subscribes to every channel,
and collects the binary ``messageData`` (opcode 1: subscription id, log time, payload) and ``time``
(opcode 2) frames. :func:`decoder` decodes a channel's payloads with the schema the channel advertised:
protobuf from its FileDescriptorSet (Foxglove's schemas), ROS 2 CDR from its ``ros2msg`` text (mcap_ros2's
dynamic decoder, as Foxglove's own libraries do), or JSON.
"""

from __future__ import annotations

import asyncio
import base64
import json
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap_ros2._dynamic import generate_dynamic

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 1, 2


@dataclass
class Capture:
    """What one connection received."""

    server_info: dict = field(default_factory=dict)
    channels: dict[int, dict] = field(default_factory=dict)                  # channel id -> its advertisement
    messages: list[tuple[str, int, bytes]] = field(default_factory=list)     # (topic, log time ns, payload)
    times: list[int] = field(default_factory=list)                           # the server's time broadcasts
    closed: bool = False                                                     # the server closed the connection

    def topics(self) -> set[str]:
        return {channel["topic"] for channel in self.channels.values()}

    def channel(self, topic: str) -> dict:
        return next(c for c in self.channels.values() if c["topic"] == topic)

    def of(self, topic: str) -> list[tuple[int, bytes]]:
        return [(t, payload) for name, t, payload in self.messages if name == topic]


def decoder(channel: dict) -> Callable[[bytes], object]:
    """The decoder of a channel's payloads, built from its advertised schema only."""
    encoding, schema = channel["encoding"], channel["schema"]
    if encoding == "protobuf":
        files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema))
        pool = descriptor_pool.DescriptorPool()
        for file in files.file:
            pool.Add(file)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
        return cls.FromString
    if encoding == "cdr":
        assert channel["schemaEncoding"] == "ros2msg"
        return generate_dynamic(channel["schemaName"], schema)[channel["schemaName"]]
    if encoding == "json":
        return lambda payload: json.loads(payload.decode())
    raise AssertionError(f"unexpected encoding {encoding!r} on {channel['topic']}")


async def _collect(url: str, seconds: float, until: Callable[[Capture], bool] | None, settle: float) -> Capture:
    capture = Capture()
    subscribed: dict[int, str] = {}  # subscription id -> topic
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        deadline = time.monotonic() + seconds
        advertised_wall = None
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                frame = await asyncio.wait_for(ws.recv(), min(remaining, 0.2))
            except TimeoutError:
                frame = None
            except websockets.ConnectionClosed:  # the server stopped: the run is over
                capture.closed = True
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "serverInfo":
                    capture.server_info = message
                elif message["op"] == "advertise":
                    fresh = [c for c in message["channels"] if c["id"] not in capture.channels]
                    capture.channels.update({c["id"]: c for c in fresh})
                    advertised_wall = time.monotonic()
                    subscriptions = [{"id": len(subscribed) + k, "channelId": c["id"]} for k, c in enumerate(fresh)]
                    subscribed.update({s["id"]: capture.channels[s["channelId"]]["topic"] for s in subscriptions})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            elif isinstance(frame, bytes):
                if frame[0] == MESSAGE_DATA:
                    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                    capture.messages.append((subscribed[subscription], log_time, frame[13:]))
                elif frame[0] == TIME:
                    capture.times.append(struct.unpack_from("<Q", frame, 1)[0])
            if until is not None and advertised_wall is not None and time.monotonic() - advertised_wall > settle \
                    and until(capture):
                break
    return capture


def collect(url: str, seconds: float, until: Callable[[Capture], bool] | None = None,
            settle: float = 0.0) -> Capture:
    """Connects to ``url`` and collects for ``seconds`` (wall), or until ``until(capture)`` holds."""
    return asyncio.run(_collect(url, seconds, until, settle))


def free_port() -> int:
    """A TCP port nobody listens on now (the kernel's choice)."""
    with socket.create_server(("127.0.0.1", 0)) as server:
        return server.getsockname()[1]


def wait_until_serving(port: int, timeout: float) -> None:
    """Until something accepts connections on ``port`` (AssertionError after ``timeout`` wall seconds)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise AssertionError(f"nothing serves on port {port} after {timeout:g} s")


def connect_and_leave(url: str) -> dict:
    """Connects, takes the server's first message, and closes: a client that comes and goes."""

    async def once() -> dict:
        async with websockets.connect(url, subprotocols=[SUBPROTOCOL]) as ws:
            return json.loads(await asyncio.wait_for(ws.recv(), 5.0))

    return asyncio.run(once())
