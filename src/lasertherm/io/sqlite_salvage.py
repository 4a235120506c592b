"""Walk a damaged rosbag2 ``.db3`` (SQLite) file page by page (see :mod:`.ros2_salvage` for when and why).

SQLite (https://sqlite.org/fileformat.html): a damaged database often cannot be opened by SQLite at all
("database disk image is malformed"). Every page of the file that is a table b-tree leaf (type 0x0D) is
parsed; a rosbag2 ``messages`` row is recognised by its record shape ``(id, topic_id INTEGER, timestamp
INTEGER, data BLOB)`` and a ``topics`` row by ``(id, name, type, serialization_format 'cdr', ...)``.
Payloads that spill onto overflow pages are followed along their chain; a row whose chain leaves the file
is skipped. Rows are returned in ``id`` order (insertion order), each once. Pages in a ``-wal`` file are not
read. Entry point: :func:`walk_sqlite`.
"""

from __future__ import annotations

import mmap
import re
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lasertherm.io.ros1_salvage import SalvagedConnection
from lasertherm.io.ros2_salvage_types import RawMessage, Ros2SalvageScan

SQLITE_MAGIC = b"SQLite format 3\x00"


def _varint(b: bytes, pos: int) -> tuple[int, int]:
    v = 0
    for i in range(9):
        c = b[pos + i]
        if i == 8:
            return (v << 8) | c, pos + 9
        v = (v << 7) | (c & 0x7F)
        if c < 0x80:
            return v, pos + i + 1
    raise ValueError("bad varint")  # pragma: no cover


@dataclass
class _Cell:
    rowid: int
    page: int
    offset: int


class SqliteSalvage:
    """Page-level reader of a (damaged) SQLite file: table-leaf cells and their payloads."""

    def __init__(self, buf: bytes) -> None:
        if bytes(buf[:16]) != SQLITE_MAGIC:
            raise ValueError("not an SQLite database (magic missing)")
        ps = struct.unpack_from(">H", buf, 16)[0]
        self.page_size = 65536 if ps == 1 else int(ps)
        if self.page_size < 512 or self.page_size & (self.page_size - 1):
            raise ValueError(f"invalid page size {ps}")
        self.usable = self.page_size - buf[20]
        self.buf = buf
        self.n_pages = len(buf) // self.page_size  # a partial last page is unusable
        self.header_pages = int(struct.unpack_from(">I", buf, 28)[0])

    def _page(self, no: int) -> int:
        """Byte offset of page ``no`` (1-based); ValueError when it lies beyond the end of the file."""
        if not 1 <= no <= self.n_pages:
            raise ValueError(f"page {no} lies beyond the end of the file")
        return (no - 1) * self.page_size

    def leaf_cells(self) -> Iterator[_Cell]:
        """Every cell of every table-leaf page, in page order."""
        for no in range(1, self.n_pages + 1):
            base = self._page(no)
            hdr = base + (100 if no == 1 else 0)
            if self.buf[hdr] != 0x0D:
                continue
            n_cells = struct.unpack_from(">H", self.buf, hdr + 3)[0]
            if 8 + 2 * n_cells > self.page_size:
                continue
            for k in range(n_cells):
                off = struct.unpack_from(">H", self.buf, hdr + 8 + 2 * k)[0]
                if not 8 <= off < self.page_size:
                    continue
                try:
                    _p, pos = _varint(self.buf, base + off)
                    rowid, _ = _varint(self.buf, pos)
                except (IndexError, ValueError):
                    continue
                yield _Cell(rowid, no, off)

    def payload(self, cell: _Cell, max_bytes: int | None = None) -> bytes:
        """The record bytes of a cell (following overflow pages; at most ``max_bytes`` if given).
        ValueError if the overflow chain leaves the file or loops."""
        base = self._page(cell.page)
        p, pos = _varint(self.buf, base + cell.offset)
        _rowid, pos = _varint(self.buf, pos)
        u = self.usable
        x = u - 35
        if p <= x:
            local = p
        else:
            m = ((u - 12) * 32 // 255) - 23
            k = m + (p - m) % (u - 4)
            local = k if k <= x else m
        want = p if max_bytes is None else min(p, max_bytes)
        if pos + local > base + self.page_size:
            raise ValueError("cell overruns its page")
        parts = [bytes(self.buf[pos : pos + min(local, want)])]
        got = len(parts[0])
        if local < p and got < want:
            nxt = struct.unpack_from(">I", self.buf, pos + local)[0]
            seen: set[int] = set()
            while got < want:
                if nxt == 0 or nxt in seen:
                    raise ValueError("overflow chain ends early")
                seen.add(nxt)
                ob = self._page(nxt)
                take = min(u - 4, want - got)
                parts.append(bytes(self.buf[ob + 4 : ob + 4 + take]))
                got += take
                nxt = struct.unpack_from(">I", self.buf, ob)[0]
        return b"".join(parts)


def _record_types(payload: bytes) -> tuple[list[int], int]:
    """Serial types of a record and the offset of its body."""
    hsize, pos = _varint(payload, 0)
    if not 1 <= hsize <= len(payload):
        raise ValueError("bad record header")
    types: list[int] = []
    while pos < hsize:
        t, pos = _varint(payload, pos)
        types.append(t)
    return types, hsize


_INT_SIZES = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8}


