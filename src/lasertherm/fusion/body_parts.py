"""The parts of one person in the thermal image joined (:func:`merge_parts`, for
:class:`lasertherm.fusion.thermal_persons.ThermalPersonDetector`): a head above a cool collar, a torso and
legs cut apart by the excluded rim of a hot object behind them. Pure: numpy only."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ["BodyPart", "merge_parts"]

FloatArray = npt.NDArray[np.float64]


class BodyPart(NamedTuple):
    """A candidate part of a person (:meth:`.thermal_persons.ThermalPersonDetector.detect`): its pixels at the
    detector's scale (rows, columns, flat grid indices,
    azimuths), the region's 80th percentile and ring temperature, its area and azimuth extent."""

    ys: npt.NDArray[np.intp]
    xs: npt.NDArray[np.intp]
    t_body: float
    t_ring: float
    area: int
    a_lo: float
    a_hi: float
    flat: npt.NDArray[np.intp]
    az: FloatArray


def merge_parts(cands: list[BodyPart], rim: npt.NDArray[np.bool_]) -> list[list[int]]:
    """Groups of regions that are parts of one person: bearing extents overlapping by at least half of the
    narrower one, and vertically close (a head separated from the torso by a cool collar or a gap: the gap
    at most ``0.3`` of the taller of the two groups joined so far, plus 3 rows) or separated only by the
    excluded rim of a hot object behind the person (a radiator behind the legs). Pairs are tried until none
    joins: a torso cut short by the rim is joined with the legs over the rim first, then the head."""
    n = len(cands)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    rows = [(int(c.ys[0]), int(c.ys[-1])) for c in cands]  # the pixels row by row: rows increase
    span = {i: rows[i] for i in range(n)}  # per group (its root): the rows of all its parts
    changed = True
    while changed:  # until no pair joins: a join makes its group taller (a head above torso and legs)
        changed = False
        for i in range(n):
            for j in range(i + 1, n):
                ri, rj = find(i), find(j)
                if ri == rj:
                    continue
                close = _joined(cands[i], cands[j], rows[i], rows[j], span[ri], span[rj], rim=rim)
                if close:
                    parent[ri] = rj
                    span[rj] = (min(span[ri][0], span[rj][0]), max(span[ri][1], span[rj][1]))
                    changed = True
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


def _joined(
    a: BodyPart,
    b: BodyPart,
    rows_a: tuple[int, int],
    rows_b: tuple[int, int],
    span_a: tuple[int, int],
    span_b: tuple[int, int],
    *,
    rim: npt.NDArray[np.bool_],
) -> bool:
    """Whether two parts (first and last rows ``rows_*``, of groups spanning ``span_*``) are one person's
    (:func:`merge_parts`)."""
    lo, hi = max(a.a_lo, b.a_lo), min(a.a_hi, b.a_hi)
    if hi - lo < 0.5 * min(a.a_hi - a.a_lo, b.a_hi - b.a_lo):
        return False
    gap = max(rows_a[0], rows_b[0]) - min(rows_a[1], rows_b[1])
    # the taller of the two groups: a torso cut by a hot object's rim is short, the body its parts make
    # (torso and legs joined over the rim) is not
    if gap <= 0.3 * max(span_a[1] - span_a[0], span_b[1] - span_b[0]) + 3:
        return True
    c0, c1 = max(int(a.xs.min()), int(b.xs.min())), min(int(a.xs.max()), int(b.xs.max()))
    r0, r1 = min(rows_a[1], rows_b[1]) + 1, max(rows_a[0], rows_b[0])
    between = rim[r0:r1, c0 : c1 + 1]
    return c1 >= c0 and between.size > 0 and float(np.mean(between)) >= 0.5
