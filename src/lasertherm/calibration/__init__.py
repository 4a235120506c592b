"""Calibration: the V target, intrinsics (circle grid / chessboard), the laser and thermal sides of the
target method, the extrinsic solvers, the NoIR method and PnP.

Algorithms only (no IO, plotting or ROS; tests/test_import_contract.py). The submodules are not imported by
this package (``from lasertherm.calibration import intrinsics``); the front door for whole jobs is
:func:`lasertherm.calibrate_intrinsics` / :func:`lasertherm.calibrate_extrinsics`.
"""

__all__ = [
    "extrinsics",
    "intrinsics",
    "laser_features",
    "noir",
    "patterns",
    "pnp",
    "still_poses",
    "target",
    "thermal_target",
]