def _serial_size(t: int) -> int:
    if t in _INT_SIZES:
        return _INT_SIZES[t]
    if t == 7:
        return 8
    if t in (0, 8, 9):
        return 0
    if t >= 12:
        return (t - 12) // 2 if t % 2 == 0 else (t - 13) // 2
    raise ValueError(f"reserved serial type {t}")


def _decode_record(payload: bytes) -> list[Any]:
    types, pos = _record_types(payload)
    out: list[Any] = []
    for t in types:
        n = _serial_size(t)
        if pos + n > len(payload):
            raise ValueError("record body cut off")
        raw = payload[pos : pos + n]
        if t == 0:
            out.append(None)
        elif t in _INT_SIZES:
            out.append(int.from_bytes(raw, "big", signed=True))
        elif t == 7:
            out.append(struct.unpack(">d", raw)[0])
        elif t in (8, 9):
            out.append(t - 8)
        elif t % 2 == 0:
            out.append(bytes(raw))
        else:
            out.append(raw.decode("utf-8", "replace"))
        pos += n
    return out


def _is_int(t: int) -> bool:
    return t in _INT_SIZES or t in (8, 9)


_MSGTYPE = re.compile(r"^[A-Za-z0-9_]+/(msg/)?[A-Za-z0-9_]+$")


def walk_sqlite(path: str | Path, scan: Ros2SalvageScan) -> Iterator[RawMessage]:
    """Messages of a (damaged) rosbag2 SQLite file in ``id`` order; ``scan`` collects connections/notes."""
    name = Path(path).name
    with Path(path).open("rb") as fh:
        size = fh.seek(0, 2)
        scan.file_size += size
        if size < 100:
            scan.notes.append(f"{name}: file is empty or shorter than an SQLite header")
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            buf: bytes = mm  # type: ignore[assignment]
            try:
                db = SqliteSalvage(buf)
            except ValueError as err:
                scan.notes.append(f"{name}: {err}")
                return
            if db.header_pages > db.n_pages:
                scan.notes.append(
                    f"{name}: file is cut off: {db.n_pages} of {db.header_pages} database pages present"
                )
                scan.file_size += (db.header_pages - db.n_pages) * db.page_size  # the size it had
            yield from _walk_sqlite_db(db, name, scan)
            scan.bytes_read += min(size, db.n_pages * db.page_size)


def _walk_sqlite_db(db: SqliteSalvage, name: str, scan: Ros2SalvageScan) -> Iterator[RawMessage]:
    messages: dict[int, _Cell] = {}
    lost = 0
    for cell in db.leaf_cells():
        try:
            head = db.payload(cell, max_bytes=64)
            types, _ = _record_types(head)
        except (ValueError, IndexError, struct.error):
            continue
        if (
            len(types) == 4
            and types[0] == 0
            and _is_int(types[1])
            and _is_int(types[2])
            and types[3] >= 12
            and types[3] % 2 == 0
        ):
            messages.setdefault(cell.rowid, cell)
        elif len(types) >= 5 and types[0] == 0 and all(t >= 13 and t % 2 == 1 for t in types[1:5]):
            try:
                row = _decode_record(db.payload(cell))
            except (ValueError, IndexError, struct.error):
                continue
            if row[3] == "cdr" and _MSGTYPE.match(str(row[2])) and cell.rowid not in scan.connections:
                msgtype = str(row[2])
                if "/msg/" not in msgtype:
                    pkg, _, base = msgtype.partition("/")
                    msgtype = f"{pkg}/msg/{base}"
                scan.connections[cell.rowid] = SalvagedConnection(cell.rowid, str(row[1]), msgtype)
    if not scan.connections:
        scan.notes.append(f"{name}: no readable topics table; no message can be decoded")
        return
    for rowid in sorted(messages):
        cell = messages[rowid]
        try:
            _id, topic_id, stamp, data = _decode_record(db.payload(cell))
        except (ValueError, IndexError, struct.error):
            lost += 1
            continue
        conn = scan.connections.get(int(topic_id))
        if conn is None:
            lost += 1
            continue
        conn.msgcount += 1
        yield RawMessage(int(topic_id), int(stamp), bytes(data))
    if lost:
        scan.notes.append(f"{name}: {lost} message row(s) reach past the end of the file or are damaged")
