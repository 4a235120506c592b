"""The outline rule that cuts one image region into two standing bodies (fusion/silhouettes.py), on
constructed masks (made here)."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.silhouettes import silhouette_cuts

HEIGHT = 144  # half-level rows
EL_ROW = 0.43 - 0.006 * np.arange(HEIGHT)  # elevation of each row, rad (laser frame; row 0 at the top)


def _region(strip_px: int) -> tuple[np.ndarray, np.ndarray]:
    """A near standing body (columns 10-60, rows 20 to the image's bottom edge) with a strip beside it
    (``strip_px`` columns, rows 50-110): the strip's top and bottom elevations are 0.42 and 0.53 of the
    body's, and its top steps down 30 rows at the cut — what a farther standing body beside (partly behind)
    the near one looks like, except perhaps for its width."""
    hy, hx = np.mgrid[20:HEIGHT, 10:61]
    sy, sx = np.mgrid[50:111, 61 : 61 + strip_px]
    return np.concatenate([hy.ravel(), sy.ravel()]), np.concatenate([hx.ravel(), sx.ravel()])


@pytest.mark.parametrize("strip_px", [5, 6, 8, 12])
def test_a_part_as_wide_as_a_head_is_cut_off_as_a_farther_body(strip_px: int) -> None:
    hy, hx = _region(strip_px)
    assert silhouette_cuts(hy, hx, EL_ROW, HEIGHT, min_px=3) == [61]


@pytest.mark.parametrize("strip_px", [3, 4])
def test_a_strip_narrower_than_a_head_is_not_a_farther_body(strip_px: int) -> None:
    # 61 rows tall: a head (>= 0.07 of the height) is >= 4.3 columns wide; a body's own edge or arm is
    # narrower (family smoke model 'walk' seed 2 at 0.8 s: 6 by 141 full-resolution pixels at 1.3 m)
    hy, hx = _region(strip_px)
    assert silhouette_cuts(hy, hx, EL_ROW, HEIGHT, min_px=3) == []
