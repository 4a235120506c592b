"""Sensor data types: laser scans, thermal frames, intensity images; thermal decoding.

Frozen dataclasses that validate on construction (docs/conventions.md: REP-103 / REP-117 scans, integer-ns
stamps, temperatures in °C as float32). They hold plain numpy arrays and know nothing about ROS or files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import EncodingError, InputError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class LaserScan:
    """One 2D laser scan (``sensor_msgs/LaserScan`` without ROS).

    Attributes:
        stamp_ns: header stamp, integer nanoseconds.
        angle_min: angle of beam 0, radians, counter-clockwise from +x of the laser frame.
        angle_increment: radians between beams (may be negative).
        ranges: (N,) metres, float64; REP-117: NaN invalid, +Inf no return, -Inf too close.
        intensities: (N,) or (0,) unitless.
        range_min, range_max: metres; a finite range is valid only within [range_min, range_max): a range at
            ``range_max`` is how many drivers and simulators write *no return* (REP-117's +Inf).
        frame_id: the laser frame's name.
        time_increment: seconds between the measurements of consecutive beams (ROS ``time_increment``;
            0 = an instantaneous scan). Beam ``i`` was measured at ``stamp + i * time_increment``: the header
            stamp is the first beam's time (ROS convention).
        scan_time: seconds between scans (ROS ``scan_time``; 0 = unknown).
    """

    stamp_ns: int
    angle_min: float
    angle_increment: float
    ranges: FloatArray
    intensities: FloatArray = field(default_factory=lambda: np.zeros(0))
    range_min: float = 0.0
    range_max: float = float("inf")
    frame_id: str = "laser"
    time_increment: float = 0.0
    scan_time: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.stamp_ns, bool) or not isinstance(self.stamp_ns, int | np.integer):
            raise InputError(f"scan stamp must be integer nanoseconds, got {type(self.stamp_ns).__name__}")
        ranges = np.asarray(self.ranges, dtype=np.float64).ravel().copy()
        inten = np.asarray(self.intensities, dtype=np.float64).ravel().copy()
        if ranges.size == 0:
            raise InputError("scan has no beams")
        if inten.size not in (0, ranges.size):
            raise InputError(f"scan has {ranges.size} ranges but {inten.size} intensities")
        for name in ("angle_min", "angle_increment", "range_min", "time_increment", "scan_time"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"scan {name} must be finite")
        if self.angle_increment == 0.0:
            raise InputError("scan angle_increment must not be zero")
        if abs(self.angle_increment) * ranges.size > 2 * np.pi * (1 + 1e-6) + abs(self.angle_increment):
            raise InputError(
                f"scan of {ranges.size} beams at {self.angle_increment} rad covers more than 360 degrees"
            )
        if not (self.range_min >= 0 and self.range_max > self.range_min) or np.isnan(self.range_max):
            raise InputError(f"scan range limits invalid: [{self.range_min}, {self.range_max}]")
        ranges.setflags(write=False)
        inten.setflags(write=False)
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))
        object.__setattr__(self, "angle_min", float(self.angle_min))
        object.__setattr__(self, "angle_increment", float(self.angle_increment))
        object.__setattr__(self, "range_min", float(self.range_min))
        object.__setattr__(self, "range_max", float(self.range_max))
        object.__setattr__(self, "time_increment", float(self.time_increment))
        object.__setattr__(self, "scan_time", float(self.scan_time))
        object.__setattr__(self, "ranges", ranges)
        object.__setattr__(self, "intensities", inten)

    @property
    def n_beams(self) -> int:
        return int(self.ranges.size)

    @property
    def angles(self) -> FloatArray:
        """(N,) beam angles ``angle_min + i * angle_increment``, radians."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.size, dtype=np.float64)

    @cached_property
    def valid(self) -> BoolArray:
        """(N,) REP-117 validity: finite and within ``[range_min, range_max)`` (``range_max`` itself: no
        return, as many drivers write it; computed once; read-only, like :attr:`ranges`)."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            ok = np.asarray(np.isfinite(r) & (r >= self.range_min) & (r < self.range_max), dtype=np.bool_)
        ok.setflags(write=False)
        return ok

    def points(self) -> FloatArray:
        """(N, 3) ``p_laser = r (cos a, sin a, 0)``; NaN rows where the beam is invalid."""
        a = self.angles
        r = np.where(self.valid, self.ranges, np.nan)
        return np.stack([r * np.cos(a), r * np.sin(a), r * 0.0], axis=1)

    @property
    def stamp_s(self) -> float:
        return self.stamp_ns * 1e-9

    def beam_times_s(self) -> FloatArray:
        """(N,) seconds of each beam's measurement after the header stamp: ``i * time_increment``."""
        return self.time_increment * np.arange(self.ranges.size, dtype=np.float64)


@dataclass(frozen=True)
class ThermalFrame:
    """A radiometric thermal image.

    Attributes:
        stamp_ns: header stamp, integer nanoseconds.
        temperature_c: (H, W) float32, degrees Celsius; NaN marks invalid pixels.
        frame_id: the camera frame's name.
    """

    stamp_ns: int
    temperature_c: npt.NDArray[np.float32]
    frame_id: str = "thermal_optical_frame"

    def __post_init__(self) -> None:
        t = np.asarray(self.temperature_c, dtype=np.float32)
        if t.ndim != 2 or t.shape[0] < 1 or t.shape[1] < 1:
            raise InputError(f"thermal frame must be a 2-D image, got shape {t.shape}")
        t = t.copy()
        t.setflags(write=False)
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))
        object.__setattr__(self, "temperature_c", t)

    @classmethod
    def adopt(
        cls, stamp_ns: int, temperature_c: npt.NDArray[np.float32], frame_id: str = "thermal_optical_frame"
    ) -> ThermalFrame:
        """A frame that takes ``temperature_c`` over without copying it: for an array the caller made for
        the frame and gives up (a bag reader's freshly decoded pixels; the copy of a 382×288 frame was ≈ 1 %
        of a ``fuse`` pass). It is made read-only. Anything but a C-contiguous (H, W) float32 array that owns
        its memory is copied as by the constructor."""
        t = temperature_c
        if not (
            isinstance(t, np.ndarray)
            and t.dtype == np.float32
            and t.ndim == 2
            and t.shape[0] >= 1
            and t.shape[1] >= 1
            and t.flags.c_contiguous
            and t.flags.owndata
        ):
            return cls(stamp_ns, temperature_c, frame_id)
        t.setflags(write=False)
        frame = object.__new__(cls)
        object.__setattr__(frame, "stamp_ns", int(stamp_ns))
        object.__setattr__(frame, "temperature_c", t)
        object.__setattr__(frame, "frame_id", frame_id)
        return frame

    @classmethod
    def deferred(
        cls,
        stamp_ns: int,
        raw: npt.NDArray[np.uint16],
        encoding: ThermalEncoding,
        frame_id: str = "thermal_optical_frame",
    ) -> ThermalFrame:
        """A frame of raw ``mono16`` counts (H, W) whose °C (``encoding.decode(raw)``) are computed when
        ``temperature_c`` is first read — or handed in by whoever decoded the same counts with the same
        encoding elsewhere (:func:`set_decoded`: the frame worker of a ``fuse`` pass, which decodes the frame
        in its own process while this one fuses the frame before). Reads as any frame."""
        r = np.asarray(raw)
        if r.ndim != 2 or r.shape[0] < 1 or r.shape[1] < 1 or r.dtype != np.uint16:
            raise InputError(f"deferred thermal frame must be a 2-D uint16 image, got {r.dtype} {r.shape}")
        frame = object.__new__(_DeferredThermalFrame)
        object.__setattr__(frame, "stamp_ns", int(stamp_ns))
        object.__setattr__(frame, "frame_id", frame_id)
        object.__setattr__(frame, "_raw", (r, encoding))
        return frame

    @property
    def width(self) -> int:
        return int(self.temperature_c.shape[1])

    @property
    def height(self) -> int:
        return int(self.temperature_c.shape[0])


