"""The book's local Sphinx extension (book/_ext/elsa_book.py): titles from the table of
contents, each page's downloads from dvc.yaml, run noise left out, figures that open."""

import importlib.util
from types import SimpleNamespace

import yaml
from docutils import nodes
from docutils.frontend import get_default_settings
from docutils.parsers.rst import Parser
from docutils.utils import new_document

from tests.conftest import ROOT

_spec = importlib.util.spec_from_file_location("elsa_book", ROOT / "book" / "_ext" / "elsa_book.py")
ext = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ext)


def test_pages_from_one_notebook_get_their_table_of_contents_titles():
    titles = ext.toc_titles(yaml.safe_load((ROOT / "book" / "_toc.yml").read_text()))
    assert titles["executed/11_closed_loop_gp_bo"] == "Closed loop: GP Bayesian optimisation"
    assert titles["executed/07_ablation_gamma"] == "Ablation: Discount factor gamma"
    shared = [f for f in titles if f.startswith(("executed/07_ablation_", "executed/11_"))]
    assert len(shared) == 14 and len({titles[f] for f in shared}) == 14
    assert "intro" not in titles  # a page without a toc title keeps its own H1


def test_every_executed_page_lists_its_stages_metric_files_and_they_exist():
    dvc = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    downloads = ext.stage_downloads(dvc, params)
    assert downloads["executed/07_ablation_gamma"] == ["data/metrics/ablations/gamma.json"]
    assert downloads["executed/09_report"] == ["data/metrics/reproduction_report.csv"]
    assert downloads["executed/participants/VP01"] == ["data/metrics/participants/VP01.json"]
    assert set(downloads["executed/15_default_opi"]) == {
        "data/metrics/default_opi.json",
        "data/metrics/default_opi_one_step.json",
        "data/metrics/default_opi_one_step.csv",
    }
    assert downloads["executed/11_closed_loop_gp_bo"] == []  # a page without metric files
    executed = {
        p.relative_to(ROOT / "book").with_suffix("").as_posix()
        for p in (ROOT / "book" / "executed").glob("**/*.ipynb")
    }
    assert executed <= set(downloads)  # every executed notebook is some stage's
    for files in downloads.values():
        for name in files:
            assert (ROOT / name).is_file(), name  # tracked in git: the links resolve offline


def _doctree(text):
    doc = new_document("<test>", get_default_settings(Parser))
    Parser().parse(text, doc)
    return doc


def test_dask_shutdown_lines_are_dropped_and_other_stderr_kept():
    doc = nodes.document(None, None)
    noise = (
        "2026-12-15 01:39:01,661 - distributed.nanny - WARNING - Worker process still alive "
        "after 4.0 seconds, killing"
    )
    only = nodes.container("", nodes.literal_block(noise, noise, classes=["output", "stderr"]))
    mixed_text = noise + "\nUserWarning: block 3 left out"
    mixed = nodes.literal_block(mixed_text, mixed_text, classes=["output", "stderr"])
    kept = nodes.literal_block("x = 1", "x = 1", classes=["output", "stream"])
    doc += [only, mixed, kept]
    ext._drop_dask_logs(None, doc)
    blocks = list(doc.findall(nodes.literal_block))
    assert [b.astext() for b in blocks] == ["UserWarning: block 3 left out", "x = 1"]
    assert not list(doc.findall(nodes.container))  # the emptied container went with it


def test_figures_are_wrapped_in_links_to_themselves():
    body, sources = ext._figure_links('<p><img alt="" src="../_images/a.png" /></p>')
    assert sources == ["../_images/a.png"]
    assert body == (
        '<p><a class="elsa-figure" href="../_images/a.png" target="_blank" '
        'title="open the figure full size"><img alt="" src="../_images/a.png" /></a></p>'
    )


def test_the_first_section_title_is_replaced_only_for_pages_with_a_toc_title():
    app = SimpleNamespace(
        config=SimpleNamespace(elsa_toc_titles={"executed/07_ablation_gamma": "Ablation: gamma"}),
        env=SimpleNamespace(docname="executed/07_ablation_gamma"),
    )
    doc = _doctree("Shared title\n============\n\ntext\n\nSection\n-------\n\nmore\n")
    ext._retitle(app, doc)
    titles = [t.astext() for t in doc.findall(nodes.title)]
    assert titles == ["Ablation: gamma", "Section"]
    app.env.docname = "intro"
    doc = _doctree("Own title\n=========\n\ntext\n")
    ext._retitle(app, doc)
    assert [t.astext() for t in doc.findall(nodes.title)] == ["Own title"]


def test_snake_case_headers_read_as_words_and_tables_scroll():
    assert ext.readable_header("final_regret_median") == "final regret (median)"
    assert ext.readable_header("speed_kmh") == "speed [km/h]"
    assert ext.readable_header("blocks_to_threshold_hi") == "blocks to threshold (interval high)"
    assert ext.readable_header("n_valid") == "number of valid"
    assert ext.readable_header("J_star") == "J*"
    assert ext.readable_header("saturation_theta_trig") == "saturation theta_trig"
    for name in ("d_plant", "tau_lim", "S11", "mean RMSE", "p"):  # names and words stay
        assert ext.readable_header(name) == name
    body = (
        '<p>x</p><table border="1" class="dataframe"><thead><tr><th>p_value</th>'
        "<th>tau_lim</th></tr></thead><tbody><tr><td>a_b</td><td>1</td></tr></tbody></table>"
        "<table><tr><th>other_table</th></tr></table>"
    )
    out = ext.readable_tables(body)
    assert '<div class="elsa-table-scroll" style="overflow-x: auto"><table border="1"' in out
    assert "<th>p-value</th><th>tau_lim</th>" in out and "<td>a_b</td>" in out  # cells kept
    assert "<table><tr><th>other_table</th></tr></table>" in out  # not a data frame: as it was
