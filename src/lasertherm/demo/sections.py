"""The demo's sections, in the order they run and appear in the report (see :mod:`lasertherm.demo` for how
to add one)."""

from __future__ import annotations

from lasertherm.demo import agreement, data, extrinsics, fusion, intrinsics, latency, smoke
from lasertherm.demo.core import DemoSection

__all__ = ["SECTIONS"]

#: Every section of the demo: its stages run in this order, its report section is drawn in this order.
SECTIONS: list[DemoSection] = [
    data.SECTION,
    intrinsics.SECTION,
    extrinsics.SECTION,
    extrinsics.ERROR_SECTION,
    fusion.SECTION,
    smoke.SECTION,
    latency.SECTION,
    agreement.SECTION,
]
