"""A second process that finds the persons of the next thermal frame while this one fuses, during a bag pass.

The thermal image's persons (:meth:`ThermalPersonDetector.detect
<lasertherm.fusion.ThermalPersonDetector.detect>`, ≈ 30 % of a fused frame with persons) depend on the frame
alone. :func:`lasertherm.fuse` hands each frame to a :class:`FrameWorker` as soon as it is read; the frame
is fused when the scan after it has been read, by then (one frame later) the worker has its persons, and
this process has meanwhile fused the frame before it. The results are the same wherever they are computed
(the same code on the same pixels; tests/api/test_frame_worker.py compares the outputs byte for byte), so
the worker only changes how long a pass takes on a machine with a second core.

The worker never stands in the way: until it has started, while it is still busy with the frame before,
and after anything went wrong with it (it died, a pipe broke, ``detect`` raised) the frames' persons are
found here, as without it; an error of ``detect`` is then raised here, as always. A result not back within
:data:`WAIT_S` of being needed is found here too and dropped when it comes, and after such a late one the
pass does not wait again until a result is back in time (a machine with no idle core: the pass then runs
as fast as without the worker).

It is a *forked* copy of this process (Linux only; elsewhere no worker), started in milliseconds with the
detector as it is, where a fresh interpreter needs ≈ 1 s for its imports (longer than a pass over a 10 s
bag) and would run the caller's main script again (``multiprocessing``'s spawn). The copy runs only
``detect``: numpy, OpenCV (its pthreads pool is fork-safe: the copy runs OpenCV's calls on its one thread)
and our code. The frame's pixels go in and the label and rim grids come back through shared memory; only the
persons' descriptions are pickled (a few kB). A ``mono16`` frame read by ``fuse`` goes in as its raw counts
(:meth:`ThermalFrame.deferred`): the worker decodes it (the same :meth:`ThermalEncoding.decode`, the same
values; ≈ 5 % of this process's share of a pass) and its °C come back with the grids. The copy runs at nice
5 (on a busy machine this process goes first), ignores SIGINT and SIGHUP (Ctrl-C and a closed terminal reach
the whole process group: this process cleans up and stops the worker, :meth:`FrameWorker.close`), dies on
SIGTERM, and ends when this process dies (its pipe closes).
"""

from __future__ import annotations

import contextlib
import mmap
import multiprocessing as mp
import os
import signal
import sys
import warnings
from collections import OrderedDict
from dataclasses import replace
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.thermal_persons import ThermalPersonDetector, ThermalPersons
from lasertherm.sensors import ThermalEncoding, ThermalFrame, set_decoded, undecoded

__all__ = ["MIN_FRAMES", "WAIT_S", "FrameWorker", "can_fork", "usable_cores", "want_worker"]

#: Fewer thermal frames than this: no worker by default (it would save little).
MIN_FRAMES = 100

_SIGNALS = tuple(
    s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s
)
#: The longest :meth:`FrameWorker.take` waits for a frame's persons (a frame was handed over one frame period
#: before it is fused, and ``detect`` takes ≈ 1 ms at 382×288; later means the worker has no core of its own).
WAIT_S = 0.002
_KEEP = 8  # results kept for frames not yet fused (the pairer holds a frame for about one frame period)
_NO_GRID = np.zeros((0, 0), np.int32)


def _nbytes(a: np.ndarray[Any, Any] | None) -> int:
    return 0 if a is None else int(a.size)


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity where the OS tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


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


