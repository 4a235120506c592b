"""The outline rule that cuts one image region into two standing bodies (fusion/silhouettes.py), on
constructed masks (made here)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lasertherm.fusion.silhouettes import _two_silhouettes, silhouette_cuts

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


def test_parts_that_do_not_straddle_the_scan_plane_raise_no_warning() -> None:
    """A big part wholly above the scan plane (no straddle: both ratios infinite) is no second body, and the
    ratio test says so without numpy's ``invalid value encountered in subtract`` (printed to users before;
    seen in tests/robustness/test_property_scans.py)."""
    el_row = np.linspace(0.3, -0.3, 100)  # row 0 at +0.3 rad, the scan plane near row 50
    idx = np.array([10], dtype=np.intp)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lying, standing = _two_silhouettes(
            idx, idx + 5, idx, idx + 20, np.array([8], dtype=np.intp), el_row=el_row, height=100
        )
    assert not lying.any() and not standing.any()
