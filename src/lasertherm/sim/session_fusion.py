"""The simulated fusion session (:func:`simulate_fusion`): persons walking along :class:`PersonPath` waypoints
(named scenarios: :data:`FUSION_SCENARIOS`) and a radiator in a room, with one truth row per scan (the
nearest person's range and bearing, :func:`person_truth`). Deterministic for its ``seed`` (scene from
``default_rng([seed, 1])``, noise from ``default_rng([seed, 2])``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lasertherm.errors import InputError
from lasertherm.sim.raycast import Primitive
from lasertherm.sim.render import BeamCast, project_cv
from lasertherm.sim.rig import SimRig
from lasertherm.sim.scene import (
    Materials,
    PersonSpec,
    build_room,
    person_primitives,
)
from lasertherm.sim.session_common import (
    Array,
    Session,
    _Sensors,
    _stream,
    rig_truth,
)


@dataclass(frozen=True)
class PersonPath:
    """A person walking through waypoints ``(range_m, bearing_deg)`` in the laser frame (the range is that of
    the nearest point of the torso when facing the laser), at ``speed`` m/s, pausing ``pause_s`` at each
    waypoint; always facing the rig."""

    waypoints: tuple[tuple[float, float], ...]
    speed: float = 1.2
    pause_s: float = 0.4
    spec: PersonSpec = field(default_factory=PersonSpec)

    def _centers(self) -> Array:
        pts = []
        for r, b_deg in self.waypoints:
            b = np.deg2rad(b_deg)
            pts.append((r + self.spec.torso_b) * np.array([np.cos(b), np.sin(b)]))
        return np.array(pts)

    def duration(self) -> float:
        c = self._centers()
        legs = np.linalg.norm(np.diff(c, axis=0), axis=1)
        return float(legs.sum() / self.speed + self.pause_s * len(c))

    def center_at(self, t: float) -> Array:
        """Torso centre (x, y) in the laser frame at time ``t`` (s); the path holds its end afterwards."""
        c = self._centers()
        tau = t
        for k in range(len(c)):
            if tau <= self.pause_s:
                return np.asarray(c[k], dtype=np.float64)
            tau -= self.pause_s
            if k == len(c) - 1:
                break
            leg = float(np.linalg.norm(c[k + 1] - c[k]))
            if tau <= leg / self.speed:
                s = tau * self.speed / max(leg, 1e-12)
                return np.asarray(c[k] + s * (c[k + 1] - c[k]), dtype=np.float64)
            tau -= leg / self.speed
        return np.asarray(c[-1], dtype=np.float64)


FUSION_SCENARIOS: dict[str, tuple[tuple[tuple[float, float], ...], ...]] = {
    "persons": (
        ((0.5, 0.0), (1.2, 18.0), (2.5, -15.0), (4.0, 20.0), (6.0, -10.0), (8.0, -14.0), (10.0, -4.0)),
    ),
    "radiator_only": (),
    "multi": (
        ((1.0, -20.0), (2.2, -12.0)),
        ((3.0, 15.0), (3.1, 16.0)),
        ((7.0, 2.0), (5.0, -2.0)),
    ),
}


def _person_prims(rig: SimRig, path: PersonPath, t: float, mats: Materials) -> list[Primitive]:
    c_l = path.center_at(t)
    c_w = rig.T_world_laser.apply(np.array([c_l[0], c_l[1], 0.0]))
    heading = float(np.arctan2(-c_l[1], -c_l[0])) + float(
        np.arctan2(rig.T_world_laser.R[1, 0], rig.T_world_laser.R[0, 0])
    )
    prims: list[Primitive] = list(person_primitives(float(c_w[0]), float(c_w[1]), heading, mats, path.spec))
    return prims


def person_truth(rig: SimRig, prims: Sequence[Primitive]) -> tuple[float, float]:
    """Noiseless range (m) and bearing (rad) from the laser origin to the nearest point of one person's body
    in the scan plane (the laser is level: the plane is horizontal at the laser's height)."""
    from lasertherm.sim.raycast import EllipticCylinder

    o = rig.T_world_laser.t
    best, best_pt = np.inf, None
    for p in prims:
        if isinstance(p, EllipticCylinder) and p.z0 <= o[2] <= p.z1:
            pts = p.outline(8192)
            dist = np.hypot(pts[:, 0] - o[0], pts[:, 1] - o[1])
            i = int(np.argmin(dist))
            if dist[i] < best:
                best, best_pt = float(dist[i]), pts[i]
    if best_pt is None:
        return float("inf"), float("nan")
    p_laser = rig.T_world_laser.inverse().apply(np.array([best_pt[0], best_pt[1], o[2]]))
    return best, float(np.arctan2(p_laser[1], p_laser[0]))


def simulate_fusion(
    rig: SimRig,
    *,
    scenario: str = "persons",
    seed: int = 0,
    paths: Sequence[PersonPath] | None = None,
    duration_s: float | None = None,
    radiator: bool = True,
    with_noir: bool = False,
    range_sigma: float | None = None,
    progress: bool = False,
) -> Session:
    """A fusion recording: persons walking in front of the rig (``scenario="persons"``: one person from 0.5
    to 10 m at bearings −15…+20°; ``"multi"``: three persons at once; ``"radiator_only"``: the empty room with
    the 55 °C radiator, which is in view in every scenario unless ``radiator=False``).

    The waypoints of the scenario are jittered by the seed (±2° bearing; ±3 % range except the first and
    the last). Truth rows per scan:
    ``n_persons`` whose nearest body point is inside the thermal image and seen by the laser,
    ``nearest_range_m`` (noiseless, laser origin to the nearest body point in the scan plane; NaN if none),
    ``nearest_bearing_deg``, ``n_persons_total``.
    """
    if range_sigma is not None:
        rig = rig.with_range_sigma(range_sigma)
    if paths is None:
        if scenario not in FUSION_SCENARIOS:
            raise InputError(
                f"unknown fusion scenario {scenario!r}; use one of {', '.join(FUSION_SCENARIOS)}"
            )
        rng_scene = np.random.default_rng([seed, 1])
        paths = []
        for wps in FUSION_SCENARIOS[scenario]:
            jittered = tuple(
                (
                    r * float(rng_scene.uniform(0.97, 1.03)) if 0 < k < len(wps) - 1 else r,
                    b + float(rng_scene.uniform(-2.0, 2.0)),
                )
                for k, (r, b) in enumerate(wps)
            )
            paths.append(PersonPath(jittered))
    rng = np.random.default_rng([seed, 2])
    mats = Materials()
    scene = build_room(mats, radiator=radiator)
    person_primitives(0.0, 0.0, 0.0, mats)  # register the materials
    for p in paths:
        person_primitives(0.0, 0.0, 0.0, mats, p.spec)
    duration = duration_s if duration_s is not None else max([p.duration() for p in paths] + [4.0])
    sensors = _Sensors.build(rig, scene, with_noir)
    static_key = "static" if not paths else None

    def dynamic_at(t: float) -> tuple[list[Primitive], Any]:
        prims: list[Primitive] = []
        for p in paths:
            prims += _person_prims(rig, p, t, mats)
        return prims, static_key

    session = Session("fusion", rig, seed=seed)
    cam = rig.thermal

    def hook(t: float, stamp: int, geom: BeamCast, dyn: list[Primitive]) -> None:
        ranges, bearings = [], []
        for p in paths:
            prims = _person_prims(rig, p, t, mats)
            r, b = person_truth(rig, prims)
            if not np.isfinite(r):
                continue
            p_laser = np.array([[r * np.cos(b), r * np.sin(b), 0.0]])
            p_camera = rig.T_camera_laser.apply(p_laser)
            uv = project_cv(cam, p_camera)[0]
            in_img = (
                p_camera[0, 2] > 0.05
                and -0.5 <= uv[0] <= cam.width - 0.5
                and -0.5 <= uv[1] <= cam.height - 0.5
            )
            i = int(np.round((b - rig.laser.angle_min) / rig.laser.angle_increment)) % rig.laser.n_beams
            seen = bool(geom.center_range[i] >= r - 0.05)
            if in_img and seen:
                ranges.append(r)
                bearings.append(b)
        k = int(np.argmin(ranges)) if ranges else -1
        session.truth_rows.append(
            {
                "stamp": stamp * 1e-9,
                "stamp_ns": stamp,
                "n_persons": len(ranges),
                "nearest_range_m": float(ranges[k]) if ranges else float("nan"),
                "nearest_bearing_deg": float(np.rad2deg(bearings[k])) if ranges else float("nan"),
                "n_persons_total": len(paths),
            }
        )

    _stream(session, sensors, duration, dynamic_at, rng, with_noir, progress, scan_hook=hook)
    truth = rig_truth(rig)
    truth.update({"kind": "fusion", "seed": seed, "scenario": scenario if paths is not None else "custom"})
    truth["radiator"] = bool(radiator)
    truth["persons"] = [
        {
            "waypoints_range_m_bearing_deg": [[float(r), float(b)] for r, b in p.waypoints],
            "speed": p.speed,
            "clothing_c": p.spec.clothing_c,
            "skin_c": p.spec.skin_c,
        }
        for p in paths
    ]
    truth["truth_csv_columns"] = [
        "stamp",
        "stamp_ns",
        "n_persons",
        "nearest_range_m",
        "nearest_bearing_deg",
        "n_persons_total",
    ]
    session.truth = truth
    return session
