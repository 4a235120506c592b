"""The thermal stream read ahead in a thread (lasertherm.api.read_ahead): synthetic streams and scenes."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import lasertherm as lt
from lasertherm.api import fusion_run
from lasertherm.api.read_ahead import read_ahead
from lasertherm.errors import EncodingError
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import ThermalFrame

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics


class _Stream:
    """Yields 0..n-1 (then raises ``err`` if given); remembers whether it was closed and in which thread."""

    def __init__(self, n: int, err: Exception | None = None) -> None:
        self.n, self.err, self.closed, self.thread = n, err, False, ""

    def __call__(self) -> Iterator[int]:
        self.thread = threading.current_thread().name
        try:
            yield from range(self.n)
            if self.err is not None:
                raise self.err
        finally:
            self.closed = True


def test_the_items_in_order_read_in_another_thread() -> None:
    s = _Stream(50)
    assert list(read_ahead(s, depth=3)) == list(range(50))
    assert s.closed and s.thread == "lasertherm-read-ahead"


def test_an_error_comes_after_the_items_before_it() -> None:
    s = _Stream(4, EncodingError("frame 5 skipped"))
    gen = read_ahead(s)
    assert [next(gen) for _ in range(4)] == [0, 1, 2, 3]
    with pytest.raises(EncodingError, match="frame 5"):
        next(gen)
    assert s.closed


def test_stopping_early_stops_the_thread_and_closes_the_stream() -> None:
    s = _Stream(10_000)
    gen = read_ahead(s, depth=2)
    assert [next(gen) for _ in range(3)] == [0, 1, 2]
    gen.close()
    assert s.closed
    time.sleep(0.05)
    assert not any(t.name == "lasertherm-read-ahead" for t in threading.enumerate())


def test_fuse_gives_the_same_bytes_with_and_without_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(2)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2), (3.5, -0.6, 0.2)], radiator=(-1.3, -0.7, 0.1))
    base = make_thermal(scene, cam, T, rng).temperature_c
    bag = tmp_path / "s.bag"
    t0 = 1_700_000_000_000_000_000
    with BagWriter(bag, "bag") as w:
        for k in range(60):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=t0 + k * 20_000_000))
        for k in range(30):
            noisy = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(t0 + k * 40_000_000 + 3_000_000, noisy))
    outs = []
    for on in (False, True):
        monkeypatch.setattr(fusion_run, "READ_AHEAD", on)
        monkeypatch.setattr(fusion_run, "usable_cores", lambda: 2)
        out = tmp_path / f"d{int(on)}.jsonl"
        s = lt.fuse_to_files(bag, cam, T, out, workers=0)
        assert s.frames_fused == 30
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