class _DeferredThermalFrame(ThermalFrame):
    """A :class:`ThermalFrame` made by :meth:`ThermalFrame.deferred`: ``temperature_c`` is missing from the
    instance until first read (``__getattr__`` is asked only then) or set by :func:`set_decoded`."""

    def __getattr__(self, name: str) -> Any:
        if name != "temperature_c" or "_raw" not in self.__dict__:
            raise AttributeError(name)
        raw, encoding = self.__dict__["_raw"]
        t = encoding.decode(raw)
        t.setflags(write=False)
        object.__setattr__(self, "temperature_c", t)
        del self.__dict__["_raw"]
        return t


def undecoded(frame: ThermalFrame) -> tuple[npt.NDArray[np.uint16], ThermalEncoding] | None:
    """The raw counts and encoding of a :meth:`ThermalFrame.deferred` frame not decoded yet, else None."""
    got = frame.__dict__.get("_raw") if isinstance(frame, _DeferredThermalFrame) else None
    return None if got is None else (got[0], got[1])


def set_decoded(frame: ThermalFrame, temperature_c: npt.NDArray[np.float32]) -> None:
    """Give a :meth:`ThermalFrame.deferred` frame its °C, decoded elsewhere from its very counts with its
    encoding (a C-contiguous float32 (H, W) array the frame takes over; made read-only). A frame decoded
    already keeps its own (the same values)."""
    if undecoded(frame) is None:
        return
    raw, _enc = frame.__dict__["_raw"]
    t = temperature_c
    if t.dtype != np.float32 or t.shape != raw.shape or not t.flags.c_contiguous:
        raise ValueError(f"decoded temperatures {t.dtype} {t.shape} do not fit the frame's {raw.shape}")
    t.setflags(write=False)
    object.__setattr__(frame, "temperature_c", t)
    del frame.__dict__["_raw"]


