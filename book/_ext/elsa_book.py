"""Local Sphinx extension of the elsa-hitl book.

Jupyter Book 1 registers sphinx-thebe's inline configuration script twice (both copies
declare `const THEBE_JS_URL`), which makes the browser report a SyntaxError on every page;
this drops exact repeats of a page's scripts, keeping the first of each.
"""

from __future__ import annotations

from typing import Any


def _script_key(js: Any) -> tuple[str, tuple[tuple[str, str], ...]]:
    """An inline script's filename may be None or '' (both mean: no file)."""
    attributes = getattr(js, "attributes", {}) or {}
    return str(getattr(js, "filename", js) or ""), tuple(sorted(attributes.items()))


def _drop_repeated_scripts(
    app: Any, pagename: str, templatename: str, context: dict[str, Any], doctree: Any
) -> None:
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


def setup(app: Any) -> dict[str, Any]:
    app.connect("html-page-context", _drop_repeated_scripts)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
