"""Every notebook stage depends on the fingerprint of exactly the code its notebook runs
(directly or through other modules), which the `code` stage writes, so changing the code
reruns exactly those stages."""

import re
from pathlib import Path

import pytest
import yaml

from elsa_hitl import codedeps
from tests.conftest import ROOT, load_script

sync = load_script("sync_pipeline")
DVC = yaml.safe_load((ROOT / "dvc.yaml").read_text())


def stages():
    for name, stage in DVC["stages"].items():
        body = stage.get("do", stage)
        nb = re.search(r"notebooks/\S+\.ipynb", body["cmd"])
        if nb:
            yield name, nb.group(0), body.get("deps", [])


@pytest.mark.parametrize("name, notebook, deps", list(stages()), ids=lambda x: str(x)[:30])
def test_stage_depends_on_the_fingerprint_of_its_notebook(name, notebook, deps):
    assert codedeps.code_file(notebook) in deps, f"dvc.yaml stage {name!r}"
    assert notebook in deps, f"dvc.yaml stage {name!r}"
    # its library files are not listed one by one: the fingerprint stands for them
    assert not [d for d in deps if d.startswith("src/")], f"dvc.yaml stage {name!r}"
    # the notebook calls a stage module's run_<stage> (design.md), so its code holds one
    code = codedeps.library_deps(ROOT, ROOT / notebook)
    assert [f for f in code if f.startswith("src/elsa_hitl/stages/") and "common" not in f]


def test_code_stage_fingerprints_every_notebook_first():
    name, code = next(iter(DVC["stages"].items()))
    assert name == "code"  # first: nothing runs before its fingerprint exists
    assert code["cmd"] == "python -m elsa_hitl.codedeps data/code"
    assert code["deps"] == ["src/elsa_hitl", "notebooks"]
    notebooks = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert code["outs"] == [f"data/code/{Path(n).stem}.md5" for n in notebooks]


def test_caches_in_the_code_folders_are_not_code():
    """Python's and numba's caches land in src/elsa_hitl/**/__pycache__ whenever a stage
    imports the library; DVC must not see them, or a second `dvc repro` would rerun `code`."""
    ignored = (ROOT / ".dvcignore").read_text().split()
    assert {"__pycache__/", "*.pyc", ".ipynb_checkpoints/"} <= set(ignored)


def test_closure_follows_imports_through_the_library():
    # the acquire stage reaches the simulator's physics only through other modules
    deps = codedeps.library_deps(ROOT, ROOT / "notebooks" / "01_acquire.ipynb")
    assert "src/elsa_hitl/sim/ankle_model.py" in deps
    assert "src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv" in deps
    assert not any(d.startswith("src/elsa_hitl/learn/") for d in deps)


def test_a_stage_running_another_library_module_is_refused():
    dvc = {
        "stages": {
            "x": {
                "cmd": "papermill notebooks/01_acquire.ipynb o.ipynb && "
                "python -m elsa_hitl.cli check"
            }
        }
    }
    with pytest.raises(ValueError, match=r"stage 'x' runs elsa_hitl.cli"):
        sync.notebook_stages(dvc)


def test_book_depends_on_its_local_extension():
    book = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]["book"]
    assert {"book/_ext/elsa_book.py", "book/_config.yml", "book/_toc.yml"} <= set(book["deps"])


def test_parameters_reach_papermill_unexpanded_by_the_shell():
    """Every interpolated parameter that can hold text is single-quoted in a stage command,
    so a path such as /data/lab$1/P03 reaches papermill as written."""
    import subprocess

    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    for name, stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].items():
        cmd = stage.get("do", stage)["cmd"]
        for quote, ref in re.findall(r"(['\"]?)\$\{([\w.]+)\}", cmd):
            section, _, key = ref.partition(".")
            value = params.get(section, {}).get(key) if key else None
            # a foreach over params may carry any text; a literal list in dvc.yaml is checked
            # here to hold identifiers only
            from_params = isinstance(stage.get("foreach"), str)
            if ref == "item" and not from_params:
                assert all(re.fullmatch(r"\w+", str(i)) for i in stage["foreach"]), name
            elif isinstance(value, str) or ref == "item":
                assert quote == "'", f"dvc.yaml stage {name!r}: ${{{ref}}} is not single-quoted"
    echoed = subprocess.run(
        ["bash", "-c", "printf %s '/data/lab$1/P03'"], capture_output=True, text=True, check=True
    ).stdout
    assert echoed == "/data/lab$1/P03"


def test_dvc_yaml_and_toc_are_what_the_code_derives():
    assert sync.main(["--check"]) == 0


def test_axis_entries_follow_the_registry():
    names = ["gamma", "alpha"]
    deps = ["notebooks/08_retain.ipynb", "data/metrics/ablations/alpha.json", "data/transitions"]
    assert sync.axis_deps(deps, names) == [
        "notebooks/08_retain.ipynb",
        "data/metrics/ablations/gamma.json",
        "data/metrics/ablations/alpha.json",
        "data/transitions",
    ]
    text = (
        "parts:\n  - caption: Ablations\n    chapters:\n"
        '      - file: executed/07_ablation_old\n        title: "Old"\n'
        "      - file: executed/08_retain\n"
    )
    assert sync.toc(text, [("gamma", "G"), ("alpha", "A")]).splitlines()[3:8] == [
        "      - file: executed/07_ablation_gamma",
        '        title: "G"',
        "      - file: executed/07_ablation_alpha",
        '        title: "A"',
        "      - file: executed/08_retain",
    ]
