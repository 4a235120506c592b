"""The extrinsic calibration target: flat convex plates (default: the V of two triangles at 150°).

A target is a set of flat convex plates (polygons) in the target frame, metres. Nothing about it depends on
how the file lists it: the plates are put into a canonical order (by their centroids), each plate's
vertices into the cyclic order of its convex outline, and for a V of two plates each plate's normal points
out of the concave side (towards the other plate: the side that faces the sensors), so the opening angle,
the hinge, the plates' hinge-side and outer edges all come from the geometry — never from vertex winding or
plate order. Two files listing the same plates in any order give the identical :class:`Target` (bit for bit).

Target frame of the default target (docs/extrinsics.md has a drawing): the hinge is the z axis, from
``(0, 0, 0)`` (bottom) to ``(0, 0, height)`` (top); the V opens towards +x (towards the sensors, so the
apex is the farthest point of the scan). Wing ``k`` runs along ``d_k = (cos a, ±sin a, 0)`` with
``a = hinge_angle / 2``; each triangle is ``(hinge bottom, hinge top, outer vertex)`` with the outer
vertex at ``(gap + width)·d_k``, mid-height. The plates' outer edges are slanted to the horizontal scan
plane, which fixes the scan's height (Dong & Isler 2016). Any other target is given in a target YAML (read
and written by :mod:`lasertherm.io.target_yaml`)::

    plates:                                  # any convex polygon per plate, vertices in any order
      - [[x, y, z], [x, y, z], [x, y, z], ...]   # metres, target frame
      - ...
    triangles:                               # the older form: three vertices per plate
      - [[x, y, z], [x, y, z], [x, y, z]]

Measured targets are never exact: a vertex up to :data:`MAX_OFF_PLANE` off its plate's best-fit plane is
accepted (with a warning in :attr:`Target.warnings` above :data:`WARN_OFF_PLANE`); the plate is the
vertices projected onto that plane.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError

Array = npt.NDArray[np.float64]

#: vertices farther than this from their plate's plane are refused (metres)
MAX_OFF_PLANE = 0.002
#: vertices farther than this from their plate's plane are reported in :attr:`Target.warnings` (metres)
WARN_OFF_PLANE = 0.0002


def _plane(poly: Array) -> tuple[Array, Array]:
    """Best-fit plane of the points (n, 3): ``(centroid, unit normal)`` (normal sign not fixed)."""
    c = poly.mean(axis=0)
    _, _, vt = np.linalg.svd(poly - c)
    return c, vt[2] / np.linalg.norm(vt[2])


def _canonical_polygon(poly: Array, normal: Array, k: int) -> Array:
    """The convex polygon's vertices in counter-clockwise order seen against ``normal`` (i.e. looking from the
    side ``normal`` points to), starting at the vertex with the largest rounded ``(x, y, z)``. Raises
    InputError for a non-convex or degenerate polygon."""
    c = poly.mean(axis=0)
    u = poly[int(np.argmax(np.linalg.norm(poly - c, axis=1)))] - c
    u = u / np.linalg.norm(u)
    v = np.cross(normal, u)
    ang = np.arctan2((poly - c) @ v, (poly - c) @ u)
    ring = poly[np.argsort(ang, kind="stable")]
    n = ring.shape[0]
    e = np.roll(ring, -1, axis=0) - ring
    turn = np.einsum("ij,j->i", np.cross(e, np.roll(e, -1, axis=0)), normal)
    scale = float(np.max(np.linalg.norm(e, axis=1))) ** 2
    if np.any(turn < -1e-6 * scale):
        raise InputError(
            f"target plate {k} is not convex (list the corners of a convex plate; split other shapes into "
            "convex plates)"
        )
    if np.any(np.linalg.norm(e, axis=1) < 1e-4):
        raise InputError(f"target plate {k} has two vertices closer than 0.1 mm (a repeated vertex)")
    keys = [tuple(np.round(p, 9)) for p in ring]
    start = max(range(n), key=lambda i: keys[i])
    return np.roll(ring, -start, axis=0)


@dataclass(frozen=True, init=False)
class Target:
    """Flat convex plates in the target frame (canonical order; see the module doc).

    Attributes:
        plates: per plate ``(n_k, 3)`` vertices, metres, target frame, cyclic order of the convex outline.
        name: a label.
        temperature_c: nominal surface temperature of the heated plates (simulator, detection hints).
        warnings: notes on the geometry (vertices off their plate's plane), one line each.
    """

    plates: tuple[Array, ...]
    name: str
    temperature_c: float
    warnings: tuple[str, ...] = field(default=())

    def __init__(self, plates: Any, name: str = "target", temperature_c: float = 45.0) -> None:
        if isinstance(plates, np.ndarray):
            plates = list(plates)
        try:
            polys = [np.array(p, dtype=np.float64) for p in plates]
        except (TypeError, ValueError, OverflowError) as err:
            raise InputError("target plates must be lists of [x, y, z] vertices (metres)") from err
        if not polys:
            raise InputError("the target has no plates (give at least one list of [x, y, z] vertices)")
        for k, p in enumerate(polys):
            if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
                raise InputError(
                    f"target plate {k} must be a list of at least three [x, y, z] vertices, got shape "
                    f"{p.shape}"
                )
            if not np.all(np.isfinite(p)):
                raise InputError("target vertices contain NaN or Inf")
        big = max(float(np.max(np.abs(p))) for p in polys)
        if big > 20:
            size = max(float(np.ptp(np.concatenate(polys), axis=0).max()), big)
            if 20 <= size <= 20_000:
                raise InputError(
                    f"target vertices look like millimetres (the target spans {size:.0f} units); give them "
                    "in metres (divide every coordinate by 1000)"
                )
            raise InputError("target vertices must be in metres (a coordinate exceeds 20 m)")
        notes: list[str] = []
        planes = []
        for k, p in enumerate(polys):
            c, n = _plane(p)
            extent = float(np.max(np.linalg.norm(p - c, axis=1)))
            off = np.abs((p - c) @ n)
            # degenerate: collinear or repeated vertices
            sv = np.linalg.svd(p - c, compute_uv=False)
            if extent < 1e-3 or sv[1] < 1e-3 * max(sv[0], 1e-12) or sv[1] < 1e-4:
                raise InputError(f"target plate {k} is degenerate (its vertices are collinear or repeated)")
            if float(off.max()) > MAX_OFF_PLANE:
                raise InputError(
                    f"target plate {k} is not flat: a vertex is {1000 * off.max():.1f} mm off the plate's "
                    f"plane (at most {1000 * MAX_OFF_PLANE:g} mm is accepted); check the measured vertices"
                )
            if float(off.max()) > WARN_OFF_PLANE:
                notes.append(
                    f"target plate {k}: a vertex is {1000 * off.max():.1f} mm off the plate's plane (the "
                    "plate is taken as the vertices projected onto their best-fit plane)"
                )
            planes.append((c, n))
        # orient: for a V of two plates, each normal towards the other plate (out of the concave side)
        cents = [c for c, _ in planes]
        normals = []
        for k, (c, n) in enumerate(planes):
            if len(planes) == 2:
                s = float(n @ (cents[1 - k] - c))
                if abs(s) < 1e-9:  # coplanar plates: any fixed sign (refused where a V is needed)
                    s = float(n @ np.array([1.0, 1e-3, 1e-6]))
            else:
                p = polys[k]
                s = float(n @ np.cross(p[1] - p[0], p[2] - p[0]))  # winding (no geometry to decide by)
            normals.append(n if s >= 0 else -n)
        # project onto the plane, canonical vertex order, canonical plate order
        rings = []
        for k, (p, (c, _), n) in enumerate(zip(polys, planes, normals, strict=True)):
            off = (p - c) @ n
            flat = p - np.outer(off, n) if float(np.max(np.abs(off))) > 1e-9 else p
            rings.append(_canonical_polygon(flat, n, k))
        order = sorted(range(len(rings)), key=lambda k: tuple(-np.round(rings[k].mean(axis=0), 9)))
        out = []
        for k in order:
            r = np.ascontiguousarray(rings[k])
            r.setflags(write=False)
            out.append(r)
        object.__setattr__(self, "plates", tuple(out))
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "temperature_c", float(temperature_c))
        object.__setattr__(self, "warnings", tuple(notes))

    # ---- plates, triangles ---------------------------------------------------------------------------------

    @property
    def n_plates(self) -> int:
        return len(self.plates)

    @property
    def triangles(self) -> Array:
        """(T, 3, 3) the plates as triangles (fan triangulation of each convex plate, plate by plate)."""
        tris = [np.stack([p[0], p[i], p[i + 1]]) for p in self.plates for i in range(1, p.shape[0] - 1)]
        return np.asarray(np.stack(tris), dtype=np.float64)

    @property
    def triangle_plate(self) -> npt.NDArray[np.int64]:
        """(T,) the plate of each row of :attr:`triangles`."""
        return np.concatenate([np.full(p.shape[0] - 2, k, np.int64) for k, p in enumerate(self.plates)])

    @property
    def n_triangles(self) -> int:
        return int(sum(p.shape[0] - 2 for p in self.plates))

    def normals(self) -> Array:
        """(P, 3) unit plate normals; for a V of two plates each points out of the concave side (the side
        that faces the sensors), otherwise by the vertex winding."""
        out = []
        for p in self.plates:
            n = np.zeros(3)
            for i in range(1, p.shape[0] - 1):
                n += np.cross(p[i] - p[0], p[i + 1] - p[0])
            out.append(n / np.linalg.norm(n))
        return np.asarray(np.stack(out), dtype=np.float64)

    def plane_offsets(self) -> Array:
        """(P,) ``d`` of each plane ``n · p = d`` (target frame)."""
        n = self.normals()
        return np.array([float(n[k] @ p.mean(axis=0)) for k, p in enumerate(self.plates)])

    def plate_edges(self, k: int) -> Array:
        """(n_k, 2, 3): edge ``e`` of plate ``k`` runs from vertex ``e`` to vertex ``(e + 1) % n_k``."""
        p = self.plates[k]
        return np.stack([p, np.roll(p, -1, axis=0)], axis=1)

    def vertices(self) -> Array:
        """(V, 3) all vertices, plate by plate."""
        return np.concatenate(self.plates).copy()

    def size(self) -> float:
        """Largest distance between two vertices, metres."""
        v = self.vertices()
        return float(np.max(np.linalg.norm(v[:, None] - v[None], axis=2)))

    # ---- the V: hinge, opening, hinge-side and outer edges -------------------------------------------------

    def is_v(self) -> bool:
        """Two plates that are not coplanar (angle between the planes above 2°)."""
        if self.n_plates != 2:
            return False
        n = self.normals()
        return bool(float(np.linalg.norm(np.cross(n[0], n[1]))) > np.sin(np.deg2rad(2.0)))

    def opening_angle(self) -> float:
        """For two plates: the inside angle of the V (radians), ``π - ∠(n0, n1)`` with both normals out of
        the concave side; NaN for other counts."""
        if self.n_plates != 2:
            return float("nan")
        n = self.normals()
        return float(np.pi - np.arccos(np.clip(float(n[0] @ n[1]), -1.0, 1.0)))

    def hinge_line(self) -> tuple[Array, Array]:
        """``(p0, axis)``: the line where the two plates' planes meet; ``p0`` is the point of the line nearest
        the vertices' centroid, ``axis`` a unit direction (towards increasing target z where it has one)."""
        n = self.normals()
        d = self.plane_offsets()
        axis = np.cross(n[0], n[1])
        axis = axis / np.linalg.norm(axis)
        if axis[2] < 0 or (axis[2] == 0 and axis[1] < 0):
            axis = -axis
        c = self.vertices().mean(axis=0)
        A = np.stack([n[0], n[1], axis])
        p0 = np.linalg.solve(A, np.array([d[0], d[1], float(axis @ c)]))
        return p0, axis

    def hinge_segment(self) -> Array:
        """(2, 3) the hinge line from its lowest to its highest point over the target's vertices."""
        p0, axis = self.hinge_line()
        s = (self.vertices() - p0) @ axis
        return np.stack([p0 + s.min() * axis, p0 + s.max() * axis])

    def hinge_distances(self, k: int) -> Array:
        """(n_k,) distance of each vertex of plate ``k`` from the hinge line, metres."""
        p0, axis = self.hinge_line()
        return np.asarray(np.linalg.norm(np.cross(self.plates[k] - p0, axis), axis=1), dtype=np.float64)

    def hinge_edge(self, k: int) -> int:
        """Index (of :meth:`plate_edges`) of plate ``k``'s hinge-side edge: the edge nearest the hinge line
        (mean distance of its two ends)."""
        dist = self.hinge_distances(k)
        return int(np.argmin(dist + np.roll(dist, -1)))

    def outer_edges(self, k: int) -> Array:
        """(n_k - 1, 2, 3) the edges of plate ``k`` other than its hinge-side edge."""
        e = self.plate_edges(k)
        h = self.hinge_edge(k)
        return np.asarray(np.delete(e, h, axis=0), dtype=np.float64)

    def plate_gap(self, k: int) -> float:
        """Largest distance of plate ``k``'s hinge-side edge from the hinge line (0 for plates that reach it),
        metres."""
        dist = self.hinge_distances(k)
        h = self.hinge_edge(k)
        return float(max(dist[h], dist[(h + 1) % dist.size]))

    def to_dict(self) -> dict[str, Any]:
        key = "triangles" if all(p.shape[0] == 3 for p in self.plates) else "plates"
        return {
            "name": self.name,
            "temperature_c": float(self.temperature_c),
            key: [[[float(c) for c in v] for v in p] for p in self.plates],
        }

    def scaled(self, factor: float) -> Target:
        """The same target with every coordinate multiplied by ``factor``."""
        return Target([p * factor for p in self.plates], self.name, self.temperature_c)


def default_target(
    hinge_angle_deg: float = 150.0, height: float = 0.8, width: float = 0.5, gap: float = 0.0
) -> Target:
    """The V target: two triangles hinged along the z axis at ``hinge_angle_deg`` (inside angle).

    Args:
        hinge_angle_deg: inside angle of the V, degrees (the paper: 150°).
        height: hinge length, metres.
        width: distance from the hinge to each outer vertex, metres.
        gap: distance of each plate's hinge edge from the hinge axis (a slit at the apex), metres.
    """
    if not 20.0 <= hinge_angle_deg <= 179.0:
        raise InputError("hinge angle must be between 20 and 179 degrees")
    a = np.deg2rad(hinge_angle_deg) / 2.0
    tris = []
    for sign in (1.0, -1.0):
        d = np.array([np.cos(a), sign * np.sin(a), 0.0])
        bottom = gap * d
        top = gap * d + np.array([0.0, 0.0, height])
        outer = (gap + width) * d + np.array([0.0, 0.0, height / 2.0])
        tris.append([bottom, outer, top])
    return Target(np.array(tris), name=f"V {hinge_angle_deg:g} deg")


def turned_right_triangles(
    hinge_angle_deg: float = 150.0,
    height: float = 0.8,
    width: float = 0.5,
    gap: float = 0.0,
    widths: tuple[float, float] | None = None,
) -> Target:
    """Two right-triangle plates hinged along the z axis and turned against each other: plate 0 has its
    horizontal edge at the bottom, plate 1 at the top (seen from the front: a parallelogram whose diagonal is
    the hinge). ``gap``: each plate's distance from the hinge line; ``widths`` overrides ``width`` per
    plate (asymmetric plates)."""
    if not 20.0 <= hinge_angle_deg <= 179.0:
        raise InputError("hinge angle must be between 20 and 179 degrees")
    a = np.deg2rad(hinge_angle_deg) / 2.0
    w0, w1 = widths or (width, width)
    plates = []
    for sign, w, z_outer in ((1.0, w0, 0.0), (-1.0, w1, height)):
        d = np.array([np.cos(a), sign * np.sin(a), 0.0])
        bottom = gap * d
        top = gap * d + np.array([0.0, 0.0, height])
        outer = (gap + w) * d + np.array([0.0, 0.0, z_outer])
        plates.append([bottom, outer, top])
    return Target(plates, name=f"turned right triangles {hinge_angle_deg:g} deg")


def target_from_dict(data: dict[str, Any], source: str = "<dict>") -> Target:
    """A target from a parsed YAML mapping (``plates:`` or ``triangles:``, metres)."""
    has_p, has_t = "plates" in data, "triangles" in data
    if has_p and has_t:
        raise InputError(f"target file {source!r} has both 'plates:' and 'triangles:'; keep one of them")
    if not (has_p or has_t):
        raise InputError(
            f"target file {source!r} lacks 'plates:' (a list of plates, each a list of [x, y, z] vertices, "
            "metres) or 'triangles:'"
        )
    plates = data["plates"] if has_p else data["triangles"]
    if not isinstance(plates, list) or not all(isinstance(p, list) for p in plates):
        raise InputError(f"target file {source!r}: plates must be lists of [x, y, z] vertices (metres)")
    if has_t and any(len(p) != 3 for p in plates):
        raise InputError(
            f"target file {source!r}: every entry of 'triangles:' needs 3 vertices (use 'plates:' for other "
            "polygons); wrong shape"
        )
    temp = data.get("temperature_c", 45.0)
    if isinstance(temp, bool) or not isinstance(temp, int | float) or not -300 < temp < 10_000:
        raise InputError(f"target file {source!r}: temperature_c must be a number (°C)")
    return Target(plates, str(data.get("name", "target")), float(temp))
