"""The scan's V placed on the target: its apex on the hinge, its ends on the outer edges.

:func:`hinge_segment` / :func:`outer_edges` (target frame, metres), :func:`place_on_edges` (the positions on
the hinge and the two outer edges whose mutual distances match the scan's apex and end points: three
unknown edge parameters), :func:`fits_target` (step 6: V-like clutter of the wrong size is refused). Used by
the target method's initial estimate too (:mod:`lasertherm.calibration.extrinsics`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features.observation import VObservation
from lasertherm.calibration.target import Target

Array = npt.NDArray[np.float64]


def hinge_segment(target: Target) -> Array:
    """(2, 3) the hinge axis of a two-plate target (where the planes meet), from its lowest to its highest
    point over the target's vertices, target frame (:meth:`Target.hinge_segment`)."""
    return target.hinge_segment()


def outer_edges(target: Target) -> list[list[Array]]:
    """Per plate, its outer edges (the edges other than the hinge-side one) as (2, 3) end points."""
    return [list(target.outer_edges(k)) for k in range(2)]


_EPS3 = 1e-9 * np.eye(3)


def place_on_edges(
    apex: Array,
    ends: list[Array],
    hinge: Array,
    edges: list[Array],
    rel_tol: float = 0.01,
    abs_tol: float = 0.003,
) -> list[tuple[Array, Array, Array]]:
    """Place the scan's apex on the hinge line and its two end points on two given edges so that their
    mutual distances match the laser's (three unknowns: one parameter per line).

    Args:
        apex, ends: laser-frame points (3,).
        hinge: (2, 3) two points of the hinge line; edges: two (2, 3) edges (one per wing), target frame.
    Returns:
        Every solution ``(apex_t, end0_t, end1_t)`` (target frame) with the points within the segments.
    """
    d = np.array(
        [
            float(np.linalg.norm(ends[0] - apex)),
            float(np.linalg.norm(ends[1] - apex)),
            float(np.linalg.norm(ends[1] - ends[0])),
        ]
    )
    h0, h1 = hinge
    base = np.stack([h0, edges[0][0], edges[1][0]])
    span = np.stack([h1 - h0, edges[0][1] - edges[0][0], edges[1][1] - edges[1][0]])
    ia = np.array([1, 2, 2])
    ib = np.array([0, 0, 1])
    rows = np.arange(3)

    def residual_jac(z: Array) -> tuple[Array, Array]:
        """Residuals ``|P_a - P_b| - d`` of the pairs (end0, apex), (end1, apex), (end1, end0) and their
        Jacobian by the three line parameters."""
        P = base + z[:, None] * span
        diff = P[ia] - P[ib]
        n = np.sqrt(np.sum(diff * diff, axis=1))
        r = n - d
        g = diff / np.maximum(n, 1e-12)[:, None]
        J = np.zeros((3, 3))
        J[rows, ia] = np.sum(g * span[ia], axis=1)
        J[rows, ib] = -np.sum(g * span[ib], axis=1)
        return r, J

    out: list[tuple[Array, Array, Array]] = []
    tol = rel_tol * max(d[0], d[1]) + abs_tol
    for z0 in ([0.5, 0.5, 0.5], [0.25, 0.3, 0.3], [0.75, 0.7, 0.7]):
        z = np.array(z0, dtype=np.float64)
        r = np.zeros(3)
        for _ in range(30):
            r, J = residual_jac(z)
            try:
                step = np.linalg.solve(J.T @ J + _EPS3, -J.T @ r)
            except np.linalg.LinAlgError:
                break
            z = np.clip(z + step, -0.1, 1.1)
            if float(np.max(np.abs(step))) < 1e-10:
                break
        r, _ = residual_jac(z)
        if float(np.max(np.abs(r))) < tol:
            P = base + z[:, None] * span
            cand = (P[0], P[1], P[2])
            if not any(np.linalg.norm(c[0] - cand[0]) < 1e-3 for c in out):
                out.append(cand)
    return out


def fits_target(v: VObservation, target: Target, rel_tol: float = 0.03, abs_tol: float = 0.01) -> bool:
    """True if the V's apex and end points can lie on the target's hinge and outer edges (either wing on
    either triangle) with the laser's mutual distances: rejects V-like clutter of the wrong size."""
    if not target.is_v():
        return True
    hinge = hinge_segment(target)
    oe = outer_edges(target)
    ends = [v.wings[0].end_laser, v.wings[1].end_laser]
    for a0, a1 in ((0, 1), (1, 0)):
        for e0 in oe[a0]:
            for e1 in oe[a1]:
                if place_on_edges(v.apex_laser, ends, hinge, [e0, e1], rel_tol, abs_tol):
                    return True
    return False
