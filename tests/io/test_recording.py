"""lasertherm.io.recording: the reader that read the topics serves the first stream (simulated bags)."""

from __future__ import annotations

import gc
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import lasertherm.io.recording as recording_mod
from lasertherm.io.bags import BagReader, BagWriter
from lasertherm.io.recording import open_recording
from lasertherm.sensors import ThermalFrame

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan


def _bag(path: Path) -> Path:
    rng = np.random.default_rng(1)
    scene = Scene(wall_x=4.0, persons=[(2.0, 0.1, 0.2)])
    with BagWriter(path, "bag") as w:
        for k in range(6):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=1_000 + k * 20_000_000))
        for k in range(3):
            img = rng.uniform(20, 35, (288, 382)).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(5_000 + k * 40_000_000, img))
    return path


def test_streams_read_side_by_side_with_one_opening_fewer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = _bag(tmp_path / "a.bag")
    opened = []
    real_open = recording_mod.open_bag

    def counting_open(path: Path) -> BagReader:
        opened.append(path)
        return real_open(path)

    monkeypatch.setattr(recording_mod, "open_bag", counting_open)
    rec = open_recording(bag)
    assert len(opened) == 1
    scans, frames = rec.scans("/scan"), rec.thermal("/thermal/image_raw")
    got_s, got_f = [next(scans)], [next(frames)]  # both streams open at once: the spare and a new reader
    got_s += list(scans)
    got_f += list(frames)
    assert len(opened) == 2
    assert [s.stamp_ns for s in got_s] == [1_000 + k * 20_000_000 for k in range(6)]
    assert [f.stamp_ns for f in got_f] == [5_000 + k * 40_000_000 for k in range(3)]
    # read again: each stream opens its own reader, and reads the same
    again = [s.stamp_ns for s in rec.scans("/scan")]
    assert again == [s.stamp_ns for s in got_s] and len(opened) == 3
    assert rec.message_count("/scan") == 6 and "/thermal/image_raw" in rec.topics()


def test_an_unused_spare_reader_is_closed_with_the_recording(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "b.bag")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ResourceWarning)  # an unclosed file would warn when collected
        rec = open_recording(bag)
        spare = rec._spare[0]
        assert _is_open(spare)
        del rec
        gc.collect()
        assert not _is_open(spare)


def _is_open(reader: BagReader) -> bool:
    inner = getattr(reader._reader, "_reader", reader._reader)  # Ros1Reader wraps rosbags' Reader
    bio = getattr(inner, "bio", None)
    return bio is not None and not bio.closed


def test_deferred_frames_read_as_the_decoded_ones(tmp_path: Path) -> None:
    from lasertherm.sensors import undecoded

    rec = open_recording(_bag(tmp_path / "c.bag"))
    plain = list(rec.thermal("/thermal/image_raw"))
    deferred = list(rec.thermal("/thermal/image_raw", deferred=True))
    assert all(undecoded(f) is None for f in plain)
    assert all(undecoded(f) is not None for f in deferred)  # mono16: counts until read
    assert [f.stamp_ns for f in deferred] == [f.stamp_ns for f in plain]
    for a, b in zip(plain, deferred, strict=True):
        assert a.temperature_c.tobytes() == b.temperature_c.tobytes() and a.frame_id == b.frame_id
