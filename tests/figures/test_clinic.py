"""The clinic's figures and the session card."""

import numpy as np
import pandas as pd

from elsa_hitl.clinic import Coverage, Ensemble, advise, session_block
from elsa_hitl.figures.clinic import fig_ensemble_intervals, fig_session_features, session_card
from elsa_hitl.learn.opi import OPIModel
from elsa_hitl.learn.transitions import load_transition_set


def test_session_figure_has_one_panel_per_feature_with_the_healthy_band(mini_project):
    root, _ = mini_project
    session = session_block(root / "data/raw/VP09")
    fig = fig_session_features(session)
    assert len(fig.axes) == 6
    ref = session.references.set_index("feature")["value"].to_numpy(float)
    for ax, v in zip(fig.axes, ref, strict=True):
        assert any(np.allclose(line.get_ydata(), v) for line in ax.get_lines())


def test_ensemble_figure_and_card(mini_project):
    root, out = mini_project
    run = out["clinic"]
    fig = fig_ensemble_intervals(run.data.params, run.model_next, run.data_intervals, 0.9)
    assert len(fig.axes) == 3
    model = OPIModel.load(root / "data/models/default_opi")
    data = load_transition_set(root / "data/transitions")
    session = session_block(root / "data/raw/VP09", references=pd.read_csv(
        root / "data/references/references.csv"))  # fmt: skip
    advice = advise(session, model, Coverage.of(data, model.normalisers.action_scale),
                    Ensemble.load(root / "data/clinic"))  # fmt: skip
    page = session_card(session, advice, {"model_sha256": "abc123"})
    assert page.startswith("<!DOCTYPE html>") and page.count("<svg") == 1
    assert "abc123" in page and f"{advice.next_parameters[2]:.3g}" in page
    # the interval says where it comes from, and the predicted reward is on the card
    assert "raw quantiles of the bootstrap ensemble (not calibrated)" in page
    _, nxt, lo, hi = advice.reward
    assert f"{nxt:+.3g} (90% interval {lo:+.3g} to {hi:+.3g})" in page
