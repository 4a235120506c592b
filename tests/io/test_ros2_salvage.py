"""Damaged ROS 2 bags (and ROS 1 for comparison): truncated or corrupted ``.db3`` / ``.mcap`` files and
folders without ``metadata.yaml`` are read record by record; whatever comes out is exactly what was
written, and the losses are reported in ``BagReader.skipped``. Synthetic data written with BagWriter."""

from __future__ import annotations

import contextlib
import shutil
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lasertherm.errors import BagError
from lasertherm.io import ros2_salvage
from lasertherm.io.bags import BagWriter, open_bag
from lasertherm.sensors import LaserScan, ThermalFrame

T0 = 1_700_000_000_000_000_000
N_SCANS = 24
N_BEAMS = 1800  # 7.2 kB per scan: larger than an SQLite page, so rows spill onto overflow pages


def _scan(i: int) -> LaserScan:
    r = np.random.default_rng(i).uniform(0.5, 12.0, N_BEAMS)
    return LaserScan(T0 + i * 20_000_000, -np.pi, 2 * np.pi / N_BEAMS, r, range_min=0.1, range_max=30.0)


def _frame(i: int) -> ThermalFrame:
    return ThermalFrame(T0 + i * 20_000_000 + 1, np.full((24, 32), 20.0 + i, np.float32))


def _expected_ranges(i: int) -> np.ndarray:
    return _scan(i).ranges.astype(np.float32).astype(np.float64)


def _write(path: Path, fmt: str) -> Path:
    with BagWriter(path, fmt) as w:
        for i in range(N_SCANS):
            w.write_scan("/scan", _scan(i))
            if i % 4 == 0:
                w.write_thermal("/thermal/image_raw", _frame(i))
    return path


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    return {
        "bag": _write(root / "rec.bag", "bag"),
        "db3": _write(root / "rec_db3", "db3"),
        "mcap": _write(root / "rec_mcap", "mcap"),
    }


def _storage(bag: Path) -> Path:
    return bag if bag.is_file() else next(f for f in bag.iterdir() if f.suffix in (".db3", ".mcap"))


def _copy(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    return dst


def _check_subsequence(bag_path: Path) -> tuple[int, list[str]]:
    """Open a (damaged) bag; every scan read must be one of those written, in order, bit for bit."""
    with open_bag(bag_path) as bag:
        got = list(bag.scans("/scan"))
        frames = list(bag.thermal("/thermal/image_raw"))
        skipped = list(bag.skipped)
    idx = [(s.stamp_ns - T0) // 20_000_000 for s in got]
    assert idx == sorted(set(idx))
    for i, s in zip(idx, got, strict=True):
        assert s.stamp_ns == T0 + i * 20_000_000
        assert np.array_equal(s.ranges, _expected_ranges(int(i)))
    for f in frames:
        i = (f.stamp_ns - T0) // 20_000_000
        assert np.array_equal(f.temperature_c, _frame(int(i)).temperature_c)
    return len(got), skipped


@pytest.mark.parametrize("fmt", ["db3", "mcap"])
@pytest.mark.parametrize("fraction", [0.35, 0.8])
def test_truncated_ros2_bag_reads_the_intact_part(
    bags: dict[str, Path], tmp_path: Path, fmt: str, fraction: float
) -> None:
    bag = _copy(bags[fmt], tmp_path / "cut")
    f = _storage(bag)
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * fraction)])
    n, skipped = _check_subsequence(bag)
    # most of what lies before the cut is recovered
    assert n >= int(N_SCANS * fraction) - 6
    assert n < N_SCANS
    assert any("damaged" in s for s in skipped)
    assert any("cut off" in s or "breaks off" in s for s in skipped)


