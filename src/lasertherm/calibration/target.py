"""The extrinsic calibration target: flat triangles (default: the V of two triangles at 150°).

Target frame of the default target (docs/extrinsics.md has a drawing): the hinge is the z axis,
from ``(0, 0, 0)`` (bottom) to ``(0, 0, height)`` (top); the V opens towards +x (towards the sensors, so
the apex is the farthest point of the scan). Wing ``k`` runs along ``d_k = (cos a, ±sin a, 0)`` with
``a = hinge_angle / 2``; each triangle is ``(hinge bottom, hinge top, outer vertex)`` with the outer
vertex at ``(gap + width)·d_k``, mid-height. The normals point out of the concave side (towards +x).
The triangle's outer edges are slanted to the horizontal scan plane, which fixes the scan's height
(Dong & Isler 2016). Any other set of triangles can be given in a target YAML (read and written by
:mod:`lasertherm.io.target_yaml`)::

    triangles:
      - [[x, y, z], [x, y, z], [x, y, z]]   # metres, target frame
      - ...
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Target:
    """Flat triangles in the target frame.

    Attributes:
        triangles: (T, 3, 3): ``triangles[k, j]`` is vertex ``j`` of triangle ``k``, metres, target frame.
        name: a label.
        temperature_c: nominal surface temperature of the heated plates (simulator, detection hints).
    """

    triangles: Array
    name: str = "target"
    temperature_c: float = 45.0

    def __post_init__(self) -> None:
        try:
            tri = np.array(self.triangles, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as err:
            raise InputError("target triangles must be lists of three [x, y, z] vertices (metres)") from err
        if tri.ndim != 3 or tri.shape[1:] != (3, 3) or tri.shape[0] < 1:
            raise InputError(
                f"target triangles must have shape (T, 3, 3) (T triangles of 3 [x, y, z]), got {tri.shape}"
            )
        if not np.all(np.isfinite(tri)):
            raise InputError("target triangles contain NaN or Inf")
        area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if np.any(area2 < 1e-6):
            raise InputError("a target triangle is degenerate (its vertices are collinear or repeated)")
        if np.max(np.abs(tri)) > 20:
            raise InputError("target vertices must be in metres (a coordinate exceeds 20 m)")
        tri.setflags(write=False)
        object.__setattr__(self, "triangles", tri)

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def normals(self) -> Array:
        """(T, 3) unit normals ``(v1 - v0) × (v2 - v0)``, normalised, target frame."""
        tri = self.triangles
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return np.asarray(n / np.linalg.norm(n, axis=1, keepdims=True), dtype=np.float64)

    def plane_offsets(self) -> Array:
        """(T,) ``d`` of each plane ``n · p = d`` (target frame)."""
        return np.asarray(np.einsum("ij,ij->i", self.normals(), self.triangles[:, 0]), dtype=np.float64)

    def edges(self) -> Array:
        """(T, 3, 2, 3): edge ``e`` of triangle ``k`` runs from ``edges[k, e, 0]`` to ``edges[k, e, 1]``.

        Edge ``e`` joins vertex ``e`` and vertex ``(e + 1) % 3``."""
        tri = self.triangles
        return np.stack([np.stack([tri[:, e], tri[:, (e + 1) % 3]], axis=1) for e in range(3)], axis=1)

    def vertices(self) -> Array:
        """(3T, 3) all vertices, triangle by triangle."""
        return self.triangles.reshape(-1, 3).copy()

    def size(self) -> float:
        """Largest distance between two vertices, metres."""
        v = self.vertices()
        return float(np.max(np.linalg.norm(v[:, None] - v[None], axis=2)))

    def opening_angle(self) -> float:
        """For two triangles: the inside angle of the V (radians), ``π - ∠(n0, n1)`` with both normals
        pointing out of the concave side; NaN for other counts."""
        if self.n_triangles != 2:
            return float("nan")
        n = self.normals()
        return float(np.pi - np.arccos(np.clip(float(n[0] @ n[1]), -1.0, 1.0)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "temperature_c": float(self.temperature_c),
            "triangles": [[[float(c) for c in v] for v in t] for t in self.triangles],
        }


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
        # order the vertices so that the normal points out of the concave side (towards +x)
        tri = [bottom, outer, top] if sign > 0 else [bottom, top, outer]
        tris.append(tri)
    return Target(np.array(tris), name=f"V {hinge_angle_deg:g} deg")


def target_from_dict(data: dict[str, Any], source: str = "<dict>") -> Target:
    if "triangles" not in data:
        raise InputError(f"target file {source!r} lacks 'triangles:' (a list of triangles of 3 [x, y, z])")
    temp = data.get("temperature_c", 45.0)
    if isinstance(temp, bool) or not isinstance(temp, int | float) or not -300 < temp < 10_000:
        raise InputError(f"target file {source!r}: temperature_c must be a number (°C)")
    return Target(data["triangles"], str(data.get("name", "target")), float(temp))
