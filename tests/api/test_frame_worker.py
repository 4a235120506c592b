"""The frame worker (lasertherm.api.frame_worker): a pass with it writes exactly what a pass without it
writes, also when the worker dies mid-run or its preparation fails; frames it cannot take are prepared
here; a frame prepared there is what it is here.

Simulated data: the synthetic rig of tests/fusion/fusion_scenes.py (persons walking, a radiator), with a
frame without a scan and frames with dead (NaN) pixels in the bag.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

import lasertherm as lt
from lasertherm.api import frame_worker
from lasertherm.api.frame_worker import (
    _SCANS,
    MIN_FRAMES,
    FrameWorker,
    _current_cpu,
    can_fork,
    placement,
    want_worker,
)
from lasertherm.fusion import FusionPipeline
from lasertherm.fusion.pipeline import PreparedFrame
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import LaserScan, ThermalFrame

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


@pytest.fixture
def patient_worker(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pass waits for the worker to start and for each result it handed over (a test machine busy with
    other jobs may give the worker little time: its results would come late and be made here instead, and
    the test would not see frames prepared there). Frames are still prepared here while the worker has
    the oldest, so both processes prepare frames."""
    monkeypatch.setattr(frame_worker, "WAIT_S", 60.0)
    free = FrameWorker.free.fget
    assert free is not None

    def patient_free(self: FrameWorker) -> bool:
        if self._conn is not None and not self._ready:
            self._readable(60.0)
        return bool(free(self))

    monkeypatch.setattr(FrameWorker, "free", property(patient_free))


def _fuse_lines(bag: Path, tmp: Path, workers: int, latency: float | None = None) -> tuple[bytes, Any]:
    out = tmp / f"d{workers}.jsonl"
    summary = lt.fuse_to_files(
        bag, rig_camera(), rig_extrinsics(), out, workers=workers, thermal_latency=latency
    )
    return out.read_bytes(), summary


@needs_fork
@pytest.mark.parametrize("latency", [None, 0.012], ids=["stamps", "exposure"])
@pytest.mark.usefixtures("patient_worker")
def test_pass_with_worker_writes_the_same_bytes(tmp_path: Path, latency: float | None) -> None:
    """Pairing by the stamps, and at the exposure instant (the scan turned to it: a new scan object)."""
    bag = _walk_bag(tmp_path / "walk.bag")
    without, s0 = _fuse_lines(bag, tmp_path, 0, latency)
    with_worker, s1 = _fuse_lines(bag, tmp_path, 1, latency)
    assert s0.frames_fused > 30 and (latency is not None or s0.frames_unpaired >= 1)
    assert s0.worker_frames == 0
    # both prepared frames: the first pair here before the fork, the worker about half of them on an idle
    # machine (and at least a few with the patient pass on a busy one)
    assert 3 <= s1.worker_frames <= s1.frames_fused - 1, s1.worker_frames
    assert with_worker == without
    same = {"wall_s": 0, "worker_frames": 0, "outputs": []}
    assert s1.to_dict() | same == s0.to_dict() | same


