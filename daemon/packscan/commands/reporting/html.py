"""The batch report as one self-contained HTML file: inline CSS, the histogram as SVG,
pictures as data URIs; it prints one section after another like the PDF."""
from __future__ import annotations

import base64
from html import escape

from .document import TITLE, Histogram, Pictures, Section, Signatures, Table, Text

CSS = """
body { font-family: "DejaVu Sans", "Noto Sans CJK SC", sans-serif; font-size: 10pt; margin: 2em auto;
       max-width: 60em; color: #111; }
h1 { font-size: 16pt; } h2 { font-size: 12.5pt; margin-top: 1.6em; border-bottom: 1px solid #999; }
table { border-collapse: collapse; margin: 0.6em 0; width: 100%; }
th, td { border: 1px solid #bbb; padding: 2px 5px; text-align: left; vertical-align: top; }
th { background: #e6e6e6; }
table.mono td { font-family: "DejaVu Sans Mono", monospace; font-size: 8pt; border: none; padding: 0 6px; }
p.warning { color: #b00020; font-weight: bold; border: 1px solid #b00020; padding: 4px; }
p.ok { color: #006e32; border: 1px solid #006e32; padding: 4px; }
p.small { font-size: 8pt; color: #444; }
figure { display: inline-block; width: 31%; margin: 0.5em 1%; vertical-align: top; } figure img { width: 100%; }
.missing { height: 10em; border: 1px dashed #888; }
.sign { display: inline-block; width: 30%; margin-right: 3%; vertical-align: top; }
.sign div { border-bottom: 1px solid #000; height: 2.2em; font-size: 7pt; color: #444; }
section.page { break-before: page; }
"""


def _text(block: Text) -> str:
    cls = f' class="{block.style}"' if block.style else ""
    return f"<p{cls}>{escape(block.text)}</p>"


def _table(block: Table) -> str:
    cls = ' class="mono"' if block.mono else ""
    head = ("<tr>" + "".join(f"<th>{escape(h)}</th>" for h in block.header) + "</tr>"
            if any(block.header) else "")
    body = "".join("<tr>" + "".join(f"<td>{escape(v)}</td>" for v in row) + "</tr>" for row in block.rows)
    cols = "".join(f'<col style="width:{100 * w / sum(block.widths):.1f}%">' for w in block.widths)
    return f"<table{cls}><colgroup>{cols}</colgroup>{head}{body}</table>"


def _histogram(block: Histogram) -> str:
    d = block.distribution
    w, h, left, bottom = 640.0, 220.0, 40.0, 30.0
    lo, hi, top = d.edges[0], d.edges[-1], max(d.counts) or 1

    def x_of(v: float) -> float:
        return left + (v - lo) / (hi - lo) * (w - left - 10)

    bars = "".join(f'<rect x="{x_of(a):.1f}" y="{h - bottom - (h - bottom - 10) * c / top:.1f}" '
                   f'width="{max(0.0, x_of(b) - x_of(a) - 0.5):.1f}" height="{(h - bottom - 10) * c / top:.1f}" '
                   f'fill="#466eaa"/>' for c, a, b in zip(d.counts, d.edges, d.edges[1:]) if c)
    ticks = "".join(f'<text x="{x_of(e):.1f}" y="{h - bottom + 14}" font-size="10" text-anchor="middle">'
                    f'{e:.1f}</text>' for e in d.edges[::max(1, len(d.edges) // 6)])
    limits = "".join(f'<line x1="{x_of(x):.1f}" x2="{x_of(x):.1f}" y1="5" y2="{h - bottom}" stroke="#b00020" '
                     f'stroke-width="2"/><text x="{x_of(x) + 3:.1f}" y="14" font-size="10" fill="#b00020">'
                     f'limit {x:g} %</text>' for x in d.limits)
    axes = (f'<line x1="{left}" x2="{w - 10}" y1="{h - bottom}" y2="{h - bottom}" stroke="#000"/>'
            f'<line x1="{left}" x2="{left}" y1="10" y2="{h - bottom}" stroke="#000"/>'
            f'<text x="{left - 4}" y="18" font-size="10" text-anchor="end">{top}</text>'
            f'<text x="{w / 2}" y="{h - 2}" font-size="10" text-anchor="middle">void ratio X, %</text>')
    return f'<svg viewBox="0 0 {w:g} {h:g}" width="100%" role="img">{bars}{axes}{ticks}{limits}</svg>'


def _pictures(block: Pictures) -> str:
    out = []
    for caption, png in block.items:
        img = (f'<img alt="{escape(caption)}" src="data:image/png;base64,{base64.b64encode(png).decode()}"/>'
               if png else '<div class="missing"></div>')
        out.append(f"<figure>{img}<figcaption>{escape(caption)}</figcaption></figure>")
    return "".join(out)


def _signatures(block: Signatures) -> str:
    return "".join(f'<div class="sign"><b>{escape(role)}</b><div>name</div><div>signature</div>'
                   f'<div>date</div></div>' for role in block.roles)


_DRAW = {Text: _text, Table: _table, Histogram: _histogram, Pictures: _pictures,
         Signatures: _signatures}


def render(sections: list[Section], footer: str) -> bytes:
    """The HTML document's bytes (UTF-8)."""
    parts = [f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{escape(TITLE)}</title>'
             f"<style>{CSS}</style></head><body>"]
    for i, section in enumerate(sections):
        tag = "h1" if i == 0 else "h2"
        cls = ' class="page"' if section.new_page else ""
        parts.append(f"<section{cls}><{tag}>{escape(section.title)}</{tag}>")
        parts += [_DRAW[type(b)](b) for b in section.blocks]
        parts.append("</section>")
    parts.append(f'<p class="small">{escape(footer)}</p></body></html>')
    return "\n".join(parts).encode("utf-8")
