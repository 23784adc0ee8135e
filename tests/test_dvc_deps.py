"""Every library module a stage's notebook uses (directly or through other modules) is a
dependency of that stage in dvc.yaml, so changing the code reruns exactly those stages."""

import ast
import json
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "elsa_hitl"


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
            for alias in node.names:  # `from . import thesis_numbers`
                if module_file(f"{mod}.{alias.name}").exists():
                    out.add(f"{mod}.{alias.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("elsa_hitl")}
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


def stages():
    for name, stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].items():
        body = stage.get("do", stage)
        nb = re.search(r"notebooks/\S+\.ipynb", body["cmd"])
        if nb:
            yield name, ROOT / nb.group(0), set(body.get("deps", []))


@pytest.mark.parametrize("name, notebook, deps", list(stages()), ids=lambda x: str(x)[:30])
def test_stage_depends_on_the_code_it_runs(name, notebook, deps):
    needed = {
        str(module_file(m).relative_to(ROOT))
        for m in closure(notebook_modules(notebook))
        if not module_file(m).name == "__init__.py"
    }
    missing = sorted(needed - deps)
    assert not missing, f"dvc.yaml stage {name!r} lacks deps {missing}"


def test_book_depends_on_its_local_extension():
    book = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]["book"]
    assert {"book/_ext/elsa_book.py", "book/_config.yml", "book/_toc.yml"} <= set(book["deps"])