def _serve(conn: Connection, detector: ThermalPersonDetector, slot: mmap.mmap, out: mmap.mmap) -> None:
    """The worker's loop, in the forked copy: ``(key, shape, encoding)`` in — the frame's °C (float32) in
    ``slot``, or with ``encoding`` ``(scale, offset)`` its raw ``mono16`` counts (uint16), decoded here by
    :meth:`ThermalEncoding.decode` into the first ``4·H·W`` bytes of ``out`` —, ``(key, ThermalPersons |
    None, label shape, rim shape | None)`` out (the persons without their grids, which are in ``out`` after
    the decoded frame's place: labels as int32, then the rim as bytes; None: ``detect`` raised, the caller
    runs it (and decodes) itself and sees the error). Ends on ``None``, or when the other end of the pipe is
    gone."""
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
        while True:
            msg = conn.recv()
            if msg is None:
                return
            key, shape, encoding = msg
            n_px = shape[0] * shape[1]
            try:
                if encoding is None:
                    temps = np.frombuffer(slot, np.float32, count=n_px).reshape(shape)
                else:  # the caller's very decoding, here: the same values
                    counts = np.frombuffer(slot, np.uint16, count=n_px).reshape(shape)
                    temps = ThermalEncoding(*encoding).decode(counts)
                    np.frombuffer(out, np.float32, count=n_px)[:] = temps.ravel()
                found: ThermalPersons | None = detector.detect(temps)
            except Exception:
                found = None
            base = 4 * n_px  # the grids after the decoded frame's place
            if found is None or base + found.label_grid.nbytes + _nbytes(found.rim_grid) > len(out):
                conn.send((key, None, None, None))
                continue
            if found.temperature_c is temps:
                found = replace(found, temperature_c=None)  # the caller has (or takes) the frame
            lab, rim = np.ascontiguousarray(found.label_grid, np.int32), found.rim_grid
            np.frombuffer(out, np.int32, count=lab.size, offset=base)[:] = lab.ravel()
            if rim is not None:
                np.frombuffer(out, np.bool_, count=rim.size, offset=base + lab.nbytes)[:] = rim.ravel()
            conn.send(
                (
                    key,
                    replace(found, label_grid=_NO_GRID, rim_grid=None),
                    lab.shape,
                    None if rim is None else rim.shape,
                )
            )
            del temps, found  # no view of the slot outlives the frame
    except (EOFError, OSError, KeyboardInterrupt):
        return  # the caller is gone or stopped us
    finally:
        with contextlib.suppress(Exception):
            conn.close()


