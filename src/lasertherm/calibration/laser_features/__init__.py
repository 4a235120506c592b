"""Laser side of the extrinsic calibration (paper §3.3.1): find the V target in a 2D scan.

Pipeline (:func:`detect_v`):

1. Beams inside the camera's horizontal field of view, computed from the camera model and a rough guess of
   ``T_camera_laser`` (default :data:`NOMINAL_T_CAMERA_LASER`: the camera looks along the laser's +x), plus a
   margin. ``T_camera_laser_guess=None`` uses the whole scan (any coverage up to 360°).
2. Range gate ``[range_min, range_max]`` and an optional intensity gate.
3. Mixed pixels / edge artefacts: a beam whose range agrees with neither its left nor its right neighbours
   (linear extrapolation from two beams on each side) is set invalid, as are isolated beams.
4. Segmentation at depth jumps (``max(jump_min, jump_beams * r * |angle_increment|)``); segments separated
   by beams that look through a slit (a hinge gap: farther or no return, nothing nearer) are joined; the
   gap allowed grows with the target's slit (the plates' inner edges' distance from the hinge axis).
5. V fit: the split into two total-least-squares lines with the smallest residual (all splits, O(n) with
   prefix sums), then per-wing robust refits. Apex = intersection of the two lines (sub-beam accuracy).
   Outer end points: the last beam whose echo lies on the line, moved outwards by half a beam plus half the
   beam's footprint (:class:`LaserFeatureConfig`), intersected with the fitted line; their along-line
   standard deviation is ``spacing / sqrt(12)`` (uniform over one beam).
6. Rejection of V-like clutter (room corners, furniture): opening angle against the target's, straightness,
   wing lengths against the target's geometry, concavity towards the sensor and a depth discontinuity (to
   something farther, or no return) beyond both outer ends.

All points are in the laser frame (x forward, y left, z up; the scan plane is z = 0), metres.
The module is shared with the NoIR-assisted method (issue 9).

Modules: :mod:`.observation` (settings, the V found), :mod:`.beams` (steps 1–3, averaging),
:mod:`.lines` (segments, line fits), :mod:`.detect` (5–6, :func:`detect_v`), :mod:`.placement` (the V on
the target's edges). The public names are importable from this package.
"""

from __future__ import annotations

from lasertherm.calibration.laser_features.beams import (
    average_scans,
    filtered_ranges,
    fov_mask,
    remove_mixed_pixels,
)
from lasertherm.calibration.laser_features.detect import detect_v
from lasertherm.calibration.laser_features.lines import fit_line
from lasertherm.calibration.laser_features.observation import (
    NOMINAL_T_CAMERA_LASER,
    LaserFeatureConfig,
    VObservation,
    Wing,
)
from lasertherm.calibration.laser_features.placement import (
    fits_target,
    hinge_segment,
    outer_edges,
    place_on_edges,
)

__all__ = [
    "NOMINAL_T_CAMERA_LASER",
    "LaserFeatureConfig",
    "VObservation",
    "Wing",
    "average_scans",
    "detect_v",
    "filtered_ranges",
    "fit_line",
    "fits_target",
    "fov_mask",
    "hinge_segment",
    "outer_edges",
    "place_on_edges",
    "remove_mixed_pixels",
]
