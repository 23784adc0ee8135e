"""Rewrite the library dependencies of every notebook stage in dvc.yaml from the code it runs.

A stage's `src/` deps are exactly the library modules its notebook imports, directly or
through other library modules (static import closure), plus the package resources those
modules read. Other deps (notebooks, data, book files) are kept as written. Run it after
changing imports; tests/test_dvc_deps.py fails while dvc.yaml and the code disagree.

    python scripts/sync_dvc_deps.py          # rewrite dvc.yaml
    python scripts/sync_dvc_deps.py --check  # exit 1 if dvc.yaml is out of date
"""

from __future__ import annotations

import argparse
import ast
import json
import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "elsa_hitl"
RESOURCE = re.compile(r"[\"']([\w.-]+\.csv)[\"']")


def module_file(name: str) -> Path:
    """elsa_hitl.figures.opi -> src/elsa_hitl/figures/opi.py (or a package's __init__)."""
    path = SRC.joinpath(*name.split(".")[1:])
    return path.with_suffix(".py") if path.with_suffix(".py").exists() else path / "__init__.py"


def imports_of(path: Path) -> set[str]:
    """elsa_hitl modules imported by one library file (relative imports resolved)."""
    package = ".".join(["elsa_hitl", *path.relative_to(SRC).parent.parts])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            if not mod.startswith("elsa_hitl"):
                continue
            out.add(mod)
            for alias in node.names:  # `from elsa_hitl.campaign import thesis_numbers`
                if module_file(f"{mod}.{alias.name}").exists():
                    out.add(f"{mod}.{alias.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("elsa_hitl")}
    # a package's modules import its __init__ first
    out |= {".".join(m.split(".")[:i]) for m in list(out) for i in range(2, m.count(".") + 1)}
    return {m for m in out if module_file(m).exists()}


def closure(modules: set[str]) -> set[str]:
    todo, seen = list(modules), set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo += imports_of(module_file(m)) - seen
    return seen


def notebook_modules(path: Path) -> set[str]:
    code = "\n".join(
        "".join(c["source"])
        for c in json.loads(path.read_text())["cells"]
        if c["cell_type"] == "code"
    )
    found = set(re.findall(r"(?:from|import)\s+(elsa_hitl(?:\.\w+)*)", code))
    return {m for m in found if m != "elsa_hitl" and module_file(m).exists()}


def _docstring_only(path: Path) -> bool:
    body = ast.parse(path.read_text()).body
    return all(isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body)


def library_deps(notebook: Path) -> list[str]:
    """src/ files a notebook's stage depends on: its modules' closure and their resources."""
    files = {module_file(m) for m in closure(notebook_modules(notebook))}
    files = {f for f in files if not _docstring_only(f)}  # such a file changes no result
    resources = {
        SRC / "resources" / name
        for f in files
        for name in RESOURCE.findall(f.read_text())
        if (SRC / "resources" / name).exists()
    }
    return sorted(str(p.relative_to(ROOT)) for p in files | resources)


def synced(dvc: dict) -> dict:
    for stage in dvc["stages"].values():
        body = stage.get("do", stage)
        nb = re.search(r"notebooks/\S+\.ipynb", body["cmd"])
        if not nb:
            continue
        others = [d for d in body.get("deps", []) if not str(d).startswith("src/")]
        body["deps"] = others + library_deps(ROOT / nb.group(0))
    return dvc


def render(dvc: dict) -> str:
    return yaml.safe_dump(dvc, sort_keys=False, width=100, default_flow_style=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only report whether dvc.yaml is current")
    args = ap.parse_args(argv)
    path = ROOT / "dvc.yaml"
    current = path.read_text()
    new = render(synced(yaml.safe_load(current)))
    if args.check:
        if new != current:
            print("dvc.yaml: library deps out of date; run python scripts/sync_dvc_deps.py")
            return 1
        return 0
    if new != current:
        path.write_text(new)
        print("dvc.yaml: library deps rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
