"""Smoke in the simulator: what a 905 nm laser scanner and an 8–14 µm thermal camera see in a smoky room.

The model (docs/simulator.md, "Smoke"), per scan at time ``t``:

- **Visibility drifts**: ``V(t) = V0 · exp(drift · s(t))`` with ``s`` a sum of two slow sinusoids of random
  phase (periods ``drift_period_s`` and 0.37 of it), so the density wanders by about ``±drift`` (log) over a
  session. The laser's extinction coefficient is ``σ = laser_extinction / V`` (1/m), Koschmieder's 3.912 by
  default.
- **First smoke echo**: along each beam the distance to the first smoke echo strong enough to register
  is exponential with mean ``echo_length · V`` (backscatter events are a Poisson process whose rate grows
  with the density). An echo nearer than the surface is what a first-return scanner reports, with a weak
  intensity (``echo_intensity``, attenuated) and a volume's range spread (``echo_sigma_m``).
- **Clumps**: denser puffs (``clumps_per_s`` per second, alive ``clump_life_s``, drifting) cover a few degrees
  of the scan; inside a clump half the beams echo from its front plus an exponential depth
  (``clump_depth_m``): echoes that pile up at similar ranges in neighbouring beams, as real dense smoke does.
- **The surface echo** returns only if its attenuated intensity ``I · exp(-2 σ r)`` (both ways) is at least
  ``min_intensity`` (the scanner's sensitivity); its range noise grows near that limit (``1 + 2 √(min/I)``
  times the clear-air noise). Beams also drop out at random (``dropout``).
- **Thermal image**: LWIR extinction is ``lwir_ratio · σ`` (one to two orders of magnitude below the laser's);
  a pixel whose surface lies ``d`` away reads ``T_s + (T − T_s) · exp(−σ_LWIR d)``, with ``T_s`` the smoke's
  radiance temperature (room temperature, or ``smoke_temp_c`` for hot smoke). Linear in °C: within a few tens
  of kelvin of room temperature the LWIR radiance is close to linear in temperature.

A multi-echo scanner reports every registered echo of a beam (smoke and surface): :class:`MultiEchoScan`.
Truth per scan (:func:`simulate_smoke`): nearest person in the scan plane (range, bearing), every person's
bearing (also those lying on the floor, below the scan plane), and the visibility ``V(t)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.sensors import LaserScan, MultiEchoScan
from lasertherm.sim.frames import thermal_frame
from lasertherm.sim.occlusion import Obstacle, obstacle_prim, standing_truth, visible_person_truth
from lasertherm.sim.raycast import Box, Primitive, Sphere
from lasertherm.sim.render import BeamCast, project_cv
from lasertherm.sim.rig import SimRig
from lasertherm.sim.scene import Material, Materials, PersonSpec, build_room, person_primitives
from lasertherm.sim.session_common import Session, _progress, _Sensors, _stamps, rig_truth
from lasertherm.sim.session_fusion import PersonPath, _person_prims, person_truth

Array = npt.NDArray[np.float64]

#: Named densities: meteorological visibility for the laser's wavelength, metres.
SMOKE_DENSITIES: dict[str, float] = {"light": 10.0, "medium": 4.0, "dense": 1.5}


@dataclass(frozen=True)
class SmokeSpec:
    """Smoke parameters (module docstring). Distances in metres, times in seconds.

    Attributes:
        visibility_m: mean visibility ``V0`` (Koschmieder, 905 nm).
        drift: amplitude of the log-visibility drift; drift_period_s: its slow period.
        echo_length: mean distance to the first registering smoke echo, in units of the visibility.
        echo_sigma_m: range spread of a smoke echo; echo_intensity: its intensity before attenuation.
        min_intensity: weakest surface echo the scanner registers (intensity units of the simulator:
            ``1000 · reflectivity / (1 + 0.02 r²)`` in clear air).
        dropout: probability that a beam returns nothing regardless.
        clumps_per_s, clump_life_s, clump_width_deg, clump_depth_m: denser puffs (module docstring).
        lwir_ratio: LWIR extinction over laser extinction.
        laser_extinction: the laser's extinction coefficient times the visibility, for the two-way
            attenuation of the echoes (Koschmieder's 3.912; 1.0: the extinction of one mean free path of the
            echo model, far milder — at 3.912 a body in dense smoke (1.5 m) echoes only out to ≈ 2.2 m).
        smoke_temp_c: radiance temperature of the smoke (None: the room's, 20 °C).
    """

    visibility_m: float
    drift: float = 0.25
    drift_period_s: float = 7.0
    echo_length: float = 1.0
    echo_sigma_m: float = 0.03
    echo_intensity: float = 60.0
    min_intensity: float = 0.005
    dropout: float = 0.01
    clumps_per_s: float = 2.0
    clump_life_s: float = 0.6
    clump_width_deg: tuple[float, float] = (1.0, 6.0)
    clump_depth_m: float = 0.25
    lwir_ratio: float = 0.02
    smoke_temp_c: float | None = None
    laser_extinction: float = 3.912

    def __post_init__(self) -> None:
        if not (np.isfinite(self.visibility_m) and self.visibility_m > 0):
            raise InputError(f"smoke visibility must be a positive number of metres, got {self.visibility_m}")
        if not (0 <= self.dropout < 1 and self.echo_length > 0 and self.min_intensity > 0):
            raise InputError("smoke dropout must be in [0, 1), echo_length and min_intensity > 0")
        if not (0 <= self.lwir_ratio <= 1 and self.drift >= 0):
            raise InputError("smoke lwir_ratio must be in [0, 1] and drift >= 0")

    @property
    def name(self) -> str:
        for k, v in SMOKE_DENSITIES.items():
            if v == self.visibility_m:
                return k
        return f"{self.visibility_m:g}m"


def parse_smoke(text: str) -> SmokeSpec:
    """``light`` / ``medium`` / ``dense`` or a visibility in metres (``"6.5"``) -> :class:`SmokeSpec`."""
    t = text.strip().lower()
    if t in SMOKE_DENSITIES:
        return SmokeSpec(SMOKE_DENSITIES[t])
    try:
        v = float(t.removesuffix("m"))
    except ValueError as err:
        raise InputError(
            f"--smoke wants light, medium, dense or a visibility in metres, got {text!r}"
        ) from err
    return SmokeSpec(v)


class SmokeState:
    """The smoke of one session: drifting visibility, the clumps alive at a time (deterministic per rng)."""

    def __init__(self, spec: SmokeSpec, duration_s: float, rng: np.random.Generator) -> None:
        self.spec = spec
        self._phase = rng.uniform(0, 2 * np.pi, 2)
        n = int(rng.poisson(spec.clumps_per_s * (duration_s + spec.clump_life_s)))
        self.clumps = [
            {
                "t0": float(rng.uniform(-spec.clump_life_s, duration_s)),
                "bearing": float(np.radians(rng.uniform(-40.0, 40.0))),
                "width": float(np.radians(rng.uniform(*spec.clump_width_deg))),
                "range": float(rng.uniform(0.3, max(0.6, min(6.0, 2.0 * spec.visibility_m)))),
                "v_range": float(rng.normal(0.0, 0.3)),
                "v_bearing": float(np.radians(rng.normal(0.0, 5.0))),
            }
            for _ in range(n)
        ]

    def visibility(self, t: float) -> float:
        s = self.spec
        w = 2 * np.pi / s.drift_period_s
        wave = 0.6 * np.sin(w * t + self._phase[0]) + 0.4 * np.sin(w * t / 0.37 + self._phase[1])
        return float(s.visibility_m * np.exp(s.drift * wave))

    def clumps_at(self, t: float) -> list[tuple[float, float, float]]:
        """(bearing rad, half width rad, front range m) of the clumps alive at ``t``."""
        out = []
        for c in self.clumps:
            age = t - c["t0"]
            if 0 <= age <= self.spec.clump_life_s:
                r = max(0.2, c["range"] + c["v_range"] * age)
                out.append((c["bearing"] + c["v_bearing"] * age, c["width"] / 2, r))
        return out


def smoke_scan(
    clear: LaserScan,
    geom: BeamCast,
    spec: SmokeSpec,
    visibility_m: float,
    clumps: Sequence[tuple[float, float, float]],
    rng: np.random.Generator,
    range_sigma: float,
) -> tuple[LaserScan, MultiEchoScan]:
    """The first-return scan and the multi-echo scan of a beam geometry in smoke (module docstring).

    ``clear`` is the clear-air scan (noisy ranges, intensities) of ``geom``. Returns float32-exact ranges.
    """
    n = clear.n_beams
    sigma = spec.laser_extinction / visibility_m
    r_s = np.asarray(clear.ranges, dtype=np.float64)
    inten = np.asarray(clear.intensities, dtype=np.float64)
    if inten.size == 0:
        inten = np.full(n, 300.0)
    finite = np.isfinite(r_s) & (r_s > 0)
    r_pos = np.where(finite, r_s, clear.range_max)
    i_att = inten * np.exp(-2.0 * sigma * r_pos)
    surface_ok = finite & (i_att >= spec.min_intensity) & (rng.random(n) >= spec.dropout)
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = 2.0 * np.sqrt(spec.min_intensity / np.maximum(i_att, 1e-300))
    r_surf = r_s + rng.normal(0.0, 1.0, n) * range_sigma * np.minimum(extra, 2.0)
    # first registering smoke echo: exponential distance, plus clumps
    d = rng.exponential(spec.echo_length * visibility_m, n)
    a = clear.angles
    for bearing, half, front in clumps:
        inside = np.abs(np.angle(np.exp(1j * (a - bearing)))) <= half
        hit = inside & (rng.random(n) < 0.5)
        d = np.where(hit, np.minimum(d, front + rng.exponential(spec.clump_depth_m, n)), d)
    d = d + rng.normal(0.0, spec.echo_sigma_m, n)
    limit = np.where(finite, r_s - 0.02, clear.range_max)
    smoke_ok = (d < limit) & (d >= clear.range_min)
    smoke_int = spec.echo_intensity * rng.uniform(0.3, 1.0, n) * np.exp(-2.0 * sigma * np.maximum(d, 0.0))
    first = np.where(smoke_ok, d, np.where(surface_ok, r_surf, np.inf))
    first_int = np.where(smoke_ok, smoke_int, np.where(surface_ok, i_att, 0.0))
    first = np.where(np.isfinite(first) & (first < clear.range_min), -np.inf, first)
    first = first.astype(np.float32).astype(np.float64)
    scan = replace_scan(clear, first, first_int.astype(np.float32).astype(np.float64))
    echoes = np.full((n, 2), np.nan)
    echo_int = np.zeros((n, 2))
    echoes[smoke_ok, 0] = d[smoke_ok]
    echo_int[smoke_ok, 0] = smoke_int[smoke_ok]
    echoes[surface_ok, 1] = r_surf[surface_ok]
    echo_int[surface_ok, 1] = i_att[surface_ok]
    multi = MultiEchoScan(
        stamp_ns=clear.stamp_ns,
        angle_min=clear.angle_min,
        angle_increment=clear.angle_increment,
        ranges=echoes.astype(np.float32).astype(np.float64),
        intensities=echo_int.astype(np.float32).astype(np.float64),
        range_min=clear.range_min,
        range_max=clear.range_max,
        frame_id=clear.frame_id,
    )
    return scan, multi


def replace_scan(scan: LaserScan, ranges: Array, intensities: Array) -> LaserScan:
    """``scan`` with new ranges and intensities (same geometry and stamp)."""
    return LaserScan(
        stamp_ns=scan.stamp_ns,
        angle_min=scan.angle_min,
        angle_increment=scan.angle_increment,
        ranges=ranges,
        intensities=intensities,
        range_min=scan.range_min,
        range_max=scan.range_max,
        frame_id=scan.frame_id,
    )


def smoke_thermal_values(
    values_c: Array, depth_m: Array, spec: SmokeSpec, visibility_m: float, room_c: float = 20.0
) -> Array:
    """Apparent temperatures (°C) through smoke: ``T_s + (T − T_s) exp(−σ_LWIR d)`` (module docstring)."""
    sigma_lwir = spec.lwir_ratio * 3.912 / visibility_m
    t_s = room_c if spec.smoke_temp_c is None else float(spec.smoke_temp_c)
    d = np.where(np.isfinite(depth_m), depth_m, 30.0)
    tau = np.exp(-sigma_lwir * d)
    return np.asarray(t_s + (values_c - t_s) * tau, dtype=np.float64)


# ---- sessions --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LyingPerson:
    """A person lying on the floor (below the scan plane): body box ``length × 0.40 × 0.25`` m along the
    laser's y axis, head at one end; centre ``(range_m, bearing_deg)`` in the laser frame."""

    range_m: float
    bearing_deg: float
    length: float = 1.6
    clothing_c: float = 31.0
    skin_c: float = 34.0


def _lying_prims(rig: SimRig, lp: LyingPerson, mats: Materials) -> list[Primitive]:
    b = np.radians(lp.bearing_deg)
    c = rig.T_world_laser.apply(np.array([lp.range_m * np.cos(b), lp.range_m * np.sin(b), 0.0]))
    cloth = mats.add(Material("clothing (lying)", lp.clothing_c, 0.5, 0.3))
    skin = mats.add(Material("skin (lying)", lp.skin_c, 0.45, 0.35))
    half = lp.length / 2
    body = Box(
        np.array([c[0] - 0.2, c[1] - half, 0.0]), np.array([c[0] + 0.2, c[1] + half - 0.2, 0.25]), cloth
    )
    head = Sphere(np.array([c[0], c[1] + half - 0.1, 0.11]), 0.1, skin)
    return [body, head]


SMOKE_SCENARIOS = ("walk", "lying", "multi", "empty")


def random_person_spec(rng: np.random.Generator) -> PersonSpec:
    """A body as the smoke scenarios draw one: size ×0.75–1.2 (torso, legs), torso top 1.3–1.55 m, head top
    1.45–1.7 m, clothing 29–33 °C, skin 32.5–35 °C, trousers 28–31 °C (six draws from ``rng``, in this
    order)."""
    k = float(rng.uniform(0.75, 1.2))  # body size
    return PersonSpec(
        torso_a=0.19 * k,
        torso_b=0.12 * k,
        torso_z=(0.8, float(rng.uniform(1.3, 1.55))),
        head_z=float(rng.uniform(1.45, 1.7)),
        leg_radius=0.075 * k,
        leg_offset=0.1 * k,
        clothing_c=float(rng.uniform(29.0, 33.0)),
        skin_c=float(rng.uniform(32.5, 35.0)),
        trousers_c=float(rng.uniform(28.0, 31.0)),
    )


def _scenario(scenario: str, rng: np.random.Generator) -> tuple[list[PersonPath], list[LyingPerson]]:
    """Paths of the standing persons and the lying persons of a scenario, varied by the seed."""

    def spec() -> PersonSpec:
        return random_person_spec(rng)

    def jitter(wps: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
        return tuple((r * float(rng.uniform(0.93, 1.07)), b + float(rng.uniform(-4, 4))) for r, b in wps)

    wps: tuple[tuple[float, float], ...]
    if scenario == "walk":
        wps = ((1.0, 8.0), (2.0, -14.0), (3.5, 12.0), (5.0, -6.0), (6.0, 8.0), (4.0, 0.0), (1.5, -8.0))
        return [PersonPath(jitter(wps), spec=spec(), speed=float(rng.uniform(0.8, 1.3)))], []
    if scenario == "lying":
        lp = LyingPerson(float(rng.uniform(2.0, 4.0)), float(rng.uniform(-15, 15)))
        side = -1.0 if lp.bearing_deg > 0 else 1.0
        wps = ((1.5, 18.0 * side), (4.5, 14.0 * side), (2.5, 20.0 * side))
        return [PersonPath(jitter(wps), spec=spec())], [lp]
    if scenario == "multi":
        return [
            PersonPath(jitter(((1.2, -18.0), (2.5, -12.0))), spec=spec()),
            PersonPath(jitter(((3.0, 14.0), (3.3, 16.0))), spec=spec()),
            PersonPath(jitter(((6.0, 2.0), (4.5, -2.0))), spec=spec()),
        ], []
    if scenario == "empty":
        return [], []
    raise InputError(f"unknown smoke scenario {scenario!r}; use one of {', '.join(SMOKE_SCENARIOS)}")


@dataclass
class SmokeSession(Session):
    """A :class:`Session` in smoke, with the multi-echo scans beside the first-return scans."""

    multi_echo: list[MultiEchoScan] = field(default_factory=list)
    smoke: SmokeSpec | None = None
    write_multi_echo: bool = False


def simulate_smoke(
    rig: SimRig,
    smoke: SmokeSpec | str | float = "medium",
    *,
    scenario: str = "walk",
    seed: int = 0,
    duration_s: float | None = None,
    paths: Sequence[PersonPath] | None = None,
    lying: Sequence[LyingPerson] = (),
    obstacles: Sequence[Obstacle] = (),
    occlusion_truth: bool = False,
    radiator: bool = True,
    progress: bool = False,
    write_multi_echo: bool = False,
    thermal_offset_s: float = 0.013,
) -> SmokeSession:
    """A fusion recording in smoke (module docstring).

    ``smoke``: a :class:`SmokeSpec`, a density name or a visibility in metres. ``scenario``: ``walk`` (one
    person 1–6 m away), ``lying`` (one walking, one lying on the floor), ``multi`` (three persons), ``empty``
    (the room and the radiator only); body sizes, temperatures and paths vary with the seed. ``paths`` and
    ``lying`` replace the scenario's persons. ``write_multi_echo``: the session's files get the multi-echo
    scans too (``/scan_multi``). ``thermal_offset_s``: the first frame's time after the first scan (the
    camera's phase against the scanner), seconds. Truth rows per scan: those of :func:`simulate_fusion`
    (``n_persons``, ``nearest_range_m``, ``nearest_bearing_deg``, ``n_persons_total``) plus
    ``visibility_m``, ``bearings_deg`` (every person in the thermal view: standing ones at the nearest point,
    lying ones at the body's centre), ``standing_ranges_m`` / ``standing_bearings_deg`` (the standing persons
    in view, noiseless nearest points), ``standing_centre_bearings_deg`` (the same persons' body centres: the
    bearing of the torso's axis, where the thermal image sees the body; at leg height the nearest point is
    one leg's, up to ``atan(leg offset / range)`` beside it), ``n_below_plane`` and ``body_extents_deg``
    (every person in the room, in view or not: :func:`body_extents_deg`).

    ``obstacles``: boxes on the floor (:class:`Obstacle`) added to the room. ``occlusion_truth``: a
    standing person whose nearest point the laser does not see (a box, another body in front) is at its
    nearest *seen* point (:func:`visible_person_truth`) instead of left out, and one the laser does not see
    at all but whose body the camera sees (the front of its head or torso) is a standing person in view
    (``bearings_deg``, the ``standing_*`` lists, after those the laser sees) at its true nearest point, which
    is never the frame's ``nearest_range_m`` (no range for it can be expected; a range of its body, from
    the echoes of a scan before it was hidden, is not wrong; one from what hides it is); their count is the
    rows' ``n_hidden_in_plane``, not in ``n_persons``. Off by default: the truth of the recordings made
    before.
    """
    spec = smoke if isinstance(smoke, SmokeSpec) else parse_smoke(str(smoke))
    rng_scene = np.random.default_rng([seed, 1])
    if paths is None:
        paths_l, lying_l = _scenario(scenario, rng_scene)
        if lying:
            lying_l = list(lying)
    else:
        paths_l, lying_l = list(paths), list(lying)
    rng = np.random.default_rng([seed, 2])
    mats = Materials()
    scene = build_room(mats, radiator=radiator)
    scene.static.extend(obstacle_prim(rig, ob, mats) for ob in obstacles)
    for p in paths_l:
        person_primitives(0.0, 0.0, 0.0, mats, p.spec)
    lying_prims: list[Primitive] = []
    for lp in lying_l:
        lying_prims += _lying_prims(rig, lp, mats)
    duration = duration_s if duration_s is not None else max([p.duration() for p in paths_l] + [4.0])
    sensors = _Sensors.build(rig, scene, with_noir=False)
    state = SmokeState(spec, duration, np.random.default_rng([seed, 3]))
    cam = rig.thermal

    def dynamic_at(t: float) -> list[Primitive]:
        prims: list[Primitive] = list(lying_prims)
        for p in paths_l:
            prims += _person_prims(rig, p, t, mats)
        return prims

    lying_bearings = []
    for lp in lying_l:
        b = np.radians(lp.bearing_deg)
        p_cam = rig.T_camera_laser.apply(np.array([[lp.range_m * np.cos(b), lp.range_m * np.sin(b), -0.85]]))
        uv = project_cv(cam, p_cam)[0]
        if p_cam[0, 2] > 0.05 and 0 <= uv[0] < cam.width and 0 <= uv[1] < cam.height:
            lying_bearings.append(float(lp.bearing_deg))

    session = SmokeSession("fusion", rig, seed=seed, smoke=spec, write_multi_echo=write_multi_echo)
    for t, stamp in _progress(_stamps(rig, duration, rig.laser.rate_hz, 0.0), "scans", progress):
        dyn = dynamic_at(t)
        geom = sensors.laser.geometry(dyn)
        clear = sensors.laser.scan(geom, stamp, rng)
        vis = state.visibility(t)
        scan, multi = smoke_scan(clear, geom, spec, vis, state.clumps_at(t), rng, rig.laser.range_sigma)
        session.scans.append(scan)
        session.multi_echo.append(multi)
        ranges, bearings, centres, hidden = standing_truth(
            rig, sensors, paths_l, t, mats=mats, geom=geom, dyn=dyn, occlusion_truth=occlusion_truth
        )
        k = int(np.argmin(ranges)) if ranges else -1
        extra = {"n_hidden_in_plane": len(hidden)} if occlusion_truth else {}
        n_seen = len(ranges)
        for r, b_deg, c_deg in hidden:  # after the nearest one is chosen: it has no range to be right
            ranges.append(r)
            bearings.append(b_deg)
            centres.append(c_deg)
        session.truth_rows.append(
            {
                "stamp": stamp * 1e-9,
                "stamp_ns": stamp,
                "n_persons": n_seen,
                "nearest_range_m": float(ranges[k]) if k >= 0 else float("nan"),
                "nearest_bearing_deg": float(bearings[k]) if k >= 0 else float("nan"),
                "n_persons_total": len(paths_l) + len(lying_l),
                "visibility_m": vis,
                "n_below_plane": len(lying_bearings),
                "bearings_deg": bearings + lying_bearings,
                "standing_ranges_m": list(ranges),
                "standing_bearings_deg": list(bearings),
                "standing_centre_bearings_deg": centres,
                "body_extents_deg": body_extents_deg(paths_l, lying_l, t),
                **extra,
            }
        )
    frame_times = _stamps(rig, duration, rig.thermal_spec.rate_hz, thermal_offset_s)
    for t, stamp in _progress(frame_times, "thermal", progress):
        dyn = dynamic_at(t)
        values = sensors.thermal.render(dyn, 4)
        depth = sensors.thermal.depth(dyn)
        values = smoke_thermal_values(values, depth, spec, state.visibility(t))
        session.thermal.append(thermal_frame(values, rig.thermal_spec, rng, stamp))
    truth = rig_truth(rig)
    truth.update(
        {
            "kind": "fusion",
            "seed": seed,
            "scenario": f"smoke_{scenario}" if paths is None else "smoke_custom",
            "radiator": bool(radiator),
            "smoke": _smoke_truth(spec),
            "persons": [
                {
                    "waypoints_range_m_bearing_deg": [[float(r), float(b)] for r, b in p.waypoints],
                    "speed": p.speed,
                    "torso_width_m": 2 * p.spec.torso_a,
                    "clothing_c": p.spec.clothing_c,
                    "skin_c": p.spec.skin_c,
                }
                for p in paths_l
            ],
            "lying_persons": [{"range_m": lp.range_m, "bearing_deg": lp.bearing_deg} for lp in lying_l],
            "obstacles": [
                {"x_m": list(ob.x_m), "y_m": list(ob.y_m), "height_m": ob.height_m} for ob in obstacles
            ],
            "occlusion_truth": bool(occlusion_truth),
        }
    )
    session.truth = truth
    return session


def _centre_bearing_deg(path: PersonPath, t: float) -> float:
    """Bearing (degrees, laser frame) of the torso's axis of the person on ``path`` at ``t`` (s)."""
    c = path.center_at(t)
    return float(np.degrees(np.arctan2(c[1], c[0])))


def scenario_persons(scenario: str, seed: int) -> tuple[list[PersonPath], list[LyingPerson]]:
    """The standing persons' paths and the lying persons :func:`simulate_smoke` makes for ``scenario`` and
    ``seed`` (the same random draws)."""
    return _scenario(scenario, np.random.default_rng([seed, 1]))


def add_centre_bearings(rig: SimRig, rows: Sequence[dict[str, Any]], paths: Sequence[PersonPath]) -> None:
    """Give truth ``rows`` made without ``standing_centre_bearings_deg`` (an older recording of
    :func:`simulate_smoke` with the standing persons on ``paths``) that field, in place: each standing
    person in a row is the path whose noiseless nearest point (:func:`person_truth`) has its range, to 1 µm.
    Rows that have the field are left as they are."""
    mats = Materials()
    for row in rows:
        if "standing_centre_bearings_deg" in row:
            continue
        t = (int(row["stamp_ns"]) - rig.stamp0_ns) * 1e-9
        truth = [(person_truth(rig, _person_prims(rig, p, t, mats))[0], p) for p in paths]
        centres = []
        for r in row.get("standing_ranges_m") or []:
            match = [p for rp, p in truth if abs(rp - float(r)) <= 1e-6]
            if len(match) != 1:
                raise ValueError(f"truth row at {row['stamp_ns']}: no unique person at range {r} m")
            centres.append(_centre_bearing_deg(match[0], t))
        row["standing_centre_bearings_deg"] = centres


def body_extents_deg(
    paths: Sequence[PersonPath], lying: Sequence[LyingPerson], t: float
) -> list[list[float]]:
    """The bearing extent ``[low, high]`` (degrees, laser frame) of every person in the room at ``t`` (s),
    in view or not: a standing person's torso (centre ± ``asin(torso_a / distance)``), a lying person's body
    box. A person whose nearest point is outside the thermal view (so not in the truth's ``bearings_deg``)
    may still show part of its body at the image's edge: a person reported there is not a false one
    (:func:`lasertherm.evaluation.smoke.score_smoke_frame`)."""
    out: list[list[float]] = []
    for p in paths:
        c = p.center_at(t)
        d = float(np.hypot(c[0], c[1]))
        b = float(np.degrees(np.arctan2(c[1], c[0])))
        h = float(np.degrees(np.arcsin(min(1.0, p.spec.torso_a / max(d, 1e-9)))))
        out.append([b - h, b + h])
    for lp in lying:
        b = np.radians(lp.bearing_deg)
        x, y = lp.range_m * np.cos(b), lp.range_m * np.sin(b)
        corners = [
            float(np.degrees(np.arctan2(y + sy * lp.length / 2, x + sx * 0.2)))
            for sx in (-1, 1)
            for sy in (-1, 1)
        ]
        out.append([min(corners), max(corners)])
    return out


def add_body_extents(
    rig: SimRig, rows: Sequence[dict[str, Any]], paths: Sequence[PersonPath], lying: Sequence[LyingPerson]
) -> None:
    """Give truth ``rows`` made without ``body_extents_deg`` (an older recording of :func:`simulate_smoke`
    with these persons) that field, in place; rows that have it are left as they are."""
    for row in rows:
        if "body_extents_deg" not in row:
            t = (int(row["stamp_ns"]) - rig.stamp0_ns) * 1e-9
            row["body_extents_deg"] = body_extents_deg(paths, lying, t)


def _smoke_truth(spec: SmokeSpec) -> dict[str, Any]:
    d: dict[str, Any] = {k: getattr(spec, k) for k in spec.__dataclass_fields__}
    d["clump_width_deg"] = list(spec.clump_width_deg)
    d["name"] = spec.name
    return d


__all__ = [
    "SMOKE_DENSITIES",
    "SMOKE_SCENARIOS",
    "LyingPerson",
    "Obstacle",
    "SmokeSession",
    "SmokeSpec",
    "SmokeState",
    "add_body_extents",
    "add_centre_bearings",
    "body_extents_deg",
    "parse_smoke",
    "random_person_spec",
    "scenario_persons",
    "simulate_smoke",
    "smoke_scan",
    "smoke_thermal_values",
    "visible_person_truth",
]
