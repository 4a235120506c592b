"""A second, differently made smoke generator for benchmarks/smoke.py (not lasertherm.sim.smoke's code).

Our own simulator's smoke (lasertherm.sim.smoke) is one model; the recordings the fusion must handle are made
by other simulators and by real smoke. This module takes **clear-air** recordings of the project's raycaster
(the room, the radiator, persons walking, standing and lying, every scanner resolution and rate asked for)
and puts its own smoke on them, per beam and independently of lasertherm.sim.smoke:

- **Visibility** ``V(t)``: a log-normal Ornstein-Uhlenbeck walk around ``V0`` (``drift`` its stationary
  log-sd, ``drift_tau_s`` its correlation time), one value per scan.
- **First registering smoke echo**: per beam the distance ``d`` is exponential with mean ``mfp · V``. If
  ``d`` is in front of the beam's clear-air surface the beam reports it with probability ``p_echo`` (a weak,
  random intensity, range spread ``echo_sigma_m``), else nothing. Otherwise the beam passes and the surface
  echo is attenuated both ways, ``I exp(-2 k r / V)`` (``k = 0``: no attenuation, ``k = 1``: the
  extinction of a mean free path ``V``, ``k = 3.912``: Koschmieder's), and registers only above
  ``sensitivity``; its range noise grows as it weakens.
- **Pile-ups**: sheets of denser smoke (``sheets_per_s``, alive 0.2–1.5 s, 2–12° wide, drifting in range and
  bearing); a beam through a sheet echoes from it with probability ``sheet_p`` at the sheet's range plus a
  Gaussian thickness ``sheet_sigma_m`` — echoes at similar ranges in neighbouring beams, for a while.
- **Multi-echo scanner** (``multi_echo``): the beam reports the smoke echo *and* the surface echo; the
  benchmark feeds :meth:`MultiEchoScan.solid_echo` (the last echo) to the fusion, as ``fuse`` does.
- **Thermal**: the frame's contrast to the smoke's radiance temperature ``T_s`` is scaled by
  ``exp(-lwir · 3.912 / V · depth)`` with a per-frame depth of 3–5 m (one factor for the whole image, unlike
  lasertherm.sim.smoke's per-pixel one), plus extra pixel noise ``extra_netd_c``.

The persons, their paths and the truth rows come from the clear recording (the noiseless nearest point of
every standing person in view; every person's bearing). All data here is simulated.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.sensors import LaserScan, MultiEchoScan, ThermalFrame
from lasertherm.sim import default_rig
from lasertherm.sim.rig import LaserSpec, SimRig, thermal_camera
from lasertherm.sim.smoke import (
    SmokeSpec,
    add_body_extents,
    add_centre_bearings,
    scenario_persons,
    simulate_smoke,
)

#: Named densities (visibility V0, metres), as the issue's.
DENSITIES: dict[str, float] = {"light": 10.0, "medium": 4.0, "dense": 1.5}


@dataclass(frozen=True)
class Camera:
    """The thermal camera of a family member: pixels, horizontal field of view (degrees, distortion
    included), optical blur (Gaussian σ, pixels), NETD (K), its phase against the scanner (the first frame's
    time after the first scan, seconds), its frame rate (Hz). Default: the rig's Optris PI 400-like camera at
    10 Hz, 13 ms after a scan."""

    width: int = 382
    height: int = 288
    hfov_deg: float = 62.0
    blur_sigma_px: float = 1.0
    netd_k: float = 0.08
    thermal_offset_s: float = 0.013
    rate_hz: float = 10.0

    def apply(self, rig: SimRig) -> SimRig:
        """``rig`` with this thermal camera (same mounting and distortion)."""
        if self == Camera():
            return rig
        camera = thermal_camera(hfov_deg=self.hfov_deg, width=self.width, height=self.height)
        spec = replace(
            rig.thermal_spec, blur_sigma_px=self.blur_sigma_px, netd_k=self.netd_k, rate_hz=self.rate_hz
        )
        return replace(rig, thermal=camera, thermal_spec=spec)


@dataclass(frozen=True)
class Scanner:
    """The rig of a family member: the scanner's resolution (degrees), scan rate (Hz), range noise (m),
    height (m), and the thermal camera (:class:`Camera`)."""

    resolution_deg: float = 0.25
    rate_hz: float = 25.0
    range_sigma_m: float = 0.01
    height_m: float = 1.0
    camera: Camera = Camera()

    def rig(self) -> SimRig:
        n = round(360.0 / self.resolution_deg)
        rig = default_rig(range_sigma=self.range_sigma_m, laser_height=self.height_m)
        laser = LaserSpec(
            n_beams=n,
            rate_hz=self.rate_hz,
            range_sigma=self.range_sigma_m,
            footprint=2 * np.pi / n,
        )
        return self.camera.apply(replace(rig, laser=laser))

    def key(self) -> dict[str, Any]:
        """The scanner's fields for a cache key; the camera only when it is not the default one (the
        recordings cached before cameras were a member's are the default camera's)."""
        d = asdict(self)
        if self.camera == Camera():
            del d["camera"]
        elif self.camera.rate_hz == Camera.rate_hz:
            del d["camera"]["rate_hz"]  # cached before cameras had other rates
        return d


@dataclass(frozen=True)
class FamilySmoke:
    """One member of the smoke family (module docstring). Distances in metres, times in seconds."""

    mfp: float = 1.0
    p_echo: float = 0.8
    echo_sigma_m: float = 0.05
    atten_k: float = 1.0
    sensitivity: float = 0.3
    drift: float = 0.15
    drift_tau_s: float = 3.0
    sheets_per_s: float = 1.5
    sheet_p: float = 0.6
    sheet_sigma_m: float = 0.06
    dropout: float = 0.02
    multi_echo: bool = False
    lwir: float = 0.03
    smoke_temp_c: float = 20.0
    extra_netd_c: float = 0.1
    quantum_m: float = 0.0


#: The family's members (name, smoke, scanner): what the fusion must not depend on.
VARIANTS: list[tuple[str, FamilySmoke, Scanner]] = [
    ("base 0.25° 25 Hz", FamilySmoke(), Scanner()),
    ("0.5° 20 Hz, no smoke echoes", FamilySmoke(p_echo=0.0), Scanner(0.5, 20.0)),
    ("1° 10 Hz, all smoke echoes", FamilySmoke(p_echo=1.0), Scanner(1.0, 10.0, 0.015)),
    (
        "0.25° 40 Hz, Koschmieder attenuation",
        FamilySmoke(atten_k=3.912, sensitivity=0.005),
        Scanner(0.25, 40.0),
    ),
    (
        "0.5° 20 Hz, many thick pile-ups",
        FamilySmoke(sheets_per_s=5.0, sheet_sigma_m=0.15, sheet_p=0.8),
        Scanner(0.5, 20.0),
    ),
    ("0.25° 25 Hz, multi-echo", FamilySmoke(multi_echo=True), Scanner()),
    (
        "0.5° 25 Hz, scan at leg height, 1 cm quanta",
        FamilySmoke(quantum_m=0.01),
        Scanner(0.5, 25.0, 0.01, 0.6),
    ),
    ("0.25° 25 Hz, hot smoke, strong LWIR loss", FamilySmoke(smoke_temp_c=36.0, lwir=0.06), Scanner()),
    ("0.25° 25 Hz, echoes nearer (mfp 0.6 V), no attenuation", FamilySmoke(mfp=0.6, atten_k=0.0), Scanner()),
    # other thermal cameras, the base smoke and scanner: the camera is the only change
    ("0.25° 25 Hz, camera 160×120 90° (PI 160-like)", FamilySmoke(), Scanner(camera=Camera(160, 120, 90.0))),
    ("0.25° 25 Hz, camera 640×480 60° (PI 640-like)", FamilySmoke(), Scanner(camera=Camera(640, 480, 60.0))),
    ("0.25° 25 Hz, camera 382×288 30° (narrow lens)", FamilySmoke(), Scanner(camera=Camera(hfov_deg=30.0))),
    (
        "0.25° 25 Hz, camera blur 2 px, NETD 0.2 K (soft, noisy)",
        FamilySmoke(),
        Scanner(camera=Camera(blur_sigma_px=2.0, netd_k=0.2)),
    ),
    # fine scanners: modes of the paper's Pepperl+Fuchs R2000 (samples per turn at a rate)
    ("0.043° 30 Hz (R2000-like, 8400 beams)", FamilySmoke(), Scanner(360.0 / 8400, 30.0)),
    ("0.071° 50 Hz (R2000-like, 5040 beams)", FamilySmoke(), Scanner(360.0 / 5040, 50.0)),
    ("0.014° 10 Hz (R2000-like, 25200 beams)", FamilySmoke(), Scanner(360.0 / 25200, 10.0)),
    # other frame rates of the camera (an Optris PI runs at 27 Hz, a Lepton at 8.7 Hz): more or fewer frames
    # per scan, each paired with its nearest scan (fuse's rule)
    ("0.25° 25 Hz, camera 27 Hz (Optris PI)", FamilySmoke(), Scanner(camera=Camera(rate_hz=27.0))),
    ("0.25° 25 Hz, camera 8.7 Hz (Lepton-like)", FamilySmoke(), Scanner(camera=Camera(rate_hz=8.7))),
    (
        "1° 10 Hz, all smoke echoes, camera 27 Hz",
        FamilySmoke(p_echo=1.0),
        Scanner(1.0, 10.0, 0.015, camera=Camera(rate_hz=27.0)),
    ),
    # the camera's phase against a slow scanner: fuse pairs each frame with its nearest scan, 20-50 ms away
    ("0.25° 25 Hz, camera at a scan's stamp", FamilySmoke(), Scanner(camera=Camera(thermal_offset_s=0.0))),
    (
        "1° 10 Hz, all smoke echoes, camera 50 ms after a scan",
        FamilySmoke(p_echo=1.0),
        Scanner(1.0, 10.0, 0.015, camera=Camera(thermal_offset_s=0.05)),
    ),
]


@dataclass
class FamilySession:
    """What benchmarks/smoke.py's ``evaluate`` needs: the rig, scans, thermal frames and truth rows."""

    rig: SimRig
    scans: list[LaserScan] = field(default_factory=list)
    thermal: list[ThermalFrame] = field(default_factory=list)
    truth_rows: list[dict[str, Any]] = field(default_factory=list)
    #: per scan, (N,) True where the reported echo is the clear-air surface's (not smoke): the oracle's truth
    surface_echo: list[np.ndarray] = field(default_factory=list)
    #: per scan of a ``multi_echo`` member, the scanner's multi-echo scan (``scans`` holds its solid echo):
    #: what a bag's ``sensor_msgs/MultiEchoLaserScan`` carries (benchmarks/smoke_bags.py); empty otherwise
    multi_echo: list[MultiEchoScan] = field(default_factory=list)