class FrameWorker:
    """``detector.detect`` in a forked second process (module docstring).

    ``submit(frame)`` hands a frame over if the worker is free; ``take(frame)`` returns its
    :class:`ThermalPersons` (waiting if they are being found) or ``None`` (not handed over, or the worker
    failed: detect here). ``close()`` stops the process (also on errors; idempotent). On a platform without
    fork (:func:`can_fork`) it starts nothing and hands nothing over. Frames of another size than
    ``shape`` (H, W) are not handed over.
    """

    def __init__(self, detector: ThermalPersonDetector, shape: tuple[int, int]) -> None:
        self._conn: Connection | None = None
        self._proc: Any = None
        self._ready = False
        self._shape = (int(shape[0]), int(shape[1]))
        self._busy: int | None = None  # key of the frame with the worker
        # results by frame key, with the frame (so that its id is not reused while the key is kept)
        self._done: OrderedDict[int, tuple[ThermalFrame, ThermalPersons | None]] = OrderedDict()
        self._held: dict[int, ThermalFrame] = {}
        self._raw_keys: set[int] = set()  # frames handed over as raw counts (decoded there)
        self._on_time = True  # the last result wanted was back in time
        if not can_fork():
            return
        try:
            n_px = self._shape[0] * self._shape[1]
            self._slot = mmap.mmap(-1, 4 * n_px)  # the frame, shared with the fork
            # the frame decoded there (float32), then its label grid (int32) and rim (bool), at most full size
            self._out = mmap.mmap(-1, 9 * n_px)
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe(duplex=True)
            proc = ctx.Process(
                target=_serve,
                args=(child, detector, self._slot, self._out),
                name="lasertherm-frame-worker",
                daemon=True,
            )
            old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            try:  # a signal now waits for this process's handler; the copy sets its own, then unblocks
                with warnings.catch_warnings():
                    # Python >= 3.12 warns on every fork of a process with threads (OpenCV's pool, a progress
                    # bar's monitor); the copy runs only detect(), which takes none of their locks
                    warnings.filterwarnings("ignore", message=".*fork.*", category=DeprecationWarning)
                    proc.start()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
            child.close()
            self._conn, self._proc = parent, proc
        except (OSError, ValueError, RuntimeError):
            self.close()

    @property
    def alive(self) -> bool:
        """Whether frames can still be handed over (started, or starting, and nothing failed)."""
        return self._conn is not None

    def _fail(self) -> None:
        self._busy = None
        self.close()

    def _receive(self, wait_s: float = 0.0) -> None:
        """Take what the worker sent, waiting up to ``wait_s`` for the frame it has."""
        conn = self._conn
        if conn is None:
            return
        try:
            while conn.poll(wait_s if self._busy is not None else 0.0):
                msg = conn.recv()
                if msg == "ready":
                    self._ready = True
                    continue
                key, found, lab_shape, rim_shape = msg
                frame = self._held.pop(key, None)
                if frame is not None and found is not None:
                    found = self._unpack(key, frame, found, lab_shape, rim_shape)
                self._raw_keys.discard(key)
                if frame is not None:
                    self._done[key] = (frame, found)
                    while len(self._done) > _KEEP:
                        self._done.popitem(last=False)
                if key == self._busy:
                    self._busy = None
        except (EOFError, OSError, ValueError):
            self._fail()

    def _unpack(
        self,
        key: int,
        frame: ThermalFrame,
        found: ThermalPersons,
        lab_shape: tuple[int, ...],
        rim_shape: tuple[int, ...] | None,
    ) -> ThermalPersons:
        """The persons with their grids — and the frame with its °C if it was decoded there — out of the
        shared slot (copies: the slot is the next frame's)."""
        n_px = self._shape[0] * self._shape[1]
        if key in self._raw_keys:
            set_decoded(frame, np.frombuffer(self._out, np.float32, count=n_px).reshape(self._shape).copy())
        base = 4 * n_px
        n_lab = int(np.prod(lab_shape))
        lab = np.frombuffer(self._out, np.int32, count=n_lab, offset=base).reshape(lab_shape).copy()
        rim = None
        if rim_shape is not None:
            n_rim = int(np.prod(rim_shape))
            rim = np.frombuffer(self._out, np.bool_, count=n_rim, offset=base + 4 * n_lab)
            rim = rim.reshape(rim_shape).copy()
        return replace(found, label_grid=lab, rim_grid=rim)

    def submit(self, frame: ThermalFrame) -> bool:
        """Hand ``frame`` over if the worker is free; whether it was. A frame not decoded yet
        (:meth:`ThermalFrame.deferred`) goes as its raw counts and is decoded there (given back by
        :meth:`take`)."""
        self._receive()
        if self._conn is None or not self._ready or self._busy is not None:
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
        try:
            np.frombuffer(self._slot, dtype, count=data.size).reshape(self._shape)[...] = data
            self._conn.send((key, self._shape, encoding))
        except (OSError, ValueError):
            self._fail()
            return False
        self._busy, self._held[key] = key, frame
        if encoding is not None:
            self._raw_keys.add(key)
        return True

    def take(self, frame: ThermalFrame, wait_s: float | None = None) -> ThermalPersons | None:
        """The worker's persons of ``frame`` (given the frame's temperatures back), waiting for them up to
        ``wait_s`` (default :data:`WAIT_S`, and not at all after a late one until one is back in time);
        None if the frame is not the worker's, the worker failed, or it is late (a machine whose other cores
        are busy: the caller finds them sooner itself; the late result is dropped)."""
        key = id(frame)
        if key == self._busy:
            # after a late result, no waiting until one is back in time (a busy machine: waiting would
            # only add to the frame's time)
            self._receive(wait_s if wait_s is not None else WAIT_S if self._on_time else 0.0)
            self._on_time = key != self._busy
            self._held.pop(key, None)  # still not back: dropped when it comes
        elif key in self._done:
            self._on_time = True
        got = self._done.pop(key, None)
        if got is None or got[0] is not frame or got[1] is None:
            return None
        found = got[1]
        if found.temperature_c is None:
            found = replace(found, temperature_c=frame.temperature_c)
        return found

    def close(self) -> None:
        """Stop the worker: a started one is asked to end (and killed if it has not within 1 s), one still
        starting is killed."""
        conn, proc, ready = self._conn, self._proc, self._ready
        self._conn, self._proc, self._ready, self._busy = None, None, False, None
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
