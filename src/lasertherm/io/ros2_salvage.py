"""Read what is readable of a damaged ROS 2 bag: a truncated or corrupted ``.mcap`` or ``.db3`` file, or a
bag folder whose ``metadata.yaml`` is missing (the recorder was killed before it could write it).

MCAP (https://mcap.dev/spec): after the 8-byte magic, records ``<opcode u8><length u64><content>``. Schema
(0x03) and Channel (0x04) records name the topics and types; Message records (0x05) hold
``channel_id u16, sequence u32, log_time u64, publish_time u64, data``; Chunk records (0x06) hold further
records, uncompressed or ``lz4``/``zstd`` compressed, with a CRC-32 of the uncompressed records. The
summary at the end of the file (what ``rosbags`` needs) is not used: the records are walked from the start
up to the cut. A chunk cut off by the truncation is decompressed as far as its bytes go (streaming
decompression) and its complete records are kept. A *complete* chunk whose CRC does not match was altered
on disk: its messages are skipped (no silently wrong data).

SQLite (https://sqlite.org/fileformat.html): a damaged database often cannot be opened by SQLite at all
("database disk image is malformed"). Every page of the file that is a table b-tree leaf (type 0x0D) is
parsed; a rosbag2 ``messages`` row is recognised by its record shape ``(id, topic_id INTEGER, timestamp
INTEGER, data BLOB)`` and a ``topics`` row by ``(id, name, type, serialization_format 'cdr', ...)``.
Payloads that spill onto overflow pages are followed along their chain; a row whose chain leaves the file
is skipped. Rows are returned in ``id`` order (insertion order), each once. Pages in a ``-wal`` file are not
read.

Deserialisation (CDR) is done by the caller with the ROS 2 type store; this module only yields raw bytes.
"""

from __future__ import annotations

import bz2
import mmap
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lasertherm.io.ros1_salvage import SalvagedConnection

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_MAX_RECORD = 1 << 40  # a larger record length is garbage, not data


@dataclass
class RawMessage:
    """One message as stored: connection id, receive time (ns), serialised CDR bytes."""

    conn_id: int
    log_time_ns: int
    data: bytes


@dataclass
class Ros2SalvageScan:
    """What a salvage walk found: connections, messages (in storage order) and the reasons for losses."""

    connections: dict[int, SalvagedConnection] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    bytes_read: int = 0
    file_size: int = 0


# ---- MCAP ------------------------------------------------------------------------------------------


def _u16(b: bytes, pos: int) -> int:
    return int(struct.unpack_from("<H", b, pos)[0])


def _u32(b: bytes, pos: int) -> int:
    return int(struct.unpack_from("<I", b, pos)[0])


def _u64(b: bytes, pos: int) -> int:
    return int(struct.unpack_from("<Q", b, pos)[0])