def clear_session(
    scanner: Scanner, scenario: str, seed: int, duration_s: float | None, cache: Path | None
) -> Any:
    """The clear-air recording (the raycaster's room and persons, no smoke at all), cached on disk."""
    key = hashlib.sha1(repr((scanner.key(), scenario, seed, duration_s)).encode()).hexdigest()[:16]
    path = cache / f"clear-{key}.pkl" if cache is not None else None
    if path is not None and path.exists():
        s = pickle.loads(path.read_bytes())
        paths, lying = scenario_persons(scenario, seed)
        add_body_extents(s.rig, s.truth_rows, paths, lying)  # not cached: a recording cached before it
        if all("standing_centre_bearings_deg" in row for row in s.truth_rows):
            return s
        # a recording cached before the truth had the body centres: add them (and cache that)
        add_centre_bearings(s.rig, s.truth_rows, scenario_persons(scenario, seed)[0])
    else:
        clear = SmokeSpec(1e9, drift=0.0, dropout=0.0, clumps_per_s=0.0, lwir_ratio=0.0)
        s = simulate_smoke(
            scanner.rig(),
            clear,
            scenario=scenario,
            seed=seed,
            duration_s=duration_s,
            thermal_offset_s=scanner.camera.thermal_offset_s,
        )
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")  # several runs may share one cache
        tmp.write_bytes(pickle.dumps(s))
        tmp.replace(path)
    return s


