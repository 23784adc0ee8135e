"""Open the built book in headless Chromium, from disk, and check every page.

For every HTML page: it loads from file:// without any network request; every image decodes
(non-zero natural width); MathJax has typeset the math (no raw TeX delimiters left in the
visible text); the console shows no errors and no script throws. Saves screenshots of the
landing page and of one figure page.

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

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
TEX_LEFTOVERS = re.compile(r"\$\$|\\\(|\\\)|\\\[|\\\]|\\begin\{|\\frac\{|\\mathcal\{")
FIGURE_PAGE = "executed/05_train.html"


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
    problems: list[str] = field(default_factory=list)


def pages_of(html_dir: Path) -> list[Path]:
    """Every HTML page of the book (the redirecting index.html included)."""
    return sorted(p for p in html_dir.rglob("*.html") if "_static" not in p.parts)


def check_page(page: Any, path: Path, html_dir: Path) -> PageReport:
    report = PageReport(str(path.relative_to(html_dir)))
    errors: list[str] = []
    page.on(
        "console",
        lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None,
    )
    page.on("pageerror", lambda e: errors.append(f"script error: {e}"))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto(path.as_uri(), wait_until="load")
    page.wait_for_load_state("networkidle")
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
    report.problems += errors
    return report


def check_book(html_dir: Path, screenshots: Path | None = None) -> list[PageReport]:
    """Check every page of the book at html_dir; returns one report per page."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    if exe is None:
        raise FileNotFoundError("Chromium not found: apt-get install chromium (or set CHROMIUM)")
    reports = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        context = browser.new_context(viewport={"width": 1280, "height": 900})

        def offline(route: Any) -> None:
            if route.request.url.startswith("file://"):
                route.continue_()
            else:
                route.abort()  # the book must work offline: any other request fails the page

        context.route("**/*", offline)
        for path in pages_of(html_dir):
            page = context.new_page()
            reports.append(check_page(page, path, html_dir))
            page.close()
        if screenshots is not None:
            screenshots.mkdir(parents=True, exist_ok=True)
            for name, rel in (("landing", "index.html"), ("figure_page", FIGURE_PAGE)):
                page = context.new_page()
                page.goto((html_dir / rel).as_uri(), wait_until="load")
                page.wait_for_load_state("networkidle")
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