@needs_fork
@pytest.mark.usefixtures("patient_worker")
def test_the_worker_is_forked_after_the_first_pair_with_the_tables_made(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The first paired frame is prepared here, then the worker is forked: it inherits the tables made on
    the way (the beams that can be in view, the image detector's pixel rays) instead of making them again."""
    from lasertherm.api import fusion_run

    seen: list[tuple[object, int]] = []

    class Recording(FrameWorker):
        def __init__(self, pipeline: FusionPipeline, shape: tuple[int, int]) -> None:
            seen.append((pipeline.projector._key, len(pipeline.thermal_detector._map_cache)))
            super().__init__(pipeline, shape)

    monkeypatch.setattr(fusion_run, "FrameWorker", Recording)
    bag = _walk_bag(tmp_path / "walk.bag", n_frames=12)
    _lines, summary = _fuse_lines(bag, tmp_path, 1)
    assert len(seen) == 1
    key, n_maps = seen[0]
    assert key is not None and n_maps >= 1  # made before the fork
    assert summary.worker_frames >= 1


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


class _FailingPipeline(FusionPipeline):
    """A pipeline whose prepare fails on a frame whose first pixel is negative (the worker's copy too)."""

    def prepare(self, scan: Any, frame: Any, *args: Any, **kwargs: Any) -> PreparedFrame:
        temps = frame.temperature_c if isinstance(frame, ThermalFrame) else frame
        if temps[0, 0] < 0:
            raise ValueError("bad frame")
        return super().prepare(scan, frame, *args, **kwargs)


class _SlowPipeline(FusionPipeline):
    def prepare(self, *args: Any, **kwargs: Any) -> PreparedFrame:
        time.sleep(0.3)
        return super().prepare(*args, **kwargs)


def _one_person(seed: int, k: int = 0) -> tuple[LaserScan, ThermalFrame]:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(seed)
    scene = Scene(wall_x=5.0, persons=[(2.5 + 0.05 * k, 0.3, 0.2)])
    stamp = T0 + k * 40_000_000
    return make_scan(scene, rng, stamp_ns=stamp), make_thermal(scene, cam, T, rng, stamp_ns=stamp)


def _same(a: PreparedFrame, b: PreparedFrame) -> bool:
    """The same preparation, value for value (the beams array by array; the persons and regions pickled:
    their numbers and arrays)."""
    beams_same = all(
        np.array_equal(x, y, equal_nan=True) and x.dtype == y.dtype
        for x, y in zip(vars(a.beams).values(), vars(b.beams).values(), strict=True)
    )
    return (
        beams_same
        and a.frame_stamp_ns == b.frame_stamp_ns
        and a.smoke_fraction == b.smoke_fraction
        and pickle.dumps((a.hottest, a.of_blobs)) == pickle.dumps((b.hottest, b.of_blobs))
        and a.found.label_grid.tobytes() == b.found.label_grid.tobytes()
        and [x.bbox for x in a.found.blobs] == [x.bbox for x in b.found.blobs]
    )


def _wait_ready(worker: FrameWorker) -> None:
    for _ in range(500):
        if worker.free:
            return
        time.sleep(0.01)
    raise AssertionError("the worker never started")


@needs_fork
def test_prepared_there_as_here_and_errors_and_wrong_sizes_stay_here() -> None:
    cam, T = rig_camera(), rig_extrinsics()
    pipe = _FailingPipeline(cam, T)
    scan, good = _one_person(1)
    scan, ctx = pipe.frame_scans(scan, [])
    bad_t = good.temperature_c.copy()
    bad_t[0, 0] = -40.0
    bad = ThermalFrame(T0 + 1, bad_t)
    worker = FrameWorker(pipe, (cam.height, cam.width))
    try:
        _wait_ready(worker)
        assert worker.submit(good, scan, ctx)
        prep = worker.take(good, wait_s=30.0)
        assert prep is not None
        here = pipe.prepare(scan, good, ctx, canonical=True)
        assert _same(prep, here) and prep.of_blobs and prep.of_blobs[0][1]
        assert prep.scan is scan and prep.found.temperature_c is good.temperature_c
        # the persons' regions are the image persons' own blobs (one pickle)
        assert all(any(blob is b for b in prep.found.blobs) for blob, _ in prep.of_blobs)
        # finished here, as if prepared here
        assert json.dumps(pipe.finish(prep).to_json_dict()) == json.dumps(
            _FailingPipeline(cam, T).process(scan, good, ctx).to_json_dict()
        )
        assert worker.submit(bad, scan, ctx)
        assert (
            worker.take(bad, wait_s=30.0) is None
        )  # it raised there: the caller prepares it, sees the error
        with pytest.raises(ValueError, match="bad frame"):
            pipe.prepare(scan, bad, ctx, canonical=True)
        assert worker.alive
        small = ThermalFrame(T0 + 2, good.temperature_c[:100, :100].copy())
        assert not worker.submit(small, scan, ctx)  # another size: not handed over
        assert worker.take(small) is None
    finally:
        worker.close()
    assert not worker.alive
    worker.close()  # idempotent


@needs_fork
def test_scans_are_sent_once_and_the_worker_keeps_them_as_the_caller() -> None:
    """Frames sharing their other scans: each scan crosses once (by key afterwards), and every frame is
    prepared there as here, also after the oldest scans were forgotten on both sides."""
    cam, T = rig_camera(), rig_extrinsics()
    pipe = FusionPipeline(cam, T)
    pairs = [_one_person(3 + k, k) for k in range(_SCANS + 6)]
    scans = [pipe.frame_scans(s, [])[0] for s, _ in pairs]
    worker = FrameWorker(pipe, (cam.height, cam.width))
    try:
        _wait_ready(worker)
        wires: list[list[tuple[int, LaserScan | None]]] = []
        wire_of = worker._wire
        worker._wire = lambda scans: wires.append(wire_of(scans)) or wires[-1]  # type: ignore[method-assign]
        for k, (_s, frame) in enumerate(pairs):
            ctx = scans[max(0, k - 3) : k]  # the three scans before: sent with the frames before
            assert worker.submit(frame, scans[k], ctx)
            assert [s is not None for _, s in wires[-1]] == [True] + [False] * len(ctx), k
            prep = worker.take(frame, wait_s=30.0)
            assert prep is not None, k
            assert _same(prep, pipe.prepare(scans[k], frame, ctx, canonical=True)), k
        # a scan forgotten on both sides is sent again
        old = scans[0]
        assert worker.submit(pairs[0][1], old, scans[-2:])
        assert [s is not None for _, s in wires[-1]] == [True, False, False]
        prep = worker.take(pairs[0][1], wait_s=30.0)
        assert prep is not None and _same(prep, pipe.prepare(old, pairs[0][1], scans[-2:], canonical=True))
        sent = sum(s is not None for w in wires for _, s in w)
        assert sent == len(pairs) + 1  # each scan once: its own frame's, the next frames' by key
        assert len(worker._sent) == _SCANS
    finally:
        worker.close()


@needs_fork
def test_late_result_is_dropped_and_the_caller_goes_on() -> None:
    cam, T = rig_camera(), rig_extrinsics()
    pipe = _SlowPipeline(cam, T)
    scan, frame = _one_person(1)
    scan, ctx = pipe.frame_scans(scan, [])
    first, second, third = (ThermalFrame(T0 + k, frame.temperature_c.copy()) for k in range(3))
    worker = FrameWorker(pipe, (cam.height, cam.width))
    try:
        _wait_ready(worker)
        assert worker.submit(first, scan, ctx)
        assert not worker.ready(first)
        assert worker.take(first, wait_s=0.01) is None  # late: the caller prepares it itself
        assert not worker._on_time  # the next default take does not wait
        assert worker.submit(second, scan, ctx)  # waits in the worker's queue behind the first
        assert not worker.free and not worker.submit(third, scan, ctx)  # IN_FLIGHT (2) with it
        assert list(worker._flight) == [id(first), id(second)]
        deadline = time.monotonic() + 30.0  # (a loaded machine: the worker runs at nice 5)
        while not worker.submit(third, scan, ctx) and time.monotonic() < deadline:
            time.sleep(0.05)
        # the late result came and was dropped (its slot free again), the third went in
        assert list(worker._flight) == [id(second), id(third)] or list(worker._flight) == [id(third)]
        prep = worker.take(second, wait_s=30.0)
        assert prep is not None and prep.found.temperature_c is second.temperature_c
        assert worker._on_time  # back in time: default takes wait again
        prep3 = worker.take(third, wait_s=30.0)  # in the other slot: its own pixels and grids
        assert prep3 is not None and prep3.found.temperature_c is third.temperature_c
        assert _same(prep3, pipe.prepare(scan, third, ctx, canonical=True))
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
    and prepares it; this process never decodes it."""
    from lasertherm.sensors import ThermalEncoding, undecoded

    cam, T = rig_camera(), rig_extrinsics()
    pipe = FusionPipeline(cam, T)
    scan, plain = _one_person(2)
    scan, ctx = pipe.frame_scans(scan, [])
    enc = ThermalEncoding()
    counts = enc.encode(plain.temperature_c)
    frame = ThermalFrame.deferred(T0, counts, enc)
    worker = FrameWorker(pipe, (cam.height, cam.width))
    try:
        _wait_ready(worker)
        assert worker.submit(frame, scan, ctx)
        assert undecoded(frame) is not None  # handed over as counts
        prep = worker.take(frame, wait_s=30.0)
        assert prep is not None and undecoded(frame) is None  # its °C came back with its persons
        assert frame.temperature_c.tobytes() == enc.decode(counts).tobytes()
        assert prep.found.temperature_c is frame.temperature_c
        here = pipe.prepare(scan, ThermalFrame(T0, enc.decode(counts)), ctx, canonical=True)
        assert _same(prep, here) and prep.found.blobs
    finally:
        worker.close()


def test_placement_puts_the_two_on_a_cpu_each_only_on_two_cpus() -> None:
    assert placement({0, 1}, 1) == (1, 0)  # this thread keeps the CPU it is on
    assert placement({0, 1}, 0) == (0, 1)
    assert placement({3, 7}, 7) == (7, 3)
    assert placement({3, 7}, None) == (3, 7)  # not told: the lower one
    assert placement({3, 7}, 5) == (3, 7)
    assert placement({0}, 0) is None  # one CPU: nothing to divide
    assert placement({0, 1, 2, 3}, 2) is None  # more: the scheduler finds idle ones; passes side by side
    assert placement(set(), None) is None


@pytest.mark.skipif(
    not can_fork() or not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs Linux with at least two CPUs (CPU affinity)",
)
def test_worker_and_this_thread_run_on_a_cpu_each_and_the_affinity_is_put_back() -> None:
    """On two usable CPUs the worker gets one and this thread the other for the pass; close() gives this
    thread its affinity back. On more than two nothing is pinned."""
    before = os.sched_getaffinity(0)
    two = set(sorted(before)[:2])
    os.sched_setaffinity(0, two)
    try:
        worker = FrameWorker(FusionPipeline(rig_camera(), rig_extrinsics()), (288, 382))
        try:
            assert worker.alive and worker._proc is not None
            mine, theirs = os.sched_getaffinity(0), os.sched_getaffinity(worker._proc.pid)
            assert len(mine) == 1 and len(theirs) == 1 and mine | theirs == two
            cpu = _current_cpu()
            assert cpu is None or cpu in mine
        finally:
            worker.close()
        assert os.sched_getaffinity(0) == two
        if len(before) > 2:  # more CPUs: the scheduler places both
            os.sched_setaffinity(0, before)
            worker = FrameWorker(FusionPipeline(rig_camera(), rig_extrinsics()), (288, 382))
            try:
                assert os.sched_getaffinity(0) == before
                assert worker._proc is not None and os.sched_getaffinity(worker._proc.pid) == before
            finally:
                worker.close()
    finally:
        os.sched_setaffinity(0, before)