class _Sheets:
    def __init__(self, smoke: FamilySmoke, duration_s: float, rng: np.random.Generator) -> None:
        n = int(rng.poisson(smoke.sheets_per_s * (duration_s + 1.5)))
        self.t0 = rng.uniform(-1.5, duration_s, n)
        self.life = rng.uniform(0.2, 1.5, n)
        self.bearing = np.radians(rng.uniform(-35.0, 35.0, n))
        self.half = np.radians(rng.uniform(2.0, 12.0, n)) / 2
        self.range = rng.uniform(0.4, 5.0, n)
        self.v_range = rng.normal(0.0, 0.4, n)
        self.v_bearing = np.radians(rng.normal(0.0, 4.0, n))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        age = t - self.t0
        on = (age >= 0) & (age <= self.life)
        return (
            self.bearing[on] + self.v_bearing[on] * age[on],
            self.half[on],
            np.maximum(0.25, self.range[on] + self.v_range[on] * age[on]),
        )


def _smoke_beams(
    clear: LaserScan,
    smoke: FamilySmoke,
    vis: float,
    sheets: tuple[np.ndarray, np.ndarray, np.ndarray],
    rng: np.random.Generator,
    sigma0: float,
) -> tuple[LaserScan, MultiEchoScan | None, np.ndarray]:
    """The scan in smoke, the multi-echo scan (``multi_echo`` members) and the (N,) mask of the beams whose
    reported echo is the clear-air surface's (benchmarks/smoke_oracle.py's body echoes)."""
    n = clear.n_beams
    r = np.asarray(clear.ranges, dtype=np.float64)
    solid = np.isfinite(r) & (r > 0)
    r_pos = np.where(solid, r, clear.range_max)
    inten = np.asarray(clear.intensities, dtype=np.float64)
    if inten.size == 0:
        inten = np.full(n, 300.0)
    # first registering smoke echo: exponential, and the pile-up sheets the beam crosses
    d = rng.exponential(smoke.mfp * vis, n)
    a = clear.angles
    for b, h, rs in zip(*sheets, strict=True):
        inside = np.abs(np.angle(np.exp(1j * (a - b)))) <= h
        hit = inside & (rng.random(n) < smoke.sheet_p)
        d = np.where(hit, np.minimum(d, rs + rng.normal(0.0, smoke.sheet_sigma_m, n)), d)
    d = np.maximum(d, 0.02)
    in_front = d < r_pos - 0.03
    echo = in_front & (rng.random(n) < smoke.p_echo) & (d >= clear.range_min)
    d_rep = d + rng.normal(0.0, smoke.echo_sigma_m, n) * 0.5
    # passing beams: attenuated both ways
    i_att = inten * np.exp(-2.0 * smoke.atten_k * r_pos / vis)
    surf_ok = solid & (i_att >= smoke.sensitivity) & (rng.random(n) >= smoke.dropout)
    weak = np.sqrt(smoke.sensitivity / np.maximum(i_att, 1e-300))
    r_surf = r + rng.normal(0.0, 1.0, n) * sigma0 * np.minimum(1.5 * weak, 2.0)
    if smoke.multi_echo:
        # per beam the smoke echo (if any) then the surface echo (if any); fuse takes the last one
        ranges = np.stack([np.where(echo, d_rep, np.nan), np.where(surf_ok, r_surf, np.nan)], axis=1)
        multi = MultiEchoScan(
            stamp_ns=clear.stamp_ns,
            angle_min=clear.angle_min,
            angle_increment=clear.angle_increment,
            ranges=ranges,
            intensities=np.where(np.isnan(ranges), 0.0, 1.0),
            range_min=clear.range_min,
            range_max=clear.range_max,
            frame_id=clear.frame_id,
        )
        return multi.solid_echo(), multi, surf_ok
    out = np.where(in_front, np.where(echo, d_rep, np.inf), np.where(surf_ok, r_surf, np.inf))
    if smoke.quantum_m > 0:
        out = np.where(np.isfinite(out), np.round(out / smoke.quantum_m) * smoke.quantum_m, out)
    smoke_int = rng.uniform(0.5, 30.0, n)
    out_int = np.where(in_front, np.where(echo, smoke_int, 0.0), np.where(surf_ok, i_att, 0.0))
    scan = LaserScan(
        stamp_ns=clear.stamp_ns,
        angle_min=clear.angle_min,
        angle_increment=clear.angle_increment,
        ranges=out.astype(np.float32).astype(np.float64),
        intensities=out_int,
        range_min=clear.range_min,
        range_max=clear.range_max,
        frame_id=clear.frame_id,
    )
    return scan, None, ~in_front & surf_ok


