"""Walk a damaged ``.mcap`` file record by record (see :mod:`.ros2_salvage` for when and why).

MCAP (https://mcap.dev/spec): after the 8-byte magic, records ``<opcode u8><length u64><content>``. Schema
(0x03) and Channel (0x04) records name the topics and types; Message records (0x05) hold
``channel_id u16, sequence u32, log_time u64, publish_time u64, data``; Chunk records (0x06) hold further
records, uncompressed or ``lz4``/``zstd`` compressed, with a CRC-32 of the uncompressed records. The
summary at the end of the file (what ``rosbags`` needs) is not used: the records are walked from the start
up to the cut. A chunk cut off by the truncation is decompressed as far as its bytes go (streaming
decompression) and its complete records are kept. A *complete* chunk whose CRC does not match was altered
on disk: its messages are skipped (no silently wrong data). Entry point: :func:`walk_mcap`.
"""

from __future__ import annotations

import bz2
import mmap
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lasertherm.io.ros1_salvage import SalvagedConnection
from lasertherm.io.ros2_salvage_types import RawMessage, Ros2SalvageScan

MCAP_MAGIC = b"\x89MCAP0\r\n"

_MAX_RECORD = 1 << 40  # a larger record length is garbage, not data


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
