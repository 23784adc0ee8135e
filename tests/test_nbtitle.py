"""nbtitle: one notebook executed per participant gets its own page title."""

import json

import pytest

from elsa_hitl.nbtitle import main, retitle


def notebook(first_markdown):
    return {
        "cells": [
            {"cell_type": "code", "source": ["x = 1\n"], "outputs": [], "metadata": {}},
            {"cell_type": "markdown", "source": first_markdown, "metadata": {}},
            {"cell_type": "markdown", "source": ["# Another heading\n"], "metadata": {}},
        ]
    }


def test_the_first_markdown_heading_is_replaced_and_nothing_else():
    nb = retitle(notebook(["# One participant\n", "\n", "Text.\n"]), "Participant P03")
    assert nb["cells"][1]["source"] == ["# Participant P03\n", "\n", "Text.\n"]
    assert nb["cells"][2]["source"] == ["# Another heading\n"]
    assert nb["cells"][0]["source"] == ["x = 1\n"]
    as_text = retitle(notebook("# One participant\nText."), "P")  # source as one string
    assert as_text["cells"][1]["source"] == ["# P\n", "Text."]


@pytest.mark.parametrize("source", [["## Not a title\n"], ["Text first\n", "# Late\n"], []])
def test_a_notebook_without_a_leading_title_is_refused(source):
    with pytest.raises(ValueError, match="does not start with a '# ' heading"):
        retitle(notebook(source), "Participant P03")


def test_main_rewrites_the_file_and_checks_its_arguments(tmp_path):
    path = tmp_path / "nb.ipynb"
    path.write_text(json.dumps(notebook(["# One participant\n"])))
    assert main([str(path), "Participant VP01"]) == 0
    assert json.loads(path.read_text())["cells"][1]["source"] == ["# Participant VP01\n"]
    assert main([str(path)]) == 2 and main([str(path), "  "]) == 2
