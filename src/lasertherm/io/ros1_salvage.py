"""Read what is readable of a damaged ROS 1 bag (no index: recording cut off, file truncated).

A ROS 1 bag (format 2.0) is a sequence of records ``<header_len><header><data_len><data>``; the header is
a list of ``<field_len><name>=<value>`` fields, ``op`` gives the record kind. Messages sit in *chunk*
records (op 0x05, possibly bz2/lz4 compressed) that hold connection records (op 0x07) and message data
records (op 0x02). The index at the end of the file is what rosbags needs to open a bag; when it is missing
this module walks the records from the start and stops at the first one that is cut off.

Only uncompressed, bz2 and lz4 chunks are supported (the three ROS 1 writes).
"""

from __future__ import annotations

import bz2
import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

OP_MSG_DATA = 0x02
OP_CHUNK = 0x05
OP_CONNECTION = 0x07
MAGIC = b"#ROSBAG V2.0\n"


@dataclass
class SalvagedConnection:
    conn_id: int
    topic: str
    msgtype: str  # ROS 2 form, pkg/msg/Name
    msgdef: str = ""
    md5sum: str = ""
    msgcount: int = 0


@dataclass
class SalvageScan:
    """Result of walking a damaged bag: connections, message positions and why it stopped."""

    connections: dict[int, SalvagedConnection] = field(default_factory=dict)
    stop_reason: str = ""
    bytes_read: int = 0
    file_size: int = 0


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(header):
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        if n > len(header) - pos:
            raise ValueError("header field overruns its header")
        name, _, value = header[pos : pos + n].partition(b"=")
        out[name.decode("ascii", "replace")] = value
        pos += n
    return out


def _records(buf: bytes, start: int = 0) -> Iterator[tuple[dict[str, bytes], bytes, int]]:
    """Yield ``(header_fields, data, end_offset)``; stops silently at a cut-off record (raises
    ValueError with the reason)."""
    pos = start
    n = len(buf)
    while pos < n:
        if pos + 4 > n:
            raise ValueError(f"record header length cut off at byte {pos}")
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if pos + 4 + hlen + 4 > n:
            raise ValueError(f"record header cut off at byte {pos}")
        header = _fields(buf[pos + 4 : pos + 4 + hlen])
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        dstart = pos + 8 + hlen
        if dstart + dlen > n:
            raise ValueError(f"record data cut off at byte {pos}")
        end = dstart + dlen
        yield header, buf[dstart:end], end
        pos = end


def _decompress(header: dict[str, bytes], data: bytes) -> bytes:
    comp = header.get("compression", b"none").decode()
    if comp == "none":
        return data
    if comp == "bz2":
        return bz2.decompress(data)
    if comp == "lz4":
        import lz4.frame  # rosbags depends on lz4

        return bytes(lz4.frame.decompress(data))
    raise ValueError(f"unsupported chunk compression {comp!r}")


def _msgtype(ros1_type: str) -> str:
    pkg, _, name = ros1_type.partition("/")
    return f"{pkg}/msg/{name}" if "/msg/" not in ros1_type else ros1_type


def walk(path: str | Path) -> Iterator[tuple[SalvageScan, SalvagedConnection | None, int, bytes]]:
    """Walk a (damaged) ROS 1 bag. Yields ``(state, connection, stamp_ns, raw)`` for every message in
    file order; ``state`` is updated in place (connections, ``stop_reason`` when the walk ends early)."""
    with Path(path).open("rb") as fh:
        size = fh.seek(0, 2)
        if size == 0:
            yield from ()
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            yield from _walk_buffer(mm)  # type: ignore[arg-type]


def _walk_buffer(buf: bytes) -> Iterator[tuple[SalvageScan, SalvagedConnection | None, int, bytes]]:
    state = SalvageScan(file_size=len(buf))
    if buf[: len(MAGIC)] != MAGIC:
        state.stop_reason = "not a ROS 1 bag (magic line missing)"
        return
    try:
        for header, data, end in _records(buf, len(MAGIC)):
            op = header.get("op", b"\x00")[0]
            if op == OP_CHUNK:
                inner = _decompress(header, data)
                for h2, d2, _ in _records(inner):
                    op2 = h2.get("op", b"\x00")[0]
                    if op2 == OP_CONNECTION:
                        _add_connection(state, h2, d2)
                    elif op2 == OP_MSG_DATA:
                        conn_id = struct.unpack("<I", h2["conn"])[0]
                        sec, nsec = struct.unpack("<II", h2["time"])
                        conn = state.connections.get(conn_id)
                        if conn is not None:
                            conn.msgcount += 1
                        yield state, conn, sec * 1_000_000_000 + nsec, d2
            elif op == OP_CONNECTION:
                _add_connection(state, header, data)
            state.bytes_read = end
    except (ValueError, KeyError, struct.error, OSError) as err:
        state.stop_reason = str(err)


def _add_connection(state: SalvageScan, header: dict[str, bytes], data: bytes) -> None:
    conn_id = struct.unpack("<I", header["conn"])[0]
    if conn_id in state.connections:
        return
    f = _fields(data)
    topic = header.get("topic", f.get("topic", b"")).decode()
    state.connections[conn_id] = SalvagedConnection(
        conn_id,
        topic,
        _msgtype(f.get("type", b"").decode()),
        f.get("message_definition", b"").decode("utf-8", "replace"),
        f.get("md5sum", b"").decode(),
    )
