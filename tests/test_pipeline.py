"""The DVC pipeline end to end on the default data, in a scratch copy of the project.

Checks: every stage runs to the rendered book; a second `dvc repro` does nothing; forcing the
acquire stage again reproduces byte-identical outputs (same hashes in dvc.lock); executed
notebooks carry no timestamps.
"""

import html
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

pytestmark = pytest.mark.pipeline

SMALL_STUDY = {
    "participants": 3,
    "seeds": 1,
    "budget": 20,
    "thesis_opi_exploration": 10,
    "iterated_opi_exploration": 6,
    "iterated_opi_every": 5,
    "default_opi_exploration": 6,
    "default_opi_every": 5,
    "deployment_exploration": 10,
    "deployment_blocks": 5,
    "dataset_sizes": "10,15",
    "dataset_deployed": 3,
    "n_boot": 200,
}
"""The closed-loop study of the DAG test: 3 participants x 1 seed x 20 blocks (the default study
runs under `make all`; its committed metrics are not compared here)."""

SMALL_CALIBRATION = {"participants": 4}
"""The calibration of the DAG test: 4 cohort members on the small study's protocol."""

CLOSED_LOOP_METRICS = "data/metrics/closed_loop.json"
STUDY_METRICS = (
    CLOSED_LOOP_METRICS,
    "data/metrics/deployment.json",
    "data/metrics/calibration.json",
)
"""Metrics of the closed-loop studies and of the calibration on their protocol: the DAG test
runs smaller ones than the committed run."""
CALIBRATED = ("data/metrics/clinic.json", "data/metrics/participants/VP01.json")
"""Records whose intervals carry the calibration's factors: compared without them."""


def uncalibrated(record):
    """A recommendation record (or a structure holding some) without what the calibration's
    factors set: the parameters' intervals, the reward's interval, the factors themselves."""
    if isinstance(record, dict):
        out = {}
        for key, value in record.items():
            if key in ("interval", "interval_calibration"):
                continue
            out[key] = uncalibrated(value)
        return out
    if isinstance(record, list):
        return [uncalibrated(v) for v in record]
    return record


SKIP = ("data/", "book/executed/", "book/_build/", ".dvc/", "dvc.lock", ".dvcignore")
"""Stage outputs and DVC state: the scratch copy starts like a fresh clone before `dvc init`
(the project's .dvcignore is copied after it)."""


def project_files():
    """What a fresh clone holds (git's tracked and untracked, non-ignored files) minus SKIP."""
    out = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    return [f for f in out if f and not f.startswith(SKIP) and (ROOT / f).is_file()]


