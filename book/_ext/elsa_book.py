"""Local Sphinx extension of the elsa-hitl book.

- Jupyter Book 1 registers sphinx-thebe's inline configuration script twice (both copies
  declare `const THEBE_JS_URL`), which makes the browser report a SyntaxError on every page;
  exact repeats of a page's scripts are dropped, keeping the first of each.
- Pages executed from one notebook (the six ablation axes, the closed-loop strategies) share
  that notebook's H1; a page whose entry in `_toc.yml` has a `title` gets it as its H1 and
  browser title too, so no two pages share a title.
- Dask's worker-shutdown log lines (stderr, with a wall-clock timestamp) are run noise, not
  results: they are not rendered.
- Every figure opens full size on click, and every page that a DVC stage executed ends with
  its downloads: the stage's metric files (`metrics`, and the uncached `outs` under
  data/metrics/ in dvc.yaml, copied into the HTML tree, so the links work offline) and the
  page's figures.
- Tables read as tables: a data frame's snake_case column and index headers
  (`final_regret_median`) are shown in words (`final regret (median)`; the three tuned
  parameters keep their names), and every data frame sits in a container that scrolls
  sideways instead of being cut off at the page's width. The notebooks and the downloads keep
  the stage's own keys.
"""

from __future__ import annotations

import html
import re
import shutil
from pathlib import Path
from typing import Any

import yaml
from docutils import nodes

from elsa_hitl.nbclean import without_dask_logs

DOWNLOADS = "downloads"
"""Folder of the HTML tree that holds the copied metric files."""
IMG = re.compile(r"<img\b[^>]*\bsrc=\"([^\"]+)\"[^>]*>")
TABLE = re.compile(r"<table\b[^>]*class=\"[^\"]*dataframe[^\"]*\"[^>]*>.*?</table>", re.S)
HEADER = re.compile(r"(<th\b[^>]*>)([^<]*)(</th>)")
SNAKE = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)+")
"""A header that is an identifier: words joined by underscores."""
NAMES = ("d_plant", "theta_trig", "tau_lim", "lambda_h", "lambda_reg", "R_a", "S_aa", "sdp_eps")
"""Names of the thesis (its parameters and symbols) that keep their underscore."""
SUFFIXES = {
    "mean": "(mean)",
    "median": "(median)",
    "lo": "(interval low)",
    "hi": "(interval high)",
    "sd": "(sd)",
    "star": "*",
    "kmh": "[km/h]",
    "kg": "[kg]",
    "s": "[s]",
    "pct": "[%]",
}
"""Trailing words read as a qualifier or a unit."""


def readable_header(name: str) -> str:
    """`final_regret_median` -> `final regret (median)`, `speed_kmh` -> `speed [km/h]`,
    `a_d_plant` -> `a d_plant`, `J_star` -> `J*`; anything that is not snake_case (or is one
    of NAMES) unchanged."""
    if not SNAKE.fullmatch(name) or name in NAMES:
        return name
    keep = {n.replace("_", "\0"): n for n in NAMES}
    text = name
    for joined, original in ((n, n.replace("_", "\0")) for n in NAMES):
        text = re.sub(rf"(?<![A-Za-z0-9]){re.escape(joined)}(?![A-Za-z0-9])", original, text)
    words = text.split("_")
    tail = []
    while len(words) > 1 and words[-1] in SUFFIXES:
        tail.insert(0, SUFFIXES[words.pop()])
    if words[0] == "n" and len(words) > 1:
        words[0] = "number of"
    if words == ["p", "value"]:
        words = ["p-value"]
    out = " ".join(words)
    for t in tail:
        out = out + t if t == "*" else f"{out} {t}"
    for joined, original in keep.items():
        out = out.replace(joined, original)
    return out


def readable_tables(body: str) -> str:
    """Every data-frame table of a page in a sideways-scrolling container, its snake_case
    headers in words (`readable_header`)."""

    def table(match: re.Match[str]) -> str:
        text = HEADER.sub(
            lambda h: (
                h.group(1)
                + html.escape(readable_header(html.unescape(h.group(2).strip())))
                + h.group(3)
            ),
            match.group(0),
        )
        return f'<div class="elsa-table-scroll" style="overflow-x: auto">{text}</div>'

    return TABLE.sub(table, body)


def _script_key(js: Any) -> tuple[str, tuple[tuple[str, str], ...]]:
    """An inline script's filename may be None or '' (both mean: no file)."""
    attributes = getattr(js, "attributes", {}) or {}
    return str(getattr(js, "filename", js) or ""), tuple(sorted(attributes.items()))


def _drop_repeated_scripts(context: dict[str, Any]) -> None:
    scripts = context.get("script_files")
    if not scripts:
        return
    seen: set[tuple[str, tuple[tuple[str, str], ...]]] = set()
    kept: list[Any] = []
    for js in scripts:
        key = _script_key(js)
        if key not in seen:
            seen.add(key)
            kept.append(js)
    context["script_files"] = kept


def toc_titles(toc: dict[str, Any]) -> dict[str, str]:
    """{file: title} of every entry of a Jupyter Book `_toc.yml` that sets a title."""
    found: dict[str, str] = {}

    def walk(entries: list[Any]) -> None:
        for entry in entries or []:
            if not isinstance(entry, dict):
                continue
            if "file" in entry and entry.get("title"):
                found[str(entry["file"])] = str(entry["title"])
            for key in ("chapters", "sections", "parts"):
                walk(entry.get(key, []))

    walk([toc])
    return found


