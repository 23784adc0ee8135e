"""The library code each notebook runs, and its fingerprint (the `code` stage of dvc.yaml).

A notebook's code is the closure of the `elsa_hitl` modules it imports and of those a stage's
command runs after it (`COMMAND_MODULES`: `python -m elsa_hitl.nbclean`), directly or through other
library modules (static imports, relative ones resolved), plus the package resources
(`resources/*.csv`) those modules name; a module holding only a docstring changes no result
and is left out.

`python -m elsa_hitl.codedeps data/code` writes, for every notebook in `notebooks/`,
`data/code/<notebook>.md5`: one line `<md5>  <path>` per file of its code (md5sum's format,
sorted by path, paths from the project root), so `md5sum -c data/code/05_train.md5` checks it
by hand. A stage depends on the file of the notebook it executes instead of listing its 20 to
70 library files: DVC reruns the `code` stage when anything in `src/elsa_hitl` or `notebooks`
changes (a second or so), then exactly the stages whose file changed (docs/decisions.md,
"Code dependencies"). `scripts/sync_pipeline.py` writes the `code` stage's outputs and each
stage's dependency on its file into dvc.yaml.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import re
import sys
from pathlib import Path

from elsa_hitl.paths import project_root

RESOURCE = re.compile(r"[\"']([\w.-]+\.csv)[\"']")
"""A package resource named in a module (`"references_moreira2021_P1.csv"`)."""
RUN_MODULE = re.compile(r"python -m (elsa_hitl(?:\.\w+)+)")
"""A library module a stage's command runs."""
CODE_DIR = "data/code"
"""Where the `code` stage writes the fingerprints, relative to the project root."""
COMMAND_MODULES = ("elsa_hitl.nbclean", "elsa_hitl.nbtitle")
"""The library modules a stage's command may run after its notebook (`python -m ...`: clean
the executed notebook, retitle a per-participant page): part of every notebook's code, so a
change to either reruns every stage (two small post-processing modules; the one stage that
retitles is not told apart). `scripts/sync_pipeline.py --check` fails on a stage that runs
another."""


def code_file(notebook: str) -> str:
    """The fingerprint of a notebook's code (root-relative): notebooks/05_train.ipynb ->
    data/code/05_train.md5."""
    return f"{CODE_DIR}/{Path(notebook).stem}.md5"


def command_modules(cmd: str) -> list[str]:
    """The library modules a stage's command runs (`python -m elsa_hitl.x`), in order."""
    return RUN_MODULE.findall(cmd)


def module_file(root: Path, name: str) -> Path:
    """elsa_hitl.figures.opi -> <root>/src/elsa_hitl/figures/opi.py (or a package's
    __init__.py); the path need not exist."""
    path = root.joinpath("src", "elsa_hitl", *name.split(".")[1:])
    return path.with_suffix(".py") if path.with_suffix(".py").exists() else path / "__init__.py"


@functools.cache
def _parse(text: str, filename: str) -> ast.Module:
    """A source file's syntax tree, parsed once per content."""
    return ast.parse(text, filename=filename)


def _tree(path: Path) -> ast.Module:
    return _parse(path.read_text(), str(path))


@functools.cache
def _import_statements(text: str, filename: str) -> tuple[tuple[int, str, tuple[str, ...]], ...]:
    """Every import of a source file as (level, module, names): `import a.b` is
    (-1, "", ("a.b",)), `from ..x import y, z` is (2, "x", ("y", "z")); found once per content
    (a closure visits the shared modules once per notebook)."""
    out: list[tuple[int, str, tuple[str, ...]]] = []
    for node in ast.walk(_parse(text, filename)):
        if isinstance(node, ast.ImportFrom):
            out.append((node.level, node.module or "", tuple(a.name for a in node.names)))
        elif isinstance(node, ast.Import):
            out.append((-1, "", tuple(a.name for a in node.names)))
    return tuple(out)


