"""A second process that prepares thermal frames while this one fuses others, during a bag pass.

:meth:`FusionPipeline.prepare <lasertherm.fusion.FusionPipeline.prepare>` — the beams in view and their
temperatures, the smoke fraction, the hottest target, the image's persons and each region's persons with
their surfaces, ≈ 80 % of the work of a pass with persons (4.2 of 5.4 G instructions) — depends on the
scan, its frame and the frame's other scans alone; only :meth:`~lasertherm.fusion.FusionPipeline.finish`
(the ranges the tracks judge, the tracks) depends on the frames before. :func:`lasertherm.fuse` keeps the
last few paired frames (:data:`AHEAD`, :data:`MAX_AHEAD`) before finishing them in order: it hands the
newest to a :class:`FrameWorker` when it is free and prepares the oldest itself, so both cores prepare
frames and the work divides itself between them. The results are the same wherever a frame is prepared
(the same code on the same pixels and echoes; tests/api/test_frame_worker.py compares the outputs byte for
byte), so the worker only changes how long a pass takes on a machine with a second core.

The worker never stands in the way: until it has started, while it is busy, and after anything went wrong
with it (it died, a pipe broke, ``prepare`` raised) the frames are prepared here, as without it; an error
of ``prepare`` is then raised here, as always. A result not back within :data:`WAIT_S` of being needed is
made here too and dropped when it comes, and after such a late one the pass does not wait again until a
result is back in time (a machine with no idle core: the pass then runs as fast as without the worker).

It is a *forked* copy of this process (Linux only; elsewhere no worker), started in milliseconds with the
pipeline as it is (its configuration, camera, extrinsics), where a fresh interpreter needs ≈ 1 s for its
imports (longer than a pass over a 10 s bag) and would run the caller's main script again
(``multiprocessing``'s spawn). The copy runs only ``prepare``: numpy, OpenCV (its pthreads pool is
fork-safe: the copy runs OpenCV's calls on its one thread) and our code. The frame's pixels go in and its
label and rim grids come back through shared memory; the scans and the prepared persons are pickled (a few
tens of kB). A ``mono16`` frame read by ``fuse`` goes in as its raw counts (:meth:`ThermalFrame.deferred`):
the worker decodes it (the same :meth:`ThermalEncoding.decode`, the same values) and its °C come back with
the grids. On a machine with exactly two usable CPUs the two processes are placed on one each for the pass
(:func:`placement`; this thread's own CPU affinity is put back by :meth:`FrameWorker.close`): the scheduler
otherwise wakes the worker on the CPU of the process that wrote to its pipe, and whenever the other CPU is
busy (any other program running) the two then take turns on one CPU. The copy runs at nice 5 (on a busy
machine this process goes first), ignores SIGINT and SIGHUP
(Ctrl-C and a closed terminal reach the whole process group: this process cleans up and stops the worker,
:meth:`FrameWorker.close`), dies on SIGTERM, and ends when this process dies (its pipe closes).
"""

from __future__ import annotations

import contextlib
import math
import mmap
import multiprocessing as mp
import os
import select
import signal
import sys
import threading
import time
import warnings
from collections import OrderedDict
from dataclasses import replace
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.pipeline import FusionPipeline, PreparedFrame
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame, set_decoded, undecoded

__all__ = [
    "AHEAD",
    "IN_FLIGHT",
    "MAX_AHEAD",
    "MIN_FRAMES",
    "WAIT_S",
    "FrameWorker",
    "can_fork",
    "placement",
    "usable_cores",
    "want_worker",
]

#: Fewer thermal frames than this: no worker by default (it would save little).
MIN_FRAMES = 100

_SIGNALS = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s
)
#: The longest :meth:`FrameWorker.take` waits for a prepared frame (``prepare`` takes ≈ 4 ms at 382×288 with
#: persons, 3600 beams; when it is needed this process has meanwhile prepared the frames after it, so later
#: means the worker has no core of its own).
WAIT_S = 0.02
#: Frames with the worker at most: one being prepared, the next waiting (each has its shared slots).
IN_FLIGHT = 2
#: Paired frames a pass keeps before finishing the oldest (the newest go to the worker, the oldest are
#: prepared here: both have work while the other prepares) ...
AHEAD = 3
#: ... and at most, while the worker still makes the oldest (this process reads on and prepares the next).
MAX_AHEAD = 8
_KEEP = 2 * MAX_AHEAD  # results kept for frames not yet finished (a pass keeps at most MAX_AHEAD)
_NO_GRID = np.zeros((0, 0), np.int32)
#: Scans the worker keeps (a frame's scan and its other scans are sent once: the next frames share them).
_SCANS = 24


