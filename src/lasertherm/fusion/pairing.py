"""Which scan a thermal frame is fused with: the ONE pairing rule of ``lasertherm fuse`` and the ROS 1 node.

The rule (:func:`nearest_scan_index`): a frame is paired with the scan whose header stamp is nearest to the
frame's target time ``t = frame.stamp_ns - frame_delay_ns`` and at most ``tolerance_ns`` away
(``|scan.stamp_ns - t| <= tolerance_ns``); on a tie the earlier scan wins. A frame with no scan that close
is unpaired. ``frame_delay_ns`` (default 0) is the hook for a camera whose frames show the world some time
before their stamp (thermal latency): then ``t`` is the time the frame shows.

:class:`StreamPairer` applies the rule to two live streams (a bag read front to back, or the node's
subscriptions): scans and frames are fed as they come, in any interleaving of the two streams, and the
pairs come out in frame order. A frame is *decided* when a scan later than ``t + tolerance_ns`` has been
seen (no later scan can be nearer when each stream comes in stamp order), or when the caller calls
:meth:`StreamPairer.flush` (end of the bag; in the node, a frame that waited too long). Because the outcome
of a frame depends only on the scans around it and not on when the frame arrived relative to them, the node
fed by ``rosbag play`` pairs exactly as ``fuse`` does on the bag.

Time that goes backwards (``rosbag play -l``, a restarted simulation): a stamp more than ``jump_back_ns``
earlier than the newest one seen on its stream decides the pending frames with what is buffered (as the end
of a stream would), emits a :class:`TimeJump` and starts afresh; the caller resets its tracks there. The two
streams come over separate connections, so the last messages of the old pass on one stream can arrive after
the first of the new pass on the other: the new pass's messages are held back until the other stream has
jumped too (or its new timeline spans ``keep_ns``, or :meth:`StreamPairer.flush`), and the other stream's
late messages still join the old pass. Each jump is reported once and both passes pair alike.

Pure: no IO, no ROS. Items need only an integer ``stamp_ns`` attribute (``lasertherm.sensors`` types).
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, Literal, Protocol, TypeVar

from lasertherm.errors import InputError


class Stamped(Protocol):
    """Anything with a header stamp in integer nanoseconds."""

    @property
    def stamp_ns(self) -> int: ...


S = TypeVar("S", bound=Stamped)
F = TypeVar("F", bound=Stamped)


def nearest_scan_index(
    scan_stamps_ns: Sequence[int], target_ns: int, tolerance_ns: int, *, presorted: bool = False
) -> int | None:
    """Index of the scan a frame is paired with (module docstring), or None.

    Args:
        scan_stamps_ns: the candidate scans' header stamps, ns (any order unless ``presorted``).
        target_ns: the frame's target time, ns (``frame.stamp_ns - frame_delay_ns``).
        tolerance_ns: the largest accepted ``|scan stamp - target_ns|``, ns (>= 0).
        presorted: the stamps are ascending (binary search instead of a scan of all of them).
    Returns:
        the index into ``scan_stamps_ns`` of the nearest stamp within the tolerance (ties: the earlier
        stamp; equal stamps: the first), or None.
    """
    if tolerance_ns < 0:
        raise InputError("pairing tolerance must be >= 0")
    if presorted:
        window = range(
            bisect.bisect_left(scan_stamps_ns, target_ns - tolerance_ns),
            bisect.bisect_right(scan_stamps_ns, target_ns + tolerance_ns),
        )
    else:
        window = range(len(scan_stamps_ns))
    best: int | None = None
    best_key = (tolerance_ns + 1, 0)
    for j in window:
        s = int(scan_stamps_ns[j])
        key = (abs(s - target_ns), s)
        if key < best_key:  # strict: of equal stamps the first wins
            best, best_key = j, key
    return best


def pair_nearest(
    scans: Sequence[S], frames: Sequence[F], tolerance_ns: int, *, frame_delay_ns: int = 0
) -> list[tuple[S, F]]:
    """Pair whole recordings held in memory by :func:`nearest_scan_index`.

    Args:
        scans, frames: stamped items (any order); each frame yields at most one pair, a scan may serve
            several frames.
        tolerance_ns: the largest accepted ``|scan.stamp_ns - (frame.stamp_ns - frame_delay_ns)|``.
        frame_delay_ns: see the module docstring (0: pair by the frames' stamps).
    Returns:
        ``[(scan, frame), ...]`` in the order of ``frames``; frames without a scan within tolerance left out.
    """
    ordered = sorted(scans, key=lambda s: s.stamp_ns)
    stamps = [s.stamp_ns for s in ordered]
    pairs: list[tuple[S, F]] = []
    for f in frames:
        j = nearest_scan_index(stamps, f.stamp_ns - frame_delay_ns, tolerance_ns, presorted=True)
        if j is not None:
            pairs.append((ordered[j], f))
    return pairs


@dataclass(frozen=True)
class Paired(Generic[S, F]):
    """A decided frame: ``scan`` is the scan it is fused with, or None (no scan within tolerance);
    ``context``: the other scans within ``context_ns`` of ``scan`` (in arrival order), the frame's other
    scans for a fusion that gathers their echoes (:class:`StreamPairer` ``context_ns``)."""

    frame: F
    scan: S | None
    context: tuple[S, ...] = ()


@dataclass(frozen=True)
class TimeJump:
    """Time went backwards on ``stream`` from ``from_ns`` to ``to_ns``: the pairer has been cleared; reset
    what depends on time order (person tracks)."""

    stream: Literal["scan", "frame", "clock"]
    from_ns: int
    to_ns: int

    def message(self) -> str:
        """One warning line, in the words of tf2's ``Detected jump back in time``."""
        return (
            f"Detected jump back in time of {(self.from_ns - self.to_ns) * 1e-9:.3f} s on the {self.stream} "
            "stamps; clearing the pairing buffers and person tracks"
        )


Event = Paired[S, F] | TimeJump


class StreamPairer(Generic[S, F]):
    """Streaming form of the pairing rule (module docstring), for bags too large to hold and live topics.

    Feed with :meth:`add_scan` / :meth:`add_frame`; each returns the events it decided, in order: a
    :class:`Paired` per decided frame (in frame order) and a :class:`TimeJump` where time went back.
    :meth:`flush` decides every pending frame with the scans buffered (end of the streams).

    Args:
        tolerance_ns: the largest accepted stamp difference, ns (>= 0).
        keep_ns: scans older than the newest scan by more than this are dropped (bounded memory), once no
            frame can need them any more (the frames seen so far are past them) or more than ``max_scans``
            are kept; default ``max(2 * tolerance_ns, 1 s)``. So a thermal stream that lags the scans (a
            burst of ``rosbag play -r 20``) still finds its scans.
        frame_delay_ns: the frames show the world ``frame_delay_ns`` before their stamp (default 0).
        jump_back_ns: a stamp earlier than its stream's newest by more than this is a jump back in time;
            default ``max(tolerance_ns, 1 ms)``.
        max_pending: frames waiting for a later scan; beyond this the oldest is decided at once (a dead scan
            topic must not grow memory).
        context_ns: each pair also carries the other scans within this of its scan (:attr:`Paired.context`);
            a frame is then decided once a scan later than ``t + tolerance_ns + context_ns`` was seen, so
            the context is complete whatever the arrival order (default 0: no context, no wait).
        max_context: at most this many context scans, the nearest in stamp (ties: the earlier arrival),
            kept in arrival order; bounds a frame's cost when stamps pile up (a driver that stamps every
            scan alike, a scanner far above 100 Hz). 16 covers ±50 ms of a 150 Hz scanner.
    """

    def __init__(
        self,
        tolerance_ns: int,
        *,
        keep_ns: int | None = None,
        frame_delay_ns: int = 0,
        jump_back_ns: int | None = None,
        max_pending: int = 1000,
        context_ns: int = 0,
        max_scans: int = 2000,
        max_context: int = 16,
    ) -> None:
        if tolerance_ns < 0:
            raise InputError("pairing tolerance must be >= 0")
        self.tolerance_ns = int(tolerance_ns)
        self.keep_ns = int(keep_ns if keep_ns is not None else max(2 * self.tolerance_ns, 1_000_000_000))
        self.frame_delay_ns = int(frame_delay_ns)
        jump = jump_back_ns if jump_back_ns is not None else max(self.tolerance_ns, 1_000_000)
        self.jump_back_ns = int(jump)
        self.max_pending = max(int(max_pending), 1)
        if context_ns < 0:
            raise InputError("pairing context must be >= 0")
        self.context_ns = int(context_ns)
        self.max_scans = max(int(max_scans), 1)
        self.max_context = max(int(max_context), 0)
        self._scans: deque[S] = deque()
        self._pending: deque[F] = deque()
        self._newest_scan: int | None = None
        self._newest_frame: int | None = None
        self.time_jumps = 0
        # a jump seen on one stream only (stream, from_ns, to_ns), and that stream's new-pass items held back
        self._half: tuple[Literal["scan", "frame"], int, int] | None = None
        self._next: list[tuple[Literal["scan", "frame"], S | F]] = []

    # ---- state ----------------------------------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Frames waiting for a later scan (with those of a new pass held back after a jump)."""
        return len(self._pending) + sum(kind == "frame" for kind, _ in self._next)

    @property
    def newest_ns(self) -> int | None:
        """The newest stamp seen on either stream since the last reset (None: nothing yet)."""
        seen = [t for t in (self._newest_scan, self._newest_frame) if t is not None]
        return max(seen) if seen else None

    def reset(self) -> None:
        """Forget every buffered scan and pending frame (no events)."""
        self._scans.clear()
        self._pending.clear()
        self._newest_scan = self._newest_frame = None
        self._half, self._next = None, []

    # ---- feeding --------------------------------------------------------------------------------------
    def add_scan(self, scan: S) -> list[Event[S, F]]:
        """Buffer a scan; returns the frames it decides (and a :class:`TimeJump` if time went back)."""
        t = int(scan.stamp_ns)
        events: list[Event[S, F]] = []
        jumped = self._newest_scan is not None and t < self._newest_scan - self.jump_back_ns
        held = self._hold("scan", scan, jumped)
        if held is not None:
            return held
        self._scans.append(scan)
        if self._newest_scan is None or t > self._newest_scan:
            self._newest_scan = t
        self._prune()
        events += self._decide(final=False)
        return events

    def add_frame(self, frame: F) -> list[Event[S, F]]:
        """Queue a frame; returns the frames decided now (this one if a later scan is already buffered)."""
        t = int(frame.stamp_ns)
        events: list[Event[S, F]] = []
        jumped = self._newest_frame is not None and t < self._newest_frame - self.jump_back_ns
        held = self._hold("frame", frame, jumped)
        if held is not None:
            return held
        if self._newest_frame is None or t > self._newest_frame:
            self._newest_frame = t
        self._pending.append(frame)
        events += self._decide(final=False)
        while len(self._pending) > self.max_pending:
            events.append(self._pair(self._pending.popleft()))
        return events

    def flush(self, older_than_ns: int | None = None) -> list[Event[S, F]]:
        """Decide pending frames with the scans buffered: all of them, or those whose stamp is below
        ``older_than_ns``. Returns their :class:`Paired` events in frame order."""
        if self._half is not None:  # the end: the other stream's late messages will not come now
            return self._complete() + self.flush(older_than_ns)
        out: list[Event[S, F]] = []
        while self._pending and (older_than_ns is None or self._pending[0].stamp_ns < older_than_ns):
            out.append(self._pair(self._pending.popleft()))
        return out

    def clock_jumped(self, from_ns: int, to_ns: int) -> list[Event[S, F]]:
        """The clock (``/clock`` with ``use_sim_time``) went back: if the buffers hold stamps of the old
        timeline (newer than ``to_ns + keep_ns``), decide the pending frames, clear, and emit a
        :class:`TimeJump`; else (already cleared by the stamps) nothing."""
        if self._half is not None:  # the stamps jumped already: finish that jump (reported once)
            return self._complete()
        newest = self.newest_ns
        if newest is None or newest <= to_ns + self.keep_ns:
            return []
        return self._jump("clock", from_ns, to_ns)

    # ---- internals ------------------------------------------------------------------------------------
    def _hold(self, stream: Literal["scan", "frame"], item: S | F, jumped: bool) -> list[Event[S, F]] | None:
        """Time going back on ``stream`` (``jumped``): hold this pass's items until the other stream jumps
        too (module docstring). Returns the events when ``item`` was dealt with here, None to go on."""
        if self._half is None:
            if not jumped:
                return None
            other_newest = self._newest_frame if stream == "scan" else self._newest_scan
            newest = self._newest_scan if stream == "scan" else self._newest_frame
            assert newest is not None
            if other_newest is None:  # nothing of the other stream to wait for
                return self._jump(stream, newest, int(item.stamp_ns)) + self._feed(stream, item)
            self._half, self._next = (stream, newest, int(item.stamp_ns)), [(stream, item)]
            return []
        first = self._half[0]
        if stream == first:
            self._next.append((stream, item))
            span = int(item.stamp_ns) - self._half[2]
            return self._complete() if span > self.keep_ns else []  # the other stream stays silent
        return (self._complete() + self._feed(stream, item)) if jumped else None

    def _feed(self, stream: Literal["scan", "frame"], item: S | F) -> list[Event[S, F]]:
        return self.add_scan(item) if stream == "scan" else self.add_frame(item)  # type: ignore[arg-type]

    def _complete(self) -> list[Event[S, F]]:
        """Both streams are in the new pass: decide the old one's frames, report the jump, replay."""
        assert self._half is not None
        stream, from_ns, to_ns = self._half
        held = self._next
        events = self._jump(stream, from_ns, to_ns)
        for kind, item in held:
            events += self._feed(kind, item)
        return events

    def _jump(self, stream: Literal["scan", "frame", "clock"], from_ns: int, to_ns: int) -> list[Event[S, F]]:
        self._half = None
        events: list[Event[S, F]] = list(self.flush())
        self.reset()
        self.time_jumps += 1
        events.append(TimeJump(stream, from_ns, to_ns))
        return events

    def _prune(self) -> None:
        """Drop scans older than ``keep_ns`` before the newest that no frame to come can need (each frame
        needs the scans from ``target - tolerance - context`` on; frames come in order)."""
        if self._newest_scan is None:
            return
        need_from: int | None = None
        if self._newest_frame is not None:
            heads = [self._newest_frame] + ([self._pending[0].stamp_ns] if self._pending else [])
            need_from = min(heads) - self.frame_delay_ns - self.tolerance_ns - self.context_ns
        while self._scans and self._newest_scan - self._scans[0].stamp_ns > self.keep_ns:
            if (
                need_from is not None
                and self._scans[0].stamp_ns >= need_from
                and len(self._scans) <= self.max_scans
            ):
                break  # a frame that lags the scans may still need it
            if need_from is None and len(self._scans) <= self.max_scans:
                break  # no frame yet: keep (up to max_scans) for the first frames
            self._scans.popleft()

    def _decide(self, final: bool) -> list[Event[S, F]]:
        out: list[Event[S, F]] = []
        while self._pending:
            target = self._pending[0].stamp_ns - self.frame_delay_ns
            wait_to = target + self.tolerance_ns + self.context_ns
            if not final and (self._newest_scan is None or self._newest_scan <= wait_to):
                break
            out.append(self._pair(self._pending.popleft()))
        return out

    def _pair(self, frame: F) -> Paired[S, F]:
        stamps = [s.stamp_ns for s in self._scans]
        j = nearest_scan_index(stamps, frame.stamp_ns - self.frame_delay_ns, self.tolerance_ns)
        if j is None:
            return Paired(frame, None)
        chosen = self._scans[j]
        context: tuple[S, ...] = ()
        if self.context_ns > 0:
            c = chosen.stamp_ns
            near = [
                (abs(sc.stamp_ns - c), k)
                for k, sc in enumerate(self._scans)
                if k != j and abs(sc.stamp_ns - c) <= self.context_ns
            ]
            if len(near) > self.max_context:
                near = sorted(near)[: self.max_context]
            context = tuple(self._scans[k] for k in sorted(k for _, k in near))
        return Paired(frame, chosen, context)