def run(cmd, cwd, env):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    return proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    proj = tmp_path_factory.mktemp("project")
    for name in project_files():
        dst = proj / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, dst)
    params = yaml.safe_load((proj / "params.yaml").read_text())
    params["closed_loop"].update(SMALL_STUDY)
    params["calibration"].update(SMALL_CALIBRATION)
    (proj / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    env = dict(os.environ)
    env["ELSA_HITL_ROOT"] = str(proj)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    dvc = [str(Path(sys.executable).parent / "dvc")]
    run(["git", "init", "-q"], proj, env)
    run([*dvc, "init", "-q"], proj, env)
    run([*dvc, "config", "core.analytics", "false"], proj, env)
    shutil.copy(ROOT / ".dvcignore", proj / ".dvcignore")  # the project's, over dvc init's
    first = run([*dvc, "repro"], proj, env)
    return proj, env, dvc, first


def lock_outs(proj):
    lock = yaml.safe_load((proj / "dvc.lock").read_text())
    return {s: [(o["path"], o["md5"]) for o in v["outs"]] for s, v in lock["stages"].items()}


def test_repro_builds_the_book(project):
    proj, _, _, first = project
    for stage in (
        "acquire",
        "extract_features",
        "build_references",
        "build_transitions",
        "train",
        "validate",
        "ablate@gamma",
        "ablate@R_a_per_dim_scale",
        "retain",
        "cohort",
        "closed_loop@thesis_opi",
        "closed_loop@oracle",
        "default_opi",
        "closed_loop_default_opi",
        "dataset_size",
        "deployment",
        "compare",
        "diagnosis",
        "calibration",
        "clinic",
        "book",
    ):
        assert f"Running stage '{stage}'" in first
    html = proj / "book" / "_build" / "html"
    assert (html / "index.html").is_file()
    for page in (
        "01_acquire",
        "02_extract_features",
        "03_build_references",
        "04_build_transitions",
        "05_train",
        "06_validate",
        "07_ablation_lambda_reg",
        "08_retain",
        "10_cohort",
        "11_closed_loop_gp_bo",
        "12_dataset_size",
        "13_compare",
        "11_closed_loop_default_opi",
        "14_diagnosis",
        "15_default_opi",
        "16_deployment",
    ):
        assert (html / "executed" / f"{page}.html").is_file()
    assert "Figure 5.1" in (html / "executed" / "02_extract_features.html").read_text()
    assert "Figure 2.1" in (html / "executed" / "03_build_references.html").read_text()
    page = (html / "executed" / "01_acquire.html").read_text()
    assert page.count("<img") >= 5 and "simulated" in page.lower()
    assert len(list((proj / "data" / "raw" / "VP01").glob("block_*.csv"))) == 53
    assert (proj / "data" / "features" / "cycles.parquet").is_file()
    assert (proj / "data" / "references" / "references.csv").is_file()
    assert (proj / "data" / "models" / "baseline" / "model.json").is_file()
    metrics = json.loads((proj / "data" / "metrics" / "baseline.json").read_text())
    assert metrics["improvement_violations"] == 0 and metrics["cv_folds"] == 5
    assert "Figure 8.4" in (html / "executed" / "06_validate.html").read_text()
    assert "Figure G.2" in (html / "executed" / "07_ablation_lambda_reg.html").read_text()
    assert "Figure 8.6" in (html / "executed" / "08_retain.html").read_text()
    retained = json.loads((proj / "data" / "metrics" / "retained.json").read_text())
    assert retained["improvement_violations"] == 0
    train_page = (html / "executed" / "05_train.html").read_text()
    for fig in ("Figure 8.1", "Figure 8.2", "Figure 8.3", "Figure B.1", "Figure B.2"):
        assert fig in train_page


def test_closed_loop_study_runs_in_the_dag(project):
    """The small study: every participant's optimum, every strategy's episodes, the oracle at
    zero regret, the learning curve over both K, and a headline sentence in the metrics."""
    import pandas as pd

    proj = project[0]
    study = proj / "data" / "closed_loop"
    optima = pd.read_csv(study / "cohort" / "optima.csv")
    assert len(optima) == SMALL_STUDY["participants"]
    for name in ("thesis_opi", "iterated_opi", "gp_bo", "cma_es", "random_search", "oracle"):
        episodes = pd.read_parquet(study / "runs" / name / "episodes.parquet")
        assert len(episodes) == SMALL_STUDY["participants"] * SMALL_STUDY["seeds"]
        assert episodes["final_regret"].between(0, 1).all()
        if name == "oracle":
            assert (episodes["final_regret"] < 1e-9).all()  # p* read back from optima.csv
    curve = pd.read_csv(study / "dataset_size" / "curve.csv")
    assert sorted(curve["K"]) == [10, 15]
    metrics = json.loads((proj / CLOSED_LOOP_METRICS).read_text())
    assert "thesis OPI" in metrics["headline"] and metrics["oracle.final_regret_median"] == 0
    first_clause = metrics["headline"].split(";")[0]
    for page in ("13_compare.html", "../intro.html"):
        text = (proj / "book" / "_build" / "html" / "executed" / page).read_text()
        # as a reader sees it: entities decoded, Sphinx's typographic apostrophes plain
        assert first_clause in html.unescape(text).replace("\u2019", "'"), page


def test_default_configuration_beside_the_thesis_and_the_diagnosis(project):
    """Issue 14 on the default participant: the default trains, passes every failure check the
    thesis-faithful model fails, and its one-step recommendation improves the truth from at
    least 90 % of the blocks; the diagnosis finds the thesis baseline floored."""
    import pandas as pd

    proj = project[0]
    metrics = proj / "data" / "metrics"
    default = json.loads((metrics / "default_opi.json").read_text())
    thesis = json.loads((metrics / "baseline.json").read_text())
    assert default["failure_flags"] == 0 and thesis["failure_flags"] >= 3
    one_step = json.loads((metrics / "default_opi_one_step.json").read_text())
    assert one_step["default_one_step_share"] >= 0.9
    assert one_step["default_one_step_share"] > one_step["thesis_one_step_share"]
    mech = pd.read_csv(proj / "data" / "diagnosis" / "mechanism.csv").set_index("variant")
    assert mech.loc["thesis baseline", "floored"]
    assert not mech.loc["post-decision Q (the default)", "floored"]
    episodes = pd.read_parquet(
        proj / "data" / "closed_loop" / "runs" / "default_opi" / "episodes.parquet"
    )
    assert len(episodes) == SMALL_STUDY["participants"] * SMALL_STUDY["seeds"]
    deployed = pd.read_parquet(proj / "data" / "closed_loop" / "deployment" / "traces.parquet")
    assert (
        deployed["block"].max()
        == SMALL_STUDY["deployment_exploration"] + SMALL_STUDY["deployment_blocks"]
    )


def test_executed_notebooks_have_no_errors_or_timestamps(project):
    proj = project[0]
    for path in (proj / "book" / "executed").glob("*.ipynb"):
        nb = json.loads(path.read_text())
        text = path.read_text()
        assert not re.search(r"20\d\d-\d\d-\d\dT\d\d:\d\d", text), f"{path.name} holds a timestamp"
        for cell in nb["cells"]:
            assert all(o.get("output_type") != "error" for o in cell.get("outputs", []))


def test_rendered_book_carries_no_build_date(project):
    """The book's pages hold no "Last updated" date of the day they were built (Sphinx shows
    one whenever html_last_updated_fmt is set, "" included), so its hash in dvc.lock does
    not change from one day to the next."""
    import datetime

    html_dir = project[0] / "book" / "_build" / "html"
    today = datetime.date.today()
    stamps = (today.strftime("%b %d, %Y"), today.isoformat(), "Last updated")
    pages = sorted(html_dir.rglob("*.html"))
    assert len(pages) >= 18
    for page in pages:
        text = page.read_text()
        assert not any(s in text for s in stamps), f"{page.name} holds its build date"


def test_rendered_book_does_not_depend_on_where_it_was_built(project):
    """No file of the rendered book holds the project's or the environment's absolute path,
    and there is no Sphinx .buildinfo: its config hash covers `templates_path`, which
    sphinx-book-theme fills with the absolute path of its own install in the venv, so a
    clone elsewhere (whose venv lies in it) hashed the book differently in dvc.lock."""
    proj = project[0]
    html_dir = proj / "book" / "_build" / "html"
    assert not (html_dir / ".buildinfo").exists()
    places = (str(proj), str(Path(sys.executable).parent.parent), str(ROOT))
    texts = [p for p in html_dir.rglob("*") if p.suffix in (".html", ".js", ".txt", ".json")]
    assert len(texts) >= 18
    for path in texts:
        text = path.read_text(errors="replace")
        assert not any(place in text for place in places), f"{path.name} holds a local path"


def test_second_repro_does_nothing(project):
    proj, env, dvc, _ = project
    before = (proj / "dvc.lock").read_text()
    # caches that importing the library writes beside the code are not code
    for folder in ("src/elsa_hitl/__pycache__", "src/elsa_hitl/sim/__pycache__"):
        (proj / folder).mkdir(parents=True, exist_ok=True)
        (proj / folder / "cached.cpython-311.pyc").write_bytes(b"\0")
    (proj / "notebooks" / ".ipynb_checkpoints").mkdir(exist_ok=True)
    (proj / "notebooks" / ".ipynb_checkpoints" / "05_train-checkpoint.ipynb").write_text("{}")
    second = run([*dvc, "repro"], proj, env)
    assert "Running stage" not in second
    assert (proj / "dvc.lock").read_text() == before
    status = run([*dvc, "status"], proj, env)
    assert "up to date" in status


def test_a_code_edit_reruns_exactly_the_stages_that_run_it(project):
    """After editing one library file, `dvc repro code` leaves exactly the stages whose
    notebook's code holds that file out of date (read off the fingerprints independently);
    the edit undone, nothing is."""
    proj, env, dvc, _ = project
    edited = "src/elsa_hitl/figures/acquire.py"
    path = proj / edited
    original = path.read_bytes()
    lock = yaml.safe_load((proj / "dvc.lock").read_text())["stages"]
    expected = set()
    for name, stage in lock.items():
        code = [d["path"] for d in stage.get("deps", []) if d["path"].startswith("data/code/")]
        if code and edited in (proj / code[0]).read_text():
            expected.add(name)
    assert expected and len(expected) < len(lock) - 1  # the file is run by some stages only
    try:
        path.write_bytes(original + b"\n# edited\n")
        run([*dvc, "repro", "--single-item", "code"], proj, env)
        status = run([*dvc, "status", "--json"], proj, env)
        assert set(json.loads(status[status.index("{") :])) == expected
    finally:
        path.write_bytes(original)
        run([*dvc, "repro", "--single-item", "code"], proj, env)
    status = run([*dvc, "status"], proj, env)
    assert "up to date" in status


def test_forced_rerun_is_byte_identical(project):
    proj, env, dvc, _ = project
    before = lock_outs(proj)
    run([*dvc, "repro", "--force", "acquire"], proj, env)
    assert lock_outs(proj)["acquire"] == before["acquire"]


def test_report_is_generated_from_the_metrics(project):
    proj = project[0]
    import pandas as pd

    table = pd.read_csv(
        proj / "data" / "metrics" / "reproduction_report.csv", keep_default_na=False
    )
    assert len(table) > 200
    findings = table[table["finding holds here"] != ""]
    assert set(findings["finding holds here"]) <= {"yes", "no", "not testable here"}
    assert len(findings) >= 20
    page = (proj / "book" / "_build" / "html" / "executed" / "09_report.html").read_text()
    assert "Reproduction report" in page and "simulated" in page.lower()
    ours = json.loads((proj / "data" / "metrics" / "baseline.json").read_text())
    row = table[(table["section"] == "8.1 baseline") & (table["quantity"] == "Bellman RMSE")]
    assert float(row["this run (simulated)"].iloc[0]) == pytest.approx(
        ours["bellman_rmse"], rel=1e-3
    )


def test_book_in_a_real_browser(project):
    """Headless Chromium opens every page from disk: loads offline, images decode, math is
    typeset, no console errors. Screenshots land in book/_build/screenshots/."""
    from tests.conftest import load_script

    check = load_script("check_book")
    if check.chromium_path() is None:
        if os.environ.get("CI"):
            pytest.fail("CI must test the book in Chromium: apt-get install chromium")
        pytest.skip("Chromium not installed (apt-get install chromium)")
    html = project[0] / "book" / "_build" / "html"
    shots = ROOT / "book" / "_build" / "screenshots"
    reports = check.check_book(html, shots)
    assert len(reports) == len(check.pages_of(html)) >= 18
    problems = {r.page: r.problems for r in reports if r.problems}
    assert not problems, problems
    assert sum(r.images for r in reports) >= 30
    assert any(r.math > 10 for r in reports)  # math pages were typeset
    for name in ("landing", "figure_page"):
        assert (shots / f"{name}.png").stat().st_size > 10_000


def _numbers(text):
    return [float(x) for x in re.findall(r"-?\d+\.?\d*(?:[eE][-+]?\d+)?", text)]


def test_tracked_outputs_equal_the_committed_files(project):
    """A fresh clone's run leaves git's tracked outputs as committed: the baseline's metric
    files exactly (4 significant digits, stages.common.round_metric), but for the numbers
    whose last digits are the SDP solver's (bootstrap widths, ratios to the SDP floor: within
    2 %); the campaign's within 2 % (the lambda_h = 1 fit ends OPTIMAL_INACCURATE and its
    digits move between machines, docs/decisions.md)."""
    proj = project[0]
    tracked = subprocess.run(
        ["git", "ls-files", "data"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert len(tracked) >= 10
    for name in tracked:
        if name.endswith(".gitignore") or name in STUDY_METRICS:
            continue  # the DAG test runs a smaller study than the committed one
        ours, committed = (proj / name).read_text(), (ROOT / name).read_text()
        if name.endswith("baseline.json"):
            # exact, but for the bootstrap ensemble's widths (quantiles over 20 refits, each
            # an SDP solve whose last digits may move between machines) and the curvature's
            # ratios to the SDP floor (lambda_min sits on eps = 1e-6 to the solver's tolerance:
            # 1.0 on one CPU, 1.001 on another)
            mine, theirs = json.loads(ours), json.loads(committed)
            boot = {k for k in theirs if k.startswith("failure_bootstrap_")} | {
                "failure_curvature_condition",
                "failure_curvature_floor_ratio",
            }
            assert set(mine) == set(theirs), f"{name}: other keys than the committed file"
            for key in set(theirs) - boot:
                assert mine[key] == theirs[key], f"{name}: {key} differs from the committed file"
            for key in boot:
                assert mine[key] == pytest.approx(theirs[key], rel=2e-2), f"{name}: {key} moved"
        elif Path(name).name.startswith("baseline"):
            assert ours == committed, f"{name} differs from the committed file"
        else:
            if name in CALIBRATED:  # the small calibration's factors widen other intervals
                ours, committed = (
                    json.dumps(uncalibrated(json.loads(t)), sort_keys=True)
                    for t in (ours, committed)
                )
            a, b = _numbers(ours), _numbers(committed)
            assert len(a) == len(b), f"{name}: different shape from the committed file"
            assert a == pytest.approx(b, rel=2e-2, abs=1e-5), f"{name} moved beyond 2 %"


def test_clinic_stage_and_landing_page_show_the_commands_recommendation(project):
    """The clinic stage's worked example is what `elsa-hitl recommend --json` prints for the
    default participant, and the landing page shows its table before the headline."""
    proj, env = project[0], project[1]
    worked = json.loads((proj / "data" / "metrics" / "clinic.json").read_text())["VP01"]
    out = subprocess.run(
        [str(Path(sys.executable).parent / "elsa-hitl"), "recommend", "data/raw/VP01", "--json",
         "--no-log"],
        cwd=proj, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    record = json.loads(out.stdout)
    for p in ("d_plant", "theta_trig", "tau_lim"):
        assert worked["parameters"][p]["next"] == pytest.approx(
            record["parameters"][p]["next"], rel=1e-3
        )
    text = html.unescape((proj / "book/_build/html/intro.html").read_text())
    # the sections of the page itself (the sidebar's part captions come earlier in the HTML)
    assert text.index('<section id="what-does-it-recommend">') < text.index(
        '<section id="does-it-tune">'
    )
    assert f"{record['parameters']['tau_lim']['next']:.3g}" in text
    # participant@VP01: the default participant's own model is the deployed one, so its
    # recommendation is the clinic's; its page carries its own title
    own = json.loads((proj / "data/metrics/participants/VP01.json").read_text())
    assert own["recommendation"] == worked
    page = (proj / "book/_build/html/executed/participants/VP01.html").read_text()
    assert "<title>Participant VP01 " in page and "Simulated participant." in page
