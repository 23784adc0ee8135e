"""Open the built book in headless Chromium, from disk, and check every page.

For every HTML page: it loads from file:// without any network request; every image decodes
(non-zero natural width) and opens full size on click (it sits in a link); MathJax has typeset
the math (no raw TeX delimiters left in the visible text); the console shows no errors and no
script throws; no table cell reads NaN, nan, None or <NA>, no header is a snake_case key, no
table is cut off at the page's width; no stray cell output (a stream, a
stderr message or a bare text result) is rendered; every local link (a download, another
page) resolves to a file of the book; and no two pages share a title. On the landing page both
answers (what it recommends, whether it tunes) start within the first screen (the first
paragraph of each section); and in every SVG figure, no text renders below MIN_TEXT_PX CSS px
at the size the page shows it (font size in the SVG x displayed width / the SVG's width; the
book's figures keep their text as text, `svg.fonttype: none`) and no two text labels
overprint each other. Saves screenshots of the landing page and of one figure page.

Usage: python scripts/check_book.py [book/_build/html] [--screenshots DIR]
Needs Chromium (Debian: apt-get install chromium) and the `playwright` package (pinned in
requirements.lock); the browser is the system's, nothing is downloaded.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
TEX_LEFTOVERS = re.compile(
    r"\$\$|\\\(|\\\)|\\\[|\\\]|\\begin\{|\\frac\{|\\mathcal\{|\$[^$\s][^$\n]{0,80}?[^$\s]\$"
)
"""TeX left in the visible text: display or inline delimiters (an untypeset $x_1$ too)."""
FIGURE_PAGE = "executed/05_train.html"
LANDING = "intro.html"
FIRST_SCREEN = ("what-does-it-recommend", "does-it-tune")
"""Sections of the landing page whose first paragraph must start within the first screen."""
MISSING_VALUE = re.compile(r"^\s*(nan|NaN|None|<NA>|NaT)\s*$")
SNAKE_HEADER = re.compile(r"^[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)+$")


def _extension_names() -> set[str]:
    """The thesis names the book extension keeps in headers (book/_ext/elsa_book.py NAMES)."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "book" / "_ext" / "elsa_book.py"
    spec = importlib.util.spec_from_file_location("elsa_book", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return set(module.NAMES)


HEADER_NAMES = _extension_names()
"""Thesis names a header may show as they are (the book extension's NAMES)."""
TABLE_CUT = r"""() => Array.from(document.querySelectorAll('article table')).filter(t => {
  let e = t.parentElement;
  while (e && e.tagName !== 'ARTICLE') {
    const o = getComputedStyle(e).overflowX;
    if (o === 'auto' || o === 'scroll') return false;
    e = e.parentElement;
  }
  const article = t.closest('article');
  return article && t.getBoundingClientRect().right > article.getBoundingClientRect().right + 1;
}).length"""
"""Tables wider than the page's column with no sideways-scrolling container around them."""
STRAY = ".cell_output .output.stream, .cell_output .output.stderr, .cell_output .output.text_plain"
"""Cell outputs that are not a result a reader should see (myst-nb's classes)."""
VIEWPORT = {"width": 1280, "height": 900}
IDLE_TIMEOUT_MS = 120_000
"""How long a page may take to settle (no request for 0.5 s) before it counts as a problem:
generous, as the first pages of a freshly installed Chromium on a loaded 2-core machine
have taken over 30 s (Playwright's default), which then failed the whole check unnamed."""
MIN_TEXT_PX = 8.0
"""Smallest text of a figure, in CSS px as shown (elsa_hitl.figures.style.MIN_TEXT_PX)."""
SVG_TEXTS = r"""() => {
  const svg = document.documentElement;
  const vb = svg.viewBox && svg.viewBox.baseVal;
  const width = vb && vb.width ? vb.width : svg.getBoundingClientRect().width;
  const scale = svg.getBoundingClientRect().width / width;  // screen px per user unit here
  const artists = new Map();  // a matplotlib Text is a <g id="text_N"> (mathtext: many <text>)
  for (const t of svg.querySelectorAll('text')) {
    const g = t.closest('g[id^="text_"]') || t;
    if (!artists.has(g)) artists.set(g, []);
    artists.get(g).push(t);
  }
  const out = [];
  for (const [g, texts] of artists) {
    // mathtext is a <text> of positioned <tspan> glyphs: measure the glyphs, not the
    // whitespace between them (which the browser lays out from the text's origin)
    const parts = texts.flatMap(t => {
      const spans = Array.from(t.querySelectorAll('tspan'));
      return spans.length ? spans : [t];
    }).filter(e => e.textContent.trim());
    const label = parts.map(e => e.textContent.trim()).join('');
    if (!label) continue;
    const sizes = parts.map(e => parseFloat(getComputedStyle(e).fontSize));
    const size = Math.max(...sizes);  // the label's body size
    const script = Math.min(...sizes);  // its sub- and superscripts (mathtext: x 0.7)
    const tf = texts.map(t => t.getAttribute('transform') || '').join(' ')
      + ' ' + (g.getAttribute('transform') || '');
    const rot = [...tf.matchAll(/rotate\(([-\d.]+)/g)].map(m => parseFloat(m[1]));
    const slanted = rot.some(a => Math.abs(a) % 90 > 0.5);
    const rs = parts.map(e => e.getBoundingClientRect());
    const box = [Math.min(...rs.map(r => r.left)), Math.min(...rs.map(r => r.top)),
                 Math.max(...rs.map(r => r.right)), Math.max(...rs.map(r => r.bottom))];
    out.push([label, size, slanted, ...box.map(v => v / scale), script]);
  }
  return [width, out];
}"""
"""In a standalone SVG: its width (user units) and, per text label, [text, body font size
(user units), slanted, box in user units (4), smallest script size (user units)]."""
SCRIPT_SCALE = 0.7
"""Sub- and superscripts (mathtext draws them at 0.7 of the body size) may render down to
SCRIPT_SCALE x MIN_TEXT_PX; a label's body text must reach MIN_TEXT_PX."""


def chromium_path() -> str | None:
    """The system Chromium ($CHROMIUM overrides)."""
    env = os.environ.get("CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass
class PageReport:
    page: str
    images: int = 0
    math: int = 0
    title: str = ""
    problems: list[str] = field(default_factory=list)


def pages_of(html_dir: Path) -> list[Path]:
    """Every HTML page of the book (the redirecting index.html included)."""
    return sorted(p for p in html_dir.rglob("*.html") if "_static" not in p.parts)


@dataclass
class SvgText:
    width: float
    labels: list[tuple[str, float, bool, float, float, float, float, float]]


def svg_texts(context: Any, svg: Path, cache: dict[Path, SvgText]) -> SvgText:
    """The text labels of one SVG file, opened on its own (measured once per file)."""
    if svg not in cache:
        page = context.new_page()
        page.goto(svg.as_uri(), wait_until="load")
        width, labels = page.evaluate(SVG_TEXTS)
        page.close()
        cache[svg] = SvgText(float(width), [tuple(x) for x in labels])
    return cache[svg]


def overlapping(
    labels: list[tuple[str, float, bool, float, float, float, float, float]], tol: float
) -> Any:
    """Pairs of upright labels whose boxes overlap by more than tol in both directions."""
    upright = [x for x in labels if not x[2]]
    for i, a in enumerate(upright):
        for b in upright[i + 1 :]:
            w = min(a[5], b[5]) - max(a[3], b[3])
            h = min(a[6], b[6]) - max(a[4], b[4])
            if w > tol and h > tol:
                yield a[0], b[0]


def figure_text_problems(page: Any, path: Path, cache: dict[Path, SvgText]) -> list[str]:
    """Text below MIN_TEXT_PX as shown, and overprinting labels, in the page's SVG figures."""
    shown = page.evaluate(
        "() => Array.from(document.images).filter(i => /\\.svg([?#].*)?$/i"
        ".test(i.getAttribute('src') || '')).map(i => [i.getAttribute('src'),"
        " i.getBoundingClientRect().width])"
    )
    problems = []
    for src, width in shown:
        target = local_target(path, src)
        if target is None or not target.is_file() or width <= 0:
            continue
        found = svg_texts(page.context, target, cache)
        if not found.labels or found.width <= 0:
            continue
        factor = width / found.width  # CSS px per SVG user unit on this page
        label, size = min(((x[0], x[1]) for x in found.labels), key=lambda x: x[1])
        if size * factor < MIN_TEXT_PX:
            problems.append(
                f"text renders at {size * factor:.1f} px (< {MIN_TEXT_PX:g}) in {src}: "
                f"{label[:40]!r}"
            )
        label, script = min(((x[0], x[7]) for x in found.labels), key=lambda x: x[1])
        if script * factor < SCRIPT_SCALE * MIN_TEXT_PX:
            problems.append(
                f"sub/superscript renders at {script * factor:.1f} px "
                f"(< {SCRIPT_SCALE * MIN_TEXT_PX:g}) in {src}: {label[:40]!r}"
            )
        for a, b in overlapping(found.labels, tol=1.0 / factor):
            problems.append(f"text labels overlap in {src}: {a[:40]!r} and {b[:40]!r}")
    return problems


def check_page(
    page: Any, path: Path, html_dir: Path, svg_cache: dict[Path, SvgText] | None = None
) -> PageReport:
    report = PageReport(str(path.relative_to(html_dir)))
    errors: list[str] = []
    page.on(
        "console",
        lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None,
    )
    page.on("pageerror", lambda e: errors.append(f"script error: {e}"))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page.goto(path.as_uri(), wait_until="load", timeout=IDLE_TIMEOUT_MS)
    try:
        page.wait_for_load_state("networkidle", timeout=IDLE_TIMEOUT_MS)
    except PlaywrightTimeout:  # name the page and go on with the others
        report.problems.append(f"never settled (requests still open after {IDLE_TIMEOUT_MS} ms)")
        return report
    has_mathjax = page.evaluate("() => !!(window.MathJax && window.MathJax.startup)")
    if has_mathjax:
        page.evaluate("() => window.MathJax.startup.promise")
    images = page.evaluate(
        "() => Array.from(document.images).map(i => [i.getAttribute('src'), i.complete,"
        " i.naturalWidth])"
    )
    report.images = len(images)
    for src, complete, width in images:
        if not complete or width == 0:
            report.problems.append(f"image does not decode: {src}")
    text = page.evaluate("() => document.body.innerText")
    leftover = TEX_LEFTOVERS.search(text)
    if leftover:
        start = max(leftover.start() - 40, 0)
        report.problems.append(f"raw TeX in the text: ...{text[start : leftover.end() + 40]}...")
    report.math = page.evaluate("() => document.querySelectorAll('mjx-container').length")
    redirected = page.url.split("#")[0] != path.as_uri()  # index.html forwards to the landing
    report.title = "" if redirected else page.evaluate("() => document.title")
    unlinked = page.evaluate(
        "() => Array.from(document.querySelectorAll('article img'))"
        ".filter(i => !i.closest('a[href]')).map(i => i.getAttribute('src'))"
    )
    report.problems += [f"figure does not open on click: {src}" for src in unlinked]
    cells = page.evaluate(
        "() => Array.from(document.querySelectorAll('td, th')).map(c => c.innerText)"
    )
    missing = [c for c in cells if MISSING_VALUE.match(c)]
    if missing:
        report.problems.append(f"{len(missing)} table cell(s) read {missing[0].strip()!r}")
    headers = page.evaluate(
        "() => Array.from(document.querySelectorAll('th')).map(c => c.innerText.trim())"
    )
    snake = sorted({h for h in headers if SNAKE_HEADER.match(h) and h not in HEADER_NAMES})
    if snake:
        report.problems.append(f"table header(s) in snake_case: {', '.join(snake[:5])}")
    cut = page.evaluate(TABLE_CUT)
    if cut:
        report.problems.append(f"{cut} table(s) cut off at the page's width (no scrolling)")
    stray = page.evaluate(
        f"() => Array.from(document.querySelectorAll({STRAY!r})).map(o => o.innerText)"
    )
    report.problems += [f"stray cell output: {text.strip()[:80]!r}" for text in stray]
    report.problems += figure_text_problems(page, path, {} if svg_cache is None else svg_cache)
    hrefs = page.evaluate(
        "() => Array.from(document.querySelectorAll('a[href]')).map(a => a.getAttribute('href'))"
    )
    for href in hrefs:
        target = local_target(path, href)
        if target is not None and not target.is_file():
            report.problems.append(f"link does not resolve: {href}")
    if path.relative_to(html_dir).as_posix() == LANDING:
        for section in FIRST_SCREEN:
            top = page.evaluate(
                f"() => {{ const e = document.getElementById({section!r});"
                " const p = e && (e.querySelector('p') || e);"
                " return p ? p.getBoundingClientRect().top : null; }"
            )
            if top is None or top >= VIEWPORT["height"]:
                report.problems.append(f"landing page: section {section!r} not on the first screen")
    report.problems += errors
    return report


def local_target(page: Path, href: str) -> Path | None:
    """The file a relative link of `page` points to (None for an anchor, a URL, mailto:...)."""
    if not href or href.startswith("#") or re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", href):
        return None
    name = unquote(href.split("#", 1)[0].split("?", 1)[0])
    if not name:
        return None
    target = (page.parent / name).resolve()
    return target / "index.html" if target.is_dir() else target


def duplicate_titles(reports: list[PageReport]) -> None:
    """Add a problem to every page that shares its title with another (redirect pages aside)."""
    by_title: dict[str, list[PageReport]] = {}
    for r in reports:
        if r.title:
            by_title.setdefault(r.title, []).append(r)
    for title, same in by_title.items():
        if len(same) > 1:
            for r in same:
                others = ", ".join(o.page for o in same if o is not r)
                r.problems.append(f"title {title!r} also on {others}")


def check_book(html_dir: Path, screenshots: Path | None = None) -> list[PageReport]:
    """Check every page of the book at html_dir; returns one report per page."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise FileNotFoundError("Chromium not found: apt-get install chromium (or set CHROMIUM)")
    reports = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        context = browser.new_context(viewport=VIEWPORT)

        def offline(route: Any) -> None:
            if route.request.url.startswith("file://"):
                route.continue_()
            else:
                route.abort()  # the book must work offline: any other request fails the page

        context.route("**/*", offline)
        svg_cache: dict[Path, SvgText] = {}
        for path in pages_of(html_dir):
            page = context.new_page()
            reports.append(check_page(page, path, html_dir, svg_cache))
            page.close()
        duplicate_titles(reports)
        if screenshots is not None:
            screenshots.mkdir(parents=True, exist_ok=True)
            for name, rel in (("landing", "index.html"), ("figure_page", FIGURE_PAGE)):
                page = context.new_page()
                page.goto((html_dir / rel).as_uri(), wait_until="load", timeout=IDLE_TIMEOUT_MS)
                page.wait_for_load_state("networkidle", timeout=IDLE_TIMEOUT_MS)
                page.screenshot(path=str(screenshots / f"{name}.png"), full_page=False)
                page.close()
        browser.close()
    return reports


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("html", nargs="?", default="book/_build/html", type=Path)
    parser.add_argument("--screenshots", type=Path, default=Path("book/_build/screenshots"))
    args = parser.parse_args()
    reports = check_book(args.html.resolve(), args.screenshots.resolve())
    bad = [r for r in reports if r.problems]
    for r in reports:
        status = "ok" if not r.problems else "FAIL"
        print(f"{status:4} {r.page}: {r.images} images, {r.math} math elements")
        for p in r.problems:
            print(f"     - {p}")
    print(f"{len(reports)} pages, {len(bad)} with problems; screenshots in {args.screenshots}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
