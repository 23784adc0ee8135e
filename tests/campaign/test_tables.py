"""Per-axis tables: this run beside the thesis, in the thesis's units."""

from types import SimpleNamespace

import pandas as pd
import pytest

from elsa_hitl.campaign.axes import get_axis
from elsa_hitl.campaign.results import AxisRun, VariantRun
from elsa_hitl.campaign.tables import axis_comparison, axis_findings, axis_table
from elsa_hitl.campaign.units import format_axis_table
from elsa_hitl.learn.config import OPIConfig


def gamma_run() -> AxisRun:
    def validation(sat, s11):
        return SimpleNamespace(
            metrics={"saturated_at_least_one": sat, "S11": s11, "S_aa_diagonal": [0.1, 0.2, 0.3]}
        )

    model = SimpleNamespace(config=OPIConfig())
    return AxisRun(
        get_axis("gamma"),
        VariantRun("baseline", 0.9, model, validation(0.5, 10.0)),
        [
            VariantRun("gamma=0.95", 0.95, model, validation(0.6, 12.0)),
            VariantRun("gamma=0.7", 0.7, model, validation(0.4, 9.0)),
        ],
        data=None,
    )


def test_axis_comparison_puts_thesis_beside_run():
    t = axis_comparison(gamma_run())
    assert t.loc["S[1,1] (bias)", ("gamma=0.95", "thesis")] == 80.65
    assert t.loc["S[1,1] (bias)", ("gamma=0.95", "this run")] == 12.0
    assert t.loc["sat. >= 1 dim [%]", ("baseline", "thesis")] == pytest.approx(69.7)
    assert t.loc["sat. >= 1 dim [%]", ("baseline", "this run")] == pytest.approx(50.0)
    assert t.loc["S_aa[tau_lim]", ("baseline", "this run")] == 0.3
    assert t[("gamma=0.7", "thesis")].isna().all()  # not a value the thesis tested


def test_axis_table_and_findings_of_a_run():
    t = axis_table(gamma_run())
    assert list(t.columns) == ["baseline", "gamma=0.95", "gamma=0.7"]
    assert t.loc["S[1,1] (bias)"].tolist() == [10.0, 12.0, 9.0]
    rows = axis_findings(gamma_run())
    assert [r["thesis finding"] for r in rows] == [x.claim for x in get_axis("gamma").findings]
    assert rows[0]["holds there"] == "yes"  # the thesis's own numbers confirm its claim
    assert rows[0]["holds here"] in ("yes", "no")


def test_format_axis_table_units():
    t = pd.DataFrame(
        {"baseline": [69.7123, 13.87123, 1.0, float("nan")]},
        index=[
            "sat. >= 1 dim [%]",
            "sens. p95",
            "evaluation solves at reduced accuracy",
            "S[1,1] (bias)",
        ],
    )
    assert list(format_axis_table(t)["baseline"]) == ["69.7", "13.87", "1", "-"]
