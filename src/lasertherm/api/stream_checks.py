"""What a fusion pass checks of its two streams: header stamps that allow pairing by time, and the first
frame's temperatures (a wrong ``--thermal-encoding``). Used by :mod:`lasertherm.api.fusion_run`."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from lasertherm.errors import InputError, LaserthermWarning

__all__ = ["StampCheck", "warn_implausible_temperatures"]


class StampCheck:
    """Watches the header stamps of both streams; :meth:`check` raises when pairing by stamp failed."""

    def __init__(self) -> None:
        self.frame_first: int | None = None
        self.scan_first: int | None = None
        self.frames_constant = True
        self.scans_constant = True
        self.n_frames = 0
        self.n_scans = 0

    def see_frame(self, stamp_ns: int) -> None:
        self.n_frames += 1
        if self.frame_first is None:
            self.frame_first = stamp_ns
        elif stamp_ns != self.frame_first:
            self.frames_constant = False

    def see_scan(self, stamp_ns: int) -> None:
        self.n_scans += 1
        if self.scan_first is None:
            self.scan_first = stamp_ns
        elif stamp_ns != self.scan_first:
            self.scans_constant = False

    def check(self, frames_fused: int, scan_topic: str, thermal_topic: str, tolerance_ms: float) -> None:
        for topic, n, constant, first in (
            (thermal_topic, self.n_frames, self.frames_constant, self.frame_first),
            (scan_topic, self.n_scans, self.scans_constant, self.scan_first),
        ):
            if n >= 2 and constant:
                raise InputError(
                    f"all {n} header stamps of {topic} are {first} ns, so frames cannot be paired with scans "
                    "by time; record with drivers that stamp their messages"
                )
        if self.n_frames == 0:
            raise InputError(f"no readable thermal frame on {thermal_topic}; check the topic and the bag")
        if frames_fused == 0:
            offset = ""
            if self.frame_first is not None and self.scan_first is not None:
                dt = (self.frame_first - self.scan_first) * 1e-9
                offset = f"; the first frame is stamped {dt:+.3f} s from the first scan (clocks apart?)"
            raise InputError(
                f"none of {self.n_frames} thermal frames could be paired with one of {self.n_scans} scans "
                f"within {tolerance_ms:g} ms{offset}; check the topics, --tolerance-ms or the clocks"
            )


def warn_implausible_temperatures(temperature_c: Any) -> None:
    """Warn when a frame's median lies outside -50..150 °C: most likely a wrong --thermal-encoding
    (e.g. Optris counts decoded as Lepton centikelvin read as -260 °C)."""
    t = np.asarray(temperature_c)[np.isfinite(temperature_c)]
    if t.size and not -50.0 <= float(np.median(t)) <= 150.0:
        warnings.warn(
            f"the first thermal frame reads {float(np.median(t)):.1f} °C (median); "
            "is --thermal-encoding right for this camera?",
            LaserthermWarning,
            stacklevel=3,
        )
