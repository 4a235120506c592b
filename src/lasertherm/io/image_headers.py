"""What an image file declares, read from its first bytes without decoding pixels, and the checks made on
it before anything is decoded (docs/images.md, docs/bad-input.md).

:func:`read_header` parses JPEG (seeking over APPn/EXIF segments to the frame header; baseline and
progressive), PNG, TIFF/BigTIFF, BMP and PGM/PPM/PNM headers into an :class:`ImageHeader`;
:func:`check_header` refuses a declared size that is impossible, above ``max_pixels``
(:data:`DEFAULT_MAX_PIXELS`) or not the camera file's, so that a 1 MB PNG declaring 30000x30000 pixels costs
33 bytes of reading instead of gigabytes. A file larger than :data:`MAX_FILE_BYTES` or not a regular file is
refused. Completeness: a JPEG whose entropy-coded data ends before its end-of-image marker, or a PNG without
its ``IEND`` chunk, is *cut off* (bytes after the end marker are not). Re-exported by
:mod:`lasertherm.io.images`, which decodes the pixels.
"""

from __future__ import annotations

import io
import os
import stat
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from lasertherm.errors import InputError

#: Largest image accepted by default (pixels): above every thermal camera and the 108 MP phone sensors; a
#: 120 MP 16-bit colour image decodes to 720 MB.
DEFAULT_MAX_PIXELS = 120_000_000
#: Largest image file read (bytes); far above what :data:`DEFAULT_MAX_PIXELS` pixels compress to.
MAX_FILE_BYTES = 1 << 30
#: Largest side accepted (JPEG's own limit is 65535).
MAX_SIDE = 65535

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
