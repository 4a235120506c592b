"""Thermal side of the extrinsic calibration: the heated V target in the thermal image.

Pipeline (:func:`detect_target`):

1. Levels: background = median of the image, target = a high percentile; the target must stand out by
   ``min_contrast_k``. The hot region (above the mid level, closed so that a cold hinge slit does not split
   it) with the largest area is the target; its convex hull simplified to a quadrilateral gives rough sides.
2. Sub-pixel edge points: along each rough side (away from the corners, which blur rounds) the temperature
   profile across the side is sampled (bilinear) and the crossing of the mid level between the inside and the
   outside temperature is located by linear interpolation — not the pixels of a thresholded contour, which
   bias the outline.
3. The edge points are undistorted (camera model) and a straight line is fitted per side (robust TLS) in
   normalised coordinates — straight edges are straight only there. Corners = intersections of adjacent lines.

The target's outline (:func:`outline_model`) is derived from the target's triangles: for a V of two triangles,
each triangle has a hinge edge (closest to the line where the two planes meet) and two outer edges; the
outline is the cycle of the four outer edges, its corners are the outer vertices and the two points where the
outer edges of the two triangles meet near the hinge ends (the hinge vertices when there is no slit).

:func:`pose_candidates` gives per-pose PnP solutions (SQPNP and IPPE, refined with Levenberg–Marquardt) for
every cyclic labelling of the image corners; the half-turn and fold-flip ambiguities are left for the joint
solver to decide with the laser (:mod:`lasertherm.calibration.extrinsics`).

Frames: ``uv`` distorted pixels (pixel (0, 0) = centre of the top-left pixel), ``xy`` undistorted normalised
camera coordinates ``(X/Z, Y/Z)``, target frame in metres.

Modules: :mod:`.config`, :mod:`.outline` (the outline from the target's geometry), :mod:`.edges` (the
outline in an image by edge profiles), :mod:`.poses` (pose hypotheses from corners), :mod:`.plates` (plate
fitting: the hypotheses the target method uses). The public names are importable from this package.
"""

from __future__ import annotations

from lasertherm.calibration.thermal_target.config import ThermalTargetConfig
from lasertherm.calibration.thermal_target.edges import (
    ThermalObservation,
    average_frames,
    detect_target,
    join_plates,
    quad_from_hull,
)
from lasertherm.calibration.thermal_target.outline import OutlineModel, outline_model
from lasertherm.calibration.thermal_target.plates import (
    HotRegion,
    edge_rms_px,
    fit_plate_edges,
    hot_region,
    plate_pose_candidates,
    polygon_from_hull,
    sample_plate_edges,
)
from lasertherm.calibration.thermal_target.poses import (
    PlateEdges,
    PoseCandidate,
    corner_pose_candidates,
    pose_candidates,
)

__all__ = [
    "HotRegion",
    "OutlineModel",
    "PlateEdges",
    "PoseCandidate",
    "ThermalObservation",
    "ThermalTargetConfig",
    "average_frames",
    "corner_pose_candidates",
    "detect_target",
    "edge_rms_px",
    "fit_plate_edges",
    "hot_region",
    "join_plates",
    "outline_model",
    "plate_pose_candidates",
    "polygon_from_hull",
    "pose_candidates",
    "quad_from_hull",
    "sample_plate_edges",
]