@pytest.mark.parametrize("fmt", ["db3", "mcap"])
def test_folder_without_metadata_reads_everything(bags: dict[str, Path], tmp_path: Path, fmt: str) -> None:
    bag = _copy(bags[fmt], tmp_path / "nometa")
    (bag / "metadata.yaml").unlink()
    n, skipped = _check_subsequence(bag)
    assert n == N_SCANS
    assert any("metadata" in s for s in skipped)
    n_file, _ = _check_subsequence(_storage(bag))  # the bare storage file as well
    assert n_file == N_SCANS
    with open_bag(bag) as b:
        assert not b.is_ros1
        assert b.damaged
        assert b.message_count("/scan") == N_SCANS
        assert b.topics()["/thermal/image_raw"] == "sensor_msgs/msg/Image"


def _set_mcap_crc(path: Path) -> int:
    """Give the (single) chunk of an MCAP file its true CRC (rosbags writes 0 = unchecked); returns
    the chunk's offset."""
    b = bytearray(path.read_bytes())
    pos = 8
    while True:
        op, length = b[pos], struct.unpack_from("<Q", b, pos + 1)[0]
        if op == 0x06:
            cs = pos + 9
            (clen,) = struct.unpack_from("<I", b, cs + 28)
            rstart = cs + 28 + 4 + clen + 8
            (rlen,) = struct.unpack_from("<Q", b, rstart - 8)
            struct.pack_into("<I", b, cs + 24, zlib.crc32(bytes(b[rstart : rstart + rlen])))
            path.write_bytes(bytes(b))
            return pos
        pos += 9 + length


def test_mcap_chunk_failing_its_crc_is_skipped_not_trusted(bags: dict[str, Path], tmp_path: Path) -> None:
    bag = _copy(bags["mcap"], tmp_path / "crc")
    f = _storage(bag)
    chunk_at = _set_mcap_crc(f)
    with open_bag(bag) as b:  # a correct CRC: the file reads normally
        assert len(list(b.scans("/scan"))) == N_SCANS
    data = bytearray(f.read_bytes())
    mid = chunk_at + len(data) // 3
    data[mid : mid + 64] = bytes(64)  # silent damage inside message data
    f.write_bytes(bytes(data))
    (bag / "metadata.yaml").unlink()  # force the record-by-record reader
    n, skipped = _check_subsequence(bag)
    assert n == 0
    assert any("CRC" in s for s in skipped)


def _mcap_message_offsets(path: Path) -> list[int]:
    """File offsets of the message records inside the (uncompressed) chunk of an MCAP file."""
    b = path.read_bytes()
    pos, out = 8, []
    while pos < len(b) - 8:
        op, length = b[pos], struct.unpack_from("<Q", b, pos + 1)[0]
        if op == 0x06:
            cs = pos + 9
            (clen,) = struct.unpack_from("<I", b, cs + 28)
            rstart = cs + 28 + 4 + clen + 8
            (rlen,) = struct.unpack_from("<Q", b, rstart - 8)
            q = rstart
            while q < rstart + rlen:
                iop, ilen = b[q], struct.unpack_from("<Q", b, q + 1)[0]
                if iop == 0x05:
                    out.append(q)
                q += 9 + ilen
        pos += 9 + length
    return out


@pytest.mark.parametrize("with_metadata", [True, False])
def test_mcap_damage_across_a_record_boundary(
    bags: dict[str, Path], tmp_path: Path, with_metadata: bool
) -> None:
    """Damage that runs from inside one message into the next record: the messages before it and after
    it (walked record by record) come back exact; the damaged ones are dropped and reported."""
    bag = _copy(bags["mcap"], tmp_path / "mid")
    f = _storage(bag)
    offsets = _mcap_message_offsets(f)
    data = bytearray(f.read_bytes())
    k = len(offsets) // 2
    start = offsets[k] - 500
    data[start : start + 1000] = bytes((i * 37 + 11) % 256 for i in range(1000))
    f.write_bytes(bytes(data))
    if not with_metadata:
        (bag / "metadata.yaml").unlink()
    n, skipped = _check_subsequence(bag)
    assert 0 < n < N_SCANS
    assert any("damage" in s for s in skipped)


