"""The self-contained HTML page of a report: inline CSS, figures as base64 PNG data URIs,
no external resources (opens from disk without a server or network).

A small inline script records, once the page has loaded, how many images decoded
(``naturalWidth > 0``) in ``<body data-figures-ok="k/n">`` and the ``#render-check``
element; the headless-browser test reads it with ``--dump-dom``.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence
from typing import Any

from pipelines.plots.report import png_data_uri

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.6em}table{border-collapse:collapse;margin:.5em 0 1em}
th,td{border:1px solid #ddd;padding:.25em .6em;text-align:left;font-variant-numeric:
tabular-nums}th{background:#f4f4f4}td.num{text-align:right}.bad{color:#b00020;
font-weight:bold}.ok{color:#1b7f3b;font-weight:bold}.meta{color:#666;font-size:.9em}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}ul.warn li{color:#8a5300}
#render-check{color:#999;font-size:.8em}
"""

SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var mark = ok + '/' + imgs.length;
  document.body.setAttribute('data-figures-ok', mark);
  var el = document.getElementById('render-check');
  if (el) { el.textContent = 'figures decoded: ' + mark; }
});
"""


def esc(x: Any) -> str:
    """HTML-escaped text."""
    return html.escape(str(x), quote=True)


def fmt(x: Any, digits: int = 4) -> str:
    """A number for a table: ``digits`` significant digits; ``—`` for None/NaN."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    if isinstance(x, float):
        if not math.isfinite(x):
            return "—"
        return f"{x:.{digits}g}"
    return esc(x)


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """An HTML table; numbers right-aligned and formatted with :func:`fmt`."""
    out = ["<table><thead><tr>", *(f"<th>{esc(h)}</th>" for h in header), "</tr></thead>",
           "<tbody>"]
    for r in rows:
        out.append("<tr>")
        for v in r:
            if isinstance(v, Raw):
                out.append(f"<td>{v.text}</td>")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                out.append(f'<td class="num">{fmt(v)}</td>')
            else:
                out.append(f"<td>{fmt(v)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


class Raw:
    """Pre-escaped HTML for a table cell."""

    def __init__(self, text: str) -> None:
        self.text = text


def figure(png: bytes, fig_id: str, caption: str) -> str:
    """A ``<figure>`` with the PNG embedded as a data URI."""
    return (f'<figure id="fig-{esc(fig_id)}"><img src="{png_data_uri(png)}" '
            f'alt="{esc(caption)}"><figcaption>{esc(caption)}</figcaption></figure>')


def page(title: str, meta: str, sections: Sequence[tuple[str, str]]) -> str:
    """The whole page: title, a meta line and ``(heading, html)`` sections."""
    body = "".join(f'<section><h2>{esc(h)}</h2>{content}</section>' for h, content in sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body>"
            f"<h1>{esc(title)}</h1><p class=\"meta\">{meta}</p>{body}"
            f"<p id=\"render-check\"></p><script>{SCRIPT}</script></body></html>\n")
