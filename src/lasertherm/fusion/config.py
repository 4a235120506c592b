"""The fusion's settings: :class:`FusionConfig`, every threshold with its default (the one source of them).

``lasertherm fuse`` (its argparse defaults), the ROS 1 node (its ``~parameters``) and the library read the
defaults from here. Pure data: no IO, no ROS.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from lasertherm.errors import InputError

__all__ = ["FusionConfig", "SurfaceConfig", "ThermalPersonConfig"]


@dataclass(frozen=True)
class ThermalPersonConfig:
    """Thresholds of the image person detector (:mod:`lasertherm.fusion.thermal_persons`). °C, pixels.

    Attributes:
        band_slack_c: the band's lower edge may be this much lower for the body's apparent temperature.
        min_contrast_c: a person is at least this much warmer than the background around it.
        floor_contrast_c: a region's pixels are at least this much warmer than the background (the band's
            relative lower edge: hot smoke lifts the walls into the band) and than the image opened along
            its rows (:func:`.hot_smoke_band.above_background`); applied where the image's median
            is within it of the band's lower edge and its 2nd percentile above ``hot_background_c`` (smoke
            hotter than the room lifts every surface, a near body only the median).
        background_px: side of the opening's square (warm structures narrower than this are removed).
        background_percentile: percentile of the image that bounds the background from above.
        min_seed_px, min_area_px, min_size_px: smallest seed count, area and width/height of a person.
        max_extent_deg: widest bearing extent of one person.
        min_height_deg: smallest elevation span of a person's silhouette (the half-level pixels' top and
            bottom pixel centres, degrees): a hot object thinner than a pixel is as thin as the blur.
        max_median_below_top_c: a region whose median temperature is above ``band_c[1]`` minus this is a
            hot object dimmed into the band (a radiator seen through dense smoke), not a person in clothes.
        assumed_range_m: range at which pixel rays are turned into laser-frame bearings.
    """

    band_slack_c: float = 4.0
    min_contrast_c: float = 2.5
    floor_contrast_c: float = 1.25
    hot_background_c: float = 20.5
    background_px: int = 61
    background_percentile: float = 20.0
    min_seed_px: int = 6
    min_area_px: int = 20
    min_size_px: int = 3
    max_extent_deg: float = 65.0
    min_height_deg: float = 0.7
    max_median_below_top_c: float = 0.7
    assumed_range_m: float = 3.0


@dataclass(frozen=True)
class SurfaceConfig:
    """Thresholds of :func:`lasertherm.fusion.surface.solid_surface` (see its module). Metres, degrees.

    Attributes:
        edge_margin: fraction of the window's width left out at each edge (mixed pixels, halo).
        link_gap_deg, link_gap_frac: largest bearing step between two linked beams: the larger of
            ``link_gap_deg`` and ``link_gap_frac`` of the window's width, the latter at most
            ``link_gap_max_beams`` (a coarse scanner, a body seen through smoke with holes of several beams;
            over longer gaps smoke echoes chain the body to the smoke).
        link_gap_min_beams: the link gap by angle is at least this many beam steps (unless
            ``link_gap_max_beams`` is smaller): on a scanner coarser than 0.5° ``link_gap_deg`` is a single
            step, and one beam ending in smoke in front of a far body (4-5 beams of 1°) split it into runs
            too short for a surface; finer scanners have two steps or more already.
        link_tol_m, link_tol_rel, link_tol_slope: largest range difference of two linked beams,
            ``max(link_tol_m, link_tol_rel · r, link_tol_slope · Δθ · r)`` (``Δθ`` the beam spacing, radians:
            a coarse scanner's neighbours on a slanted body differ by up to ``Δθ · r``); ``link_speed_mps``
            times their time difference is added for echoes of different scans (the body moves between them).
        min_beams, min_support, min_span: smallest surface (beams; share of the window's beams; share of
            the window's width between its first and last beam).
        max_rms_m, max_rms_rel: largest RMS of the surface's ranges about a parabola in bearing.
        strong_support: share of the window's beams above which a surface needs no confirmation over time.
        context_ms: scans this close to the paired one are the frame's other scans (their echoes join).
        moderate_support, moderate_beams: a surface with at least this share and this many beams needs no
            confirmation either (a far body through medium smoke); weaker ones must agree with the last.
        background_m, excess_sigmas, excess_min: a weakly supported surface must hold at least
            ``λ + excess_sigmas √λ + excess_min`` echoes, ``λ`` the count smoke gives in its range shell
            (estimated from the echoes within ``±background_m`` of it): a chance cluster of smoke echoes
            is no surface.
        check_all: the smoke checks (opacity, echoes above the smoke's, image width) for strongly
            supported surfaces too; the pipeline sets it in frames whose smoke indicator is on.
        agreeing_echoes: nor does a surface of at least this many echoes to which two of the frame's scans
            give at least two each (independent smoke draws agreeing on one surface).
        behind_m, max_behind: a body is opaque: a weakly supported surface with more than ``max_behind``
            of the echoes inside its own span lying more than ``max(behind_m, 10 % r)`` behind it is smoke
            (beams pass it) — a pile-up in front of the body, not the body.
        min_body_width_m: a weakly supported surface must make the person's image extent at least this
            wide at its range (a smoke echo near the rig on a far person's pixels makes it too narrow).
        confirm_m: largest range change (plus ``track_max_speed · dt``) between frames for a confirmation.
        front_depth_m: depth of the nearest-point fit window.
    """

    edge_margin: float = 0.1
    link_gap_deg: float = 1.0
    link_gap_frac: float = 0.2
    link_gap_max_beams: int = 8
    link_gap_min_beams: int = 2
    link_speed_mps: float = 1.0
    link_tol_m: float = 0.05
    link_tol_rel: float = 0.01
    link_tol_slope: float = 1.0
    min_beams: int = 4
    min_support: float = 0.05
    min_span: float = 0.4
    max_rms_m: float = 0.03
    max_rms_rel: float = 0.005
    strong_support: float = 0.5
    moderate_support: float = 0.25
    moderate_beams: int = 8
    agreeing_echoes: int = 6
    background_m: float = 0.6
    excess_sigmas: float = 4.0
    excess_min: float = 3.0
    check_all: bool = False
    context_ms: float = 50.0
    confirm_m: float = 0.25
    behind_m: float = 0.3
    max_behind: float = 0.1
    min_body_width_m: float = 0.2
    front_depth_m: float = 0.04


@dataclass(frozen=True)
class FusionConfig:
    """Every threshold of the fusion (defaults tuned on the simulator; see docs/fusion.md).

    Attributes:
        band_c: human surface-temperature band (low, high), °C.
        hottest_window_c: the paper's window below ``t_max`` for the hottest target, °C.
        tolerance_ms: maximum |stamp difference| when pairing a thermal frame with a scan, milliseconds; with
            ``widen_tolerance``, a scanner slower than ``1 / (2 · tolerance)`` pairs up to 0.55 of its period
            away (:class:`.exposure.NearestScanPairer`).
        widen_tolerance: let a slow scanner's nearest scan pair beyond ``tolerance_ms`` (False: the plain
            rule, frames with no scan within ``tolerance_ms`` are not fused).
        jump_abs_m, jump_rel: cluster break where consecutive ranges differ by more than
            ``max(jump_abs_m, jump_rel * r)``.
        max_gap_beams: invalid beams tolerated inside a cluster.
        halo_px: beams this close (image pixels) to a cluster end bordering a nearer cluster are halo.
        rim_px: beams this close (image pixels) to a beam hotter than the band are a hot object's rim.
        max_hot_fraction: a cluster with more of its in-view beams hotter than the band is a hot object.
        warm_fraction: fraction of a person's core beams that must lie in the band.
        min_core_beams: fewest core (non-halo, non-rim) in-view beams a person needs.
        min_width_m, max_width_m: plausible chord width of a person's cluster, metres.
        one_body_m: widest chord of one body with its arms: an image region narrower than this at its first
            surface's range holds one person (the image splits bodies it tells apart itself).
        front_depth_m: depth of the window fitted for the nearest point, metres.
        run_gap_beams, min_bump_m: warm runs inside a non-person cluster (persons merged with the background):
            largest gap in a run, and how far (m) the run must stand in front of the beams beside it.
        track_gate_m, track_max_speed_mps, track_max_age_s: tracker gating (:mod:`.tracking`).
        history_s, history_scans: a tracked person without a range may take one from its echoes in the scans
            of its frames of the last ``history_s`` seconds (at most ``history_scans`` of them), moved to the
            present by its image bearing and range rate (:mod:`.frame_history`); 0 switches this off.
        history_coarse_s: how far back the frame history reaches instead for a person a slow scanner puts
            few beams on (one scan per frame, 10 Hz or slower; a 1° scanner, a body beyond 2.5 m:
            :func:`.coarse_reach.history_span`); at most ``history_scans`` scans either way; the tracker
            keeps 0.5 s of scans.
        history_long_s, history_long_scans: where those give none and the frame has three or more scans of
            its own, the scans of the last ``history_long_s`` (at most ``history_long_scans``) are searched
            too (thick pile-ups; :func:`.frame_history.range_over_frames`); ``history_long_s`` at most
            ``history_s`` switches this off.
        hold_s: in a smoky frame, a tracked person without a range keeps its track's last laser range, moved
            by the track's range rate, for at most this long (:mod:`.held_range`); 0 switches this off.
        coast_blind_zone: follow a tracked person into the blind zone with the laser alone (reported with
            ``in_blind_zone`` and the temperature last measured).
        thermal: the image person detector (:class:`ThermalPersonConfig`, :mod:`.thermal_persons`).
        surface: the solid-surface range rule (:class:`SurfaceConfig`, :mod:`.surface`).
        smoke_threshold: a frame whose smoke fraction (:func:`.surface.smoke_fraction`) reaches this is
            flagged ``smoke.detected``.
    """

    band_c: tuple[float, float] = (28.0, 38.0)
    hottest_window_c: float = 3.0
    tolerance_ms: float = 15.0
    widen_tolerance: bool = True
    jump_abs_m: float = 0.15
    jump_rel: float = 0.03
    max_gap_beams: int = 3
    halo_px: float = 6.0
    rim_px: float = 8.0
    max_hot_fraction: float = 0.2
    warm_fraction: float = 0.6
    min_core_beams: int = 3
    min_width_m: float = 0.08
    max_width_m: float = 1.2
    one_body_m: float = 0.7
    front_depth_m: float = 0.04
    run_gap_beams: int = 3
    min_bump_m: float = 0.08
    track_gate_m: float = 0.5
    track_max_speed_mps: float = 2.5
    track_max_age_s: float = 1.0
    history_s: float = 0.3
    history_scans: int = 6
    history_coarse_s: float = 0.5
    history_long_s: float = 0.5
    history_long_scans: int = 10
    hold_s: float = 0.3
    coast_blind_zone: bool = True
    thermal: ThermalPersonConfig = field(default_factory=ThermalPersonConfig)
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    smoke_threshold: float = 0.1

    def __post_init__(self) -> None:
        lo, hi = self.band_c
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"temperature band must be LOW,HIGH with LOW < HIGH, got {self.band_c}")
        if self.hottest_window_c < 0 or self.tolerance_ms < 0:
            raise InputError("hottest window and pairing tolerance must not be negative")
        if not (0 < self.min_width_m < self.max_width_m):
            raise InputError("person widths must satisfy 0 < min_width_m < max_width_m")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["band_c"] = list(self.band_c)
        return d
