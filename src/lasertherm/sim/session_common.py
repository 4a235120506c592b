"""What every simulated session shares: the :class:`Session` container, the topic names (:data:`TOPICS`),
the rig part of the truth (:func:`rig_truth`), message stamps at a sensor's rate, the renderers of one
static scene (:class:`_Sensors`) and the stream of scans, thermal and NoIR frames over a session
(:func:`_stream`, noiseless renders memoised per still pose). The session kinds are in
:mod:`.session_extrinsics`, :mod:`.session_intrinsics` and :mod:`.session_fusion`; :mod:`.sessions`
re-exports them all.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.target import Target
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import Image, LaserScan, ThermalFrame
from lasertherm.sim.frames import laser_spots_laser, noir_frame, stripe_spots, thermal_frame
from lasertherm.sim.raycast import Primitive
from lasertherm.sim.render import BeamCast, CameraRenderer, LaserRenderer
from lasertherm.sim.rig import SimRig
from lasertherm.sim.scene import (
    BoardSpec,
    Scene,
)

Array = npt.NDArray[np.float64]
K = TypeVar("K")

TOPICS = {
    "scan": "/scan",
    "thermal": "/thermal/image_raw",
    "thermal_info": "/thermal/camera_info",
    "noir": "/noir/image_raw",
    "noir_info": "/noir/camera_info",
}


@dataclass
class Session:
    """A simulated recording held in memory.

    Attributes:
        kind: ``"extrinsics"``, ``"intrinsics"`` or ``"fusion"``.
        rig: the rig that recorded it (true cameras and transforms).
        scans, thermal, noir: the messages, each in stamp order.
        truth: YAML-able mapping (``T_camera_laser`` 4×4 nested list, ``T_noir_laser``, ``intrinsics``,
            and per session kind ``poses`` / ``views`` / ``persons``), see docs/simulator.md.
        truth_rows: fusion: one row per scan (``stamp``, ``stamp_ns``, ``n_persons``, ``nearest_range_m``,
            ``nearest_bearing_deg``, ``n_persons_total``); empty for the other kinds.
        target: the calibration target (extrinsics), board: the circle grid (intrinsics).
    """

    kind: str
    rig: SimRig
    scans: list[LaserScan] = field(default_factory=list)
    thermal: list[ThermalFrame] = field(default_factory=list)
    noir: list[Image] = field(default_factory=list)
    truth: dict[str, Any] = field(default_factory=dict)
    truth_rows: list[dict[str, Any]] = field(default_factory=list)
    target: Target | None = None
    board: BoardSpec | None = None
    seed: int = 0


# ---- helpers ---------------------------------------------------------------------------------------


def _matrix_list(T: RigidTransform) -> list[list[float]]:
    return [[float(v) for v in row] for row in T.matrix]


def _camera_truth(cam: CameraModel) -> dict[str, Any]:
    return {
        "width": cam.width,
        "height": cam.height,
        "distortion_model": cam.distortion_model,
        "K": [[float(v) for v in row] for row in cam.K],
        "D": [float(v) for v in cam.D],
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
    }


def rig_truth(rig: SimRig) -> dict[str, Any]:
    """The rig part of a session's truth mapping."""
    rvec, tvec = rig.T_camera_laser.as_rvec_tvec()
    return {
        "T_camera_laser": _matrix_list(rig.T_camera_laser),
        "rvec_camera_laser": [float(v) for v in rvec],
        "tvec_camera_laser": [float(v) for v in tvec],
        "T_noir_laser": _matrix_list(rig.T_noir_laser),
        "T_camera_noir": _matrix_list(rig.T_camera_laser @ rig.T_noir_laser.inverse()),
        "T_world_laser": _matrix_list(rig.T_world_laser),
        "intrinsics": {"thermal": _camera_truth(rig.thermal), "noir": _camera_truth(rig.noir)},
        "laser": {
            "n_beams": rig.laser.n_beams,
            "rate_hz": rig.laser.rate_hz,
            "range_sigma": rig.laser.range_sigma,
            "range_max": rig.laser.range_max,
            "sub_rays": rig.laser.sub_rays,
        },
        "thermal": {
            "rate_hz": rig.thermal_spec.rate_hz,
            "netd_k": rig.thermal_spec.netd_k,
            "blur_sigma_px": rig.thermal_spec.blur_sigma_px,
            "encoding": "mono16 optris (degC = raw / 10 - 100)",
        },
        "noir": {"rate_hz": rig.noir_spec.rate_hz, "stripe_sigma_px": rig.noir_spec.stripe_sigma_px},
        "topics": dict(TOPICS),
    }


def _stamps(rig: SimRig, duration_s: float, rate_hz: float, offset_s: float) -> list[tuple[float, int]]:
    """(time since start s, stamp_ns) at ``rate_hz`` over ``[0, duration_s]``, starting at ``offset_s``."""
    n = int(np.floor((duration_s - offset_s) * rate_hz + 1e-9)) + 1 if duration_s >= offset_s else 0
    out = []
    for i in range(n):
        t = offset_s + i / rate_hz
        out.append((t, rig.stamp0_ns + round(t * 1e9)))
    return out