def stage_downloads(dvc: dict[str, Any], params: dict[str, Any]) -> dict[str, list[str]]:
    """{docname: [metric files]} from dvc.yaml: for every stage (each instance of a foreach
    stage, its ${key} and ${item} filled in from params.yaml) that executes a notebook into
    book/, the files it declares as `metrics` and its uncached `outs` under data/metrics/."""
    out: dict[str, list[str]] = {}
    for stage in dvc.get("stages", {}).values():
        body = stage.get("do", stage)
        foreach = stage.get("foreach")
        if foreach is None:
            instances: list[tuple[str, str]] = [("", "")]
        elif isinstance(foreach, str):
            values = params.get(foreach.strip("${} "), {})
            pairs = values.items() if isinstance(values, dict) else ((v, v) for v in values)
            instances = [(str(k), str(v)) for k, v in pairs]
        else:
            instances = [(str(v), str(v)) for v in foreach]
        for key, item in instances:

            def fill(text: str, key: str = key, item: str = item) -> str:
                return text.replace("${key}", key).replace("${item}", item)

            notebook = re.search(r"book/(\S+)\.ipynb", fill(body.get("cmd", "")))
            if notebook is None:
                continue
            files = []
            for entry in [*body.get("metrics", []), *body.get("outs", [])]:
                path, opts = (entry, {}) if isinstance(entry, str) else next(iter(entry.items()))
                path = fill(str(path))
                is_metric = entry in body.get("metrics", [])
                if is_metric or (path.startswith("data/metrics/") and opts.get("cache") is False):
                    files.append(path)
            out[notebook.group(1)] = files
    return out


def _retitle(app: Any, doctree: nodes.document) -> None:
    title = app.config.elsa_toc_titles.get(app.env.docname)
    if not title:
        return
    for section in doctree.findall(nodes.section):
        heading = section.next_node(nodes.title)
        if heading is not None:
            heading.children = [nodes.Text(title)]
        return


def _drop_dask_logs(app: Any, doctree: nodes.document) -> None:
    """dask.distributed's log records and their tracebacks out of stderr blocks (notebooks
    executed before `elsa_hitl.nbclean` dropped them)."""
    for block in list(doctree.findall(nodes.literal_block)):
        if "stderr" not in block.get("classes", []):
            continue
        text = block.astext()
        kept = without_dask_logs(text)
        if kept == text:
            continue
        if kept.strip():
            block.children = [nodes.Text(kept)]
        else:
            parent = block.parent
            parent.remove(block)
            if isinstance(parent, nodes.container) and not parent.children:
                parent.parent.remove(parent)


def _figure_links(body: str) -> tuple[str, list[str]]:
    """The body with every image wrapped in a link to itself, and the images' sources."""
    sources: list[str] = []

    def wrap(match: re.Match[str]) -> str:
        sources.append(match.group(1))
        return (
            f'<a class="elsa-figure" href="{match.group(1)}" target="_blank" '
            f'title="open the figure full size">{match.group(0)}</a>'
        )

    return IMG.sub(wrap, body), sources


def _page(
    app: Any, pagename: str, templatename: str, context: dict[str, Any], doctree: Any
) -> None:
    _drop_repeated_scripts(context)
    body = context.get("body")
    if not isinstance(body, str) or doctree is None:
        return
    body, figures = _figure_links(readable_tables(body))
    files = app.config.elsa_downloads.get(pagename, [])
    if files or (figures and pagename in app.config.elsa_downloads):
        up = "../" * pagename.count("/")
        items = [
            f'<li><a href="{up}{DOWNLOADS}/{html.escape(f)}" download>{html.escape(f)}</a></li>'
            for f in files
        ]
        items += [
            f'<li><a href="{html.escape(src)}" download>Figure {i} '
            f"({Path(src).suffix.lstrip('.').upper() or 'image'})</a></li>"
            for i, src in enumerate(figures, 1)
        ]
        body += (
            '<section id="downloads" class="elsa-downloads"><h2>Downloads</h2>'
            "<p>This page's metric files (what the stage wrote; the book only renders them) "
            f"and figures.</p><ul>{''.join(items)}</ul></section>"
        )
    context["body"] = body


def _copy_downloads(app: Any, exception: Exception | None) -> None:
    if exception is not None or app.builder.format != "html":
        return
    root = Path(app.srcdir).parent
    for files in app.config.elsa_downloads.values():
        for name in files:
            source = root / name
            if not source.is_file():
                raise FileNotFoundError(f"{name}: listed in dvc.yaml, missing (run dvc repro)")
            target = Path(app.outdir) / DOWNLOADS / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)


def _configure(app: Any, config: Any) -> None:
    src = Path(app.srcdir)
    config.elsa_toc_titles = toc_titles(yaml.safe_load((src / "_toc.yml").read_text()))
    root = src.parent
    dvc = yaml.safe_load((root / "dvc.yaml").read_text()) if (root / "dvc.yaml").is_file() else {}
    params = (
        yaml.safe_load((root / "params.yaml").read_text())
        if (root / "params.yaml").is_file()
        else {}
    )
    config.elsa_downloads = stage_downloads(dvc or {}, params or {})


def setup(app: Any) -> dict[str, Any]:
    app.add_config_value("elsa_toc_titles", {}, "env")
    app.add_config_value("elsa_downloads", {}, "env")
    app.connect("config-inited", _configure)
    app.connect("doctree-read", _retitle, priority=100)  # before Sphinx collects the titles
    app.connect("doctree-read", _drop_dask_logs)
    app.connect("html-page-context", _page)
    app.connect("build-finished", _copy_downloads)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
