"""Laser–thermal fusion: a temperature per beam, the paper's hottest target, tracked warm persons.

Core algorithms only (no IO, plotting or ROS). Entry point: :class:`FusionPipeline`; settings:
:class:`FusionConfig` (:mod:`lasertherm.fusion.config`). Fusing a whole recording is
:func:`lasertherm.fuse` (the front door, which reads bags).
"""

from lasertherm.fusion.config import FusionConfig, SurfaceConfig, ThermalPersonConfig
from lasertherm.fusion.hottest import HottestTarget, hottest_target
from lasertherm.fusion.persons import ClusterVerdict, PersonDetection, detect_persons, nearest_point
from lasertherm.fusion.pipeline import (
    FusionPipeline,
    FusionResult,
    PreparedFrame,
    blind_zone_range,
    blind_zone_ranges,
    optical_axis_bearing,
)
from lasertherm.fusion.projection import BeamProjector, ProjectedBeams, project_beams, sample_bilinear
from lasertherm.fusion.surface import Surface, smoke_fraction, solid_surface
from lasertherm.fusion.thermal_persons import ThermalBlob, ThermalPersonDetector, ThermalPersons
from lasertherm.fusion.tracking import PersonTracker, Track

__all__ = [
    "BeamProjector",
    "ClusterVerdict",
    "FusionConfig",
    "FusionPipeline",
    "FusionResult",
    "HottestTarget",
    "PersonDetection",
    "PersonTracker",
    "PreparedFrame",
    "ProjectedBeams",
    "Surface",
    "SurfaceConfig",
    "ThermalBlob",
    "ThermalPersonConfig",
    "ThermalPersonDetector",
    "ThermalPersons",
    "Track",
    "blind_zone_range",
    "blind_zone_ranges",
    "detect_persons",
    "hottest_target",
    "nearest_point",
    "optical_axis_bearing",
    "project_beams",
    "sample_bilinear",
    "smoke_fraction",
    "solid_surface",
]
