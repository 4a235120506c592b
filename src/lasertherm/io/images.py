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
"""

from __future__ import annotations

import glob
import io
import os
import re
import stat
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.sensors import Image

IMAGE_SUFFIXES: frozenset[str] = frozenset(
    {".png", ".jpg", ".jpeg", ".jpe", ".jfif", ".tif", ".tiff", ".pgm", ".ppm", ".pnm", ".bmp"}
)
#: Largest image accepted by default (pixels): above every thermal camera and the 108 MP phone sensors; a
#: 120 MP 16-bit colour image decodes to 720 MB.
DEFAULT_MAX_PIXELS = 120_000_000
#: Largest image file read (bytes); far above what :data:`DEFAULT_MAX_PIXELS` pixels compress to.
MAX_FILE_BYTES = 1 << 30
#: Largest side accepted (JPEG's own limit is 65535).
MAX_SIDE = 65535

_GLOB_CHARS = re.compile(r"[*?\[]")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: JPEG start-of-frame markers (SOF0..SOF15 except DHT C4, JPG C8, DAC CC)
_SOF_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
_PROGRESSIVE_SOF = frozenset({0xC2, 0xC6, 0xCA, 0xCE})


@dataclass(frozen=True)
class ImageHeader:
    """What an image file's header declares (read without decoding the pixels).

    Attributes:
        format: ``"JPEG"``, ``"PNG"``, ``"TIFF"``, ``"BMP"``, ``"PNM"`` …
        width, height: pixels.
        channels: samples per pixel (1 grey, 3 colour, 4 with alpha; a palette image counts 3), or 0 if the
            header does not say.
        bits: bits per sample (8, 16, 32), or 0 if the header does not say.
        palette: the file stores palette indices (colour-mapped: colours are not measurements).
        progressive: a progressive JPEG.
    """

    format: str
    width: int
    height: int
    channels: int = 0
    bits: int = 0
    palette: bool = False
    progressive: bool = False

    @property
    def pixels(self) -> int:
        return self.width * self.height

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``."""
        return (self.width, self.height)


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


# ---- headers (no pixel decoding) --------------------------------------------------------------------


class _EndOfFileError(Exception):
    """The file ends inside its header (cut off)."""


def _read_exact(fh: BinaryIO, n: int) -> bytes:
    b = fh.read(n)
    if len(b) != n:
        raise _EndOfFileError
    return b


def _jpeg_header(fh: BinaryIO) -> ImageHeader | None:
    """Walk the JPEG's marker segments (seeking over their contents) up to its start-of-frame segment."""
    fh.seek(2)
    while True:
        b = _read_exact(fh, 1)
        if b != b"\xff":
            continue  # stray byte between segments (decoders skip them too)
        m = _read_exact(fh, 1)
        while m == b"\xff":  # fill bytes
            m = _read_exact(fh, 1)
        marker = m[0]
        if marker in (0xD9, 0xDA):  # EOI or SOS before any frame header
            return None
        if 0xD0 <= marker <= 0xD7 or marker in (0x01, 0x00):
            continue
        length = struct.unpack(">H", _read_exact(fh, 2))[0]
        if length < 2:
            return None
        if marker in _SOF_MARKERS:
            bits, height, width, comps = struct.unpack(">BHHB", _read_exact(fh, 6))
            return ImageHeader("JPEG", width, height, comps, bits, progressive=marker in _PROGRESSIVE_SOF)
        here = fh.tell()
        if fh.seek(here + length - 2) != here + length - 2 or not fh.read(1):
            raise _EndOfFileError
        fh.seek(-1, io.SEEK_CUR)


def _png_header(fh: BinaryIO) -> ImageHeader | None:
    fh.seek(8)
    head = _read_exact(fh, 8 + 13)
    if head[4:8] != b"IHDR":
        return None
    width, height, bits, colour_type = struct.unpack(">IIBB", head[8:18])
    channels = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}.get(colour_type, 0)
    return ImageHeader("PNG", width, height, channels, bits, palette=colour_type == 3)


#: TIFF field types: (struct code, size) of SHORT, LONG, LONG8
_TIFF_TYPES = {3: ("H", 2), 4: ("I", 4), 16: ("Q", 8)}


