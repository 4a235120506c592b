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

The MCAP walk is in :mod:`.mcap_salvage`, the SQLite walk in :mod:`.sqlite_salvage`, the records they yield
in :mod:`.ros2_salvage_types`; this module walks a whole bag (:func:`walk`, :func:`storage_files`) and reads
it (:class:`Ros2Salvage`). The names of all four are importable from here.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from lasertherm.io.mcap_salvage import MCAP_MAGIC, walk_mcap
from lasertherm.io.ros2_salvage_types import RawMessage, Ros2SalvageScan
from lasertherm.io.sqlite_salvage import SQLITE_MAGIC, SqliteSalvage, walk_sqlite

__all__ = [
    "MCAP_MAGIC",
    "SQLITE_MAGIC",
    "RawMessage",
    "Ros2Salvage",
    "Ros2SalvageScan",
    "SqliteSalvage",
    "diagnose",
    "storage_files",
    "walk",
    "walk_mcap",
    "walk_sqlite",
]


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
