"""The thermal delay file of ``lasertherm time-offset`` and the ``--thermal-latency`` option.

The file is a YAML mapping with ``thermal_latency_s`` (seconds; the frame was exposed that long before its
stamp) and ``thermal_latency_sigma_s``; any other mapping that carries the key (an extrinsics file from
``calibrate-extrinsics``) is read as well.
"""

from __future__ import annotations

import math
import os
from typing import Literal

from lasertherm.errors import InputError
from lasertherm.io.files import load_yaml


def load_thermal_latency(path: str | os.PathLike[str]) -> float:
    """``thermal_latency_s`` from a YAML file; :class:`InputError` if it lacks the key or it is not a
    finite number below 1 s in magnitude."""
    data = load_yaml(path, "thermal latency file")
    if "thermal_latency_s" not in data:
        raise InputError(
            f"{str(path)!r} has no 'thermal_latency_s'; write one with 'lasertherm time-offset ... -o FILE'"
        )
    value = data["thermal_latency_s"]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{str(path)!r}: thermal_latency_s must be a number of seconds, got {value!r}")
    return _checked(float(value), str(path))


def _checked(value: float, source: str) -> float:
    if not abs(value) < 1.0:
        raise InputError(f"thermal latency {value:g} s from {source} is not below 1 s; it is in seconds")
    return value


def parse_thermal_latency(text: str) -> float | Literal["auto"]:
    """``--thermal-latency SECONDS|auto|FILE``: a number of seconds, ``auto``, or a file holding
    ``thermal_latency_s``."""
    spec = text.strip()
    if spec == "auto":
        return "auto"
    try:
        value = float(spec)
    except ValueError:
        if not os.path.exists(spec):
            raise InputError(
                f"--thermal-latency {text!r} is neither seconds, 'auto' nor an existing file"
            ) from None
        return load_thermal_latency(spec)
    if not math.isfinite(value):
        raise InputError(f"--thermal-latency must be finite, got {text!r}")
    return _checked(value, "--thermal-latency")