def _progress(items: Sequence[K], desc: str, enabled: bool) -> Iterable[K]:
    if not enabled:
        return items
    from tqdm import tqdm

    bar: Iterable[K] = tqdm(items, desc=desc, unit="msg", leave=False)
    return bar


class _Cache:
    """Memoise noiseless renders by a key (still pose index); ``None`` keys are not stored."""

    def __init__(self) -> None:
        self.store: dict[Any, Any] = {}

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        if key is None:
            return make()
        if key not in self.store:
            self.store[key] = make()
        return self.store[key]


@dataclass
class _Sensors:
    """Renderers of one static scene for the rig."""

    rig: SimRig
    scene: Scene
    laser: LaserRenderer
    thermal: CameraRenderer
    noir: CameraRenderer | None
    noir_ambient_dn: float

    @classmethod
    def build(
        cls, rig: SimRig, scene: Scene, with_noir: bool, noir_ambient_dn: float | None = None
    ) -> _Sensors:
        mats = scene.materials
        laser = LaserRenderer(rig.laser, rig.T_world_laser, scene.static, mats.table("reflectivity"))
        thermal = CameraRenderer(
            rig.thermal,
            rig.T_world_camera,
            scene.static,
            mats.table("temperature_c"),
            rig.thermal_spec.supersample,
        )
        amb = rig.noir_spec.ambient_dn if noir_ambient_dn is None else noir_ambient_dn
        noir = (
            CameraRenderer(
                rig.noir,
                rig.T_world_noir,
                scene.static,
                mats.table("albedo") * amb,
                rig.noir_spec.supersample,
            )
            if with_noir
            else None
        )
        return cls(rig, scene, laser, thermal, noir, amb)

    def noir_image(
        self,
        dynamic: Sequence[Primitive],
        geom: BeamCast | None,
        rng: np.random.Generator,
        stamp_ns: int,
        ambient: Array | None = None,
    ) -> Image:
        assert self.noir is not None
        rig = self.rig
        amb = self.noir.render(dynamic) if ambient is None else ambient
        if geom is None:
            spots, wts = np.zeros((0, 3)), np.zeros(0)
        else:
            p_laser, ok = laser_spots_laser(geom, rig.laser)
            vis = np.zeros(ok.size, dtype=bool)
            idx = np.nonzero(ok)[0]
            # only the spots that can be in the NoIR image are tested for visibility
            p_noir = rig.T_noir_laser.apply(p_laser[idx])
            cand = idx[p_noir[:, 2] > 0.05]
            if cand.size:
                vis[cand] = self.noir.visible(rig.T_world_laser.apply(p_laser[cand]), dynamic)
            spots, wts = stripe_spots(
                geom, rig.laser, rig.T_noir_laser, vis, self.scene.materials.table("reflectivity")
            )
        return noir_frame(amb, rig.noir, rig.noir_spec, rng, stamp_ns, spots, wts)


def _render_fn(renderer: CameraRenderer, dyn: list[Primitive], n: int | None) -> Callable[[], Array]:
    def make() -> Array:
        return renderer.render(dyn, n)

    return make


def _stream(
    session: Session,
    sensors: _Sensors,
    duration: float,
    dynamic_at: Callable[[float], tuple[list[Primitive], Any]],
    rng: np.random.Generator,
    with_noir: bool,
    progress: bool,
    scan_hook: Callable[[float, int, BeamCast, list[Primitive]], None] | None = None,
) -> None:
    """Scans, thermal and NoIR frames over ``duration`` seconds; noiseless renders memoised per key."""
    rig = sensors.rig
    geo_cache, th_cache, nr_cache = _Cache(), _Cache(), _Cache()

    def geometry(dyn: list[Primitive], key: Any) -> BeamCast:
        result: BeamCast = geo_cache.get(key, lambda: sensors.laser.geometry(dyn))
        return result

    for t, stamp in _progress(_stamps(rig, duration, rig.laser.rate_hz, 0.0), "scans", progress):
        dyn, key = dynamic_at(t)
        geom = geometry(dyn, key)
        session.scans.append(sensors.laser.scan(geom, stamp, rng))
        if scan_hook is not None:
            scan_hook(t, stamp, geom, dyn)
    for t, stamp in _progress(_stamps(rig, duration, rig.thermal_spec.rate_hz, 0.013), "thermal", progress):
        dyn, key = dynamic_at(t)
        values = th_cache.get(key, _render_fn(sensors.thermal, dyn, None if key is not None else 4))
        session.thermal.append(thermal_frame(values, rig.thermal_spec, rng, stamp))
    if with_noir and sensors.noir is not None:
        for t, stamp in _progress(_stamps(rig, duration, rig.noir_spec.rate_hz, 0.007), "noir", progress):
            dyn, key = dynamic_at(t)
            amb = nr_cache.get(key, _render_fn(sensors.noir, dyn, None if key is not None else 2))
            session.noir.append(sensors.noir_image(dyn, geometry(dyn, key), rng, stamp, amb))
