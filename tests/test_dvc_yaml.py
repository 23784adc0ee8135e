"""Every stage's library dependencies in dvc.yaml are exactly the code its notebook runs
(directly or through other modules), so changing the code reruns exactly those stages."""

import re

import pytest
import yaml

from tests.conftest import ROOT, load_script

sync = load_script("sync_pipeline")


def stages():
    for name, stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].items():
        body = stage.get("do", stage)
        nb = re.search(r"notebooks/\S+\.ipynb", body["cmd"])
        if nb:
            yield (
                name,
                ROOT / nb.group(0),
                [d for d in body.get("deps", []) if d.startswith("src/")],
                body["cmd"],
            )


@pytest.mark.parametrize("name, notebook, deps, cmd", list(stages()), ids=lambda x: str(x)[:30])
def test_stage_depends_on_the_code_it_runs(name, notebook, deps, cmd):
    needed = sync.library_deps(notebook, cmd)
    assert "src/elsa_hitl/nbclean.py" in needed  # every stage cleans its executed notebook
    assert sorted(deps) == needed, (
        f"dvc.yaml stage {name!r}: missing {sorted(set(needed) - set(deps))}, "
        f"stale {sorted(set(deps) - set(needed))}; run python scripts/sync_pipeline.py"
    )


def test_closure_follows_imports_through_the_library():
    # the acquire stage reaches the simulator's physics only through other modules
    deps = sync.library_deps(ROOT / "notebooks" / "01_acquire.ipynb")
    assert "src/elsa_hitl/sim/ankle_model.py" in deps
    assert "src/elsa_hitl/resources/healthy_ankle_moreira2021_P1_1kmh.csv" in deps
    assert not any(d.startswith("src/elsa_hitl/learn/") for d in deps)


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
