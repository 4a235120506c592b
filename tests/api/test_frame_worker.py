"""The frame worker (lasertherm.api.frame_worker): a pass with it writes exactly what a pass without it
writes, also when the worker dies mid-run or its detector fails; frames it cannot take are found here.

Simulated data: the synthetic rig of tests/fusion/fusion_scenes.py (persons walking, a radiator), with a
frame without a scan and frames with dead (NaN) pixels in the bag.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

import lasertherm as lt
from lasertherm.api.frame_worker import MIN_FRAMES, FrameWorker, can_fork, want_worker
from lasertherm.fusion import FusionPipeline
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import ThermalFrame

T0 = 1_700_000_000_000_000_000
needs_fork = pytest.mark.skipif(not can_fork(), reason="the frame worker runs on Linux only (fork)")


def _walk_bag(path: Path, n_frames: int = 40) -> Path:
    """Two persons walking, a radiator; 50 Hz scans, 25 Hz frames; frames 12–14 with dead pixels, no scans
    around frame 20 (it is not fused)."""
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(11)
    with BagWriter(path, "bag") as w:
        for k in range(n_frames):
            t_frame = T0 + k * 40_000_000
            scene = Scene(
                wall_x=6.0,
                persons=[(1.5 + 0.04 * k, -0.5 + 0.01 * k, 0.2), (4.0 - 0.03 * k, 0.8, 0.2)],
                radiator=(1.5, 2.4, 0.1),
            )
            if k != 20:
                for j in (0, 1):
                    w.write_scan(
                        "/scan", make_scan(scene, rng, stamp_ns=t_frame - 3_000_000 + j * 20_000_000)
                    )
            temps = make_thermal(scene, cam, T, rng).temperature_c.copy()
            if 12 <= k <= 14:
                temps[50:60, 100:140] = np.nan
            w.write_thermal("/thermal/image_raw", ThermalFrame(t_frame, temps))
    return path


def _fuse_lines(bag: Path, tmp: Path, workers: int, latency: float | None = None) -> tuple[bytes, Any]:
    out = tmp / f"d{workers}.jsonl"
    summary = lt.fuse_to_files(
        bag, rig_camera(), rig_extrinsics(), out, workers=workers, thermal_latency=latency
    )
    return out.read_bytes(), summary


@needs_fork
@pytest.mark.parametrize("latency", [None, 0.012], ids=["stamps", "exposure"])
def test_pass_with_worker_writes_the_same_bytes(tmp_path: Path, latency: float | None) -> None:
    """Pairing by the stamps, and at the exposure instant (the scan turned to it: a new scan object)."""
    bag = _walk_bag(tmp_path / "walk.bag")
    without, s0 = _fuse_lines(bag, tmp_path, 0, latency)
    with_worker, s1 = _fuse_lines(bag, tmp_path, 1, latency)
    assert s0.frames_fused > 30 and (latency is not None or s0.frames_unpaired >= 1)
    assert s0.worker_frames == 0
    assert s1.worker_frames >= 10, s1.worker_frames  # the worker did find persons of frames
    assert with_worker == without
    same = {"wall_s": 0, "worker_frames": 0, "outputs": []}
    assert s1.to_dict() | same == s0.to_dict() | same


@needs_fork
def test_worker_killed_mid_run_falls_back(tmp_path: Path) -> None:
    bag = _walk_bag(tmp_path / "walk.bag")
    reference, _ = _fuse_lines(bag, tmp_path, 0)
    run = lt.fuse(bag, rig_camera(), rig_extrinsics(), workers=1)
    records = []
    for k, res in enumerate(run):
        records.append(res)
        if k == 8:
            assert run._worker is not None and run._worker.alive
            run._worker._proc.kill()
    sink_out = tmp_path / "after_kill.jsonl"
    sink = lt.JsonlSink(sink_out)
    for res in records:
        sink.write(res)
    sink.close()
    assert sink_out.read_bytes() == reference
    assert run.summary.worker_frames <= 10  # none after the kill
    assert run._worker is None  # stopped at the end of the run


class _FailingDetector:
    """A stand-in detector that fails on a frame whose first pixel is negative."""

    def __init__(self, detector: Any) -> None:
        self.detector = detector

    def detect(self, temps: Any) -> Any:
        if temps[0, 0] < 0:
            raise ValueError("bad frame")
        return self.detector.detect(temps)


def _wait_ready(worker: FrameWorker, frame: ThermalFrame) -> None:
    for _ in range(500):
        if worker.submit(frame):
            return
        time.sleep(0.01)
    raise AssertionError("the worker never started")


@needs_fork
def test_detector_error_is_left_to_the_caller_and_wrong_sizes_stay_here() -> None:
    cam, T = rig_camera(), rig_extrinsics()
    pipe = FusionPipeline(cam, T)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)])
    good = ThermalFrame(T0, make_thermal(scene, cam, T, np.random.default_rng(1)).temperature_c)
    bad_t = good.temperature_c.copy()
    bad_t[0, 0] = -40.0
    bad = ThermalFrame(T0 + 1, bad_t)
    worker = FrameWorker(_FailingDetector(pipe.thermal_detector), (cam.height, cam.width))  # type: ignore[arg-type]
    try:
        _wait_ready(worker, good)
        found = worker.take(good, wait_s=30.0)
        assert found is not None
        here = pipe.thermal_detector.detect(good.temperature_c)
        assert [b.bearing_rad for b in found.blobs] == [b.bearing_rad for b in here.blobs]
        assert np.array_equal(found.label_grid, here.label_grid)
        assert found.temperature_c is good.temperature_c
        assert worker.submit(bad)
        assert (
            worker.take(bad, wait_s=30.0) is None
        )  # it raised there: the caller runs detect and sees the error
        assert worker.alive
        small = ThermalFrame(T0 + 2, good.temperature_c[:100, :100].copy())
        assert not worker.submit(small)  # another size: not handed over
        assert worker.take(small) is None
    finally:
        worker.close()
    assert not worker.alive
    worker.close()  # idempotent


class _SlowDetector(_FailingDetector):
    def detect(self, temps: Any) -> Any:
        time.sleep(0.3)
        return self.detector.detect(temps)


@needs_fork
def test_late_result_is_dropped_and_the_caller_goes_on() -> None:
    cam, T = rig_camera(), rig_extrinsics()
    pipe = FusionPipeline(cam, T)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)])
    t = make_thermal(scene, cam, T, np.random.default_rng(1)).temperature_c
    first, second = ThermalFrame(T0, t), ThermalFrame(T0 + 1, t.copy())
    worker = FrameWorker(_SlowDetector(pipe.thermal_detector), (cam.height, cam.width))  # type: ignore[arg-type]
    try:
        _wait_ready(worker, first)
        assert worker.take(first, wait_s=0.01) is None  # late: the caller detects itself
        assert not worker._on_time  # the next default take does not wait
        assert not worker.submit(second)  # still busy with the first
        deadline = time.monotonic() + 30.0  # (a loaded machine: the worker runs at nice 5)
        while not worker.submit(second) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert worker._busy == id(second)  # the late result came and was dropped, the second went in
        found = worker.take(second, wait_s=30.0)
        assert found is not None and found.temperature_c is second.temperature_c
        assert worker._on_time  # back in time: default takes wait again
        assert worker.take(first, wait_s=30.0) is None  # never kept
    finally:
        worker.close()


def test_want_worker() -> None:
    assert not want_worker(0, 10_000)
    assert want_worker(1, 5) == can_fork()
    assert not want_worker(None, MIN_FRAMES - 1)
    with pytest.raises(ValueError, match="workers"):
        want_worker(2, 100)


@needs_fork
def test_a_deferred_frame_is_decoded_by_the_worker() -> None:
    """A mono16 frame handed over as its counts: the worker decodes it (the same values as decoding here)
    and finds its persons; this process never decodes it."""
    from lasertherm.sensors import ThermalEncoding, undecoded

    cam, T = rig_camera(), rig_extrinsics()
    pipe = FusionPipeline(cam, T)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)])
    enc = ThermalEncoding()
    temps = make_thermal(scene, cam, T, np.random.default_rng(2)).temperature_c
    counts = enc.encode(temps)
    frame = ThermalFrame.deferred(T0, counts, enc)
    worker = FrameWorker(pipe.thermal_detector, (cam.height, cam.width))
    try:
        _wait_ready(worker, frame)
        assert undecoded(frame) is not None  # handed over as counts
        found = worker.take(frame, wait_s=30.0)
        assert found is not None and undecoded(frame) is None  # its °C came back with its persons
        assert frame.temperature_c.tobytes() == enc.decode(counts).tobytes()
        assert found.temperature_c is frame.temperature_c
        here = pipe.thermal_detector.detect(enc.decode(counts))
        assert [b.bbox for b in found.blobs] == [b.bbox for b in here.blobs] and found.blobs
        assert found.label_grid.tobytes() == here.label_grid.tobytes()
    finally:
        worker.close()
