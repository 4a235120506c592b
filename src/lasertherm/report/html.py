"""A small, dependency-free builder for self-contained HTML reports.

A :class:`Report` holds a title, a summary *scorecard* (a row of headline numbers, each with a status
colour), and an ordered list of :class:`Section` objects. A section holds blocks: paragraphs, key/value
lists, tables, figures (PNG or JPEG bytes embedded as ``data:`` URIs), preformatted text (a command's
printed output) and notices; a section without its result is shown greyed (``available = False``).
:meth:`Report.render` returns one HTML string with the stylesheet inlined and a table of contents;
:meth:`Report.write` writes it atomically.

Every piece of text that goes into the page is HTML-escaped here; callers pass plain strings, never markup.
Only the standard library is used (figures arrive as PNG bytes; see :mod:`lasertherm.report.figures`).
"""

from __future__ import annotations

import base64
import html
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from lasertherm.io.files import write_text_atomic

Status = Literal["good", "warn", "bad", "info", "na"]
NoticeKind = Literal["info", "warn", "missing"]
FigureSize = Literal["auto", "wide", "half"]


@dataclass(frozen=True)
class Badge:
    """A table cell shown as a coloured pill (e.g. a stage's status)."""

    text: str
    status: Status = "info"

    def html(self) -> str:
        return f'<span class="badge badge-{self.status}">{esc(self.text)}</span>'


Cell = str | int | float | Badge | None

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"


def esc(text: object) -> str:
    """HTML-escape ``str(text)`` (quotes included)."""
    return html.escape(str(text), quote=True)


def slugify(text: str) -> str:
    """An id-safe slug: lower-case ASCII letters, digits and dashes (``"sec"`` if nothing is left)."""
    s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")
    return s or "sec"


