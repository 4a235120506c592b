"""Fuse a late thermal frame with the scan turned to the frame's moment of exposure.

A frame stamped ``s`` with the camera's delay ``τ`` (``thermal_latency_s``) was exposed at ``t = s - τ``.
The pairing rule (``lasertherm.fusion.pairing`` where present: the scan nearest to ``t`` within the
tolerance) picks the scan; a turning rig has turned by up to ``ω · 10 ms`` between that scan and ``t``
(0.6° at 63 °/s and 50 Hz: a person's edge moves by 3 px), and each beam of a sweeping scanner has its own
time. :class:`ExposureAligner` therefore turns the picked scan to ``t``
(:func:`lasertherm.fusion.motion.scan_at`) with the yaw rate measured between it and its neighbour scan on
the side of ``t`` (scan-to-scan ICP, :func:`lasertherm.fusion.motion.match_scans`), or with a yaw track
given from odometry or an IMU.

Feed every scan with :meth:`ExposureAligner.add_scan` (it keeps the last ``keep`` scans for the neighbour
look-up), then call :meth:`ExposureAligner.at_exposure` for each paired frame. :class:`ExposurePairer`
does both around the one pairing rule (:class:`lasertherm.fusion.pairing.StreamPairer` with the frame
delay); :func:`make_pairer` is what ``fuse`` and the ROS 1 node construct. Pure: no IO, no ROS.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from itertools import pairwise
from typing import Any

import numpy as np

from lasertherm.errors import InputError
from lasertherm.fusion.motion import YawTrack, match_scans, scan_at, sweep_mid_ns
from lasertherm.fusion.pairing import Event, Paired, StreamPairer, TimeJump
from lasertherm.sensors import LaserScan, ThermalFrame


def exposure_ns(frame_stamp_ns: int, thermal_latency_s: float) -> int:
    """The moment a frame stamped ``frame_stamp_ns`` was exposed: ``stamp - thermal_latency_s``, ns."""
    return int(frame_stamp_ns) - round(float(thermal_latency_s) * 1e9)


class ExposureAligner:
    """Turns paired scans to the exposure instant of their frame (module docstring).

    Args:
        thermal_latency_s: the camera's delay, seconds (positive: stamps late).
        track: the rig's yaw from elsewhere (odometry, IMU); default: measured between neighbour scans.
        keep: scans kept for the neighbour look-up.
    """

    def __init__(self, thermal_latency_s: float, track: YawTrack | None = None, keep: int = 16) -> None:
        if not abs(float(thermal_latency_s)) < 1.0:
            raise InputError(f"thermal latency {thermal_latency_s} s is not below 1 s in magnitude")
        self.thermal_latency_s = float(thermal_latency_s)
        self.track = track
        self._scans: deque[LaserScan] = deque(maxlen=max(int(keep), 2))
        self._rates: dict[tuple[int, int], float] = {}
        self._last_rate = 0.0
        self.match_failures = 0

    def add_scan(self, scan: LaserScan) -> None:
        if self._scans and scan.stamp_ns <= self._scans[-1].stamp_ns:
            if scan.stamp_ns < self._scans[-1].stamp_ns:  # time went back (a replayed bag): start afresh
                self.reset()
            else:
                return
        self._scans.append(scan)

    def reset(self) -> None:
        self._scans.clear()
        self._rates.clear()

    def exposure_ns(self, frame_stamp_ns: int) -> int:
        return exposure_ns(frame_stamp_ns, self.thermal_latency_s)

    def _rate(self, a: LaserScan, b: LaserScan) -> float:
        """Yaw rate (rad/s) between two scans by ICP (cached by their stamps)."""
        key = (a.stamp_ns, b.stamp_ns)
        if key not in self._rates:
            dt = (sweep_mid_ns(b) - sweep_mid_ns(a)) * 1e-9
            m = match_scans(a, b, self._last_rate * dt)
            if m.ok and dt > 0:
                self._last_rate = m.yaw_rad / dt
            else:
                self.match_failures += 1
            self._rates[key] = self._last_rate
            while len(self._rates) > 64:
                self._rates.pop(next(iter(self._rates)))
        return self._rates[key]

    def local_track(self, scan: LaserScan, t_ns: int) -> YawTrack:
        """A yaw track around ``scan`` and ``t_ns``: the given one, or two samples from ``scan`` and its
        neighbour on the side of ``t_ns`` (the other side if that one is not buffered yet)."""
        if self.track is not None:
            return self.track
        scans = list(self._scans)
        k = next((i for i, s in enumerate(scans) if s.stamp_ns == scan.stamp_ns), None)
        if k is None:
            scans.append(scan)
            scans.sort(key=lambda s: s.stamp_ns)
            k = next(i for i, s in enumerate(scans) if s is scan)
        later = t_ns >= sweep_mid_ns(scan)
        order = (k + 1, k - 1) if later else (k - 1, k + 1)
        j = next((i for i in order if 0 <= i < len(scans)), None)
        t0 = sweep_mid_ns(scan)
        if j is None:
            return YawTrack.from_samples([t0, t0 + 1], [0.0, self._last_rate * 1e-9])
        a, b = (scans[k], scans[j]) if j > k else (scans[j], scans[k])
        w = self._rate(a, b)
        return YawTrack.from_samples([t0, t0 + 1_000_000_000], [0.0, w])

    def at_exposure(self, scan: LaserScan, frame_stamp_ns: int) -> LaserScan:
        """``scan`` turned to the exposure instant of the frame stamped ``frame_stamp_ns``, stamped with
        that instant."""
        t = self.exposure_ns(frame_stamp_ns)
        return scan_at(scan, self.local_track(scan, t), t)


class _AroundPairer:
    """The :class:`StreamPairer` interface around ``self.pairer``, each call's events passed through
    :meth:`_events` (the subclass's step on the decided pairs)."""

    pairer: StreamPairer[LaserScan, ThermalFrame]

    def _events(self, events: list[Event[LaserScan, ThermalFrame]]) -> list[Event[LaserScan, ThermalFrame]]:
        return events

    @property
    def pending(self) -> int:
        return self.pairer.pending

    @property
    def time_jumps(self) -> int:
        return self.pairer.time_jumps

    def add_frame(self, frame: ThermalFrame) -> list[Event[LaserScan, ThermalFrame]]:
        return self._events(self.pairer.add_frame(frame))

    def flush(self, older_than_ns: int | None = None) -> list[Event[LaserScan, ThermalFrame]]:
        return self._events(self.pairer.flush(older_than_ns))

    def clock_jumped(self, from_ns: int, to_ns: int) -> list[Event[LaserScan, ThermalFrame]]:
        return self._events(self.pairer.clock_jumped(from_ns, to_ns))


class ExposurePairer(_AroundPairer):
    """The pairing rule of :mod:`lasertherm.fusion.pairing` for a late camera, with the scans turned.

    A :class:`lasertherm.fusion.pairing.StreamPairer` with ``frame_delay_ns = τ`` (each frame paired with
    the scan nearest to its exposure instant, within the tolerance) whose pairs come out with the scan
    turned to the exposure instant by an :class:`ExposureAligner`. Same interface as the
    :class:`StreamPairer` (``add_scan``, ``add_frame``, ``flush``, ``clock_jumped``, ``pending``, ``reset``),
    so ``fuse`` and the ROS 1 node use it alike (:func:`make_pairer`).

    Because the scan is turned, the tolerance is widened to ``0.55`` of the scan period (measured from the
    stamps) when that is more than ``tolerance_ns``: with a 10–25 Hz scanner the scan nearest to an exposure
    is up to 50 ms away, and only the persons' own motion in that time is left uncorrected (1.2 m/s · 25 ms
    = 3 cm). The rule (nearest scan, ties to the earlier one) is the one of :mod:`lasertherm.fusion.pairing`.
    """

    def __init__(
        self,
        tolerance_ns: int,
        thermal_latency_s: float,
        *,
        track: YawTrack | None = None,
        **pairer_kw: Any,
    ) -> None:
        self.aligner = ExposureAligner(thermal_latency_s, track)
        self.tolerance_ns = int(tolerance_ns)
        # the inner rule looks up to 60 ms away; _turn keeps the pairs within the (widened) tolerance
        self.pairer: StreamPairer[LaserScan, ThermalFrame] = StreamPairer(
            max(self.tolerance_ns, 60_000_000), frame_delay_ns=round(thermal_latency_s * 1e9), **pairer_kw
        )

    def effective_tolerance_ns(self) -> int:
        """``max(tolerance, 0.55 · median scan period)`` over the buffered scans (at most 60 ms)."""
        stamps = [s.stamp_ns for s in self.aligner._scans]
        if len(stamps) < 3:
            return self.tolerance_ns
        period = float(np.median(np.diff(stamps)))
        return int(min(max(self.tolerance_ns, 0.55 * period), 60_000_000))

    def _events(self, events: list[Event[LaserScan, ThermalFrame]]) -> list[Event[LaserScan, ThermalFrame]]:
        out: list[Event[LaserScan, ThermalFrame]] = []
        for ev in events:
            if isinstance(ev, TimeJump):
                self.aligner.reset()
                out.append(ev)
            elif ev.scan is None:
                out.append(ev)
            elif (
                abs(ev.scan.stamp_ns - self.aligner.exposure_ns(ev.frame.stamp_ns))
                > self.effective_tolerance_ns()
            ):
                out.append(Paired(ev.frame, None))
            else:
                out.append(Paired(ev.frame, self.aligner.at_exposure(ev.scan, ev.frame.stamp_ns), ev.context))
        return out

    def add_scan(self, scan: LaserScan) -> list[Event[LaserScan, ThermalFrame]]:
        self.aligner.add_scan(scan)
        return self._events(self.pairer.add_scan(scan))

    def reset(self) -> None:
        self.pairer.reset()
        self.aligner.reset()


#: The widest pairing of a slow scanner, ns (0.55 of a 9 Hz scanner's period).
MAX_WIDENED_NS = 60_000_000


def widened_tolerance_ns(tolerance_ns: int, scan_stamps_ns: Sequence[int]) -> int:
    """``max(tolerance, 0.55 · median scan period)``, at most :data:`MAX_WIDENED_NS` (or the tolerance if
    larger), from the stamps of the last scans (at least 3; fewer: ``tolerance_ns``): a frame's nearest scan
    is at most half a period away, so with a scanner slower than ``1 / (2 · tolerance)`` every frame finds
    one."""
    if len(scan_stamps_ns) < 3:
        return int(tolerance_ns)
    # np.median(np.diff(stamps)) in plain Python (called per scan; numpy's argument handling was ≈ 50 µs of
    # it): the middle difference, or the two middle ones' mean, as np.median gives it in float64
    st = [int(s) for s in scan_stamps_ns]
    d = sorted(b - a for a, b in pairwise(st))
    h = len(d) // 2
    period = float(d[h]) if len(d) % 2 else (float(d[h - 1]) + float(d[h])) / 2
    return int(min(max(float(tolerance_ns), 0.55 * period), max(float(tolerance_ns), MAX_WIDENED_NS)))


class NearestScanPairer(_AroundPairer):
    """The pairing rule for any scanner: :class:`lasertherm.fusion.pairing.StreamPairer` (the scan nearest
    the frame's stamp, ties to the earlier one) whose tolerance grows with a slow scanner's period.

    A scanner of ``1 / (2 · tolerance)`` or faster (≥ 34 Hz at 15 ms) pairs exactly as the plain rule. A
    slower scanner's nearest scan can be half its period away (a 25 Hz one 20 ms, a 10 Hz one 50 ms; with
    the plain rule a 10 Hz scanner 16–50 ms out of phase with the camera pairs no frame at all): the
    tolerance is :func:`widened_tolerance_ns` of the last scans' stamps. The scan is used as it is — what
    that leaves is the rig's turn and the persons' own motion over that time (1.2 m/s · 50 ms = 6 cm). The
    scan is deliberately not turned to the frame by scan-to-scan ICP here: in smoke the smoke's echoes make
    ICP report turns of a still rig (measured: 266 of 400 such pairs of a still 1° 10 Hz scanner turned,
    right ranges 83.5 → 64.5 % in light smoke). A turning rig passes its delay (``--thermal-latency 0``:
    :class:`ExposurePairer`) or a yaw track. ``widen=False``: the plain rule alone.

    Same interface as the :class:`StreamPairer` (``add_scan``, ``add_frame``, ``flush``, ``clock_jumped``,
    ``pending``, ``reset``, ``time_jumps``), as :class:`ExposurePairer`; :attr:`widened_pairs` counts the
    pairs further apart than ``tolerance_ns``.
    """

    def __init__(self, tolerance_ns: int, *, widen: bool = True, **pairer_kw: Any) -> None:
        self.tolerance_ns = int(tolerance_ns)
        self.widen = bool(widen)
        self.pairer: StreamPairer[LaserScan, ThermalFrame] = StreamPairer(self.tolerance_ns, **pairer_kw)
        self._stamps: deque[int] = deque(maxlen=9)
        #: pairs further apart than the tolerance (fused with the scan nearest the frame)
        self.widened_pairs = 0

    def _events(self, events: list[Event[LaserScan, ThermalFrame]]) -> list[Event[LaserScan, ThermalFrame]]:
        for ev in events:
            if isinstance(ev, TimeJump):
                self._stamps.clear()
                self.pairer.tolerance_ns = self.tolerance_ns
            elif ev.scan is not None and abs(ev.scan.stamp_ns - ev.frame.stamp_ns) > self.tolerance_ns:
                self.widened_pairs += 1
        return events

    def add_scan(self, scan: LaserScan) -> list[Event[LaserScan, ThermalFrame]]:
        if self.widen:
            if self._stamps and scan.stamp_ns <= self._stamps[-1]:
                self._stamps.clear()  # time went back (or a repeated stamp): measure the period afresh
            self._stamps.append(int(scan.stamp_ns))
            self.pairer.tolerance_ns = widened_tolerance_ns(self.tolerance_ns, self._stamps)
        return self._events(self.pairer.add_scan(scan))

    def reset(self) -> None:
        self.pairer.reset()
        self._stamps.clear()
        self.pairer.tolerance_ns = self.tolerance_ns


def make_pairer(
    tolerance_ns: int, thermal_latency_s: float | None = None, *, widen: bool = True, **pairer_kw: Any
) -> NearestScanPairer | ExposurePairer:
    """The pairer of ``fuse`` and the ROS 1 node: a :class:`NearestScanPairer` when no latency is given
    (``None``; ``widen``: its tolerance grows with a slow scanner's period), else an
    :class:`ExposurePairer` (also for 0: a sweeping scan is then still turned to the frame's stamp beam by
    beam)."""
    if thermal_latency_s is None:
        return NearestScanPairer(tolerance_ns, widen=widen, **pairer_kw)
    return ExposurePairer(tolerance_ns, thermal_latency_s, **pairer_kw)