def _tiff_header(fh: BinaryIO) -> ImageHeader | None:
    """The first IFD of a TIFF or BigTIFF: width (256), height (257), BitsPerSample (258), Photometric (262,
    3 = palette), SamplesPerPixel (277)."""
    fh.seek(0)
    head = _read_exact(fh, 16)
    end = "<" if head[:2] == b"II" else ">"
    version = struct.unpack(end + "H", head[2:4])[0]
    if version == 42:
        ifd_at, count_fmt, entry_size, off_fmt = struct.unpack(end + "I", head[4:8])[0], "H", 12, "I"
    elif version == 43:
        ifd_at, count_fmt, entry_size, off_fmt = struct.unpack(end + "Q", head[8:16])[0], "Q", 20, "Q"
    else:
        return None
    fh.seek(ifd_at)
    n = struct.unpack(end + count_fmt, _read_exact(fh, struct.calcsize(count_fmt)))[0]
    if n > 4096:
        return None
    entries = _read_exact(fh, n * entry_size)
    tags: dict[int, int] = {}
    for k in range(n):
        e = entries[k * entry_size : (k + 1) * entry_size]
        tag, typ = struct.unpack(end + "HH", e[:4])
        if typ not in _TIFF_TYPES or tag not in (256, 257, 258, 262, 277):
            continue
        code, size = _TIFF_TYPES[typ]
        count = struct.unpack(end + off_fmt, e[4 : 4 + struct.calcsize(off_fmt)])[0]
        inline = e[4 + struct.calcsize(off_fmt) :]
        if count * size <= len(inline):
            tags[tag] = struct.unpack(end + code, inline[:size])[0]
        else:  # e.g. BitsPerSample (8, 8, 8) stored elsewhere: its first value
            back = fh.tell()
            fh.seek(struct.unpack(end + off_fmt, inline)[0])
            tags[tag] = struct.unpack(end + code, _read_exact(fh, size))[0]
            fh.seek(back)
    if 256 not in tags or 257 not in tags:
        return None
    palette = tags.get(262) == 3
    channels = 3 if palette else tags.get(277, 1)
    return ImageHeader("TIFF", tags[256], tags[257], channels, tags.get(258, 1), palette=palette)


