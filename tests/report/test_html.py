"""The HTML report builder (no data: synthetic strings and a tiny PNG made here)."""

from __future__ import annotations

import base64
import re
import struct
import zlib
from html.parser import HTMLParser
from pathlib import Path

import pytest

from lasertherm.report.html import Badge, Report, esc, format_cell, slugify


def tiny_png(width: int = 2, height: int = 2) -> bytes:
    """A valid grey PNG built from the spec (no imaging library needed)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"".join(b"\x00" + bytes([128] * width) for _ in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    )


class Collector(HTMLParser):
    """Collects ids, hrefs, img srcs and whether any script/link/external reference is present."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: list[str] = []
        self.hrefs: list[str] = []
        self.srcs: list[str] = []
        self.tags: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        a = dict(attrs)
        if a.get("id"):
            self.ids.append(str(a["id"]))
        if a.get("href"):
            self.hrefs.append(str(a["href"]))
        if tag == "img":
            self.srcs.append(str(a.get("src")))

    def handle_data(self, data: str) -> None:
        self.text.append(data)


def parse(page: str) -> Collector:
    c = Collector()
    c.feed(page)
    c.close()
    return c


def test_sections_toc_scorecard_and_figures() -> None:
    rep = Report("Demo <report>", subtitle="seed 0", footer="made by a test")
    rep.score("Rotation error", "0.042°", "target method", status="good", target="extrinsics")
    rep.score("Detection rate", "n/a", status="na")
    sec = rep.section("Extrinsics", "extrinsics")
    sec.paragraph("The V target.")
    sec.table(["pose", "rms [mm]"], [[1, 1.23456], [2, None]], caption="per pose", precision=2)
    png = tiny_png()
    sec.figure(png, "scan with the fitted V", fig_id="fig-v")
    sec.key_values({"seed": 0, "version": "0.1.0"})
    sec.pre("fx 409.1\nfy 409.3", summary="printed output")
    fusion = rep.section("Fusion").notice("Skipped: needs the fused detections", "missing")
    fusion.available = False
    page = rep.render()
    doc = parse(page)
    assert page.startswith("<!DOCTYPE html>")
    assert {"extrinsics", "fusion", "fig-v"} <= set(doc.ids)
    assert "#extrinsics" in doc.hrefs
    assert "#fusion" in doc.hrefs
    # figure embedded, decodes back to the same bytes
    (src,) = doc.srcs
    assert src.startswith("data:image/png;base64,")
    assert base64.b64decode(src.split(",", 1)[1]) == png
    text = "".join(doc.text)
    assert "1.23" in text
    assert "1.2346" not in text
    assert "0.042°" in text
    assert "Skipped: needs the fused detections" in text
    assert "toc-na" in page
    assert "score-good" in page
    assert "score-na" in page


def test_self_contained_no_external_references() -> None:
    rep = Report("x")
    rep.section("a").figure(tiny_png(), "c")
    page = rep.render()
    doc = parse(page)
    assert "script" not in doc.tags
    assert "link" not in doc.tags
    assert not re.search(r"""(src|href)=["']?(https?:|//)""", page)
    assert all(h.startswith("#") for h in doc.hrefs)


def test_all_text_is_escaped() -> None:
    evil = "<script>alert(\"x\")</script> & 'q'"
    rep = Report(evil, subtitle=evil, footer=evil)
    rep.score(evil, evil, evil, target=evil)
    sec = rep.section(evil)
    sec.paragraph(evil).table([evil], [[evil]], caption=evil).key_values({evil: evil}, caption=evil)
    sec.pre(evil, summary=evil).notice(evil, "warn")
    sec.figure(tiny_png(), evil, fig_id=evil, alt=evil)
    page = rep.render()
    assert "<script>" not in page
    assert "alert(&quot;x&quot;)" in page
    doc = parse(page)
    assert "script" not in doc.tags
    # the evil string comes back intact as text wherever it was text
    assert "".join(doc.text).count(evil) >= 8


def test_section_ids_unique_and_slugs() -> None:
    rep = Report("x")
    a = rep.section("Same title")
    b = rep.section("Same title")
    assert a.section_id == "same-title"
    assert b.section_id == "same-title-2"
    assert slugify("Bland–Altman (fusion)!") == "bland-altman-fusion"
    assert slugify("¿¿") == "sec"


def test_format_cell_and_esc() -> None:
    assert format_cell(None) == "–"
    assert format_cell(float("nan")) == "–"
    assert format_cell(True) == "yes"
    assert format_cell(3) == "3"
    assert format_cell(1.0 / 3.0, 4) == "0.3333"
    assert esc("<a&b>") == "&lt;a&amp;b&gt;"


def test_bad_input_rejected() -> None:
    rep = Report("x")
    sec = rep.section("a")
    with pytest.raises(ValueError, match="not a PNG or JPEG"):
        sec.figure(b"GIF89a", "no")
    with pytest.raises(ValueError, match="cells"):
        sec.table(["a", "b"], [[1]])


def test_write_is_atomic_and_complete(tmp_path: Path) -> None:
    rep = Report("x")
    rep.section("a").paragraph("hello")
    out = rep.write(tmp_path / "sub" / "report.html")
    assert out.read_text(encoding="utf-8") == rep.render()
    assert [p.name for p in out.parent.iterdir()] == ["report.html"]


def test_write_failure_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rep = Report("x")

    def boom() -> str:
        raise RuntimeError("render failed")

    monkeypatch.setattr(rep, "render", boom)
    with pytest.raises(RuntimeError):
        rep.write(tmp_path / "report.html")
    assert list(tmp_path.iterdir()) == []


def test_badge_cells() -> None:
    rep = Report("x")
    rep.section("a").table(
        ["stage", "status"], [["fuse", Badge("ok <1>", "good")], ["noir", Badge("missing", "na")]]
    )
    page = rep.render()
    assert '<span class="badge badge-good">ok &lt;1&gt;</span>' in page
    assert '<span class="badge badge-na">missing</span>' in page


def test_jpeg_figures_get_their_mime_type() -> None:
    jpeg = b"\xff\xd8\xff\xe0" + b"\x00" * 16  # the magic is what the builder checks
    rep = Report("x")
    rep.section("a").figure(jpeg, "photo", fig_id="p")
    assert 'src="data:image/jpeg;base64,' in rep.render()
