"""Read and write target YAML files (``triangles:`` a list of three ``[x, y, z]`` vertices, metres)."""

from __future__ import annotations

import os

from lasertherm.calibration.target import Target, target_from_dict
from lasertherm.io.files import dump_yaml, load_yaml, write_text_atomic


def load_target(path: str | os.PathLike[str]) -> Target:
    """Load a target YAML (``triangles:`` list of three ``[x, y, z]`` vertices each, metres)."""
    return target_from_dict(load_yaml(path, "target file"), str(path))


def save_target(target: Target, path: str | os.PathLike[str]) -> None:
    text = (
        "# lasertherm calibration target: triangles in the target frame, metres (docs/extrinsics.md)\n"
        + dump_yaml(target.to_dict())
    )
    write_text_atomic(path, text)