def test_db3_damaged_page_loses_only_its_rows(bags: dict[str, Path], tmp_path: Path) -> None:
    bag = _copy(bags["db3"], tmp_path / "page")
    f = _storage(bag)
    data = bytearray(f.read_bytes())
    page = int.from_bytes(data[16:18], "big")
    leaves = [p for p in range(1, len(data) // page) if data[p * page] == 0x0D]
    data[leaves[len(leaves) // 2] * page : leaves[len(leaves) // 2] * page + 16] = b"\xff" * 16
    f.write_bytes(bytes(data))
    n, skipped = _check_subsequence(bag)
    assert 0 < n < N_SCANS
    assert skipped


def _compressed_mcap(src: Path, dst: Path, compression: str) -> None:
    """Rewrite a one-chunk MCAP file with its chunk compressed (zstd or lz4), as the ROS 2 recorder does."""
    b = src.read_bytes()
    out = bytearray(b[:8])
    pos = 8
    while pos < len(b) - 8:
        op, length = b[pos], struct.unpack_from("<Q", b, pos + 1)[0]
        rec = b[pos : pos + 9 + length]
        if op == 0x06:
            cs = pos + 9
            start, end, usize, _crc = struct.unpack_from("<QQQI", b, cs)
            (clen,) = struct.unpack_from("<I", b, cs + 28)
            rstart = cs + 28 + 4 + clen + 8
            (rlen,) = struct.unpack_from("<Q", b, rstart - 8)
            inner = b[rstart : rstart + rlen]
            if compression == "zstd":
                from backports import zstd  # type: ignore[import-not-found,unused-ignore]

                packed = zstd.compress(inner)
            else:
                import lz4.frame

                packed = lz4.frame.compress(inner, block_size=lz4.frame.BLOCKSIZE_MAX64KB)
            name = compression.encode()
            content = (
                struct.pack("<QQQI", start, end, usize, zlib.crc32(inner))
                + struct.pack("<I", len(name))
                + name
                + struct.pack("<Q", len(packed))
                + packed
            )
            rec = bytes([0x06]) + struct.pack("<Q", len(content)) + content
        if op == 0x0F:
            out += b[pos:]
            break
        out += rec
        pos += 9 + length
    dst.write_bytes(bytes(out))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_cut_compressed_mcap_chunk_is_decompressed_as_far_as_it_goes(
    bags: dict[str, Path], tmp_path: Path, compression: str
) -> None:
    full = tmp_path / f"full.{compression}.mcap"
    _compressed_mcap(_storage(bags["mcap"]), full, compression)
    n_full, _ = _check_subsequence(full)
    assert n_full == N_SCANS
    cut = tmp_path / "cut.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.9)])  # zstd decodes whole 128 kB blocks only
    n, skipped = _check_subsequence(cut)
    assert 0 < n < N_SCANS
    assert any("breaks off inside a chunk" in s for s in skipped)


@pytest.mark.parametrize("fmt", ["db3", "mcap"])
def test_garbage_and_empty_storage_files_are_a_bag_error(tmp_path: Path, fmt: str) -> None:
    junk = tmp_path / f"junk.{fmt}"
    junk.write_bytes(bytes(range(256)) * 20)
    with pytest.raises(BagError, match="cannot read bag"):
        open_bag(junk)
    empty = tmp_path / f"empty.{fmt}"
    empty.write_bytes(b"")
    with pytest.raises(BagError, match="cannot read bag"):
        open_bag(empty)
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(BagError, match="cannot read bag"):
        open_bag(folder)


def test_storage_files_natural_order(tmp_path: Path) -> None:
    for k in (10, 2, 0, 1):
        (tmp_path / f"rec_{k}.db3").write_bytes(b"")
    names = [f.name for f in ros2_salvage.storage_files(tmp_path)]
    assert names == ["rec_0.db3", "rec_1.db3", "rec_2.db3", "rec_10.db3"]


@settings(
    max_examples=12,
    database=None,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(fmt=st.sampled_from(["bag", "db3", "mcap"]), fraction=st.floats(0.0, 1.0))
def test_any_truncation_gives_a_bag_error_or_exact_messages(
    bags: dict[str, Path], tmp_path_factory: pytest.TempPathFactory, fmt: str, fraction: float
) -> None:
    """Cut any of the three kinds at any byte: the bag either cannot be opened (BagError) or every message
    read back is one that was written, unaltered, in order."""
    bag = _copy(bags[fmt], tmp_path_factory.mktemp("cut") / bags[fmt].name)
    f = _storage(bag)
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * fraction)])
    with contextlib.suppress(BagError):
        _check_subsequence(bag)


@pytest.mark.parametrize("fmt", ["db3", "mcap"])
def test_split_bag_without_metadata_reads_every_file_in_order(
    bags: dict[str, Path], tmp_path: Path, fmt: str
) -> None:
    """A recording split into rec_0, rec_1, ... with no metadata.yaml (the recorder was killed): all
    storage files are read, in natural order; the last one may be cut off."""
    folder = tmp_path / "split"
    folder.mkdir()
    one = _storage(bags[fmt])
    for k in (0, 1, 10):
        (folder / f"rec_{k}.{fmt}").write_bytes(one.read_bytes())
    data = one.read_bytes()
    (folder / f"rec_10.{fmt}").write_bytes(data[: len(data) // 2])
    with open_bag(folder) as b:
        assert b.damaged
        stamps = [s.stamp_ns for s in b.scans("/scan")]
    assert len(stamps) > 2 * N_SCANS
    assert stamps[: 2 * N_SCANS] == [T0 + (i % N_SCANS) * 20_000_000 for i in range(2 * N_SCANS)]
    assert len(stamps) < 3 * N_SCANS


@pytest.mark.parametrize("fmt", ["db3", "mcap"])
def test_metadata_yaml_path_opens_its_bag(bags: dict[str, Path], fmt: str) -> None:
    with open_bag(bags[fmt] / "metadata.yaml") as b:
        assert not b.damaged
        assert b.message_count("/scan") == N_SCANS


def test_a_standalone_mcap_file_is_not_damaged_and_a_cut_one_says_what_was_lost(
    bags: dict[str, Path], tmp_path: Path
) -> None:
    """An .mcap file on its own (no metadata.yaml beside it: copied out of its folder, or written by a
    non-ROS tool) that reads to its end with right CRCs is a complete bag; cut off, it is damaged and the
    note says where it breaks off."""
    alone = tmp_path / "alone.mcap"
    alone.write_bytes(_storage(bags["mcap"]).read_bytes())
    with open_bag(alone) as b:
        assert not b.damaged and b.complete
        assert b.message_count("/scan") == N_SCANS
        assert len(list(b.scans("/scan"))) == N_SCANS
        assert b.skipped == []
    data = alone.read_bytes()
    pos, data_end = 8, None  # the top-level records: find the DataEnd record (opcode 0x0F)
    while pos + 9 <= len(data):
        op, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if op == 0x0F:
            data_end = pos
            break
        pos += 9 + length
    assert data_end is not None
    for cut_at, words in (
        (len(data) // 2, "breaks off inside a chunk"),
        (data_end, "without the MCAP data-end"),
    ):
        cut = tmp_path / f"cut_{cut_at}.mcap"
        cut.write_bytes(data[:cut_at])
        with open_bag(cut) as b:
            assert b.damaged
            list(b.scans("/scan"))
            note = " ".join(b.skipped)
        assert "damaged" in note and cut.name in note and words in note, note
        assert "metadata" not in note  # a missing metadata.yaml is not the damage of a standalone file
    # Cut inside the summary (after the data-end record): every message is there, only the index is lost.
    cut = tmp_path / "no_summary.mcap"
    cut.write_bytes(data[: data_end + 20])
    with open_bag(cut) as b:
        assert not b.damaged and len(list(b.scans("/scan"))) == N_SCANS