@dataclass(frozen=True)
class Image:
    """An intensity image (NoIR camera, chessboard photos). ``pixels``: (H, W) or (H, W, 3), uint8/uint16."""

    stamp_ns: int
    pixels: npt.NDArray[np.generic]
    encoding: str = "mono8"
    frame_id: str = "camera"

    def __post_init__(self) -> None:
        px = np.asarray(self.pixels)
        if px.ndim not in (2, 3) or px.shape[0] < 1 or px.shape[1] < 1:
            raise InputError(f"image must be (H, W) or (H, W, C), got shape {px.shape}")
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    def gray(self) -> npt.NDArray[np.generic]:
        """Single-channel view (BGR/RGB averaged with OpenCV's weights)."""
        px = np.asarray(self.pixels)
        if px.ndim == 2:
            return px
        import cv2

        code = cv2.COLOR_RGB2GRAY if self.encoding.startswith("rgb") else cv2.COLOR_BGR2GRAY
        return np.asarray(cv2.cvtColor(px, code))


# ---- thermal decoding ------------------------------------------------------------------------------

THERMAL_PRESETS: dict[str, tuple[float, float]] = {
    "optris": (0.1, -100.0),
    "lepton-centikelvin": (0.01, -273.15),
}


@dataclass(frozen=True)
class ThermalEncoding:
    """Linear map from raw 16-bit counts to °C: ``°C = raw * scale + offset``.

    The default is the Optris PI convention ``°C = raw / 10 - 100``.
    """

    scale: float = 0.1
    offset: float = -100.0

    @classmethod
    def parse(cls, spec: str) -> ThermalEncoding:
        """From a preset (``optris``, ``lepton-centikelvin``) or ``SCALE,OFFSET`` (e.g. ``0.04,-273.15``)."""
        if spec in THERMAL_PRESETS:
            return cls(*THERMAL_PRESETS[spec])
        try:
            scale_s, offset_s = spec.split(",")
            enc = cls(float(scale_s), float(offset_s))
        except ValueError as err:
            raise EncodingError(
                f"unknown thermal encoding {spec!r}; use {', '.join(THERMAL_PRESETS)} or SCALE,OFFSET"
            ) from err
        if not (np.isfinite(enc.scale) and np.isfinite(enc.offset) and enc.scale != 0):
            raise EncodingError(f"thermal encoding {spec!r} needs a finite, non-zero scale")
        return enc

    def decode(self, raw: npt.NDArray[np.generic]) -> npt.NDArray[np.float32]:
        """Raw counts -> °C (float32): ``raw · scale + offset`` in float64, rounded to float32."""
        t = np.array(raw, dtype=np.float64)  # a copy: scaled in place (the same values, fewer temporaries)
        t *= self.scale
        t += self.offset
        return t.astype(np.float32)

    def encode(self, temperature_c: npt.ArrayLike) -> npt.NDArray[np.uint16]:
        """°C -> raw uint16 counts (rounded, clipped to 0..65535)."""
        raw = np.rint((np.asarray(temperature_c, dtype=np.float64) - self.offset) / self.scale)
        out: npt.NDArray[np.uint16] = np.clip(np.nan_to_num(raw, nan=0.0), 0, 65535).astype(np.uint16)
        return out


