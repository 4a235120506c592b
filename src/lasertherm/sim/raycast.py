"""Vectorised ray casting against the simulator's primitives (world frame, metres).

Every primitive answers ``intersect(o, d) -> (t, material)`` for ``M`` rays at once: ``o`` (M, 3) origins,
``d`` (M, 3) directions (any length; ``t`` is in units of ``|d|``, so unit directions give metres), ``t`` (M,)
the smallest ``t > EPS`` of a hit (``+inf`` for a miss) and ``material`` (M,) the material index of the hit
(``-1`` for a miss). Nothing here knows about cameras or lasers.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

EPS = 1e-9


def _miss(m: int) -> tuple[Array, IntArray]:
    return np.full(m, np.inf), np.full(m, -1, dtype=np.int64)


class Primitive(abc.ABC):
    """Abstract base: a surface with a material index."""

    material: int = 0

    @abc.abstractmethod
    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        """``(t, material)`` of the first hit of each ray (see the module docstring)."""

    @abc.abstractmethod
    def bounds(self) -> tuple[Array, Array]:
        """Axis-aligned bounding box ``(lo, hi)`` of the primitive, world frame."""


@dataclass
class Triangles(Primitive):
    """Double-sided flat triangles; ``vertices`` (T, 3, 3), ``materials`` (T,) (Möller–Trumbore)."""

    vertices: Array
    materials: IntArray

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        t_best, m_best = _miss(o.shape[0])
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        for k in range(self.vertices.shape[0]):
            v0, v1, v2 = self.vertices[k]
            e1, e2 = v1 - v0, v2 - v0
            # pvec = d x e2, det = pvec . e1
            px = dy * e2[2] - dz * e2[1]
            py = dz * e2[0] - dx * e2[2]
            pz = dx * e2[1] - dy * e2[0]
            det = px * e1[0] + py * e1[1] + pz * e1[2]
            sx, sy, sz = o[:, 0] - v0[0], o[:, 1] - v0[1], o[:, 2] - v0[2]
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                u = (sx * px + sy * py + sz * pz) * inv
                # q = s x e1
                qx = sy * e1[2] - sz * e1[1]
                qy = sz * e1[0] - sx * e1[2]
                qz = sx * e1[1] - sy * e1[0]
                v = (dx * qx + dy * qy + dz * qz) * inv
                t = (qx * e2[0] + qy * e2[1] + qz * e2[2]) * inv
            hit = (np.abs(det) > 1e-15) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > EPS) & (t < t_best)
            t_best = np.where(hit, t, t_best)
            m_best = np.where(hit, self.materials[k], m_best)
        return t_best, m_best

    def bounds(self) -> tuple[Array, Array]:
        v = self.vertices.reshape(-1, 3)
        return v.min(axis=0), v.max(axis=0)


@dataclass
class Box(Primitive):
    """Solid axis-aligned box ``lo <= p <= hi`` seen from outside (slab method)."""

    lo: Array
    hi: Array
    material: int = 0

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (self.lo - o) * inv
            t2 = (self.hi - o) * inv
        lo = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
        hi = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
        tmin = lo.max(axis=1)
        tmax = hi.min(axis=1)
        hit = (tmax >= tmin) & (tmin > EPS)
        return np.where(hit, tmin, np.inf), np.where(hit, self.material, -1).astype(np.int64)

    def bounds(self) -> tuple[Array, Array]:
        return np.asarray(self.lo, dtype=np.float64), np.asarray(self.hi, dtype=np.float64)


@dataclass
class RoomInterior(Primitive):
    """The inside of an axis-aligned room ``lo..hi``: a ray from inside hits the wall it leaves through.

    Materials: ``floor`` (z = lo), ``ceiling`` (z = hi), ``wall`` (the four walls)."""

    lo: Array
    hi: Array
    floor: int = 0
    ceiling: int = 0
    wall: int = 0

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        with np.errstate(divide="ignore", invalid="ignore"):
            t_exit = np.where(d > 0, (self.hi - o) / d, np.where(d < 0, (self.lo - o) / d, np.inf))
        t_exit = np.where(np.isnan(t_exit), np.inf, t_exit)
        axis = np.argmin(t_exit, axis=1)
        t = t_exit[np.arange(o.shape[0]), axis]
        mat = np.full(o.shape[0], self.wall, dtype=np.int64)
        mat[(axis == 2) & (d[:, 2] < 0)] = self.floor
        mat[(axis == 2) & (d[:, 2] > 0)] = self.ceiling
        ok = np.isfinite(t) & (t > EPS)
        return np.where(ok, t, np.inf), np.where(ok, mat, -1)

    def bounds(self) -> tuple[Array, Array]:
        return np.asarray(self.lo, dtype=np.float64), np.asarray(self.hi, dtype=np.float64)


@dataclass
class EllipticCylinder(Primitive):
    """Solid vertical elliptic cylinder: centre ``(cx, cy)``, semi-axes ``a`` (along ``yaw``) and ``b``,
    from ``z0`` to ``z1``, with flat caps."""

    cx: float
    cy: float
    a: float
    b: float
    yaw: float
    z0: float
    z1: float
    material: int = 0

    def _local(self, o: Array, d: Array) -> tuple[Array, Array, Array, Array]:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        ox, oy = o[:, 0] - self.cx, o[:, 1] - self.cy
        lx = (c * ox + s * oy) / self.a
        ly = (-s * ox + c * oy) / self.b
        dx = (c * d[:, 0] + s * d[:, 1]) / self.a
        dy = (-s * d[:, 0] + c * d[:, 1]) / self.b
        return lx, ly, dx, dy

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        lx, ly, dx, dy = self._local(o, d)
        A = dx * dx + dy * dy
        B = 2.0 * (lx * dx + ly * dy)
        C = lx * lx + ly * ly - 1.0
        disc = B * B - 4 * A * C
        t = np.full(o.shape[0], np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            for root in ((-B - sq) / (2 * A), (-B + sq) / (2 * A)):
                z = o[:, 2] + root * d[:, 2]
                ok = (root > EPS) & (z >= self.z0) & (z <= self.z1) & (root < t)
                t = np.where(ok, root, t)
            for zc in (self.z0, self.z1):
                tc = (zc - o[:, 2]) / d[:, 2]
                x, y = lx + tc * dx, ly + tc * dy
                ok = (tc > EPS) & (x * x + y * y <= 1.0) & (tc < t)
                t = np.where(ok, tc, t)
        hit = np.isfinite(t)
        return t, np.where(hit, self.material, -1).astype(np.int64)

    def bounds(self) -> tuple[Array, Array]:
        r = max(self.a, self.b)
        return np.array([self.cx - r, self.cy - r, self.z0]), np.array([self.cx + r, self.cy + r, self.z1])

    def nearest_distance_in_plane(self, x0: float, y0: float, z: float, n: int = 8192) -> float:
        """Distance (metres) from ``(x0, y0)`` to the nearest point of the cylinder's cross-section at
        height ``z`` (the horizontal ellipse), ``inf`` if the plane misses the cylinder."""
        if not self.z0 <= z <= self.z1:
            return float("inf")
        return float(np.min(np.hypot(*(self.outline(n) - np.array([x0, y0])).T)))

    def outline(self, n: int = 8192) -> Array:
        """(n, 2) points of the horizontal cross-section ellipse, world x, y."""
        phi = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        ex, ey = self.a * np.cos(phi), self.b * np.sin(phi)
        return np.stack([self.cx + c * ex - s * ey, self.cy + s * ex + c * ey], axis=1)


@dataclass
class Sphere(Primitive):
    """Solid sphere."""

    center: Array
    radius: float
    material: int = 0

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        oc = o - self.center
        A = np.einsum("ij,ij->i", d, d)
        B = 2.0 * np.einsum("ij,ij->i", oc, d)
        C = np.einsum("ij,ij->i", oc, oc) - self.radius**2
        disc = B * B - 4 * A * C
        t = np.full(o.shape[0], np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            for root in ((-B + sq) / (2 * A), (-B - sq) / (2 * A)):
                ok = (root > EPS) & (root < t)
                t = np.where(ok, root, t)
        return t, np.where(np.isfinite(t), self.material, -1).astype(np.int64)

    def bounds(self) -> tuple[Array, Array]:
        c = np.asarray(self.center, dtype=np.float64)
        return c - self.radius, c + self.radius


@dataclass
class CircleBoard(Primitive):
    """A flat rectangular board with a grid of circles (double-sided), its pose ``R``, ``t`` in the world.

    Board frame: circle ``(i, j)`` at ``(i * spacing, j * spacing, 0)``, ``i < cols``, ``j < rows``; the board
    spans ``[-margin, (cols - 1) * spacing + margin] x [-margin, (rows - 1) * spacing + margin]``.
    ``p_world = R p_board + t``."""

    R: Array
    t: Array
    rows: int
    cols: int
    spacing: float
    radius: float
    margin: float
    material: int = 0  # the board
    circle_material: int = 1

    def intersect(self, o: Array, d: Array) -> tuple[Array, IntArray]:
        R, t0 = self.R, self.t
        ox, oy, oz = o[:, 0] - t0[0], o[:, 1] - t0[1], o[:, 2] - t0[2]
        dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
        # board-frame coordinates: R^T (o - t), R^T d
        olz = ox * R[0, 2] + oy * R[1, 2] + oz * R[2, 2]
        dlz = dx * R[0, 2] + dy * R[1, 2] + dz * R[2, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -olz / dlz
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        x = px * R[0, 0] + py * R[1, 0] + pz * R[2, 0]
        y = px * R[0, 1] + py * R[1, 1] + pz * R[2, 1]
        s = self.spacing
        xmax = (self.cols - 1) * s + self.margin
        ymax = (self.rows - 1) * s + self.margin
        hit = (t > EPS) & (x >= -self.margin) & (x <= xmax) & (y >= -self.margin) & (y <= ymax)
        x = np.where(hit, x, 0.0)
        y = np.where(hit, y, 0.0)
        i = np.clip(np.rint(x / s), 0, self.cols - 1)
        j = np.clip(np.rint(y / s), 0, self.rows - 1)
        circle = (x - i * s) ** 2 + (y - j * s) ** 2 <= self.radius**2
        mat = np.where(circle, self.circle_material, self.material).astype(np.int64)
        return np.where(hit, t, np.inf), np.where(hit, mat, -1)

    def corners(self) -> Array:
        """(4, 3) board corners in the world."""
        m, s = self.margin, self.spacing
        xs = [-m, (self.cols - 1) * s + m]
        ys = [-m, (self.rows - 1) * s + m]
        pts = np.array([[x, y, 0.0] for x in xs for y in ys])
        return np.asarray(pts @ self.R.T + self.t, dtype=np.float64)

    def bounds(self) -> tuple[Array, Array]:
        c = self.corners()
        return c.min(axis=0), c.max(axis=0)


@dataclass
class Hits:
    """Result of :func:`cast`: ``t`` (M,) distance, ``material`` (M,), ``prim`` (M,) primitive index."""

    t: Array
    material: IntArray
    prim: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def cast(o: Array, d: Array, prims: Sequence[Primitive], prim_offset: int = 0) -> Hits:
    """Nearest hit of each ray among ``prims``; ``prim`` is ``prim_offset`` + index in ``prims`` (-1 miss)."""
    m = o.shape[0]
    t_best, m_best = _miss(m)
    p_best = np.full(m, -1, dtype=np.int64)
    if m == 0:
        return Hits(t_best, m_best, p_best)
    o = np.broadcast_to(o, d.shape) if o.shape != d.shape else o
    for k, prim in enumerate(prims):
        t, mat = prim.intersect(np.ascontiguousarray(o), d)
        better = t < t_best
        t_best = np.where(better, t, t_best)
        m_best = np.where(better, mat, m_best)
        p_best = np.where(better, prim_offset + k, p_best)
    return Hits(t_best, m_best, p_best)


def merge(a: Hits, b: Hits) -> Hits:
    """Per ray, the nearer of two hit sets."""
    better = b.t < a.t
    return Hits(
        np.where(better, b.t, a.t), np.where(better, b.material, a.material), np.where(better, b.prim, a.prim)
    )
