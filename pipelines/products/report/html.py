"""The self-contained HTML page of a report: inline CSS, figures as base64 PNG data URIs,
no external resources (opens from disk without a server or network).

Numbers are written by :func:`fmt` (significant digits, no float noise, ``∞`` for an
infinite value, powers of ten as ``×10ⁿ``); free text from the fit (messages, warnings,
notes) goes through :func:`tidy`, which rounds the float noise in it
(``250.00000000002754`` → ``250``).

A small inline script checks, once the page has loaded, what a reader would see and records
it for the headless-browser test (``--dump-dom``):

* ``<body data-figures-ok="k/n">``: how many images decoded (``naturalWidth > 0``);
* ``<body data-layout="ok">`` or the list of layout problems (``;``-separated): the page
  wider than the window, a block sticking out of its section, two blocks of a section
  overlapping, text cut off in a table cell, a figure shown at less than 60 % of its pixel
  size (its labels too small to read).

Both are also written into the ``#render-check`` element.
"""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.6em}h3{margin:1em 0 .3em;font-size:1.05em}table{border-collapse:collapse;
margin:.5em 0 1em}th,td{border:1px solid #ddd;padding:.25em .6em;text-align:left;
font-variant-numeric:tabular-nums;vertical-align:top}th{background:#f4f4f4}
td.num{text-align:right;white-space:nowrap}.bad{color:#b00020;font-weight:bold}
.ok{color:#1b7f3b;font-weight:bold}.warn{color:#8a5300;font-weight:bold}
.meta{color:#666;font-size:.9em}.verdict{padding:.5em .8em;border-left:4px solid #1b7f3b;
background:#f3faf5}.verdict.bad-v{border-color:#b00020;background:#fdf3f4}
.verdict.warn-v{border-color:#c77700;background:#fdf8ef}.verdict ul{margin:.3em 0}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}ul.warn li{color:#8a5300}
td.why{max-width:44em}#render-check{color:#999;font-size:.8em}
"""

SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var mark = ok + '/' + imgs.length;
  document.body.setAttribute('data-figures-ok', mark);
  var bad = [];
  var doc = document.documentElement;
  if (doc.scrollWidth > window.innerWidth + 1) {
    bad.push('page wider than the window (' + doc.scrollWidth + ' > ' + window.innerWidth
             + ' px)');
  }
  var secs = document.querySelectorAll('section');
  for (var s = 0; s < secs.length; s++) {
    var sec = secs[s], sr = sec.getBoundingClientRect();
    var name = (sec.querySelector('h2') || {}).textContent || ('section ' + s);
    var kids = Array.prototype.slice.call(sec.children);
    var prev = null;
    for (var k = 0; k < kids.length; k++) {
      var r = kids[k].getBoundingClientRect();
      if (r.width === 0 && r.height === 0) { continue; }
      if (r.right > sr.right + 1 || r.left < sr.left - 1) {
        bad.push(name + ': a ' + kids[k].tagName.toLowerCase() + ' sticks out of the section');
      }
      if (prev && r.top < prev.bottom - 1) {
        bad.push(name + ': a ' + kids[k].tagName.toLowerCase() + ' overlaps the block above');
      }
      prev = r;
    }
  }
  var cells = document.querySelectorAll('td, th');
  for (var c = 0; c < cells.length; c++) {
    if (cells[c].scrollWidth > cells[c].clientWidth + 1) {
      bad.push('text cut off in a table cell: ' + cells[c].textContent.slice(0, 40));
    }
  }
  for (var i = 0; i < imgs.length; i++) {
    var im = imgs[i];
    if (im.naturalWidth > 0 && im.width < 0.6 * im.naturalWidth) {
      bad.push('figure ' + (im.closest('figure') || {}).id + ' shown at '
               + Math.round(100 * im.width / im.naturalWidth) + ' % of its size');
    }
  }
  var layout = bad.length ? bad.join('; ') : 'ok';
  document.body.setAttribute('data-layout', layout);
  var el = document.getElementById('render-check');
  if (el) { el.textContent = 'figures decoded: ' + mark + '; layout: ' + layout; }
});
"""

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def esc(x: Any) -> str:
    """HTML-escaped text."""
    return html.escape(str(x), quote=True)


def number(x: float, digits: int = 4) -> str:
    """A float as a reader writes it: ``digits`` significant digits, no exponent between
    10⁻³ and 10⁶ (larger values rounded to whole units with thousands separators), ``×10ⁿ``
    outside, ``∞`` for an infinite value, ``—`` for NaN (plain text, not escaped)."""
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    ax = abs(x)
    if 1e-3 <= ax < 10 ** digits:
        s = f"{x:.{digits}g}"
        if "e" not in s:
            return s.replace("-", "−")
    if 10 ** digits <= ax < 1e6:
        return f"{x:,.0f}".replace("-", "−")
    mant, exp = f"{ax:.{digits - 1}e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return ("−" if x < 0 else "") + f"{mant}×10{str(int(exp)).translate(_SUPERSCRIPT)}"


def interval(lo: float, hi: float, digits: int = 4) -> str:
    """``[lo, hi]`` with enough significant digits that the two ends differ (at most 7)."""
    d = digits
    while d < 7 and number(lo, d) == number(hi, d) and lo != hi:
        d += 1
    return f"[{number(lo, d)}, {number(hi, d)}]"


def fmt(x: Any, digits: int = 4) -> str:
    """A value for a table cell, escaped: numbers by :func:`number`, ints with thousands
    separators, booleans as yes/no, ``—`` for None/NaN, text through :func:`tidy`."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}"
    if isinstance(x, float):
        return esc(number(x, digits))
    return esc(tidy(str(x)))


#: a decimal number with five or more decimals (float noise), not part of a time of day
_NOISY = re.compile(r"(?<![\w.:])-?\d+\.\d{5,}(?:[eE][+-]?\d+)?(?![\w.])")


def tidy(text: str, digits: int = 4) -> str:
    """Free text with its float noise rounded: ``between 0.3 and 249.99999999999977 Hz`` →
    ``between 0.3 and 250 Hz`` (numbers with five or more decimals get ``digits``
    significant digits; plain text, not escaped)."""
    return _NOISY.sub(lambda m: number(float(m.group(0)), digits), text)


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], cls: str = "") -> str:
    """An HTML table; numbers right-aligned and formatted with :func:`fmt`."""
    out = [f"<table{f' class={cls!r}' if cls else ''}><thead><tr>",
           *(f"<th>{esc(h)}</th>" for h in header), "</tr></thead>", "<tbody>"]
    for r in rows:
        out.append("<tr>")
        for v in r:
            if isinstance(v, Raw):
                out.append(f"<td{f' class={v.cls!r}' if v.cls else ''}>{v.text}</td>")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                out.append(f'<td class="num">{fmt(v)}</td>')
            else:
                out.append(f"<td>{fmt(v)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


class Raw:
    """Pre-escaped HTML for a table cell (``cls``: the cell's CSS class)."""

    def __init__(self, text: str, cls: str = "") -> None:
        self.text = text
        self.cls = cls


def figure(png: bytes, fig_id: str, caption: str) -> str:
    """A ``<figure>`` with the PNG embedded as a data URI."""
    from pipelines.plots.report import png_data_uri  # (the plots import this package)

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