def decode_thermal(
    data: npt.NDArray[np.generic], encoding: str, thermal: ThermalEncoding | None = None
) -> npt.NDArray[np.float32]:
    """Temperatures in °C from an image array and its ROS encoding.

    ``mono16``/``16UC1``: linear map ``thermal`` (default Optris); ``32FC1``: °C as is. Anything else has no
    temperature and raises :class:`EncodingError`.
    """
    enc = encoding.lower()
    if enc in ("mono16", "16uc1"):
        return (thermal or ThermalEncoding()).decode(data)
    if enc == "32fc1":
        return np.asarray(data, dtype=np.float32)
    raise EncodingError(
        f"image encoding {encoding!r} carries no temperature; thermal frames must be mono16, 16UC1 or 32FC1"
    )


@dataclass(frozen=True)
class MultiEchoScan:
    """A multi-echo scan (``sensor_msgs/MultiEchoLaserScan`` without ROS): up to E echoes per beam.

    Attributes:
        stamp_ns, angle_min, angle_increment, range_min, range_max, frame_id: as :class:`LaserScan`.
        ranges: (N, E) metres, NaN where a beam has fewer than E echoes (echoes in the order received).
        intensities: (N, E) or (N, 0), zeros/NaN where no echo.
    """

    stamp_ns: int
    angle_min: float
    angle_increment: float
    ranges: FloatArray
    intensities: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    range_min: float = 0.0
    range_max: float = float("inf")
    frame_id: str = "laser"

    def __post_init__(self) -> None:
        r = np.asarray(self.ranges, dtype=np.float64)
        if r.ndim == 1:
            r = r[:, None]
        if r.ndim != 2 or r.shape[0] == 0:
            raise InputError(f"multi-echo scan ranges must be (beams, echoes), got shape {r.shape}")
        inten = np.asarray(self.intensities, dtype=np.float64)
        if inten.size == 0:
            inten = np.zeros((r.shape[0], 0))
        elif inten.ndim == 1:
            inten = inten[:, None]
        if inten.shape[1] and inten.shape != r.shape:
            raise InputError(f"multi-echo scan has ranges {r.shape} but intensities {inten.shape}")
        object.__setattr__(self, "ranges", r)
        object.__setattr__(self, "intensities", inten)
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))

    @property
    def n_beams(self) -> int:
        return int(self.ranges.shape[0])

    def solid_echo(self, min_relative_intensity: float = 0.0) -> LaserScan:
        """A :class:`LaserScan` with, per beam, the echo most likely on a solid surface: the **last** valid
        echo, the farthest (smoke, dust and glass give the early ones), whose intensity is at least
        ``min_relative_intensity`` times the beam's strongest echo (0: the farthest valid echo). The farthest,
        not the last in the array: drivers list a beam's echoes by range, some by strength."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(r) & (r >= self.range_min) & (r < self.range_max)  # at range_max: no echo
            if self.intensities.shape[1] and min_relative_intensity > 0:
                inten = np.where(ok, np.nan_to_num(self.intensities), 0.0)
                ok &= inten >= min_relative_intensity * inten.max(axis=1, keepdims=True)
        rows = np.arange(r.shape[0])
        has = ok.any(axis=1)
        pick = np.where(ok, r, -np.inf).argmax(axis=1) if r.shape[1] else np.zeros(r.shape[0], np.intp)
        ranges = np.where(has, r[rows, pick], np.inf) if r.shape[1] else np.full(r.shape[0], np.inf)
        inten_out = (
            np.where(has, self.intensities[rows, pick], 0.0) if self.intensities.shape[1] else np.zeros(0)
        )
        return LaserScan(
            stamp_ns=self.stamp_ns,
            angle_min=self.angle_min,
            angle_increment=self.angle_increment,
            ranges=ranges,
            intensities=np.nan_to_num(inten_out),
            range_min=self.range_min,
            range_max=self.range_max,
            frame_id=self.frame_id,
        )
