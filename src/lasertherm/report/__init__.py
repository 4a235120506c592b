"""Figures, overlays and the self-contained HTML report (matplotlib / OpenCV drawing).

The submodules are not imported by this package.
"""

__all__ = [
    "agreement_plot",
    "extrinsics_figures",
    "figures",
    "html",
    "intrinsics_figures",
    "overlay",
]
