"""For the clinic: the session card (`elsa-hitl card`) and the figures of the clinic chapter.

The session card is one self-contained HTML page for the clinic:
Participant and block; the six features of the block against the healthy band (reference
+- sd, Moreira et al. 2021 in the participant's units); the recommendation for the next block
with its interval and warnings; the identity of the model and the data (hashes, version).
The figure is inline SVG and the page has no external resource, so it opens offline.
"""

from __future__ import annotations

import html
import io
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from elsa_hitl.clinic.advice import REWARD_LABEL, Advice
from elsa_hitl.clinic.session import SessionBlock
from elsa_hitl.device import PARAMETER_UNITS, TUNED_PARAMETERS
from elsa_hitl.figures.style import (
    HEALTHY_COLOR,
    PARAM_COLORS,
    PARAM_MATH,
    SIM_COLOR,
    SVG_METADATA,
    apply_style,
    book_figure,
    legend_beside,
)
from elsa_hitl.gait.features import FEATURE_NAMES, FEATURES


def fig_session_features(session: SessionBlock) -> Figure:
    """The block's six features (mean +- sd over its valid cycles) against the healthy band,
    each panel in its own units."""
    apply_style()
    ref = session.references.set_index("feature").loc[list(FEATURES)]
    values, sds = ref["value"].to_numpy(float), ref["sd"].to_numpy(float)
    units = [str(u) for u in ref["unit"]]
    fig = book_figure(8.0, 2.8)
    axes = fig.subplots(1, 6)
    for i, (ax, f) in enumerate(zip(axes, FEATURES, strict=True)):
        v, sd = values[i], sds[i]
        ax.axhspan(v - sd, v + sd, color=HEALTHY_COLOR, alpha=0.2, lw=0)
        ax.axhline(v, color=HEALTHY_COLOR, lw=1.2)
        ax.errorbar(
            [0],
            [session.features[i]],
            yerr=[session.feature_sd[i]],
            fmt="o",
            color=SIM_COLOR,
            capsize=3,
        )
        ax.set_xticks([])
        ax.set_xlim(-1, 1)
        ax.set_title(f"${f[0]}_{f[1:]}$ [{units[i]}]", fontsize=9)
        ax.tick_params(labelsize=8)
    fig.suptitle(
        f"{session.participant}, block {session.block}: features (blue, mean ± sd) against "
        "the healthy reference (grey band, ± sd)",
        fontsize=9,
    )
    return fig


def fig_ensemble_intervals(
    params: NDArray[np.float64],
    model_next: NDArray[np.float64],
    intervals: NDArray[np.float64],
    level: float,
) -> Figure:
    """From every training block: the parameters walked (grey), the model's recommended next
    parameters (dot) and the ensemble's level-interval of them (bar); one panel per parameter.
    params, model_next (n_blocks, 3); intervals (n_blocks, 2, 3); physical units."""
    apply_style()
    fig = book_figure(8.0, 6.5)
    axes = fig.subplots(3, 1, sharex=True)
    x = np.arange(params.shape[0])
    for i, (ax, name) in enumerate(zip(axes, TUNED_PARAMETERS, strict=True)):
        lo, hi = intervals[:, 0, i], intervals[:, 1, i]
        ax.vlines(
            x,
            lo,
            hi,
            color=PARAM_COLORS[name],
            lw=3,
            alpha=0.45,
            label=f"ensemble {level:.0%} interval",
        )
        ax.plot(
            x, model_next[:, i], "o", ms=3.5, color=PARAM_COLORS[name], label="recommended next"
        )
        ax.plot(x, params[:, i], "_", ms=7, color=HEALTHY_COLOR, label="walked")
        ax.set_ylabel(f"{PARAM_MATH[name]}\n[{PARAMETER_UNITS[name]}]")
    legend_beside(axes[0])
    axes[-1].set_xlabel("training block (simulated participant)")
    fig.suptitle("Recommendation from every block and its bootstrap interval", fontsize=11)
    return fig


def _svg(fig: Figure) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata=SVG_METADATA)
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg") :]


def _rows(advice: Advice) -> str:
    nxt = advice.next_parameters
    out = []
    for i, name in enumerate(TUNED_PARAMETERS):
        out.append(
            f"<tr><td>{name}</td><td>{html.escape(PARAMETER_UNITS[name])}</td>"
            f"<td>{advice.current[i]:.3g}</td><td>{advice.update[i]:+.3g}</td>"
            f"<td><b>{nxt[i]:.3g}</b></td><td>{advice.interval_text(i)}</td></tr>"
        )
    return "\n".join(out)


def session_card(session: SessionBlock, advice: Advice, identity: dict[str, Any]) -> str:
    """The card as one HTML document (str). `identity`: model path and hashes, inputs' hash,
    package version (shown verbatim)."""
    ref = session.references.set_index("feature").loc[list(FEATURES), "value"].to_numpy(float)
    feats = "\n".join(
        f"<tr><td>{f}</td><td>{html.escape(FEATURE_NAMES[f])}</td>"
        f"<td>{session.features[i]:.3g}</td><td>{ref[i]:.3g}</td>"
        f"<td>{advice.state[i]:+.3g}</td><td>{advice.predicted_change[i]:+.3g}</td></tr>"
        for i, f in enumerate(FEATURES)
    )
    warns = (
        "".join(
            f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>"
            for k, v in advice.warnings.items()
        )
        or "<li>none</li>"
    )
    ident = "".join(
        f"<tr><td>{html.escape(str(k))}</td><td><code>{html.escape(str(v))}</code></td></tr>"
        for k, v in sorted(identity.items())
    )
    ratings = ", ".join(
        f"{name} {value:.0f}/10" if np.isfinite(value) else f"{name} not rated"
        for name, value in (("comfort", session.comfort), ("assistance", session.assistance))
    )
    level = f"{advice.level:.0%}"
    notes = f"<p>Interval: {html.escape(advice.interval_origin)}.</p>"
    reward = advice.reward_text(sep=" to ")
    if reward is not None:
        notes += f"<p>{REWARD_LABEL[0].upper()}{REWARD_LABEL[1:]}: {html.escape(reward)}.</p>"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>Session card: {html.escape(session.participant)}, block {session.block}</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 1em auto; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0; }}
td, th {{ border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }}
.warn {{ background: #fff4e5; border-left: 4px solid #e69500; padding: 0.3em 1em; }}
svg {{ max-width: 100%; height: auto; }}
</style></head><body>
<h1>Session card: {html.escape(session.participant)}, block {session.block}</h1>
<p>{session.n_valid} valid gait cycles of {session.n_cycles}; {ratings}.</p>
<h2>Gait against the healthy reference</h2>
{_svg(fig_session_features(session))}
<table><tr><th>feature</th><th>what</th><th>this block</th><th>reference</th>
<th>s = f - f_ref</th><th>predicted change</th></tr>
{feats}</table>
<h2>Recommendation for the next block</h2>
<table><tr><th>parameter</th><th>unit</th><th>now</th><th>change</th><th>next</th>
<th>{level} interval</th></tr>
{_rows(advice)}</table>
{notes}
<div class="warn"><b>Warnings</b><ul>{warns}</ul></div>
<h2>Identity</h2>
<table>{ident}</table>
</body></html>
"""
