"""A Foxglove WebSocket client for the tests (the ``websockets`` package speaking the Foxglove WebSocket
protocol: serverInfo, advertise, subscribe, binary MessageData) and Foxglove's own ROS 2 decoder
(``mcap_ros2``, mcap-ros2-support) for the advertised ``ros2msg`` schemas: what Foxglove does, not
lasertherm's code."""

from __future__ import annotations

import json
import struct
import threading
from collections.abc import Callable
from typing import Any

from lasertherm.io.fusion_messages import CHANNELS

SUBPROTOCOL = "foxglove.sdk.v1"


def handshake(ws: Any) -> dict[int, dict[str, Any]]:
    """serverInfo and advertise; returns the channels by id (all of ``fuse --mcap``'s, cdr + ros2msg)."""
    channels: dict[int, dict[str, Any]] = {}
    server_info = None
    while len(channels) < len(CHANNELS):
        msg = json.loads(ws.recv(timeout=10))
        if msg["op"] == "serverInfo":
            server_info = msg
        elif msg["op"] == "advertise":
            channels.update({c["id"]: c for c in msg["channels"]})
    assert server_info is not None and server_info["name"] == "lasertherm"
    assert {c["topic"] for c in channels.values()} == set(CHANNELS)
    assert {(c["encoding"], c["schemaEncoding"]) for c in channels.values()} == {("cdr", "ros2msg")}
    return channels


def collect(
    url: str, running: Callable[[], bool], subscribed: threading.Event | None = None
) -> tuple[dict[int, dict[str, Any]], dict[str, list[tuple[int, bytes]]]]:
    """Connect, subscribe to every channel (then set ``subscribed``), collect ``(log time, payload)`` per
    topic while ``running()`` and until 1 s passes quietly after it."""
    from websockets.sync.client import connect

    got: dict[str, list[tuple[int, bytes]]] = {}
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels = handshake(ws)
        subs = dict(enumerate(channels.values()))
        subscribe = [{"id": k, "channelId": c["id"]} for k, c in subs.items()]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscribe}))
        if subscribed is not None:
            subscribed.set()
        quiet = 0
        while quiet < 2 or running():
            try:
                data = ws.recv(timeout=0.5)
            except TimeoutError:
                quiet = quiet + 1 if not running() else 0
                continue
            if isinstance(data, bytes):
                assert data[0] == 0x01  # MessageData: subscription id u32, log time u64, payload
                sub_id, log_time = struct.unpack_from("<IQ", data, 1)
                got.setdefault(subs[sub_id]["topic"], []).append((log_time, bytes(data[13:])))
    return channels, got


def foxglove_decode(channel: dict[str, Any], payload: bytes) -> Any:
    """Decode one MessageData payload with Foxglove's ``mcap_ros2`` decoder for the advertised schema."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                    data=channel["schema"].encode("utf-8"))  # fmt: skip
    decoder = DecoderFactory().decoder_for(channel["encoding"], schema)
    assert decoder is not None, channel["schemaName"]
    return decoder(payload)


def decode_all(
    channels: dict[int, dict[str, Any]], got: dict[str, list[tuple[int, bytes]]]
) -> dict[str, list[Any]]:
    """Every received message decoded (:func:`foxglove_decode`), per topic."""
    return {
        c["topic"]: [foxglove_decode(c, raw) for _, raw in got.get(c["topic"], [])] for c in channels.values()
    }