def format_cell(value: str | int | float | None, precision: int = 3) -> str:
    """Table cell text: ``None`` -> an en dash, floats with ``precision`` decimals, the rest ``str``."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.{precision}f}"
    return str(value)


# ---- blocks ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Paragraph:
    text: str

    def html(self) -> str:
        return f"<p>{esc(self.text)}</p>"


@dataclass(frozen=True)
class Heading:
    """A sub-heading inside a section (``<h3>``)."""

    text: str

    def html(self) -> str:
        return f"<h3>{esc(self.text)}</h3>"


@dataclass(frozen=True)
class KeyValues:
    """A two-column definition list (``key: value``)."""

    items: tuple[tuple[str, str], ...]
    caption: str | None = None

    def html(self) -> str:
        rows = "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in self.items)
        cap = f'<div class="caption">{esc(self.caption)}</div>' if self.caption else ""
        return f'<div class="kv-wrap">{cap}<dl class="kv">{rows}</dl></div>'


@dataclass(frozen=True)
class Table:
    """A table: ``headers`` (M,), ``rows`` (N, M) of cells; numeric cells are right-aligned. With
    ``summary`` the table is folded (``<details>``) under that line."""

    headers: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    caption: str | None = None
    precision: int = 3
    summary: str | None = None

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.headers):
                raise ValueError(f"table row {i} has {len(row)} cells, expected {len(self.headers)}")

    def html(self) -> str:
        def numeric(c: Cell) -> bool:
            return isinstance(c, int | float) and not isinstance(c, bool)

        num_cols = [
            bool(self.rows)
            and all(numeric(r[j]) or r[j] is None for r in self.rows)
            and any(numeric(r[j]) for r in self.rows)
            for j in range(len(self.headers))
        ]
        head = "".join(
            f'<th class="num">{esc(h)}</th>' if num_cols[j] else f"<th>{esc(h)}</th>"
            for j, h in enumerate(self.headers)
        )
        body = []
        for row in self.rows:
            cells = []
            for c in row:
                if isinstance(c, Badge):
                    cells.append(f"<td>{c.html()}</td>")
                    continue
                cls = ' class="num"' if numeric(c) else ""
                cells.append(f"<td{cls}>{esc(format_cell(c, self.precision))}</td>")
            body.append("<tr>" + "".join(cells) + "</tr>")
        cap = f"<caption>{esc(self.caption)}</caption>" if self.caption else ""
        table = (
            f'<div class="table-wrap"><table>{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table></div>"
        )
        if self.summary is None:
            return table
        return f"<details><summary>{esc(self.summary)}</summary>{table}</details>"


@dataclass(frozen=True)
class Figure:
    """A PNG (or JPEG) image embedded as base64, with a caption. ``fig_id`` becomes the element id.

    ``size``: ``auto`` (natural size, at most the page width), ``wide`` (on a line of its own), ``half`` (two
    side by side, scaled to half the page width).
    """

    png: bytes
    caption: str
    fig_id: str
    alt: str = ""
    size: FigureSize = "auto"

    def __post_init__(self) -> None:
        if not (self.png.startswith(PNG_MAGIC) or self.png.startswith(JPEG_MAGIC)):
            raise ValueError(f"figure {self.fig_id!r}: data is not a PNG or JPEG image")

    @property
    def mime(self) -> str:
        return "image/png" if self.png.startswith(PNG_MAGIC) else "image/jpeg"

    def html(self) -> str:
        b64 = base64.b64encode(self.png).decode("ascii")
        cls = "figure" if self.size == "auto" else f"figure {self.size}"
        return (
            f'<figure class="{cls}" id="{esc(self.fig_id)}">'
            f'<img src="data:{self.mime};base64,{b64}" alt="{esc(self.alt or self.caption)}" loading="lazy">'
            f"<figcaption>{esc(self.caption)}</figcaption></figure>"
        )


@dataclass(frozen=True)
class Preformatted:
    """Monospaced text, e.g. the output a command printed; collapsible when ``summary`` is given."""

    text: str
    summary: str | None = None
    open: bool = False

    def html(self) -> str:
        pre = f"<pre>{esc(self.text)}</pre>"
        if self.summary is None:
            return pre
        op = " open" if self.open else ""
        return f"<details{op}><summary>{esc(self.summary)}</summary>{pre}</details>"


@dataclass(frozen=True)
class Notice:
    """A highlighted box: ``info``, ``warn``, or ``missing`` (a result that was not produced)."""

    text: str
    kind: NoticeKind = "info"

    def html(self) -> str:
        return f'<div class="notice notice-{self.kind}">{esc(self.text)}</div>'


Block = Heading | Paragraph | KeyValues | Table | Figure | Preformatted | Notice


@dataclass
class Section:
    """One section of the report (``<section id=...>``), listed in the table of contents."""

    title: str
    section_id: str
    blocks: list[Block] = field(default_factory=list)
    available: bool = True

    def heading(self, text: str) -> Section:
        self.blocks.append(Heading(text))
        return self

    def paragraph(self, text: str) -> Section:
        self.blocks.append(Paragraph(text))
        return self

    def key_values(
        self, items: Mapping[str, object] | Iterable[tuple[str, object]], caption: str | None = None
    ) -> Section:
        pairs = items.items() if isinstance(items, Mapping) else items
        self.blocks.append(
            KeyValues(tuple((str(k), format_cell(v) if v is None else str(v)) for k, v in pairs), caption)
        )
        return self

    def table(
        self,
        headers: Sequence[str],
        rows: Iterable[Sequence[Cell]],
        caption: str | None = None,
        precision: int = 3,
        summary: str | None = None,
    ) -> Section:
        self.blocks.append(Table(tuple(headers), tuple(tuple(r) for r in rows), caption, precision, summary))
        return self

    def figure(
        self, png: bytes, caption: str, fig_id: str | None = None, alt: str = "", size: FigureSize = "auto"
    ) -> Section:
        fid = fig_id or f"{self.section_id}-fig{sum(isinstance(b, Figure) for b in self.blocks) + 1}"
        self.blocks.append(Figure(png, caption, fid, alt, size))
        return self

    def figure_file(
        self, path: str | os.PathLike[str], caption: str, fig_id: str | None = None, size: FigureSize = "auto"
    ) -> Section:
        """Embed a PNG file (read now; the page does not reference the file)."""
        return self.figure(Path(path).read_bytes(), caption, fig_id, size=size)

    def pre(self, text: str, summary: str | None = None, open: bool = False) -> Section:
        self.blocks.append(Preformatted(text, summary, open))
        return self

    def notice(self, text: str, kind: NoticeKind = "info") -> Section:
        self.blocks.append(Notice(text, kind))
        return self

    def html(self) -> str:
        cls = "section" if self.available else "section unavailable"
        inner = "\n".join(b.html() for b in self.blocks)
        head = f'<section class="{cls}" id="{esc(self.section_id)}"><h2>{esc(self.title)}</h2>'
        return f"{head}\n{inner}\n</section>"


@dataclass(frozen=True)
class ScoreItem:
    """One tile of the scorecard: a label, the headline value (text), a detail line, a status colour."""

    label: str
    value: str
    detail: str = ""
    status: Status = "info"
    target: str | None = None  # section id the tile links to

    def html(self) -> str:
        detail = f'<div class="score-detail">{esc(self.detail)}</div>' if self.detail else ""
        body = (
            f'<div class="score-label">{esc(self.label)}</div>'
            f'<div class="score-value">{esc(self.value)}</div>{detail}'
        )
        if self.target:
            return f'<a class="score score-{self.status}" href="#{esc(self.target)}">{body}</a>'
        return f'<div class="score score-{self.status}">{body}</div>'


# ---- the report --------------------------------------------------------------------------------------


class Report:
    """A self-contained HTML report: title, scorecard, table of contents, sections, footer."""

    def __init__(self, title: str, subtitle: str = "", footer: str = "") -> None:
        self.title = title
        self.subtitle = subtitle
        self.footer = footer
        self.scorecard: list[ScoreItem] = []
        self.sections: list[Section] = []

    def score(
        self, label: str, value: str, detail: str = "", status: Status = "info", target: str | None = None
    ) -> ScoreItem:
        item = ScoreItem(label, value, detail, status, target)
        self.scorecard.append(item)
        return item

    def section(self, title: str, section_id: str | None = None) -> Section:
        """Append a new section; its id is ``section_id`` or a unique slug of the title."""
        base = section_id or slugify(title)
        taken = {s.section_id for s in self.sections}
        sid, k = base, 2
        while sid in taken:
            sid, k = f"{base}-{k}", k + 1
        sec = Section(title, sid)
        self.sections.append(sec)
        return sec

    def toc_html(self) -> str:
        items = []
        for i, s in enumerate(self.sections, start=1):
            cls = ' class="toc-na"' if not s.available else ""
            link = f'<a href="#{esc(s.section_id)}"><span class="toc-n">{i}</span>{esc(s.title)}</a>'
            items.append(f"<li{cls}>{link}</li>")
        return f'<nav class="toc" aria-label="Contents"><h2>Contents</h2><ol>{"".join(items)}</ol></nav>'

    def render(self) -> str:
        """The whole page as one string (UTF-8, stylesheet inlined, no external references)."""
        score = ""
        if self.scorecard:
            score = '<div class="scorecard">' + "".join(s.html() for s in self.scorecard) + "</div>"
        sub = f'<p class="subtitle">{esc(self.subtitle)}</p>' if self.subtitle else ""
        foot = f"<footer>{esc(self.footer)}</footer>" if self.footer else ""
        sections = "\n".join(s.html() for s in self.sections)
        return (
            "<!DOCTYPE html>\n"
            '<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{esc(self.title)}</title><style>{STYLESHEET}</style></head>\n"
            '<body><header class="masthead"><div class="inner">'
            f"<h1>{esc(self.title)}</h1>{sub}</div></header>\n"
            f'<div class="layout">{self.toc_html()}<main>{score}\n{sections}\n{foot}</main></div>\n'
            "</body></html>\n"
        )

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Render and write atomically (temporary file, then rename); returns the path."""
        p = Path(path)
        write_text_atomic(p, self.render())
        return p