def family_session(
    density: str | float,
    smoke: FamilySmoke,
    scanner: Scanner,
    scenario: str,
    seed: int,
    duration_s: float | None = None,
    cache: Path | None = None,
) -> FamilySession:
    """A recording of ``scenario`` (lasertherm.sim.smoke's scenarios) with this module's smoke on it."""
    base = clear_session(scanner, scenario, seed, duration_s, cache)
    return smoke_on(base, density, smoke, seed)


def smoke_on(base: Any, density: str | float, smoke: FamilySmoke, seed: int) -> FamilySession:
    """This module's smoke on a clear-air recording ``base`` (a :func:`lasertherm.sim.smoke.simulate_smoke`
    session without smoke: its rig, scans, thermal frames and truth rows), for ``seed``."""
    v0 = DENSITIES[density] if isinstance(density, str) else float(density)
    rng = np.random.default_rng([seed, 77, round(v0 * 100)])
    t0 = base.scans[0].stamp_ns
    duration = (base.scans[-1].stamp_ns - t0) * 1e-9 + 0.1
    sheets = _Sheets(smoke, duration, rng)
    out = FamilySession(base.rig, truth_rows=[dict(row) for row in base.truth_rows])
    # visibility: log-normal OU walk, one value per scan
    logv = 0.0
    last_t = 0.0
    vis_of: list[tuple[int, float]] = []
    for scan in base.scans:
        t = (scan.stamp_ns - t0) * 1e-9
        dt = t - last_t
        last_t = t
        rho = np.exp(-dt / smoke.drift_tau_s)
        logv = rho * logv + np.sqrt(1 - rho * rho) * smoke.drift * float(rng.normal())
        vis = v0 * float(np.exp(logv))
        vis_of.append((scan.stamp_ns, vis))
        scan_s, multi, surface = _smoke_beams(scan, smoke, vis, sheets.at(t), rng, base.rig.laser.range_sigma)
        out.scans.append(scan_s)
        if multi is not None:
            out.multi_echo.append(multi)
        out.surface_echo.append(surface)
    for row, (_, vis) in zip(out.truth_rows, vis_of, strict=True):
        row["visibility_m"] = vis
    stamps = np.array([s for s, _ in vis_of])
    viss = np.array([v for _, v in vis_of])
    for fr in base.thermal:
        vis = float(np.interp(fr.stamp_ns, stamps, viss))
        depth = float(rng.uniform(3.0, 5.0))
        tau = float(np.exp(-smoke.lwir * 3.912 / vis * depth))
        t = fr.temperature_c.astype(np.float64)
        t = smoke.smoke_temp_c + (t - smoke.smoke_temp_c) * tau
        t = t + rng.normal(0.0, smoke.extra_netd_c, t.shape)
        out.thermal.append(ThermalFrame(fr.stamp_ns, t.astype(np.float32), fr.frame_id))
    return out
