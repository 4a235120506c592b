"""A tiny reader for CARMEN log files (``FLASER`` lines), plain or gzip-compressed.

``FLASER n r1 … rn x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp``: ``n``
ranges in metres over 180° (the front laser), the first beam at -90° (right), counter-clockwise. The scan
stamp is ``ipc_timestamp`` (seconds). Other message types are skipped.
"""

from __future__ import annotations

import gzip
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from lasertherm.errors import InputError
from lasertherm.sensors import LaserScan


def read_flaser(
    path: str | os.PathLike[str], fov_rad: float = np.pi, max_range: float = 50.0, frame_id: str = "laser"
) -> Iterator[LaserScan]:
    """Yield the ``FLASER`` scans of a CARMEN log as :class:`LaserScan` (beam spacing ``fov / (n - 1)``,
    from ``-fov / 2``). Readings at or beyond ``max_range`` (CARMEN's "no return") become ``+Inf``.
    Lines that cannot be parsed raise :class:`InputError` with the line number."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"CARMEN log {str(p)!r} does not exist; check the path")
    opener = gzip.open if p.suffix == ".gz" else open
    with opener(p, "rt", encoding="ascii", errors="replace") as fh:
        lineno = 0
        try:
            for lineno, line in enumerate(fh, 1):
                if not line.startswith("FLASER "):
                    continue
                parts = line.split()
                try:
                    n = int(parts[1])
                    ranges = np.asarray([float(v) for v in parts[2 : 2 + n]], dtype=np.float64)
                    stamp_ns = round(float(parts[2 + n + 6]) * 1e9)
                except (ValueError, IndexError, OverflowError) as err:
                    raise InputError(f"CARMEN log {str(p)!r} line {lineno}: malformed FLASER line") from err
                if ranges.size != n or n < 2:
                    raise InputError(f"CARMEN log {str(p)!r} line {lineno}: FLASER has fewer ranges than n")
                # CARMEN writes "no return" as the scanner's maximum reading (50 m, or more for some
                # loggers): REP-117 calls that +Inf, not a point at that distance
                ranges[ranges >= max_range] = np.inf
                inc = fov_rad / (n - 1)
                yield LaserScan(
                    stamp_ns=stamp_ns,
                    angle_min=-fov_rad / 2.0,
                    angle_increment=inc,
                    ranges=ranges,
                    range_min=0.01,
                    range_max=max_range,
                    frame_id=frame_id,
                )
        except (EOFError, OSError) as err:  # a cut-off or damaged .gz
            raise InputError(
                f"CARMEN log {str(p)!r} is cut off or damaged after line {lineno} ({err}); "
                "use a complete copy"
            ) from err