STYLESHEET = """
:root{--fg:#1d2330;--muted:#5d6778;--bg:#f5f7fa;--card:#fff;--line:#e2e6ec;--accent:#d9480f;
--good:#2b8a3e;--warn:#e67700;--bad:#c92a2a;--info:#1c7ed6;--na:#868e96;
--mono:ui-monospace,SFMono-Regular,Menlo,Consolas,"Liberation Mono",monospace}
*{box-sizing:border-box}
html{scroll-behavior:smooth}
body{margin:0;
font:15px/1.55 system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif;
color:var(--fg);background:var(--bg)}
.masthead{background:linear-gradient(100deg,#1b1f2a 0%,#3b1f2b 55%,#8a2f0f 100%);color:#fff;
padding:28px 0 24px}
.masthead .inner{max-width:1440px;margin:0 auto;padding:0 28px}
.masthead h1{margin:0;font-size:26px;font-weight:650;letter-spacing:.2px}
.subtitle{margin:6px 0 0;color:#f1d3c4;font-size:14px}
.layout{max-width:1440px;margin:0 auto;padding:24px 28px;display:grid;
grid-template-columns:210px 1fr;gap:28px}
.toc{position:sticky;top:16px;align-self:start;background:var(--card);border:1px solid var(--line);
border-radius:10px;padding:14px 14px 10px}
.toc h2{font-size:12px;text-transform:uppercase;letter-spacing:.08em;color:var(--muted);
margin:0 0 8px}
.toc ol{list-style:none;margin:0;padding:0}
.toc li a{display:flex;gap:8px;padding:5px 6px;border-radius:6px;color:var(--fg);
text-decoration:none;font-size:14px}
.toc li a:hover{background:#f0f2f5}
.toc-n{color:var(--muted);font-variant-numeric:tabular-nums;min-width:1.2em}
.toc li.toc-na a{color:var(--na);text-decoration:line-through}
main{min-width:0}
.scorecard{display:grid;grid-template-columns:repeat(3,minmax(0,1fr));gap:12px;
margin-bottom:22px}
.score{display:block;background:var(--card);border:1px solid var(--line);
border-left:5px solid var(--info);
border-radius:10px;padding:12px 14px;color:inherit;text-decoration:none}
a.score:hover{box-shadow:0 2px 10px rgba(20,30,50,.08)}
.score-good{border-left-color:var(--good)}.score-warn{border-left-color:var(--warn)}
.score-bad{border-left-color:var(--bad)}.score-na{border-left-color:var(--na);opacity:.75}
.score-label{font-size:12px;text-transform:uppercase;letter-spacing:.06em;color:var(--muted)}
.score-value{font-size:21px;font-weight:650;margin:2px 0;font-variant-numeric:tabular-nums}
.score-detail{font-size:12.5px;color:var(--muted)}
.section{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:18px 22px;
margin-bottom:22px}
.section h2{margin:0 0 10px;font-size:19px;font-weight:650}
.section h3{margin:22px 0 6px;font-size:15.5px;font-weight:650;color:#39414f}
.section.unavailable{opacity:.8;background:#fafbfc}
p{margin:8px 0}
.table-wrap{overflow-x:auto;margin:12px 0}
table{border-collapse:collapse;width:auto;min-width:min(100%,520px);font-size:13.5px}
caption{text-align:left;color:var(--muted);font-size:13px;padding:0 0 6px}
th,td{padding:6px 10px;border-bottom:1px solid var(--line);text-align:left}
th{white-space:nowrap}
th.num{text-align:right}
th{background:#f7f8fa;font-weight:600;color:#39414f}
td.num{white-space:nowrap;text-align:right;font-variant-numeric:tabular-nums;font-family:var(--mono);
font-size:12.5px}
tbody tr:hover{background:#fafbfd}
.kv-wrap{margin:10px 0}
.kv{display:grid;grid-template-columns:max-content 1fr;gap:4px 18px;margin:0}
.kv dt{color:var(--muted)}.kv dd{margin:0;font-family:var(--mono);font-size:13px;
word-break:break-all}
.caption{color:var(--muted);font-size:13px;margin-bottom:4px}
.figure{display:inline-block;vertical-align:top;margin:10px 14px 10px 0;max-width:100%}
.figure img{max-width:100%;height:auto;border:1px solid var(--line);border-radius:8px;
background:#fff;display:block}
.figure.wide{display:block}
.figure.half{width:calc(50% - 14px);margin:10px 10px 10px 0}
.figure.half img{width:100%}
figcaption{color:var(--muted);font-size:13px;margin-top:6px;max-width:760px}
pre{white-space:pre-wrap;word-break:break-word;background:#141821;color:#d8dee9;padding:12px 14px;
border-radius:8px;overflow-x:auto;
font:12.5px/1.45 var(--mono)}
details{margin:10px 0}summary{cursor:pointer;color:var(--info);font-size:14px}
.notice{border-radius:8px;padding:10px 14px;margin:10px 0;font-size:14px}
.notice-info{background:#e7f5ff;color:#1864ab}.notice-warn{background:#fff4e6;color:#a34700}
.notice-missing{background:#f1f3f5;color:#495057;border:1px dashed #adb5bd}
.badge{display:inline-block;padding:1px 9px;border-radius:999px;font-size:12px;font-weight:600;
background:#e7f5ff;color:#1864ab}
.badge-good{background:#ebfbee;color:#2b8a3e}.badge-bad{background:#fff5f5;color:#c92a2a}
.badge-warn{background:#fff4e6;color:#d9480f}.badge-na{background:#f1f3f5;color:#868e96}
footer{color:var(--muted);font-size:12.5px;padding:8px 2px 30px}
@media (max-width:900px){.layout{grid-template-columns:1fr}.toc{position:static}
.scorecard{grid-template-columns:1fr}}
@media print{.toc{display:none}.layout{display:block}.section{break-inside:avoid-page}}
""".strip()