def _nbytes(a: np.ndarray[Any, Any] | None) -> int:
    return 0 if a is None else int(a.size)


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def placement(allowed: set[int], current: int | None) -> tuple[int, int] | None:
    """The CPUs of this thread and of the worker during a pass, ``(mine, worker's)``, or None (let the
    scheduler place them).

    Only where exactly two CPUs are ``allowed`` (this thread's affinity): there the two processes need one
    each, and left to itself the scheduler puts a process woken through a pipe on the CPU of the one that
    woke it, where it waits while the other CPU runs some other program (measured on 2 vCPUs beside one
    busy process: ≈ 0.5 s of a 1.3 s pass spent runnable, not running). With more CPUs a wakeup finds an idle
    one and several passes at once must not all be put on the same two. ``current``: the CPU this thread
    runs on now (it keeps it); not one of ``allowed`` or None: the lower of the two."""
    if len(allowed) != 2:
        return None
    lo, hi = sorted(allowed)
    return (hi, lo) if current == hi else (lo, hi)


def _current_cpu() -> int | None:
    """The CPU this thread runs on now (``/proc/thread-self/stat``, field 39), or None where not told."""
    try:
        with open("/proc/thread-self/stat", "rb") as fh:
            stat = fh.read()
        return int(stat[stat.rindex(b")") + 2 :].split()[36])
    except (OSError, ValueError, IndexError):
        return None


def can_fork() -> bool:
    """Whether this platform gets a worker (Linux, with multiprocessing's fork start method)."""
    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


def want_worker(workers: int | None, n_frames: int | None) -> bool:
    """Whether a pass over ``n_frames`` thermal frames (None: not known) uses a worker: ``workers`` 0 no,
    1 yes where the platform can (:func:`can_fork`), None (auto) there too when at least two cores are
    usable and there are ≥ :data:`MIN_FRAMES` frames."""
    if workers not in (None, 0, 1):
        raise ValueError(f"workers must be 0, 1 or None (auto), not {workers!r}")
    if workers == 0 or not can_fork():
        return False
    return workers == 1 or (usable_cores() >= 2 and (n_frames is None or n_frames >= MIN_FRAMES))


def _scans_in(
    wire: list[tuple[int, LaserScan | None]], scans: OrderedDict[int, LaserScan]
) -> list[LaserScan]:
    """The scans of a job from ``wire``, ``(key, scan)`` for a scan sent now, ``(key, None)`` for one sent
    before: ``scans`` keeps the last :data:`_SCANS` sent, by key, as the caller's :attr:`FrameWorker._sent`
    does (the same insertions in the same order: the two stay the same)."""
    out = []
    for key, scan in wire:
        if scan is not None:
            scans[key] = scan
            while len(scans) > _SCANS:
                scans.popitem(last=False)
        out.append(scans[key])
    return out


