"""The code fingerprints of the `code` stage, on a small project whose closures are known."""

import hashlib
import json
import shutil
import subprocess

import pytest

from elsa_hitl import codedeps

FILES = {
    "dvc.yaml": "stages: {}\n",
    "src/elsa_hitl/__init__.py": '"""The package."""\n',
    "src/elsa_hitl/nbclean.py": "CLEAN = 1\n",
    "src/elsa_hitl/nbtitle.py": "TITLE = 1\n",
    # a imports b at the top and sub.c lazily, inside a function
    "src/elsa_hitl/a.py": "from elsa_hitl import b\n\n\ndef f():\n    from .sub import c\n",
    "src/elsa_hitl/b.py": 'TABLE = "table.csv"\n',
    "src/elsa_hitl/sub/__init__.py": '"""Docstring only: changes no result."""\n',
    "src/elsa_hitl/sub/c.py": "from ..d import thing\n",
    "src/elsa_hitl/d.py": "thing = 1\n",
    "src/elsa_hitl/e.py": "import numpy\n",
    "src/elsa_hitl/resources/table.csv": "x\n1\n",
    "src/elsa_hitl/resources/unused.csv": "y\n2\n",
}
COMMON = ["src/elsa_hitl/nbclean.py", "src/elsa_hitl/nbtitle.py"]
EXPECTED = {
    "01_x": sorted(
        [
            *COMMON,
            "src/elsa_hitl/a.py",
            "src/elsa_hitl/b.py",
            "src/elsa_hitl/d.py",
            "src/elsa_hitl/resources/table.csv",
            "src/elsa_hitl/sub/c.py",
        ]
    ),
    "02_y": sorted([*COMMON, "src/elsa_hitl/e.py"]),
}


def notebook(*sources: str) -> str:
    cells = [{"cell_type": "markdown", "source": ["# from elsa_hitl.e import nothing\n"]}]
    cells += [{"cell_type": "code", "source": [s], "outputs": []} for s in sources]
    return json.dumps({"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5})


@pytest.fixture()
def project(tmp_path):
    for name, text in FILES.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    nbs = tmp_path / "notebooks"
    nbs.mkdir()
    (nbs / "01_x.ipynb").write_text(notebook("x = 1", "from elsa_hitl.a import f"))
    (nbs / "02_y.ipynb").write_text(notebook("import elsa_hitl.e as e"))
    return tmp_path


def test_closure_of_each_notebook(project):
    for stem, files in EXPECTED.items():
        assert codedeps.library_deps(project, project / "notebooks" / f"{stem}.ipynb") == files


def test_fingerprint_is_md5sum_of_the_closure(project, monkeypatch):
    monkeypatch.setenv("ELSA_HITL_ROOT", str(project))
    assert codedeps.main(["data/code"]) == 0
    for stem, files in EXPECTED.items():
        text = (project / "data" / "code" / f"{stem}.md5").read_text()
        expected = "".join(
            f"{hashlib.md5((project / f).read_bytes()).hexdigest()}  {f}\n" for f in files
        )
        assert text == expected
    if shutil.which("md5sum"):
        subprocess.run(
            ["md5sum", "--check", "--quiet", "data/code/01_x.md5"], cwd=project, check=True
        )


def _fingerprints(project):
    out = project / "out"
    out.mkdir(exist_ok=True)
    return codedeps.write_fingerprints(project, out)


@pytest.mark.parametrize(
    "edit, changed",
    [
        ("src/elsa_hitl/d.py", {"01_x.ipynb"}),  # reached through a lazy import
        ("src/elsa_hitl/e.py", {"02_y.ipynb"}),
        ("src/elsa_hitl/nbclean.py", {"01_x.ipynb", "02_y.ipynb"}),  # every command runs it
        ("src/elsa_hitl/resources/table.csv", {"01_x.ipynb"}),
        ("src/elsa_hitl/resources/unused.csv", set()),
    ],
)
def test_an_edit_changes_exactly_the_fingerprints_of_the_notebooks_that_run_it(
    project, edit, changed
):
    before = _fingerprints(project)
    with (project / edit).open("a") as f:
        f.write("# edited\n")
    after = _fingerprints(project)
    assert {name for name in before if before[name] != after[name]} == changed


def test_a_module_that_gains_code_joins_the_closure(project):
    before = _fingerprints(project)
    (project / "src/elsa_hitl/sub/__init__.py").write_text('"""Now with code."""\nX = 1\n')
    after = _fingerprints(project)
    assert "src/elsa_hitl/sub/__init__.py" in after["01_x.ipynb"]
    assert after["02_y.ipynb"] == before["02_y.ipynb"]


def test_notebook_import_forms(project):
    """Magic lines are not Python; `import numpy, elsa_hitl.e` names e; `from elsa_hitl.sub
    import c` follows the module c; importing elsa_hitl.sub.c runs sub/__init__.py first."""
    nb = project / "notebooks" / "03_z.ipynb"
    nb.write_text(notebook("%matplotlib inline\nimport numpy, elsa_hitl.e\n!ls"))
    assert codedeps.library_deps(project, nb) == EXPECTED["02_y"]
    nb.write_text(notebook("from elsa_hitl.sub import c"))
    assert codedeps.library_deps(project, nb) == sorted(
        [*COMMON, "src/elsa_hitl/d.py", "src/elsa_hitl/sub/c.py"]
    )
    (project / "src/elsa_hitl/sub/__init__.py").write_text("LEVEL = 1\n")
    nb.write_text(notebook("import elsa_hitl.sub.c as c"))
    assert "src/elsa_hitl/sub/__init__.py" in codedeps.library_deps(project, nb)


def test_a_module_added_or_removed_changes_the_closure(project):
    (project / "src/elsa_hitl/f.py").write_text("F = 1\n")
    (project / "src/elsa_hitl/e.py").write_text("from elsa_hitl import f\n")
    nb = project / "notebooks" / "02_y.ipynb"
    assert "src/elsa_hitl/f.py" in codedeps.library_deps(project, nb)
    (project / "src/elsa_hitl/e.py").write_text("E = 1\n")
    (project / "src/elsa_hitl/f.py").unlink()
    assert codedeps.library_deps(project, nb) == EXPECTED["02_y"]


def test_notebook_with_invalid_python_is_named(project):
    (project / "notebooks" / "03_bad.ipynb").write_text(notebook("def broken(:"))
    with pytest.raises(ValueError, match=r"03_bad\.ipynb: a code cell is not valid Python"):
        _fingerprints(project)


def test_unreadable_notebook_is_named(project):
    (project / "notebooks" / "03_bad.ipynb").write_text("{not json")
    with pytest.raises(ValueError, match=r"03_bad\.ipynb: not a readable notebook"):
        _fingerprints(project)


def test_usage_error_without_an_output_folder(capsys):
    assert codedeps.main([]) == 2
    assert "usage: python -m elsa_hitl.codedeps" in capsys.readouterr().err


def test_code_file_names_the_notebook():
    assert codedeps.code_file("notebooks/05_train.ipynb") == "data/code/05_train.md5"
