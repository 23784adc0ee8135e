"""Write what dvc.yaml and book/_toc.yml derive from the code, so nothing is kept by hand twice.

1. A stage's `src/` deps are exactly the library modules its notebook imports, directly or
   through other library modules (static import closure), plus the package resources those
   modules read.
2. The per-axis entries (each axis's metrics, model folder and executed notebook in the deps
   of `retain`, `report` and `book`; the Ablations part of the book's table of contents) come
   from the one registry of axes, `elsa_hitl.campaign.axes.AXES`.
Other entries (notebooks, data, book files) are kept as written. Run it after changing
imports or axes; tests/test_dvc_yaml.py and `make lint` fail while the files disagree.

    python scripts/sync_pipeline.py          # rewrite dvc.yaml and book/_toc.yml
    python scripts/sync_pipeline.py --check  # exit 1 if either is out of date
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


def library_deps(notebook: Path, cmd: str = "") -> list[str]:
    """src/ files a notebook's stage depends on: the closure of the modules its notebook
    imports and of those its command runs (`python -m elsa_hitl.nbclean`), and their
    resources."""
    run = {
        m for m in re.findall(r"python -m (elsa_hitl(?:\.\w+)+)", cmd) if module_file(m).exists()
    }
    files = {module_file(m) for m in closure(notebook_modules(notebook) | run)}
    files = {f for f in files if not _docstring_only(f)}  # such a file changes no result
    resources = {
        SRC / "resources" / name
        for f in files
        for name in RESOURCE.findall(f.read_text())
        if (SRC / "resources" / name).exists()
    }
    return sorted(str(p.relative_to(ROOT)) for p in files | resources)


AXIS_DEP = re.compile(
    r"^(data/metrics/ablations/\w+\.json|data/models/ablations/\w+|"
    r"book/executed/07_ablation_\w+\.ipynb)$"
)


def axis_names() -> list[str]:
    sys.path.insert(0, str(ROOT / "src"))
    from elsa_hitl.campaign.axes import AXES

    return [a.name for a in AXES]


def axis_deps(deps: list[str], names: list[str]) -> list[str]:
    """deps with the per-axis entries rewritten from the registry, in registry order, where
    the first per-axis entry of each kind stood."""
    kinds = (
        ("data/metrics/ablations/", "data/metrics/ablations/{}.json"),
        ("data/models/ablations/", "data/models/ablations/{}"),
        ("book/executed/07_ablation_", "book/executed/07_ablation_{}.ipynb"),
    )
    out: list[str] = []
    for dep in deps:
        if not AXIS_DEP.match(str(dep)):
            out.append(dep)
            continue
        prefix, pattern = next(k for k in kinds if str(dep).startswith(k[0]))
        if not any(str(d).startswith(prefix) for d in out):
            out += [pattern.format(n) for n in names]
    return out


def toc(text: str, titles: list[tuple[str, str]]) -> str:
    """book/_toc.yml with the Ablations part's axis chapters rewritten from the registry."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if "executed/07_ablation_" in line)
    stop = start
    while stop < len(lines) and (
        "executed/07_ablation_" in lines[stop] or lines[stop].strip().startswith("title:")
    ):
        stop += 1
    indent = lines[start][: len(lines[start]) - len(lines[start].lstrip())]
    chapters = [
        line
        for name, title in titles
        for line in (f"{indent}- file: executed/07_ablation_{name}", f'{indent}  title: "{title}"')
    ]
    return "\n".join(lines[:start] + chapters + lines[stop:]) + "\n"


def synced(dvc: dict) -> dict:
    names = axis_names()
    for stage in dvc["stages"].values():
        body = stage.get("do", stage)
        body["deps"] = axis_deps(body.get("deps", []), names)
    for stage in dvc["stages"].values():
        body = stage.get("do", stage)
        nb = re.search(r"notebooks/\S+\.ipynb", body["cmd"])
        if not nb:
            continue
        others = [d for d in body.get("deps", []) if not str(d).startswith("src/")]
        body["deps"] = others + library_deps(ROOT / nb.group(0), body["cmd"])
    return dvc


def render(dvc: dict) -> str:
    return yaml.safe_dump(dvc, sort_keys=False, width=100, default_flow_style=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only report whether dvc.yaml is current")
    args = ap.parse_args(argv)
    from elsa_hitl.campaign.axes import AXES

    titles = [(a.name, f"Ablation: {a.title}") for a in AXES]
    files = {
        ROOT / "dvc.yaml": lambda text: render(synced(yaml.safe_load(text))),
        ROOT / "book" / "_toc.yml": lambda text: toc(text, titles),
    }
    stale = []
    for path, derive in files.items():
        current = path.read_text()
        new = derive(current)
        if new != current:
            stale.append(path.relative_to(ROOT))
            if not args.check:
                path.write_text(new)
                print(f"{path.relative_to(ROOT)}: rewritten from the code")
    if args.check and stale:
        print(f"{', '.join(map(str, stale))} out of date; run python scripts/sync_pipeline.py")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
