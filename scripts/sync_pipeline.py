"""Write what dvc.yaml and book/_toc.yml derive from the code, so nothing is kept by hand twice.

1. Every stage that runs a notebook depends on data/code/<notebook>.md5, the fingerprint of
   exactly the library code that notebook runs (`elsa_hitl.codedeps`: the static import
   closure of its imports and of `codedeps.COMMAND_MODULES`, plus the resources those modules
   name), and the first stage, `code`, writes one such file per notebook. dvc.lock then holds
   one entry per stage for its code instead of 20-70.
2. The per-axis entries (each axis's metrics, model folder and executed notebook in the deps
   of `retain`, `report` and `book`; the Ablations part of the book's table of contents) come
   from the one registry of axes, `elsa_hitl.campaign.axes.AXES`.
Other entries (notebooks, data, book files) are kept as written. Run it after adding a
notebook or a stage, or changing axes (a changed import needs no run: the `code` stage works
the closure out each time); tests/test_dvc_yaml.py and `make lint` fail while the files
disagree.

    python scripts/sync_pipeline.py          # rewrite dvc.yaml and book/_toc.yml
    python scripts/sync_pipeline.py --check  # exit 1 if either is out of date
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from elsa_hitl.codedeps import (  # noqa: E402
    CODE_DIR,
    COMMAND_MODULES,
    code_file,
    command_modules,
    notebooks,
)

CODE_STAGE = "code"
"""The stage that writes every notebook's code fingerprint (`elsa_hitl.codedeps`)."""
NOTEBOOK = re.compile(r"notebooks/\S+\.ipynb")
"""The notebook a stage's command executes."""


def notebook_stages(dvc: dict) -> dict[str, str]:
    """{stage: notebook} of the stages that execute a notebook (a foreach stage once), in
    dvc.yaml order; a stage whose command runs a library module that is not part of every
    notebook's code (`codedeps.COMMAND_MODULES`) is an error."""
    out = {}
    for name, stage in dvc["stages"].items():
        cmd = stage.get("do", stage)["cmd"]
        nb = NOTEBOOK.search(cmd)
        if not nb:
            continue
        extra = [m for m in command_modules(cmd) if m not in COMMAND_MODULES]
        if extra:
            raise ValueError(
                f"dvc.yaml: stage {name!r} runs {', '.join(extra)}, which is not part of its "
                f"notebook's code fingerprint; add it to elsa_hitl.codedeps.COMMAND_MODULES"
            )
        out[name] = nb.group(0)
    return out


def code_stage() -> dict:
    """The `code` stage: reruns when the library or a notebook changes and writes
    data/code/<notebook>.md5 for every notebook."""
    return {
        "cmd": f"python -m elsa_hitl.codedeps {CODE_DIR}",
        "deps": ["src/elsa_hitl", "notebooks"],
        "outs": [code_file(p.name) for p in notebooks(ROOT)],
    }


AXIS_DEP = re.compile(
    r"^(data/metrics/ablations/\w+\.json|data/models/ablations/\w+|"
    r"book/executed/07_ablation_\w+\.ipynb)$"
)


def axis_names() -> list[str]:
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
    stages = {k: v for k, v in dvc["stages"].items() if k != CODE_STAGE}
    for name, notebook in notebook_stages({"stages": stages}).items():
        body = stages[name].get("do", stages[name])
        others = [
            d for d in body.get("deps", []) if not str(d).startswith(("src/", f"{CODE_DIR}/"))
        ]
        body["deps"] = [*others, code_file(notebook)]
    dvc["stages"] = {CODE_STAGE: code_stage(), **stages}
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
