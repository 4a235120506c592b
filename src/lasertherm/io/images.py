"""Image folders and globs as a source of frames (intrinsic calibration), read as real cameras write them.

A source is a directory (its image files, not recursive), a glob pattern (``frames/*.png``,
``run*/img_??.tiff``) or a single image file. Files are ordered deterministically by a natural sort of
their path (``img2`` before ``img10``). Extensions are matched case-blind (``IMG_0001.JPG``); in a folder,
files that are not images (``notes.txt``, ``Thumbs.db``) and hidden files (``.DS_Store``, macOS's
``._IMG_0001.JPG`` resource forks) are skipped and reported through ``on_note``.

Supported: JPEG (baseline and progressive, any APPn/EXIF segments, bytes after the end-of-image marker as
FLIR and phone cameras write them), PNG (8/16 bit, grey, colour, palette), TIFF (8/16 bit, 32-bit float),
PGM/PPM/PNM, BMP. Pixels are read with OpenCV unchanged (16-bit stays 16-bit; EXIF orientation is *not*
applied: the pixels are used as the sensor wrote them, which is what an intrinsic calibration needs).

What the pixels mean (see :class:`ImageHeader` and the notes :func:`iter_images` gives):

- 8-bit grey: intensities. A colour JPEG whose three channels are equal (a grey picture saved as colour)
  is returned as grey (``mono8``).
- 8-bit colour or palette images (a thermal camera's colour-mapped JPEG, e.g. FLIR's "iron"): the colours are
  a palette, *not* temperatures. Usable for grid detection (the detector uses their grey brightness), not as
  temperatures.
- 16-bit grey (PNG/TIFF exports): raw counts or scaled temperatures, returned as stored (``mono16``); the
  caller decides the scale (:class:`lasertherm.sensors.ThermalEncoding`).
- 32-bit float grey TIFF: usually temperatures (``32FC1``), returned as stored.

Before anything is decoded, the header's dimensions are checked against ``max_pixels`` (default
:data:`DEFAULT_MAX_PIXELS`) and, when given, the size the camera file expects: a 1 MB PNG declaring
30000×30000 pixels is refused after reading its first 33 bytes, instead of allocating gigabytes. A file is
*cut off* when its coded data ends before the image does (a JPEG's entropy-coded data without the
end-of-image marker, a PNG without its ``IEND`` chunk, or any file the decoder cannot decode) — not when bytes
follow the end marker.

Encodings of the returned :class:`lasertherm.sensors.Image`: ``mono8``, ``mono16``, ``32FC1``, ``bgr8``,
``bgr16`` (alpha is dropped). ``stamp_ns`` is the file's position in the sorted list (0, 1, 2 … nanoseconds):
image files carry no header stamp.

The header parsing and the checks before decoding are in :mod:`.image_headers` (re-exported here); this
module lists the sources and decodes the pixels.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.io.image_headers import (
    DEFAULT_MAX_PIXELS,
    MAX_FILE_BYTES,
    MAX_SIDE,
    ImageHeader,
    _cut_off_at,
    check_header,
    read_header,
)
from lasertherm.sensors import Image

__all__ = [
    "DEFAULT_MAX_PIXELS",
    "IMAGE_SUFFIXES",
    "MAX_FILE_BYTES",
    "MAX_SIDE",
    "ImageHeader",
    "check_header",
    "describe_pixels",
    "is_image_source",
    "iter_images",
    "list_image_files",
    "read_header",
    "read_image",
]

IMAGE_SUFFIXES: frozenset[str] = frozenset(
    {".png", ".jpg", ".jpeg", ".jpe", ".jfif", ".tif", ".tiff", ".pgm", ".ppm", ".pnm", ".bmp"}
)

_GLOB_CHARS = re.compile(r"[*?\[]")


def _natural_key(path: Path) -> tuple[tuple[int, int | str], ...]:
    parts = re.split(r"(\d+)", str(path))
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in parts if p != "")


def _is_image_name(path: Path) -> bool:
    return path.suffix.lower() in IMAGE_SUFFIXES and not path.name.startswith(".")


def list_image_files(source: str | os.PathLike[str], skipped: list[str] | None = None) -> list[Path]:
    """The image files of a folder, glob or single file, naturally sorted.

    Args:
        source: a folder (not recursive), a glob pattern or one image file.
        skipped: if given, gets the names of the folder's (or glob's) regular files that are not images
            (other extensions, hidden files such as ``.DS_Store`` or ``._IMG_1.JPG``).
    Raises:
        InputError: the folder/file does not exist, or it holds no image files.
    """
    text = os.fspath(source)
    path = Path(text)
    if path.is_dir():
        candidates = [p for p in path.iterdir() if p.is_file()]
        where = f"folder {text!r}"
    elif path.is_file():
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(
                f"{text!r} is not an image file (supported: {', '.join(sorted(IMAGE_SUFFIXES))}); "
                "give a folder, a glob or an image"
            )
        return [path]
    elif path.exists():
        raise InputError(
            f"image source {text!r} is not a regular file or folder; give a folder, glob or file"
        )
    elif _GLOB_CHARS.search(text):
        candidates = [Path(p) for p in glob.glob(text) if Path(p).is_file()]
        where = f"glob {text!r}"
    else:
        raise InputError(f"image source {text!r} does not exist; give a folder, a glob (quoted) or a file")
    files = [p for p in candidates if _is_image_name(p)]
    if skipped is not None:
        skipped.extend(sorted((p.name for p in candidates if not _is_image_name(p)), key=_natural_key_name))
    if not files:
        raise InputError(
            f"no image files in {where} (looked for {', '.join(sorted(IMAGE_SUFFIXES))}); check the path"
        )
    return sorted(files, key=_natural_key)


def _natural_key_name(name: str) -> tuple[tuple[int, int | str], ...]:
    return _natural_key(Path(name))


# ---- reading -----------------------------------------------------------------------------------------


def _decode(data: npt.NDArray[np.uint8]) -> npt.NDArray[np.generic] | None:
    """``cv2.imdecode`` unchanged, with OpenCV's own error log (libtiff, libpng) silenced: the caller raises
    one line instead."""
    set_level = getattr(getattr(cv2, "utils", None), "logging", None)
    old = None
    if set_level is not None and hasattr(set_level, "setLogLevel"):
        old = set_level.setLogLevel(set_level.LOG_LEVEL_SILENT)
    try:
        px = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        px = None
    finally:
        if old is not None and set_level is not None:
            set_level.setLogLevel(old)
    return None if px is None else np.asarray(px)


def _is_grey_colour(px: npt.NDArray[np.generic]) -> bool:
    """A colour image whose channels are equal up to JPEG's chroma rounding (a grey picture stored as
    colour)."""
    if px.dtype != np.uint8:
        return bool(np.array_equal(px[:, :, 0], px[:, :, 1]) and np.array_equal(px[:, :, 1], px[:, :, 2]))
    step = max(1, int(np.sqrt(px.shape[0] * px.shape[1] / 250_000)))
    s = px[::step, ::step].astype(np.int16)
    d = np.maximum(np.abs(s[:, :, 0] - s[:, :, 1]), np.abs(s[:, :, 1] - s[:, :, 2]))
    return bool(np.percentile(d, 99.9) <= 3)


def read_image(
    path: str | os.PathLike[str],
    stamp_ns: int = 0,
    *,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    expect_size: tuple[int, int] | None = None,
    header: ImageHeader | None = None,
) -> Image:
    """Read one image file as the camera wrote it (8 or 16 bit, grey, colour or palette; float TIFF).

    Args:
        path: the file.
        stamp_ns: stamp of the returned image.
        max_pixels: refuse (before decoding) images whose header declares more pixels.
        expect_size: ``(width, height)`` from the camera file, if any: other sizes are refused before
            decoding.
        header: the file's :func:`read_header`, if already read.
    Raises:
        InputError: the file is missing, not a regular file, declares an impossible or unexpected size, is cut
            off or damaged, or holds pixels of an unsupported kind.
    """
    p = Path(path)
    hdr = header if header is not None else read_header(p)
    check_header(hdr, str(p), max_pixels=max_pixels, expect_size=expect_size)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"cannot read image {str(p)!r}: {err.strerror or err}") from err
    if _cut_off_at(raw, hdr):
        raise InputError(
            f"image {str(p)!r} is cut off (its {hdr.format} data ends before the end of the image, "
            f"{len(raw)} bytes); copy the file again"
        )
    px = _decode(np.frombuffer(raw, dtype=np.uint8))
    if px is None:
        raise InputError(f"cannot decode image {str(p)!r}; the file is damaged, cut off or not an image")
    if px.ndim == 3 and px.shape[2] == 1:
        px = px[:, :, 0]
    if px.ndim == 3:
        if px.shape[2] == 4:
            px = np.asarray(cv2.cvtColor(np.asarray(px, dtype=px.dtype), cv2.COLOR_BGRA2BGR))
        elif px.shape[2] == 2:  # grey + alpha
            px = px[:, :, 0]
        elif px.shape[2] != 3:
            raise InputError(f"image {str(p)!r} has {px.shape[2]} channels; use grey or colour images")
    if px.dtype == np.float32 and px.ndim == 2:
        encoding = "32FC1"
    elif px.dtype in (np.uint8, np.uint16):
        if px.ndim == 3 and not hdr.palette and _is_grey_colour(px):
            px = px[:, :, 1]
        bits = "8" if px.dtype == np.uint8 else "16"
        encoding = f"mono{bits}" if px.ndim == 2 else f"bgr{bits}"
    else:
        raise InputError(
            f"image {str(p)!r} has {px.dtype} pixels{' in colour' if px.ndim == 3 else ''}; supported are 8- "
            "and 16-bit images and 32-bit float grey TIFFs"
        )
    return Image(
        stamp_ns=int(stamp_ns), pixels=np.ascontiguousarray(px), encoding=encoding, frame_id="camera"
    )


def describe_pixels(image: Image, header: ImageHeader | None = None) -> str:
    """What the pixels of an image read by :func:`read_image` mean, in a few words (module docstring)."""
    enc = image.encoding
    if header is not None and header.palette:
        return "palette (colour-mapped) image: its colours are not temperatures"
    if enc.startswith("bgr"):
        return (
            "colour image: if it is a colour-mapped thermal image (e.g. FLIR's iron palette), its colours "
            "are a palette, not temperatures"
        )
    if enc == "mono16":
        return "16-bit grey: raw counts or scaled temperatures, used as stored"
    if enc == "32FC1":
        return "32-bit float grey: used as stored (usually temperatures)"
    return "8-bit grey"


def iter_images(
    source: str | os.PathLike[str],
    *,
    on_note: Callable[[str], None] | None = None,
    expect_size: tuple[int, int] | None = None,
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> Iterator[tuple[str, Image]]:
    """``(file name, Image)`` for each file of the source in sorted order (one file in memory at a time).

    Every file's header is read first (a few bytes each) and checked — dimensions against ``max_pixels``, the
    camera file's ``expect_size`` if given, else the first image's size — so that a bomb or an image of
    another camera is refused before anything is decoded.

    Args:
        source: folder, glob or file (:func:`list_image_files`).
        on_note: gets one line per thing the user should know: files skipped in the folder, and what the
            pixels mean when they are not plain grey intensities (palette colours, 16-bit counts).
        expect_size: ``(width, height)`` the camera file is for, if any.
        max_pixels: see :func:`check_header`.
    Raises:
        InputError: see :func:`list_image_files`, :func:`read_header`, :func:`check_header`,
            :func:`read_image`.
    """
    skipped: list[str] = []
    files = list_image_files(source, skipped)
    if skipped and on_note is not None:
        shown = ", ".join(skipped[:5]) + (f" and {len(skipped) - 5} more" if len(skipped) > 5 else "")
        on_note(f"skipped {len(skipped)} file(s) that are not images: {shown}")
    headers = [read_header(p) for p in files]
    first = files[0].name
    for path, hdr in zip(files, headers, strict=True):
        if expect_size is not None:
            check_header(hdr, path.name, max_pixels=max_pixels, expect_size=expect_size)
        else:
            check_header(hdr, path.name, max_pixels=max_pixels)
            if hdr.size != headers[0].size:
                raise InputError(
                    f"{path.name} is {hdr.width}x{hdr.height} but {first} is "
                    f"{headers[0].width}x{headers[0].height}; calibrate one camera (one image size) at a time"
                )
    told: set[str] = set()
    for i, (path, hdr) in enumerate(zip(files, headers, strict=True)):
        image = read_image(path, stamp_ns=i, max_pixels=max_pixels, header=hdr)
        what = describe_pixels(image, hdr)
        if on_note is not None and what != "8-bit grey" and what not in told:
            told.add(what)
            on_note(f"{path.name} (and the images like it): {what}; used for grid detection as they are")
        yield path.name, image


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
