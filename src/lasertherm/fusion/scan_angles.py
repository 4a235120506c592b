"""A scan's beam angles in the branch of the image's bearings, ``[-π, π)``, where the camera's view needs it.

A 360° scanner may start its beams anywhere: ``angle_min = -π`` (most drivers), ``0`` (the beam straight
ahead first, e.g. RPLidar- and Livox-style drivers, and many simulators), ``π`` going clockwise. The fusion
compares beam angles ``angle_min + i · angle_increment`` with the bearings of the thermal image (in
``(-π, π]`` around the camera), and takes runs of neighbouring beams as surfaces: with the scan's first beam
straight ahead, a person in front of the camera lies across the end and the start of the array, its right
half at 350° and its left half at 5°. Measured before this module on the smoke family's base member
(0.25°, 25 Hz; its scans re-indexed to start at 0°, seed 0, walk + multi + lying): seen 100.0 → 88.9 %,
right range 100.0 → 83.9 %, wrong 0.0 → 0.8 %, false persons 0.0 → 0.8 % in light smoke.

:func:`canonical_scan` leaves a scan whose angles, as recorded, cover the camera's view (``-π … π``, a 270°
scanner at ``-135° … 135°``, a clockwise one from ``π`` down); any other one gets angles in ``[-π, π)``: a
full revolution is rolled so that its array starts at the beam nearest ``-π`` (behind the camera), a
partial scan is shifted by whole turns where it then lies in that branch. The beams, their ranges and the
scan's stamp are unchanged; only the order in the array and the angle of the first beam. A rolled scan's
beams are no longer in time order, so its ``time_increment`` is 0 (the fusion itself does not use it;
motion compensation runs before, on the scan as recorded). Pure: no IO.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from lasertherm.sensors import LaserScan

__all__ = ["ANGLE_REL_TOL", "beam_steps", "canonical_scan", "is_full_turn"]

_TWO_PI = 2.0 * math.pi

#: Relative tolerance of comparisons made with a scan's ``angle_increment``. A ``sensor_msgs/LaserScan``
#: holds it as float32: 0.25° (``2π/1440``) is stored 7.7e-9 (relative) short, so 1440 beams of a bag's
#: scan span 2π·(1 − 7.7e-9) and 1° / 0.25° is 4.00000003. Compared to 1e-9, a bag's full turn is not one
#: and 1° needs 5 beams of 0.25°, where the same scan in float64 gives a turn and 4: the fusion of a file
#: differed from the fusion of the same scans in memory. 1e-6 is 16 float32 roundings (2^-24 each).
ANGLE_REL_TOL = 1e-6


def is_full_turn(scan: LaserScan) -> bool:
    """Whether the scan's beams cover a full revolution: ``|angle_increment| · N ≥ 2π``, to
    :data:`ANGLE_REL_TOL` (a float32 increment, as bags store it, of ``2π/N`` is one)."""
    return abs(scan.angle_increment) * scan.n_beams >= _TWO_PI * (1 - ANGLE_REL_TOL)


def beam_steps(angle_rad: float, angle_increment: float) -> int:
    """The number of beam steps that span ``angle_rad`` (radians, ≥ 0): ``⌈angle_rad / |angle_increment|⌉``,
    a ratio within :data:`ANGLE_REL_TOL` (relative) above an integer counting as that integer (1° of a 1°
    scanner is 1 step whether the increment is float64's ``radians(1)`` or a bag's float32 of it).
    0 for ``angle_rad`` 0."""
    ratio = angle_rad / abs(angle_increment)
    return math.ceil(ratio - ANGLE_REL_TOL * max(1.0, ratio))


def canonical_scan(scan: LaserScan, view_rad: tuple[float, float] = (-math.pi / 2, math.pi / 2)) -> LaserScan:
    """``scan`` as recorded when its beam angles, unwrapped, cover the camera's view ``view_rad`` (bearings
    low, high in ``(-π, π]``; the usual case: no copy); else with its angles in ``[-π, π)``, the branch of the
    image's bearings (module docstring).

    Args:
        scan: any scan (either direction of rotation).
        view_rad: the bearings the camera sees, radians (default: the half-plane in front of the laser).
    """
    n, inc = scan.n_beams, scan.angle_increment
    a0 = scan.angle_min
    a1 = a0 + (n - 1) * inc
    lo, hi = min(a0, a1), max(a0, a1)
    tol = 1e-9
    if lo <= view_rad[0] + tol and hi >= view_rad[1] - tol:
        return scan
    branch = -math.pi
    if not is_full_turn(scan):
        shift = _TWO_PI * math.floor((lo - branch + tol) / _TWO_PI)
        if shift and hi - shift < branch + _TWO_PI + tol:
            return replace(scan, angle_min=a0 - shift)
        return scan  # a partial scan across the branch's edge (behind the camera): as recorded
    # a full turn: start the array at the beam nearest the edge behind the camera, on the branch's side
    wrapped = branch + np.mod(a0 + inc * np.arange(n, dtype=np.float64) - branch, _TWO_PI)
    k = int(np.argmin(wrapped) if inc > 0 else np.argmax(wrapped))
    inten = scan.intensities
    return replace(
        scan,
        angle_min=float(wrapped[k]),
        ranges=np.roll(scan.ranges, -k),
        intensities=np.roll(inten, -k) if inten.size == n else inten,
        time_increment=0.0 if k else scan.time_increment,
    )
