"""The batch report as PDF (fpdf2): A4, the document's sections drawn in order.

fpdf2 is pure Python (with Pillow and fontTools, both wheels), needs nothing at run time
beyond the fonts, and embeds a subset of each TrueType font it uses, so the PDF shows the
same on any viewer. The fonts are Debian's DejaVu (Latin, and the mono face for hashes)
with Droid Sans Fallback for Chinese (recipe names, the named teas), from the packages
``fonts-dejavu-core`` and ``fonts-droid-fallback``.
"""
from __future__ import annotations

import io
from pathlib import Path

from fpdf import FPDF
from fpdf.enums import XPos, YPos
from fpdf.fonts import FontFace

from ...errors import PackscanError
from .document import TITLE, Histogram, Pictures, Section, Signatures, Table, Text

FONT_DIRS = (Path("/usr/share/fonts/truetype/dejavu"), Path("/usr/share/fonts/truetype/droid"))
FONTS = {("sans", ""): "DejaVuSans.ttf", ("sans", "B"): "DejaVuSans-Bold.ttf",
         ("mono", ""): "DejaVuSansMono.ttf", ("mono", "B"): "DejaVuSansMono-Bold.ttf"}
MONO_SIZE = 6.8  # pt
CJK_FONT = "DroidSansFallbackFull.ttf"
MARGIN = 15.0  # mm
WARNING_RGB, OK_RGB, GREY_RGB = (176, 0, 32), (0, 110, 50), (110, 110, 110)
HEADINGS = FontFace(emphasis="BOLD", fill_color=(230, 230, 230))


def _font_file(name: str) -> Path | None:
    return next((d / name for d in FONT_DIRS if (d / name).is_file()), None)


def needs_cjk(sections: list[Section]) -> bool:
    """Whether any text is beyond what DejaVu covers (Chinese recipe names): only then is
    the large CJK font parsed (it costs seconds)."""
    return any(ord(ch) >= 0x2E80 for text in _texts(sections) for ch in text)


def _texts(sections: list[Section]):
    for section in sections:
        yield section.title
        for block in section.blocks:
            if isinstance(block, Text):
                yield block.text
            elif isinstance(block, Table):
                yield from (v for row in (block.header,) + block.rows for v in row)
            elif isinstance(block, Pictures):
                yield from (caption for caption, _ in block.items)


class _Pdf(FPDF):
    def __init__(self, footer_text: str, cjk: bool):
        super().__init__(orientation="P", unit="mm", format="A4")
        self.footer_text = footer_text
        self.set_margins(MARGIN, MARGIN, MARGIN)
        self.set_auto_page_break(True, margin=MARGIN + 3)
        for (family, style), name in FONTS.items():
            path = _font_file(name)
            if path is None:
                raise PackscanError(f"report: font {name} not found (install Debian's fonts-dejavu-core)")
            self.add_font(family, style, str(path))
        cjk_file = _font_file(CJK_FONT) if cjk else None
        if cjk_file is not None:  # without it Chinese text shows as missing glyphs, nothing else
            self.add_font("cjk", "", str(cjk_file))
            self.set_fallback_fonts(["cjk"], exact_match=False)

    def footer(self):
        self.set_y(-MARGIN)
        self.set_font("sans", "", 7)
        self.set_text_color(*GREY_RGB)
        self.cell(0, 4, f"{self.footer_text} · page {self.page_no()} of {{nb}}", align="C")
        self.set_text_color(0, 0, 0)


