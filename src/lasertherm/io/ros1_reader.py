"""A ROS 1 bag opened with rosbags' ``rosbag1.Reader`` and message types kept for the process.

rosbags' ``AnyReader`` parses every connection's message definition into a new type store each time a bag
is opened (≈ 17 ms of CPU for a scan and an image topic) and builds each deserialiser again on first use
(≈ 20 ms for ``LaserScan``); ``lasertherm fuse`` opens a bag three times (its topics, the scans, the frames),
so a 10 s bag's pass spent ≈ 0.1 s there. :class:`Ros1Reader` has the interface :class:`lasertherm.io.bags
.BagReader` uses (``connections``, ``messages``, ``deserialize``, ``start_time``, ``end_time``, ``close``)
and takes the type store from a cache keyed by the bag's definitions (type, definition text, md5sum): the
same definitions are parsed, registered and checked against their md5sums (as ``AnyReader`` checks them)
once per process, and the store's deserialisers are shared. A bag with a connection without a definition
is left to ``AnyReader`` (``Ros1Reader.usable``).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = ["Ros1Reader"]

_LOCK = threading.Lock()
_STORES: dict[tuple[tuple[str, str, str], ...], Any] = {}
_MAX_STORES = 16


def _typestore(connections: Sequence[Any]) -> Any:
    """The registered, md5-checked type store of these connections' definitions (cached)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    key = tuple(sorted({(c.msgtype, c.msgdef.data, str(c.digest or "")) for c in connections}))
    with _LOCK:
        store = _STORES.get(key)
    if store is not None:
        return store
    typs: dict[str, Any] = {}
    for c in connections:
        typs.update(get_types_from_msg(c.msgdef.data, c.msgtype))
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    for msgtype, digest in {(c.msgtype, str(c.digest or "")) for c in connections}:
        if digest and (have := store.generate_msgdef(msgtype)[1]) != digest:
            raise ValueError(f"message type {msgtype!r} hash mismatch {have} != {digest}")
    with _LOCK:
        if len(_STORES) >= _MAX_STORES:
            _STORES.pop(next(iter(_STORES)))
        _STORES[key] = store
    return store


class Ros1Reader:
    """A ROS 1 ``.bag`` file open for reading (module docstring). Raises what rosbags raises for a file it
    cannot open, and ValueError for definitions that do not match their md5sums."""

    is2 = False

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag1 import Reader

        self._reader = Reader(path)
        self._reader.open()
        try:
            self.connections: list[Any] = list(self._reader.connections)
            self.usable = all(_has_definition(c) for c in self.connections)
            self._store = _typestore(self.connections) if self.usable and self.connections else None
        except BaseException:
            self._reader.close()
            raise

    @property
    def start_time(self) -> int:
        return int(self._reader.start_time)

    @property
    def end_time(self) -> int:
        return int(self._reader.end_time)

    def messages(self, connections: Sequence[Any] = ()) -> Iterator[tuple[Any, int, bytes]]:
        """``(connection, receive time ns, serialised bytes)`` of ``connections`` in time order."""
        return self._reader.messages(connections=connections)

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        if self._store is None:
            raise ValueError(f"no message definition for {msgtype!r} in the bag")
        return self._store.deserialize_ros1(raw, msgtype)

    def close(self) -> None:
        self._reader.close()


def _has_definition(connection: Any) -> bool:
    from rosbags.interfaces import MessageDefinitionFormat

    return bool(connection.msgdef.format == MessageDefinitionFormat.MSG and connection.msgdef.data)