def _serve(conn: Connection, pipeline: FusionPipeline, slots: list[mmap.mmap], outs: list[mmap.mmap]) -> None:
    """The worker's loop, in the forked copy: ``(key, shape, encoding, wire, j)`` in — the frame's °C
    (float32) in ``slots[j]``, or with ``encoding`` ``(scale, offset)`` its raw ``mono16`` counts (uint16),
    decoded here by :meth:`ThermalEncoding.decode` into the first ``4·H·W`` bytes of ``outs[j]``; the scan
    and the frame's other scans as :meth:`FusionPipeline.frame_scans` made them, each sent once (``wire``:
    :func:`_scans_in`) —, ``(key, parts | None, label shape, rim shape | None)`` out (``parts``:
    :meth:`FusionPipeline.prepare`'s beams, smoke fraction, hottest target, image persons without their
    grids — which are in ``outs[j]`` after the decoded frame's place: labels as int32, then the rim as bytes
    — and the regions' persons; None: ``prepare`` raised, the caller runs it (and decodes) itself and sees
    the error). Frames are prepared in the order sent (up to :data:`IN_FLIGHT` wait in the pipe, each in its
    own slot). Ends on ``None``, or when the other end of the pipe is gone."""
    with contextlib.suppress(OSError):
        os.nice(5)  # on a machine with no idle core the caller's process goes first
    # forked with these signals blocked: what the worker does with them first, then let them through
    for sig in _SIGNALS:
        signal.signal(sig, signal.SIG_DFL if sig == getattr(signal, "SIGTERM", None) else signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    try:
        # no cv2.setNumThreads here: in a fork of a process whose OpenCV pool has threads it waits for
        # them forever; OpenCV runs the copy's calls on its one thread by itself
        conn.send("ready")
        scans: OrderedDict[int, LaserScan] = OrderedDict()  # the scans sent, as the caller's _sent
        while True:
            msg = conn.recv()
            if msg is None:
                return
            key, shape, encoding, wire, j = msg
            scan, *context = _scans_in(wire, scans)
            slot, out = slots[j], outs[j]
            n_px = shape[0] * shape[1]
            try:
                if encoding is None:
                    temps = np.frombuffer(slot, np.float32, count=n_px).reshape(shape)
                else:  # the caller's very decoding, here: the same values
                    counts = np.frombuffer(slot, np.uint16, count=n_px).reshape(shape)
                    temps = ThermalEncoding(*encoding).decode(counts)
                    np.frombuffer(out, np.float32, count=n_px)[:] = temps.ravel()
                prep: PreparedFrame | None = pipeline.prepare(scan, temps, context, canonical=True)
            except Exception:
                prep = None
            base = 4 * n_px  # the grids after the decoded frame's place
            if prep is None or base + prep.found.label_grid.nbytes + _nbytes(prep.found.rim_grid) > len(out):
                conn.send((key, None, None, None))
                continue
            found = prep.found
            lab, rim = np.ascontiguousarray(found.label_grid, np.int32), found.rim_grid
            np.frombuffer(out, np.int32, count=lab.size, offset=base)[:] = lab.ravel()
            if rim is not None:
                np.frombuffer(out, np.bool_, count=rim.size, offset=base + lab.nbytes)[:] = rim.ravel()
            # the caller has the frame (or takes its °C from out) and its scans, and looks its pixels and its
            # regions' boxes up itself (caches); the blobs stay shared by the persons and regions (one pickle)
            bare = replace(found, label_grid=_NO_GRID, rim_grid=None, temperature_c=None, _boxes={})
            conn.send(
                (
                    key,
                    (prep.beams, prep.smoke_fraction, prep.hottest, bare, prep.of_blobs),
                    lab.shape,
                    None if rim is None else rim.shape,
                )
            )
            del temps, found, prep  # no view of the slot outlives the frame
    except (EOFError, OSError, KeyboardInterrupt):
        return  # the caller is gone or stopped us
    finally:
        with contextlib.suppress(Exception):
            conn.close()


class FrameWorker:
    """``pipeline.prepare`` in a forked second process (module docstring).

    ``submit(frame, scan, context)`` hands a paired frame over if the worker is free (``scan`` and
    ``context`` as :meth:`FusionPipeline.frame_scans` made them); ``ready(frame)`` tells whether it is back;
    ``take(frame)`` returns its :class:`PreparedFrame` (waiting if it is being made) or ``None`` (not handed
    over, or the worker failed: prepare it here). ``close()`` stops the process (also on errors;
    idempotent). On a platform without fork (:func:`can_fork`) it starts nothing and hands nothing over.
    Frames of another size than ``shape`` (H, W) are not handed over.
    """

    def __init__(self, pipeline: FusionPipeline, shape: tuple[int, int]) -> None:
        self._conn: Connection | None = None
        self._proc: Any = None
        self._ready = False
        self._shape = (int(shape[0]), int(shape[1]))
        # keys of the frames with the worker, in the order handed over, and their slots (the worker's queue:
        # one being prepared, the next waiting, so that it never waits for this process to hand one over)
        self._flight: dict[int, int] = {}
        # results by frame key, with the frame (so that its id is not reused while the key is kept)
        self._done: OrderedDict[int, tuple[ThermalFrame, PreparedFrame | None]] = OrderedDict()
        self._held: dict[int, tuple[ThermalFrame, LaserScan, list[LaserScan]]] = {}
        self._raw_keys: set[int] = set()  # frames handed over as raw counts (decoded there)
        self._sent: OrderedDict[int, LaserScan] = OrderedDict()  # the last scans sent (:meth:`_wire`)
        self._on_time = True  # the last result wanted was back in time
        self._pinned: tuple[int, set[int]] | None = None  # (thread id, its affinity before the pass)
        self._poller: Any = None  # select.poll on the pipe, where there is one
        if not can_fork():
            return
        try:
            n_px = self._shape[0] * self._shape[1]
            # per slot: the frame, shared with the fork; the frame decoded there (float32), then its label
            # grid (int32) and rim (bool), at most full size
            self._slots = [mmap.mmap(-1, 4 * n_px) for _ in range(IN_FLIGHT)]
            self._outs = [mmap.mmap(-1, 9 * n_px) for _ in range(IN_FLIGHT)]
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe(duplex=True)
            proc = ctx.Process(
                target=_serve,
                args=(child, pipeline, self._slots, self._outs),
                name="lasertherm-frame-worker",
                daemon=True,
            )
            old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            try:  # a signal now waits for this process's handler; the copy sets its own, then unblocks
                with warnings.catch_warnings():
                    # Python >= 3.12 warns on every fork of a process with threads (OpenCV's pool, a progress
                    # bar's monitor); the copy runs only prepare(), which takes none of their locks
                    warnings.filterwarnings("ignore", message=".*fork.*", category=DeprecationWarning)
                    proc.start()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
            child.close()
            self._conn, self._proc = parent, proc
            if hasattr(select, "poll"):
                self._poller = select.poll()
                self._poller.register(parent.fileno(), select.POLLIN)
            if proc.pid is not None:
                self._place(proc.pid)
        except (OSError, ValueError, RuntimeError):
            self.close()

    def _place(self, pid: int) -> None:
        """This thread and the worker ``pid`` on a CPU each (:func:`placement`), where the OS lets us."""
        try:
            tid, allowed = threading.get_native_id(), os.sched_getaffinity(0)
        except (AttributeError, OSError):
            return
        cpus = placement(allowed, _current_cpu())
        if cpus is None:
            return
        try:
            os.sched_setaffinity(pid, {cpus[1]})
            os.sched_setaffinity(0, {cpus[0]})
        except OSError:
            return
        self._pinned = (tid, allowed)

    def _unplace(self) -> None:
        """This thread's affinity as it was before the pass (the worker ends with it)."""
        pinned, self._pinned = self._pinned, None
        if pinned is not None:
            with contextlib.suppress(OSError):
                os.sched_setaffinity(pinned[0], pinned[1])

    @property
    def alive(self) -> bool:
        """Whether frames can still be handed over (started, or starting, and nothing failed)."""
        return self._conn is not None

    @property
    def free(self) -> bool:
        """Whether :meth:`submit` would hand a frame of the right size over now."""
        self._receive()
        return self._conn is not None and self._ready and len(self._flight) < IN_FLIGHT

    def _fail(self) -> None:
        self._flight.clear()
        self.close()

    def _receive(self, wait_s: float = 0.0, key: int | None = None) -> None:
        """Take what the worker sent, waiting up to ``wait_s`` in all for the frame ``key`` (default: the
        first with it) while it is with the worker."""
        conn = self._conn
        if conn is None:
            return
        want = next(iter(self._flight), None) if key is None else key
        deadline = time.monotonic() + wait_s
        try:
            while self._readable(max(0.0, deadline - time.monotonic()) if want in self._flight else 0.0):
                msg = conn.recv()
                if msg == "ready":
                    self._ready = True
                    continue
                got, parts, lab_shape, rim_shape = msg
                j = self._flight.pop(got, 0)
                held = self._held.pop(got, None)
                prep = None
                if held is not None and parts is not None:
                    prep = self._unpack(got, held, parts, lab_shape, rim_shape, self._outs[j])
                self._raw_keys.discard(got)
                if held is not None:
                    self._done[got] = (held[0], prep)
                    while len(self._done) > _KEEP:
                        self._done.popitem(last=False)
        except (EOFError, OSError, ValueError):
            self._fail()

    def _readable(self, timeout_s: float) -> bool:
        """Whether the pipe has a message (or is closed: ``recv`` then raises) within ``timeout_s``:
        ``Connection.poll`` without its selector made anew per call (≈ 8 µs of the 9 it costs; called
        several times per frame)."""
        if self._poller is None:
            return self._conn is not None and self._conn.poll(timeout_s)
        return bool(self._poller.poll(math.ceil(timeout_s * 1000)))

    def _unpack(
        self,
        key: int,
        held: tuple[ThermalFrame, LaserScan, list[LaserScan]],
        parts: tuple[Any, ...],
        lab_shape: tuple[int, ...],
        rim_shape: tuple[int, ...] | None,
        out: mmap.mmap,
    ) -> PreparedFrame:
        """The prepared frame with this process's scans, its image persons' grids — and the frame with its
        °C if it was decoded there — out of the shared slot (copies: the slot is the next frame's)."""
        frame, scan, context = held
        n_px = self._shape[0] * self._shape[1]
        if key in self._raw_keys:
            set_decoded(frame, np.frombuffer(out, np.float32, count=n_px).reshape(self._shape).copy())
        base = 4 * n_px
        n_lab = int(np.prod(lab_shape))
        lab = np.frombuffer(out, np.int32, count=n_lab, offset=base).reshape(lab_shape).copy()
        rim = None
        if rim_shape is not None:
            n_rim = int(np.prod(rim_shape))
            rim = np.frombuffer(out, np.bool_, count=n_rim, offset=base + 4 * n_lab)
            rim = rim.reshape(rim_shape).copy()
        beams, frac, hottest, bare, of_blobs = parts
        found = replace(bare, label_grid=lab, rim_grid=rim, temperature_c=frame.temperature_c)
        return PreparedFrame(scan, context, frame.stamp_ns, beams, frac, hottest, found, of_blobs)

    def submit(self, frame: ThermalFrame, scan: LaserScan, context: list[LaserScan]) -> bool:
        """Hand ``frame`` with its scans over if the worker is free; whether it was. A frame not decoded yet
        (:meth:`ThermalFrame.deferred`) goes as its raw counts and is decoded there (given back by
        :meth:`take`)."""
        self._receive()
        if self._conn is None or not self._ready or len(self._flight) >= IN_FLIGHT:
            return False
        raw = undecoded(frame)
        if raw is not None:
            counts, enc = raw
            if counts.shape != self._shape:
                return False
            data: npt.NDArray[Any] = counts
            dtype: type[np.generic] = np.uint16
            encoding: tuple[float, float] | None = (enc.scale, enc.offset)
        else:
            data, dtype, encoding = frame.temperature_c, np.float32, None
            if data.shape != self._shape or data.dtype != np.float32 or not data.flags.c_contiguous:
                return False
        key = id(frame)
        j = next(i for i in range(IN_FLIGHT) if i not in self._flight.values())  # a slot not in use
        try:
            np.frombuffer(self._slots[j], dtype, count=data.size).reshape(self._shape)[...] = data
            self._conn.send((key, self._shape, encoding, self._wire([scan, *context]), j))
        except (OSError, ValueError):
            self._fail()
            return False
        self._flight[key], self._held[key] = j, (frame, scan, context)
        if encoding is not None:
            self._raw_keys.add(key)
        return True

    def _wire(self, scans: list[LaserScan]) -> list[tuple[int, LaserScan | None]]:
        """``scans`` as :func:`_scans_in` takes them: each not sent before (by identity) with its key, the
        rest by key alone; :attr:`_sent` holds the last :data:`_SCANS` sent (so their ids stay theirs)."""
        wire: list[tuple[int, LaserScan | None]] = []
        for s in scans:
            k = id(s)
            if self._sent.get(k) is s:
                wire.append((k, None))
                continue
            self._sent[k] = s
            while len(self._sent) > _SCANS:
                self._sent.popitem(last=False)
            wire.append((k, s))
        return wire

    def ready(self, frame: ThermalFrame) -> bool:
        """Whether ``frame``'s result (or its failure) is back: :meth:`take` would not wait."""
        self._receive()
        return id(frame) not in self._flight

    def take(self, frame: ThermalFrame, wait_s: float | None = None) -> PreparedFrame | None:
        """The worker's :class:`PreparedFrame` of ``frame`` (given the frame's temperatures back), waiting
        for it up to ``wait_s`` (default :data:`WAIT_S`, and not at all after a late one until one is back
        in time); None if the frame is not the worker's, the worker failed, or it is late (a machine whose
        other cores are busy: the caller prepares it sooner itself; the late result is dropped)."""
        key = id(frame)
        if key in self._flight:
            # after a late result, no waiting until one is back in time (a busy machine: waiting would
            # only add to the frame's time)
            self._receive(wait_s if wait_s is not None else WAIT_S if self._on_time else 0.0, key)
            self._on_time = key not in self._flight
            self._held.pop(key, None)  # still not back: dropped when it comes
        elif key in self._done:
            self._on_time = True
        got = self._done.pop(key, None)
        if got is None or got[0] is not frame or got[1] is None:
            return None
        return got[1]

    def close(self) -> None:
        """Stop the worker: a started one is asked to end (and killed if it has not within 1 s), one still
        starting is killed."""
        conn, proc, ready = self._conn, self._proc, self._ready
        self._conn, self._proc, self._ready = None, None, False
        self._poller = None
        self._unplace()
        self._flight.clear()
        self._done.clear()
        self._held.clear()
        self._raw_keys.clear()
        if conn is not None:
            if ready:
                with contextlib.suppress(Exception):
                    conn.send(None)
            with contextlib.suppress(Exception):
                conn.close()
        if proc is not None:
            with contextlib.suppress(Exception):
                if ready:
                    proc.join(timeout=1.0)
                if proc.is_alive():
                    proc.kill()
                proc.join(timeout=2.0)
