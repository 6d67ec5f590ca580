"""The report as a reader's browser shows it: headless Chromium opens a page in a frame of a given CSS width and
returns what a script measured there.

Headless Chromium does not open windows narrower than 500 px, so the page is opened in an ``<iframe>`` exactly
``width`` CSS px wide inside a wider window; the script runs in the outer page, with ``w`` (the frame's window) and
``d`` (its document) defined, and sets ``document.title`` to a JSON string, which :func:`measure` returns parsed.
"""

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

#: A phone (390 CSS px, the width of most current phones) and a laptop.
WIDTHS = (390, 1280)
#: The height of one screen at each width [CSS px]: a 390 x 844 phone, a 1280 x 900 laptop window.
SCREEN = {390: 844, 1280: 900}


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    return None


def run_in_chromium(page: Path, window: int, script: str, tmp_path: Path, height: int = 1000) -> str:
    """Open ``page`` in a window ``window`` px wide; ``script`` sets ``document.title`` on load, which is
    returned. Raises ``RuntimeError`` when Chromium is not installed."""
    browser = chromium()
    if browser is None:
        raise RuntimeError("Chromium is not installed (.ci/run installs Debian's chromium package)")
    probe = tmp_path / f"probe-{window}-{abs(hash(script)) % 10**8}.html"
    probe.write_text(page.read_text().replace("</body>", f"<script>window.addEventListener('load', () => {{ {script} }});"
                                                          "</script></body>"))
    result = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
         "--allow-file-access-from-files",
         f"--window-size={window},{height}", f"--user-data-dir={tmp_path / f'profile-{window}'}",
         "--virtual-time-budget=30000", "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=300)
    title = re.search(r"<title>(.*?)</title>", result.stdout, flags=re.S)
    if not title:
        raise RuntimeError(result.stderr[-2000:])
    return html.unescape(title.group(1))


def measure(report: Path, width: int, script: str, tmp_path: Path) -> dict:
    """Run ``script`` against ``report`` shown in a frame exactly ``width`` CSS px wide and one screen high."""
    frame = tmp_path / f"frame-{width}.html"
    frame.write_text(f'<!DOCTYPE html><html><head><title>probe</title></head><body style="margin:0">'
                     f'<iframe id="f" src="{report.as_uri()}" style="border:0;width:{width}px;height:{SCREEN[width]}px">'
                     "</iframe></body></html>")
    title = run_in_chromium(frame, max(width, 500) + 20, "const w = document.getElementById('f').contentWindow, "
                            "d = w.document;\n" + script, tmp_path, SCREEN[width] + 100)
    return json.loads(title)


#: Every text of every SVG figure on the page, as drawn: each ``<img>`` figure's SVG is put into the page at the
#: size the image is shown at, and each glyph of each of matplotlib's text groups (``<g id="text_N">``, glyphs as
#: ``<use>`` of paths 100 units to the em) is measured by its transformation to the screen. The size of a text is
#: its smallest glyph's em in CSS px. Every ``<details>`` is opened first, so that folded figures are measured at
#: the size they open to. Returns ``{"figures": [{"name", "alt", "shown", "natural", "min", "small": [[px, text]]}]}``.
TEXT_SIZES = r"""
d.querySelectorAll('details').forEach(x => x.open = true);
const host = d.createElement('div');
host.style.cssText = 'position:absolute;left:0;top:0;visibility:hidden';
d.body.appendChild(host);
const figures = [];
for (const img of d.querySelectorAll('img')) {
  if (!img.src.startsWith('data:image/svg+xml')) { figures.push({name: img.alt, svg: false}); continue; }
  const bytes = Uint8Array.from(atob(img.src.split(',')[1]), c => c.charCodeAt(0));
  const svg = d.importNode(new DOMParser().parseFromString(new TextDecoder().decode(bytes), 'image/svg+xml')
                           .documentElement, true);
  const box = img.getBoundingClientRect();
  svg.setAttribute('width', box.width + 'px'); svg.setAttribute('height', box.height + 'px');
  host.appendChild(svg);
  let min = Infinity; const small = [];
  for (const g of svg.querySelectorAll('g[id^="text_"]')) {
    let size = Infinity;
    for (const use of g.querySelectorAll('use')) {
      const m = use.getScreenCTM();
      size = Math.min(size, 100 * Math.sqrt(Math.abs(m.a * m.d - m.b * m.c)));
    }
    if (!isFinite(size)) continue;
    const label = Array.from(g.childNodes).filter(n => n.nodeType === 8).map(n => n.data.trim()).join(' ');
    min = Math.min(min, size);
    if (size < 9) small.push([Math.round(size * 10) / 10, label]);
  }
  host.removeChild(svg);
  const fig = img.closest('figure, a[id], div[id]');
  figures.push({name: fig ? fig.id : '', alt: img.alt, svg: true, shown: Math.round(box.width),
                natural: img.naturalWidth, min: Math.round(min * 100) / 100, small: small.slice(0, 8)});
}
document.title = JSON.stringify({figures: figures});
"""

#: The page's height with every ``<details>`` folded, and with every one open [CSS px], and the page's width.
PAGE_SIZE = r"""
d.querySelectorAll('details').forEach(x => x.open = false);
const folded = d.documentElement.scrollHeight;
d.querySelectorAll('details').forEach(x => x.open = true);
const open = d.documentElement.scrollHeight, wide = d.documentElement.scrollWidth;
document.title = JSON.stringify({folded: folded, open: open, width: wide, window: w.innerWidth});
"""

#: Where the verdict box and its image end, from the top of the page [CSS px].
FIRST_SCREEN = r"""
d.querySelectorAll('details').forEach(x => x.open = false);
const box = d.getElementById('verdict');
const parts = box ? Array.from(box.querySelectorAll('*')) : [];
const bottom = parts.length ? Math.max(...parts.map(e => e.getBoundingClientRect().bottom + w.scrollY)) : null;
const img = box ? box.querySelector('img') : null;
document.title = JSON.stringify({bottom: bottom, lines: box ? box.querySelectorAll('li').length : 0,
                                 image: img ? img.getBoundingClientRect().bottom + w.scrollY : null,
                                 width: d.documentElement.scrollWidth});
"""
