"""Image folders and globs as a source of frames (intrinsic calibration).

A source is a directory (its image files, not recursive), a glob pattern (``frames/*.png``,
``run*/img_??.tiff``) or a single image file. Files are ordered deterministically by a natural sort of
their path (``img2`` before ``img10``). Supported: 8- and 16-bit PNG, JPEG, TIFF (also PGM/PPM/BMP),
grey or colour; read with OpenCV unchanged (16-bit stays 16-bit).

Encodings of the returned :class:`lasertherm.sensors.Image`: ``mono8``, ``mono16``, ``bgr8``, ``bgr16``
(colour with alpha is reduced to BGR). ``stamp_ns`` is the file's position in the sorted list (0, 1, 2 …
nanoseconds): image files carry no header stamp.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.sensors import Image

IMAGE_SUFFIXES: frozenset[str] = frozenset(
    {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".pgm", ".ppm", ".pnm", ".bmp"}
)
_GLOB_CHARS = re.compile(r"[*?\[]")


def _natural_key(path: Path) -> tuple[tuple[int, int | str], ...]:
    parts = re.split(r"(\d+)", str(path))
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in parts if p != "")


def list_image_files(source: str | os.PathLike[str]) -> list[Path]:
    """The image files of a folder, glob or single file, naturally sorted.

    Raises:
        InputError: the folder/file does not exist, or it holds no image files.
    """
    text = os.fspath(source)
    path = Path(text)
    if path.is_dir():
        files = [p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
        where = f"folder {text!r}"
    elif path.is_file():
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(
                f"{text!r} is not an image file (supported: {', '.join(sorted(IMAGE_SUFFIXES))}); "
                "give a folder, a glob or an image"
            )
        files = [path]
        where = f"file {text!r}"
    elif _GLOB_CHARS.search(text):
        files = [Path(p) for p in glob.glob(text) if Path(p).is_file()]
        files = [p for p in files if p.suffix.lower() in IMAGE_SUFFIXES]
        where = f"glob {text!r}"
    else:
        raise InputError(f"image source {text!r} does not exist; give a folder, a glob (quoted) or a file")
    if not files:
        raise InputError(
            f"no image files in {where} (looked for {', '.join(sorted(IMAGE_SUFFIXES))}); check the path"
        )
    return sorted(files, key=_natural_key)


def _is_cut_off(data: npt.NDArray[np.uint8]) -> bool:
    """True for a JPEG without its end-of-image marker or a PNG without its IEND chunk."""
    head = bytes(data[:8])
    tail = bytes(data[-64:]).rstrip(b"\x00\r\n ")
    if head[:2] == b"\xff\xd8":
        return not tail.endswith(b"\xff\xd9")
    if head == b"\x89PNG\r\n\x1a\n":
        return b"IEND" not in tail
    return False


def read_image(path: str | os.PathLike[str], stamp_ns: int = 0) -> Image:
    """Read one image file unchanged (8 or 16 bit, grey or colour).

    Raises:
        InputError: the file is missing, unreadable or of an unsupported depth.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"image {str(p)!r} does not exist")
    try:
        data = np.fromfile(p, dtype=np.uint8)
        px = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except (OSError, cv2.error) as err:
        raise InputError(f"cannot read image {str(p)!r}: {err}; is the file complete?") from err
    if px is None:
        raise InputError(f"cannot decode image {str(p)!r}; the file is damaged or not an image")
    if _is_cut_off(data):
        # some OpenCV versions decode the readable part of a cut-off JPEG/PNG without complaint
        raise InputError(f"image {str(p)!r} is cut off (no end marker); copy the file again")
    if px.dtype not in (np.uint8, np.uint16):
        raise InputError(f"image {str(p)!r} has {px.dtype} pixels; only 8- and 16-bit images are supported")
    if px.ndim == 3 and px.shape[2] == 1:
        px = px[:, :, 0]
    if px.ndim == 3:
        if px.shape[2] == 4:
            px = cv2.cvtColor(px, cv2.COLOR_BGRA2BGR)
        elif px.shape[2] != 3:
            raise InputError(f"image {str(p)!r} has {px.shape[2]} channels; use grey or colour images")
    bits = "8" if px.dtype == np.uint8 else "16"
    encoding = f"mono{bits}" if px.ndim == 2 else f"bgr{bits}"
    return Image(
        stamp_ns=int(stamp_ns), pixels=np.ascontiguousarray(px), encoding=encoding, frame_id="camera"
    )


def iter_images(source: str | os.PathLike[str]) -> Iterator[tuple[str, Image]]:
    """``(file name, Image)`` for each file of the source in sorted order (one file in memory at a time)."""
    for i, path in enumerate(list_image_files(source)):
        yield path.name, read_image(path, stamp_ns=i)


def is_image_source(source: str | os.PathLike[str]) -> bool:
    """True if ``source`` looks like a folder of images, an image file or a glob (not a bag)."""
    text = os.fspath(source)
    path = Path(text)
    if path.is_dir():
        bag_folder = any(path.glob("*.db3")) or any(path.glob("*.mcap")) or (path / "metadata.yaml").is_file()
        return not bag_folder
    if path.is_file():
        return path.suffix.lower() in IMAGE_SUFFIXES
    return bool(_GLOB_CHARS.search(text))
