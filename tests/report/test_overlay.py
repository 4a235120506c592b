"""Overlay pictures (simulated data: a synthetic scene from tests/fusion/fusion_scenes.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

from lasertherm.fusion.pipeline import FusionPipeline, FusionResult
from lasertherm.fusion.projection import ProjectedBeams
from lasertherm.report.overlay import colorize_thermal, put_text, render_overlay, text_size
from lasertherm.sensors import ThermalFrame


def _fused() -> tuple[ThermalFrame, FusionResult]:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(0)
    scene = Scene(wall_x=5.0, persons=[(3.0, 0.4, 0.2)], radiator=(-1.2, -0.6, 0.1))
    frame = make_thermal(scene, cam, T, rng)
    res = FusionPipeline(cam, T).process(make_scan(scene, rng), frame)
    return frame, res


def test_overlay_draws_beams_boxes_and_labels() -> None:
    frame, res = _fused()
    img = render_overlay(frame, res, scale=2)
    assert img.dtype == np.uint8
    assert img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] > 2 * 288 and img.shape[1] > 2 * 382
    assert len(res.persons) == 1
    # the person's box is drawn in green somewhere in the picture
    green = (img[:, :, 1] > 200) & (img[:, :, 0] < 120) & (img[:, :, 2] < 120)
    assert green.sum() > 100
    # the overlay differs from the plain colour map exactly where beams and labels are drawn
    plain = render_overlay(frame, FusionResult(res.stamp_ns, [], None, ProjectedBeams.empty(), 0.35))
    assert np.count_nonzero(np.any(img != plain, axis=2)) > 1000
    # deterministic
    assert np.array_equal(img, render_overlay(frame, res, scale=2))


def test_special_glyphs_and_colour_map() -> None:
    canvas = np.zeros((40, 200, 3), np.uint8)
    put_text(canvas, "33.8 \u00b0C \u00b7 3.02 m", (4, 30), 0.6, (255, 255, 255))
    w_special, _ = text_size("33.8 \u00b0C \u00b7 3.02 m", 0.6)
    w_ascii, _ = text_size("33.8 C  3.02 m", 0.6)
    assert w_special > w_ascii  # the degree sign and the dot take space
    assert canvas.max() == 255
    t = np.linspace(20, 40, 100, dtype=np.float32).reshape(10, 10)
    col, (lo, hi) = colorize_thermal(t, (20.0, 40.0))
    assert (lo, hi) == (20.0, 40.0)
    assert col.shape == (10, 10, 3)
    assert col[0, 0].sum() < col[-1, -1].sum()  # INFERNO: cold dark, hot bright


def test_bearing_extent_bracket_under_the_person() -> None:
    """Each person's bearing extent in the image is drawn as a bracket along the bottom edge, under the
    columns of its thermal region (data: the synthetic scene of tests/fusion)."""
    from dataclasses import replace

    frame, res = _fused()
    (p,) = res.persons
    assert p.bearing_extent_rad is not None and res.thermal_persons is not None
    img = render_overlay(frame, res, scale=2)
    without = replace(res, persons=[replace(p, bearing_extent_rad=None)])
    bare = render_overlay(frame, without, scale=2)
    diff = np.any(img != bare, axis=2)
    assert diff.any()
    rows, cols = np.nonzero(diff)
    assert rows.min() > img.shape[0] - 20  # only at the bottom edge
    (blob,) = res.thermal_persons.blobs
    u0, _, u1, _ = blob.bbox
    assert abs(cols.min() - 2 * u0) <= 4 and abs(cols.max() - 2 * (u1 + 1)) <= 4