def _text(pdf: _Pdf, block: Text) -> None:
    size = {"small": 7.5}.get(block.style, 9.5)
    pdf.set_font("sans", "B" if block.style == "warning" else "", size)
    color = {"warning": WARNING_RGB, "ok": OK_RGB}.get(block.style)
    if color:
        pdf.set_text_color(*color)
        pdf.set_draw_color(*color)
        pdf.multi_cell(0, 5, block.text, border=1, padding=1.5, align="L", new_x=XPos.LMARGIN,
                       new_y=YPos.NEXT)
        pdf.set_text_color(0, 0, 0)
        pdf.set_draw_color(0, 0, 0)
    else:
        pdf.multi_cell(0, size * 0.5, block.text, align="L", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.ln(1.5)


def _table(pdf: _Pdf, block: Table) -> None:
    if block.mono:  # long lists (every result's hash): plain lines, fast and compact
        _mono_table(pdf, block)
        return
    pdf.set_font("sans", "", 8)
    headings = any(block.header)
    with pdf.table(col_widths=block.widths, first_row_as_headings=headings, line_height=4.2,
                   text_align="LEFT", padding=0.8,
                   headings_style=HEADINGS) as table:
        for values in ((block.header,) if headings else ()) + block.rows:
            row = table.row()
            for value in values:
                row.cell(value)
    pdf.ln(2)


def _mono_table(pdf: _Pdf, block: Table) -> None:
    """Fixed-width columns in the mono face, one text run per row placed by hand: a
    thousand rows cost a thousand plain text operations, no line breaking."""
    chars = (pdf.w - 2 * MARGIN) / (MONO_SIZE * 0.6 * 25.4 / 72)  # DejaVu Sans Mono: 0.6 em
    widths = [int(chars * w / sum(block.widths)) for w in block.widths]
    step, bottom = 3.3, pdf.h - pdf.b_margin

    def line(values) -> str:
        return "".join(v.ljust(w) for v, w in zip(values, widths)).rstrip()

    def header() -> float:
        pdf.set_font("mono", "B", MONO_SIZE)
        pdf.text(MARGIN, pdf.get_y() + step - 0.8, line(block.header))
        pdf.set_font("mono", "", MONO_SIZE)
        return pdf.get_y() + step

    y = header()
    for row in block.rows:
        if y + step > bottom:
            pdf.add_page()
            y = header()
        pdf.text(MARGIN, y + step - 0.8, line(row))
        y += step
    pdf.set_y(y + 2)


def _histogram(pdf: _Pdf, block: Histogram) -> None:
    d = block.distribution
    x0, width, height = MARGIN + 12, pdf.w - 2 * MARGIN - 14, 55.0
    if pdf.will_page_break(height + 14):
        pdf.add_page()
    y0 = pdf.get_y() + 2
    lo, hi, top = d.edges[0], d.edges[-1], max(d.counts) or 1

    def x_of(v: float) -> float:
        return x0 + (v - lo) / (hi - lo) * width

    pdf.set_fill_color(70, 110, 170)
    for count, a, b in zip(d.counts, d.edges, d.edges[1:]):
        if count:
            h = height * count / top
            pdf.rect(x_of(a), y0 + height - h, x_of(b) - x_of(a), h, style="F")
    pdf.set_draw_color(0, 0, 0)
    pdf.line(x0, y0 + height, x0 + width, y0 + height)
    pdf.line(x0, y0, x0, y0 + height)
    pdf.set_font("sans", "", 7)
    for i in range(0, len(d.edges), max(1, len(d.edges) // 6)):
        pdf.text(x_of(d.edges[i]) - 3, y0 + height + 4, f"{d.edges[i]:.1f}")
    pdf.text(x0 - 11, y0 + 3, str(top))
    pdf.text(x0 - 4, y0 + height, "0")
    pdf.text(x0 + width / 2 - 12, y0 + height + 8, "void ratio X, %")
    pdf.set_draw_color(*WARNING_RGB)
    pdf.set_text_color(*WARNING_RGB)
    pdf.set_line_width(0.6)
    for limit in d.limits:
        pdf.line(x_of(limit), y0 - 1, x_of(limit), y0 + height)
        pdf.text(x_of(limit) + 1, y0 + 2, f"limit {limit:g} %")
    pdf.set_line_width(0.2)
    pdf.set_draw_color(0, 0, 0)
    pdf.set_text_color(0, 0, 0)
    pdf.set_fill_color(255, 255, 255)
    pdf.set_y(y0 + height + 11)


def _pictures(pdf: _Pdf, block: Pictures) -> None:
    columns, gap = 3, 5.0
    w = (pdf.w - 2 * MARGIN - (columns - 1) * gap) / columns
    h = w * 0.62 + 8
    for i, (caption, png) in enumerate(block.items):
        col = i % columns
        if col == 0:
            if pdf.will_page_break(h):
                pdf.add_page()
            y = pdf.get_y()
        x = MARGIN + col * (w + gap)
        if png is not None:
            pdf.image(io.BytesIO(png), x=x, y=y, w=w, h=w * 0.62, keep_aspect_ratio=True)
        else:
            pdf.set_draw_color(*GREY_RGB)
            pdf.rect(x, y, w, w * 0.62)
            pdf.set_draw_color(0, 0, 0)
        pdf.set_font("sans", "", 7.5)
        pdf.set_xy(x, y + w * 0.62 + 1)
        pdf.cell(w, 4, caption)
        if col == columns - 1 or i == len(block.items) - 1:
            pdf.set_xy(MARGIN, y + h)


def _signatures(pdf: _Pdf, block: Signatures) -> None:
    pdf.set_font("sans", "", 9)
    w = (pdf.w - 2 * MARGIN) / len(block.roles)
    if pdf.will_page_break(40):
        pdf.add_page()
    y = pdf.get_y() + 4
    for i, role in enumerate(block.roles):
        x = MARGIN + i * w
        pdf.set_xy(x, y)
        pdf.cell(w - 6, 5, role)
        for j, label in enumerate(("name", "signature", "date")):
            pdf.line(x, y + 14 + 9 * j, x + w - 8, y + 14 + 9 * j)
            pdf.set_font("sans", "", 7)
            pdf.text(x, y + 17 + 9 * j, label)
            pdf.set_font("sans", "", 9)
    pdf.set_xy(MARGIN, y + 44)


_DRAW = {Text: _text, Table: _table, Histogram: _histogram, Pictures: _pictures,
         Signatures: _signatures}


def render(sections: list[Section], footer: str) -> bytes:
    """The PDF's bytes."""
    pdf = _Pdf(footer, needs_cjk(sections))
    pdf.set_title(TITLE)
    pdf.set_creator("packscan")
    pdf.add_page()
    for i, section in enumerate(sections):
        if i and (section.new_page or pdf.will_page_break(section.keep_mm)):
            pdf.add_page()
        pdf.set_font("sans", "B", 15 if i == 0 else 12)
        pdf.multi_cell(0, 8 if i == 0 else 7, section.title, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1)
        for block in section.blocks:
            _DRAW[type(block)](pdf, block)
        pdf.ln(3)
    return bytes(pdf.output())
