"""The paper's NoIR-assisted extrinsic calibration (§3.3.2–3.3.3), automated.

A helper NoIR camera (no infrared filter, next to the thermal camera) sees the laser's scan line on the V
target. Per still pose:

1. **NoIR image** (mean of the pose's frames): CLAHE histogram equalisation, then the scan line as a *ridge*:
   the multi-scale, scale-normalised Hessian ridge strength ``max_σ σ² max(0, −λ_min(H_σ))`` (robust to the
   stripe's width), column-wise maxima with a parabolic sub-pixel peak (robust to gaps: no peak, no point).
2. The line is **painted out** of the (raw, not equalised) image with ``cv2.inpaint`` — masking it would cut
   the plates in two, and it is as bright on far walls as on the target — and the plates' outline corners are
   found on the inpainted image by :func:`lasertherm.calibration.thermal_target.detect_target` (sub-pixel
   edge profiles, straight-line fits in undistorted coordinates, corners = line intersections). The same
   detector finds the outline corners in the thermal image.
3. The ridge points **on the target alone** (inside the outline) are undistorted and split at the hinge (the
   outline diagonal that the scan line crosses, the more upright one if both); per half a straight line is
   fitted by RANSAC then total least squares on the inliers. The intersections of each half's line with its
   outer edge, and with the hinge diagonal (the apex: the mean of the two halves' hinge crossings), are the
   three image points of the pose. A crossing at a grazing angle (below ``min_crossing_angle_deg``) is
   dropped.
4. **NoIR → thermal.** ``mapping="affine"`` is the paper's way: per triangle half, ``cv2.getAffineTransform``
   from the half's three outline corners in the NoIR image to the same corners in the thermal image (raw
   pixels), applied to that half's crossings (the apex, on the hinge both halves share, maps identically by
   both). ``mapping="homography"`` is the better-founded one: a plate is a plane, and between two pinhole
   views a plane induces a homography — exactly, in *undistorted* coordinates. A triangle has only three
   corners (a homography needs four), so the homography is taken as the plane-induced one
   ``H = R + t mᵀ`` (Hartley & Zisserman §13.1) with the rig's relative pose ``(R, t)`` from the essential
   matrix of all outline corners of all poses (``cv2.findEssentialMat`` + ``cv2.recoverPose``; the NoIR–
   thermal rig is rigid) and the plane ``m = n / d`` from the plate's three corners (linear least squares).
   ``(R, t)`` is then refined so that every plate's homography transfers its corners (Levenberg–Marquardt).
   The affine map is exact only at the three corners; it ignores both lens distortions and perspective.
5. The laser side (:func:`lasertherm.calibration.laser_features.detect_v`, shared with the target method)
   gives the three 3D edge points (first end, apex, last end) of the averaged scan; they are paired with the
   image points by their left-to-right order in the image (projected with the rough mount guess).
6. :func:`lasertherm.calibration.pnp.solve_pnp` over the pairs of all poses (RANSAC + LM refinement).

Frames: ``uv`` distorted pixels, ``xy`` undistorted normalised coordinates ``(X/Z, Y/Z)`` of the named
camera, laser points in the laser frame (metres). Pure: no file IO.

Modules (in the order of the steps): :mod:`.config`, :mod:`.ridge` (1), :mod:`.outline` (2),
:mod:`.lines` (2D helpers), :mod:`.image` (1–3 on one image), :mod:`.mapping` (4), :mod:`.solve` (5–6 and
the method on a recording). The public names are importable from this package.
"""

from __future__ import annotations

from lasertherm.calibration.noir.config import Mapping, NoirConfig
from lasertherm.calibration.noir.image import NoirImageObservation, observe_noir_image
from lasertherm.calibration.noir.lines import fit_line_ransac
from lasertherm.calibration.noir.mapping import (
    RigGeometry,
    affine_map_half,
    apply_homography,
    match_outlines,
    plane_homography,
    refine_rig,
    rig_geometry,
)
from lasertherm.calibration.noir.outline import find_outline
from lasertherm.calibration.noir.ridge import (
    RidgePoints,
    equalize,
    find_ridge_points,
    line_mask,
    paint_out_line,
    ridge_strength,
)
from lasertherm.calibration.noir.solve import (
    NoirPose,
    NoirResult,
    average_images,
    calibrate_noir,
    calibrate_noir_detailed,
    laser_points_left_to_right,
    map_pose,
    observe_pose,
    observe_recording,
    solve_noir,
    to_extrinsics_result,
)

__all__ = [
    "Mapping",
    "NoirConfig",
    "NoirImageObservation",
    "NoirPose",
    "NoirResult",
    "RidgePoints",
    "RigGeometry",
    "affine_map_half",
    "apply_homography",
    "average_images",
    "calibrate_noir",
    "calibrate_noir_detailed",
    "equalize",
    "find_outline",
    "find_ridge_points",
    "fit_line_ransac",
    "laser_points_left_to_right",
    "line_mask",
    "map_pose",
    "match_outlines",
    "observe_noir_image",
    "observe_pose",
    "observe_recording",
    "paint_out_line",
    "plane_homography",
    "refine_rig",
    "ridge_strength",
    "rig_geometry",
    "solve_noir",
    "to_extrinsics_result",
]