def _resolve(
    root: Path, package: str, statements: tuple[tuple[int, str, tuple[str, ...]], ...]
) -> set[str]:
    """The existing elsa_hitl modules that import statements (`_import_statements`) made in
    `package` name: relative imports resolved against it, `from pkg import mod` counting the
    module."""
    out: set[str] = set()
    for level, module, names in statements:
        if level < 0:
            out |= {n for n in names if n == "elsa_hitl" or n.startswith("elsa_hitl.")}
            continue
        if level:
            base = package.rsplit(".", level - 1)[0] if level > 1 else package
            mod = f"{base}.{module}" if module else base
        else:
            mod = module
        if mod != "elsa_hitl" and not mod.startswith("elsa_hitl."):
            continue
        out.add(mod)
        for name in names:  # `from elsa_hitl.campaign import thesis_numbers`
            if module_file(root, f"{mod}.{name}").exists():
                out.add(f"{mod}.{name}")
    return {m for m in out if module_file(root, m).exists()}


def imports_of(root: Path, path: Path) -> set[str]:
    """The existing elsa_hitl modules one library file imports (relative imports resolved;
    `from pkg import mod` counts the module)."""
    src = root / "src" / "elsa_hitl"
    package = ".".join(["elsa_hitl", *path.relative_to(src).parent.parts])
    return _resolve(root, package, _import_statements(path.read_text(), str(path)))


def _parents(module: str) -> list[str]:
    """The packages Python imports before a module: elsa_hitl.a.b -> elsa_hitl, elsa_hitl.a."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def closure(root: Path, modules: set[str]) -> set[str]:
    """`modules`, the packages that hold them and every library module they import, directly
    or through others."""
    todo, seen = list(modules), set[str]()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo += [p for p in _parents(m) if p not in seen]
        todo += imports_of(root, module_file(root, m)) - seen
    return seen


MAGIC = re.compile(r"^\s*[%!]")
"""An IPython magic or shell line of a code cell (`%matplotlib inline`), not Python."""


def notebook_modules(root: Path, notebook: Path) -> set[str]:
    """The existing library modules a notebook's code cells import (parsed as Python, its
    magic and shell lines left out)."""
    try:
        cells = json.loads(notebook.read_text())["cells"]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{notebook}: not a readable notebook ({err})") from err
    code = "\n".join(
        "" if MAGIC.match(line) else line
        for c in cells
        if c["cell_type"] == "code"
        for line in "".join(c["source"]).splitlines()
    )
    try:
        statements = _import_statements(code, str(notebook))
    except SyntaxError as err:
        raise ValueError(f"{notebook}: a code cell is not valid Python ({err})") from err
    return _resolve(root, "elsa_hitl", statements)


def _docstring_only(path: Path) -> bool:
    body = _tree(path).body
    return all(isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body)


def library_deps(root: Path, notebook: Path) -> list[str]:
    """Root-relative paths of a notebook's code (module docstring), sorted."""
    modules = notebook_modules(root, notebook) | set(COMMAND_MODULES)
    files = {module_file(root, m) for m in closure(root, modules)}
    files = {f for f in files if not _docstring_only(f)}
    resources = root / "src" / "elsa_hitl" / "resources"
    named = {
        resources / name
        for f in files
        for name in RESOURCE.findall(f.read_text())
        if (resources / name).exists()
    }
    return sorted(p.relative_to(root).as_posix() for p in files | named)


def notebooks(root: Path) -> list[Path]:
    """The project's notebooks (notebooks/*.ipynb), sorted by name."""
    return sorted((root / "notebooks").glob("*.ipynb"))


def fingerprint(root: Path, files: list[str]) -> str:
    """md5sum's lines for `files` (root-relative paths), in the given order."""
    return "".join(f"{_md5(root / f)}  {f}\n" for f in files)


def _md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes(), usedforsecurity=False).hexdigest()


def write_fingerprints(root: Path, out_dir: Path) -> dict[str, str]:
    """Write <out_dir>/<notebook>.md5 for every notebook of the project; returns
    {notebook file name: text}."""
    written: dict[str, str] = {}
    for path in notebooks(root):
        text = fingerprint(root, library_deps(root, path))
        (out_dir / f"{path.stem}.md5").write_text(text)
        written[path.name] = text
    return written


def main(argv: list[str] | None = None) -> int:
    """`python -m elsa_hitl.codedeps <out_dir>`: the `code` stage (module docstring)."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m elsa_hitl.codedeps <out_dir>", file=sys.stderr)
        return 2
    root = project_root()
    out_dir = Path(args[0])
    out_dir = out_dir if out_dir.is_absolute() else root / out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    written = write_fingerprints(root, out_dir)
    n_files = len({line.split("  ", 1)[1] for t in written.values() for line in t.splitlines()})
    print(f"{len(written)} notebooks, {n_files} library files: {out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