def _string(b: bytes, pos: int) -> tuple[str, int]:
    n = _u32(b, pos)
    if pos + 4 + n > len(b):
        raise ValueError("string overruns its record")
    return bytes(b[pos + 4 : pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n


def _stream_decompress(compression: str, data: bytes) -> bytes:
    """As much of ``data`` decompressed as its bytes allow (``data`` may be cut off)."""
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found,unused-ignore]
        except ImportError:
            from backports import zstd  # type: ignore[import-not-found,no-redef,unused-ignore]
        dz: Any = zstd.ZstdDecompressor()
        try:
            return bytes(dz.decompress(bytes(data)))
        except Exception:
            return b""
    if compression == "lz4":
        import lz4.frame

        dl: Any = lz4.frame.LZ4FrameDecompressor()
        try:
            return bytes(dl.decompress(bytes(data)))
        except Exception:
            return b""
    if compression == "bz2":
        return bz2.BZ2Decompressor().decompress(bytes(data))
    raise ValueError(f"unsupported chunk compression {compression!r}")


class _McapState:
    def __init__(self, scan: Ros2SalvageScan) -> None:
        self.scan = scan
        self.schemas: dict[int, str] = {}

    def channel(self, content: bytes) -> None:
        cid = _u16(content, 0)
        schema_id = _u16(content, 2)
        topic, _pos = _string(content, 4)
        if cid not in self.scan.connections:
            msgtype = self.schemas.get(schema_id, "")
            self.scan.connections[cid] = SalvagedConnection(cid, topic, msgtype)


def _mcap_records(buf: bytes, start: int, end: int) -> Iterator[tuple[int, int, int, bool]]:
    """``(opcode, content_start, content_end, complete)`` of the records in ``buf[start:end]``.

    The last record may be incomplete (``complete`` False, ``content_end`` clipped to ``end``); the walk
    ends there. Raises ValueError on a record that cannot be valid (corruption)."""
    pos = start
    while pos < end:
        if pos + 9 > end:
            return
        op = buf[pos]
        length = _u64(buf, pos + 1)
        if op == 0 or length > _MAX_RECORD:
            raise ValueError(f"invalid record (opcode {op:#x}, length {length}) at byte {pos}")
        cstart = pos + 9
        if cstart + length > end:
            yield op, cstart, end, False
            return
        yield op, cstart, cstart + length, True
        pos = cstart + length


def walk_mcap(path: str | Path, scan: Ros2SalvageScan) -> Iterator[RawMessage]:
    """Messages of a (damaged) MCAP file in file order; ``scan`` collects connections and notes."""
    with Path(path).open("rb") as fh:
        size = fh.seek(0, 2)
        scan.file_size += size
        if size < len(MCAP_MAGIC):
            scan.notes.append(f"{Path(path).name}: file is empty or shorter than the MCAP magic")
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            buf: bytes = mm  # type: ignore[assignment]
            if bytes(buf[: len(MCAP_MAGIC)]) != MCAP_MAGIC:
                scan.notes.append(f"{Path(path).name}: not an MCAP file (magic missing)")
                return
            yield from _walk_mcap_buffer(buf, Path(path).name, scan)


def _walk_mcap_buffer(buf: bytes, name: str, scan: Ros2SalvageScan) -> Iterator[RawMessage]:
    state = _McapState(scan)
    size = len(buf)
    read_to = len(MCAP_MAGIC)
    ended = False  # reached DataEnd/Footer: the data section is complete
    try:
        for op, cs, ce, complete in _mcap_records(buf, len(MCAP_MAGIC), size):
            if not complete and op != 0x06:
                scan.notes.append(f"{name}: breaks off inside a record at byte {cs - 9} of {size}")
                break
            if op == 0x03:  # Schema
                sid = _u16(buf, cs)
                sname, _ = _string(buf, cs + 2)
                state.schemas[sid] = sname
            elif op == 0x04:
                state.channel(bytes(buf[cs:ce]))
            elif op == 0x05:
                yield _counted(_mcap_message(buf, cs, ce), scan)
            elif op == 0x06:
                yield from _mcap_chunk(buf, cs, ce, complete, name, state)
                if not complete:
                    scan.notes.append(f"{name}: breaks off inside a chunk at byte {cs - 9} of {size}")
                    read_to = size
                    break
            elif op in (0x0F, 0x02):  # DataEnd / Footer: the data section is over
                read_to = size
                ended = True
                break
            read_to = ce
        else:
            if not ended:  # (a break ends the loop otherwise)
                scan.notes.append(
                    f"{name}: ends at byte {size} without the MCAP data-end record and summary (the recorder "
                    "stopped before closing the file): whatever it recorded after that is lost"
                )
    except (ValueError, struct.error) as err:
        scan.notes.append(f"{name}: corrupted after byte {read_to} ({err})")
    scan.bytes_read += read_to


def _mcap_message(buf: bytes, cs: int, ce: int) -> RawMessage:
    if ce - cs < 22:
        raise ValueError(f"message record too short at byte {cs - 9}")
    return RawMessage(_u16(buf, cs), _u64(buf, cs + 6), bytes(buf[cs + 22 : ce]))


def _mcap_chunk(
    buf: bytes, cs: int, ce: int, complete: bool, name: str, state: _McapState
) -> Iterator[RawMessage]:
    scan = state.scan
    if ce - cs < 40:
        return
    uncompressed_size = _u64(buf, cs + 16)
    crc = _u32(buf, cs + 24)
    compression, pos = _string(buf, cs + 28)
    if pos + 8 > ce:
        return
    declared = _u64(buf, pos)
    data = buf[pos + 8 : min(pos + 8 + declared, ce)]
    inner = _stream_decompress(compression, data)
    if complete and (len(inner) != uncompressed_size or (crc != 0 and zlib.crc32(inner) != crc)):
        n = _count_chunk_messages(inner, state)
        scan.notes.append(
            f"{name}: chunk at byte {cs - 9} fails its CRC check (corrupted on disk); "
            f"its {n} message(s) were skipped"
        )
        return
    # A message is handed out only once the record after it parsed: damage that runs into the next
    # record's header most likely began in this message's data, so that message is dropped with it.
    pending: RawMessage | None = None
    try:
        for op, ics, ice, icomplete in _mcap_records(inner, 0, len(inner)):
            if not icomplete:
                break
            if pending is not None:
                yield _counted(pending, scan)
                pending = None
            if op == 0x03:
                state.schemas[_u16(inner, ics)] = _string(inner, ics + 2)[0]
            elif op == 0x04:
                state.channel(bytes(inner[ics:ice]))
            elif op == 0x05:
                pending = _mcap_message(inner, ics, ice)
    except (ValueError, struct.error) as err:
        where = "chunk" if complete else "cut-off chunk"
        dropped = " (with the message before the damage)" if pending is not None else ""
        scan.notes.append(
            f"{name}: {where} at byte {cs - 9} is corrupted inside; rest of it skipped{dropped} ({err})"
        )
        return
    if pending is not None:
        yield _counted(pending, scan)


def _counted(msg: RawMessage, scan: Ros2SalvageScan) -> RawMessage:
    conn = scan.connections.get(msg.conn_id)
    if conn is not None:
        conn.msgcount += 1
    return msg


def _count_chunk_messages(inner: bytes, state: _McapState) -> int:
    """Messages in a damaged chunk (not trusted, only counted); its schemas and channels are kept so
    that the topics still show."""
    n = 0
    try:
        for op, ics, ice, complete in _mcap_records(inner, 0, len(inner)):
            n += int(op == 0x05 and complete)
            if op == 0x03 and complete:
                state.schemas.setdefault(_u16(inner, ics), _string(inner, ics + 2)[0])
            elif op == 0x04 and complete:
                state.channel(bytes(inner[ics:ice]))
    except (ValueError, struct.error):
        pass
    return n


# ---- SQLite ----------------------------------------------------------------------------------------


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


# ---- a damaged ROS 2 bag ---------------------------------------------------------------------------


def storage_files(path: str | Path) -> list[Path]:
    """The storage files of a ROS 2 bag: ``path`` itself if it is a ``.db3``/``.mcap`` file, else the
    folder's ``metadata.yaml`` ``relative_file_paths`` (when it is readable) or its ``*.db3``/``*.mcap``
    files in natural order (``name_0``, ``name_1``, ..., ``name_10``)."""
    p = Path(path)
    if p.is_file():
        return [p] if p.suffix in (".db3", ".mcap") else []
    if not p.is_dir():
        return []
    meta = p / "metadata.yaml"
    if meta.is_file():
        try:
            from lasertherm.io.files import safe_load_limited

            info = safe_load_limited(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            files = [p / str(f) for f in info["relative_file_paths"]]
            inside = all(Path(os.path.realpath(f)).is_relative_to(os.path.realpath(p)) for f in files)
            if files and inside and all(f.is_file() for f in files):
                return files
        except Exception:
            pass

    def natural(f: Path) -> list[Any]:
        return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", f.name)]

    return sorted((f for f in p.iterdir() if f.suffix in (".db3", ".mcap") and f.is_file()), key=natural)


def walk(
    path: str | Path, scan: Ros2SalvageScan | None = None
) -> Iterator[tuple[Ros2SalvageScan, RawMessage]]:
    """Walk every storage file of a (damaged) ROS 2 bag; yields ``(scan, message)``.

    Connection ids are made unique across files (file ``k``'s ids offset by ``k * 2**16``)."""
    scan = scan or Ros2SalvageScan()
    for k, f in enumerate(storage_files(path)):
        part = Ros2SalvageScan()
        walker: Callable[[Path, Ros2SalvageScan], Iterator[RawMessage]]
        walker = walk_mcap if f.suffix == ".mcap" else walk_sqlite
        offset = k << 16
        for msg in walker(f, part):
            _merge(scan, part, offset)
            yield scan, RawMessage(msg.conn_id + offset, msg.log_time_ns, msg.data)
        _merge(scan, part, offset)
        scan.notes.extend(part.notes)
        scan.bytes_read += part.bytes_read
        scan.file_size += part.file_size
    return


def _merge(scan: Ros2SalvageScan, part: Ros2SalvageScan, offset: int) -> None:
    for cid, conn in part.connections.items():
        scan.connections[cid + offset] = conn


def diagnose(path: str | Path) -> str:
    """Why a ROS 2 bag yields nothing record by record (one line), e.g. "x.db3: not an SQLite database"."""
    files = storage_files(path)
    if not files:
        return "no .db3 or .mcap file found"
    scan = Ros2SalvageScan()
    for _ in walk(path, scan):
        pass
    return "; ".join(scan.notes)


class Ros2Salvage:
    """Index-free reading of a damaged ROS 2 bag, with the interface :class:`lasertherm.io.bags.BagReader`
    expects of a salvage reader (``connections``, ``stop_reason``, ``fraction``, ``start_ns``, ``end_ns``,
    ``messages(topic)``, ``deserialize(raw, msgtype)``)."""

    is_ros1 = False

    def __init__(self, path: Path, scan: Ros2SalvageScan, start_ns: int, end_ns: int, n: int) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self.connections = scan.connections
        self.stop_reason = "; ".join(scan.notes)
        self.fraction = scan.bytes_read / max(scan.file_size, 1)
        self.start_ns, self.end_ns = start_ns, end_ns
        self.n_messages = n
        self.typestore = get_typestore(Stores.ROS2_HUMBLE)
        #: Nothing was lost: a standalone ``.mcap`` file (the bag given as the file, without a readable
        #: ``metadata.yaml``) read to its data-end record with every chunk CRC right. A folder without its
        #: ``metadata.yaml`` stays damaged: the recorder was killed, and storage files may be missing.
        self.complete = path.is_file() and path.suffix == ".mcap" and not scan.notes

    @classmethod
    def try_open(cls, path: Path) -> Ros2Salvage | None:
        """Walk the bag once (counting messages per topic); None if nothing at all can be read."""
        scan = Ros2SalvageScan()
        start, end, n = 0, 0, 0
        for _scan, msg in walk(path, scan):
            start = msg.log_time_ns if n == 0 else min(start, msg.log_time_ns)
            end = max(end, msg.log_time_ns)
            n += 1
        if not scan.connections:
            return None
        return cls(path, scan, start, end, n)

    def messages(self, topic: str, after_ns: int | None = None) -> Iterator[tuple[bytes, str]]:
        """``(raw CDR, msgtype)`` of ``topic`` in storage order (only those received after ``after_ns``)."""
        for _scan, msg in walk(self.path):
            conn = self.connections.get(msg.conn_id)
            if conn is None or conn.topic != topic:
                continue
            if after_ns is not None and msg.log_time_ns <= after_ns:
                continue
            yield msg.data, conn.msgtype

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        return self.typestore.deserialize_cdr(raw, msgtype)
