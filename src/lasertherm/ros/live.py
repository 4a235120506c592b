"""A live view without ROS: ``lasertherm fuse ... --live`` serves the fused channels over the Foxglove
WebSocket protocol while it fuses (the ``foxglove-sdk`` package's server).

The channels and their messages are exactly those of ``fuse --mcap`` (:mod:`lasertherm.io.fusion_messages`:
scan, thermal image, CameraInfo, overlay, detections, person markers, ``/tf_static``): each is advertised with
its ROS 2 type as a ``ros2msg`` schema and ``cdr`` message encoding, which Foxglove decodes as it decodes a
ROS 2 MCAP file. Open Foxglove, "Open connection", ``ws://HOST:PORT`` (Foxglove WebSocket), and watch the
persons and ranges as the bag plays. The ROS 1 node serves the same view (``~live``) as it runs.

Pacing: by default the messages go out at the recording's pace (``rate`` 1: as ``rosbag play``); ``rate`` 0
sends them as fast as the fusion runs. Before the first message the view waits until a client has
subscribed to every channel (at most ``wait_s``), so the first frames are not lost while Foxglove connects.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Mapping
from typing import Any

from lasertherm.errors import InputError
from lasertherm.io.fusion_messages import Record

INSTALL_HINT = (
    "the live view needs the foxglove-sdk package: pip install 'lasertherm[live]' (or foxglove-sdk)"
)


def parse_address(text: str, option: str = "--live") -> tuple[str, int]:
    """``[HOST:]PORT`` -> ``(host, port)`` (host default ``127.0.0.1``; port 0: any free port)."""
    host, _, port_text = str(text).rpartition(":")
    try:
        port = int(port_text)
    except ValueError as err:
        raise InputError(f"{option} wants [HOST:]PORT, got {text!r}") from err
    if not 0 <= port <= 65535:
        raise InputError(f"{option} port must be 0..65535, got {port}")
    return host or "127.0.0.1", port


class LiveView:
    """A Foxglove WebSocket server carrying the fused channels.

    Args:
        channels: ``{topic: ROS 2 msgtype}`` (:meth:`lasertherm.io.fusion_messages.FusionMessages.channels`).
        schema: ``msgtype -> ros2msg schema text`` (:meth:`FusionMessages.schema`).
        host, port: where to listen (port 0: any free port, see :attr:`port`).
        rate: pace against the log times (1 = real time; 0 = no pacing).
        wait_s: before the first message, wait this long at most for a client subscribed to every channel.
    """

    def __init__(
        self,
        channels: Mapping[str, str],
        schema: Any,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        rate: float = 1.0,
        wait_s: float = 60.0,
        name: str = "lasertherm",
    ) -> None:
        try:
            import foxglove
            from foxglove.websocket import ServerListener
        except ImportError as err:
            raise InputError(INSTALL_HINT) from err
        if not (rate >= 0 and rate < float("inf")):
            raise InputError(f"--live-rate must be a finite number >= 0, got {rate}")
        self.rate = float(rate)
        self.wait_s = float(wait_s)
        self._subscribed: dict[str, set[int]] = {t: set() for t in channels}
        self._new_subscriptions: set[str] = set()
        self._cond = threading.Condition()
        self._context = foxglove.Context()
        self._channels = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=msgtype, encoding="ros2msg", data=schema(msgtype).encode("utf-8")
                ),
                message_encoding="cdr",
                context=self._context,
            )
            for topic, msgtype in channels.items()
        }
        view = self

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                with view._cond:
                    view._subscribed.setdefault(channel.topic, set()).add(int(client.id))
                    view._new_subscriptions.add(channel.topic)
                    view._cond.notify_all()

            def on_unsubscribe(self, client: Any, channel: Any) -> None:
                with view._cond:
                    view._subscribed.setdefault(channel.topic, set()).discard(int(client.id))

        try:
            self.server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context, server_listener=_Listener()
            )
        except Exception as err:  # the SDK raises its own error types (address in use, ...)
            raise InputError(f"cannot serve the live view on {host}:{port}: {err}") from err
        self.host = host
        self.port = int(self.server.port)
        self._started = False
        self._t0_wall = 0.0
        self._t0_log = 0
        self.messages_sent = 0

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def watched(self) -> bool:
        """Some client is subscribed to some channel (else building the messages can be skipped)."""
        with self._cond:
            return any(self._subscribed.values())

    def take_new_subscription(self, topic: str) -> bool:
        """True once after a client subscribed to ``topic`` (a late client needs the latched-like
        ``/tf_static`` again: the server keeps no messages)."""
        with self._cond:
            if topic in self._new_subscriptions:
                self._new_subscriptions.discard(topic)
                return True
            return False

    def wait_for_client(self, timeout_s: float | None = None) -> bool:
        """Block until some client subscribed to every channel (True) or the timeout passed (False)."""
        deadline = time.monotonic() + (self.wait_s if timeout_s is None else timeout_s)
        with self._cond:
            while not all(self._subscribed.values()):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def send(self, records: Iterable[Record]) -> None:
        """Log records on their channels, paced by their log times (``rate``)."""
        for rec in records:
            if not self._started:
                self.wait_for_client()
                self._started = True
                self._t0_wall, self._t0_log = time.monotonic(), rec.log_time_ns
            if self.rate > 0:
                due = self._t0_wall + (rec.log_time_ns - self._t0_log) * 1e-9 / self.rate
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            self._channels[rec.topic].log(rec.data, log_time=rec.log_time_ns)
            self.messages_sent += 1

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        for ch in self._channels.values():
            ch.close()
        self.server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