def _bmp_header(fh: BinaryIO) -> ImageHeader | None:
    fh.seek(14)
    dib = _read_exact(fh, 4)
    size = struct.unpack("<I", dib)[0]
    if size == 12:  # OS/2 core header
        width, height, _planes, bpp = struct.unpack("<HHHH", _read_exact(fh, 8))
    elif size >= 40:
        width, height, _planes, bpp = struct.unpack("<iiHH", _read_exact(fh, 12))
    else:
        return None
    return ImageHeader("BMP", abs(width), abs(height), 1 if bpp <= 8 else bpp // 8, 8, palette=bpp <= 8)


def _pnm_header(fh: BinaryIO) -> ImageHeader | None:
    """Netpbm P1-P6: magic, width, height (and maxval) as whitespace-separated text with # comments."""
    fh.seek(0)
    text = fh.read(4096)
    magic = text[:2].decode("latin-1")
    tokens: list[bytes] = []
    for line in text[2:].split(b"\n"):
        tokens += line.split(b"#", 1)[0].split()
        if len(tokens) >= (2 if magic in ("P1", "P4") else 3):
            break
    try:
        width, height = int(tokens[0]), int(tokens[1])
        maxval = 1 if magic in ("P1", "P4") else int(tokens[2])
    except (IndexError, ValueError):
        return None
    channels = 3 if magic in ("P3", "P6") else 1
    return ImageHeader("PNM", width, height, channels, 16 if maxval > 255 else 8)


def _header_of(fh: BinaryIO) -> ImageHeader | None:
    sig = fh.read(8)
    if sig[:2] == b"\xff\xd8":
        return _jpeg_header(fh)
    if sig == _PNG_SIGNATURE:
        return _png_header(fh)
    if sig[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return _tiff_header(fh)
    if sig[:2] == b"BM":
        return _bmp_header(fh)
    if sig[:1] == b"P" and sig[1:2] in b"123456" and sig[2:3].isspace():
        return _pnm_header(fh)
    return None


def read_header(path: str | os.PathLike[str]) -> ImageHeader:
    """What the file's header declares, read without decoding pixels (JPEG, PNG, TIFF/BigTIFF, BMP, PNM).

    Reads a few bytes (JPEG: seeks over the APPn segments to the frame header).

    Raises:
        InputError: not a regular file, unreadable, cut off inside its header, or not an image of these
            formats.
    """
    p = Path(path)
    _require_regular(p)
    try:
        with p.open("rb") as fh:
            header = _header_of(fh)
    except _EndOfFileError as err:
        raise InputError(
            f"image {str(p)!r} is cut off (it ends inside its header); copy the file again"
        ) from err
    except OSError as err:
        raise InputError(f"cannot read image {str(p)!r}: {err.strerror or err}") from err
    except struct.error as err:
        raise InputError(f"cannot decode image {str(p)!r}; its header is damaged") from err
    if header is None:
        raise InputError(f"cannot decode image {str(p)!r}; the file is damaged or not an image")
    return header


def _require_regular(p: Path) -> None:
    try:
        st = p.stat()
    except FileNotFoundError as err:
        raise InputError(f"image {str(p)!r} does not exist") from err
    except OSError as err:
        raise InputError(f"cannot read image {str(p)!r}: {err.strerror or err}") from err
    if not stat.S_ISREG(st.st_mode):
        raise InputError(
            f"image {str(p)!r} is not a regular file (a device, FIFO or folder); give image files"
        )
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(
            f"image {str(p)!r} is {st.st_size / 2**30:.1f} GiB, larger than any camera image "
            f"({MAX_FILE_BYTES / 2**30:.0f} GiB limit); it is not a camera image"
        )


def check_header(
    header: ImageHeader,
    name: str,
    *,
    max_pixels: int = DEFAULT_MAX_PIXELS,
    expect_size: tuple[int, int] | None = None,
    expect_from: str = "the camera file",
) -> None:
    """Refuse, before decoding, an image whose declared size is impossible or not the expected one.

    Args:
        header: from :func:`read_header`.
        name: the file's name for the message.
        max_pixels: largest ``width * height`` accepted.
        expect_size: ``(width, height)`` the images must have (the camera file's), if known.
        expect_from: what ``expect_size`` comes from, for the message.
    Raises:
        InputError: zero or over-large dimensions, or not ``expect_size``.
    """
    w, h = header.width, header.height
    if w <= 0 or h <= 0:
        raise InputError(f"image {name!r} declares {w}x{h} pixels; the file is damaged")
    if expect_size is not None and (w, h) != tuple(expect_size):
        ew, eh = expect_size
        raise InputError(
            f"image {name!r} is {w}x{h} but {expect_from} is for {ew}x{eh} images; use the images of that "
            "camera (or its camera file)"
        )
    if header.pixels > max_pixels or w > MAX_SIDE or h > MAX_SIDE:
        raise InputError(
            f"image {name!r} declares {w}x{h} pixels ({header.pixels / 1e6:.0f} MP), more than the "
            f"{max_pixels / 1e6:.0f} MP limit: it would take {_decoded_bytes(header) / 2**30:.1f} GiB to "
            "decode; it is not a camera image (damaged or hostile) — remove it"
        )


def _decoded_bytes(header: ImageHeader) -> int:
    return header.pixels * max(header.channels, 1) * max(header.bits // 8, 1)


# ---- completeness ------------------------------------------------------------------------------------


def _jpeg_data_end(data: bytes) -> int | None:
    """Offset just past the JPEG's end-of-image marker, or None if the coded data ends before it.

    Walks marker segments by their lengths and, after each start-of-scan, the entropy-coded data up to the
    next marker (``0xFF`` followed by a byte other than ``0x00`` stuffing or ``RSTn``). Bytes after the end
    marker (FLIR, phones) are not part of the image."""
    n = len(data)
    pos = 2
    while pos < n:
        if data[pos] != 0xFF:
            nxt = data.find(b"\xff", pos)
            if nxt < 0:
                return None
            pos = nxt
            continue
        pos += 1
        while pos < n and data[pos] == 0xFF:
            pos += 1
        if pos >= n:
            return None
        marker = data[pos]
        pos += 1
        if marker == 0xD9:
            return pos
        if 0xD0 <= marker <= 0xD7 or marker in (0x00, 0x01):
            continue
        if pos + 2 > n:
            return None
        length = (data[pos] << 8) | data[pos + 1]
        pos += length
        if length < 2 or pos > n:
            return None
        if marker == 0xDA:  # entropy-coded data follows
            while True:
                ff = data.find(b"\xff", pos)
                if ff < 0 or ff + 1 >= n:
                    return None
                b = data[ff + 1]
                if b == 0x00 or 0xD0 <= b <= 0xD7 or b == 0xFF:
                    pos = ff + 1 if b == 0xFF else ff + 2
                    continue
                pos = ff
                break
    return None


def _png_data_end(data: bytes) -> int | None:
    """Offset just past the PNG's ``IEND`` chunk, or None if a chunk runs past the end of the file."""
    n = len(data)
    pos = 8
    while pos + 8 <= n:
        length = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if end > n:
            return None
        if kind == b"IEND":
            return end
        pos = end
    return None


def _cut_off_at(data: bytes, header: ImageHeader) -> bool:
    if header.format == "JPEG":
        return _jpeg_data_end(data) is None
    if header.format == "PNG":
        return _png_data_end(data) is None
    return False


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
