"""The ablation axes of Table 7.1 (Section 7.2), one registry entry per axis.

Everything the campaign knows about an axis lives in its `Axis`: how its tested values are
parsed from params.yaml, spelled and displayed, how a value changes the baseline's
`OPIConfig` (including the inverse-variance preset of Appendix F, which needs the data), the
thesis's tested values, baseline value, the table holding its reported numbers
(`thesis_numbers`), its figures and its qualitative findings. Stages, tables, figures and
notebooks read this registry instead of switching on the axis's name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from elsa_hitl.campaign import findings as f
from elsa_hitl.campaign import thesis_numbers as tn
from elsa_hitl.campaign.findings import Evidence, Finding, Metrics
from elsa_hitl.campaign.presets import inverse_variance_weights
from elsa_hitl.campaign.units import TABLE_ROWS
from elsa_hitl.learn.config import OPIConfig
from elsa_hitl.learn.opi import Normalisers
from elsa_hitl.learn.transitions import TransitionSet


@dataclass(frozen=True)
class FigureSpec:
    """One thesis figure regenerated from an axis run."""

    figure: str
    """Thesis figure number, e.g. "8.7"."""
    title: str
    draw: str
    """Name of the figure function in `elsa_hitl.figures.ablation`, called as
    draw(run, title, **options) by `figures.ablation.draw_axis_figure` (the campaign names
    its figures; drawing them is the figures package's business)."""
    options: Mapping[str, Any] = field(default_factory=dict)
    caption_key: str = ""
    """Key of `figures.ablation.CAPTIONS` (default: the figure number)."""


Apply = Callable[[OPIConfig, Any, TransitionSet | None, Normalisers | None], OPIConfig]
"""(config, parsed value, data, normalisers) -> config with the axis's field changed."""


@dataclass(frozen=True)
class Axis:
    """One axis of Table 7.1: one OPIConfig field varied, one factor at a time."""

    name: str
    """The OPIConfig field and the key of the `ablations` section of params.yaml."""
    title: str
    """Chapter title in the book."""
    thesis_material: str
    """The thesis material this axis regenerates (sections, tables, figures)."""
    section: str
    """Section label of the axis's rows in the reproduction report."""
    table_name: str
    """Where the thesis prints this axis's numbers."""
    thesis_values: tuple[str, ...]
    """The tested values of Table 7.1, as the thesis writes them."""
    thesis_baseline: str
    """The thesis's baseline value on this axis (Section 7.2)."""
    reported: Mapping[str, Mapping[str, float]]
    """The thesis's numbers per tested value (key spelling) from `thesis_numbers`."""
    parse: Callable[[str], Any]
    """One tested value as written in params.yaml -> the value a variant carries."""
    key: Callable[[Any], str]
    """One spelling per value, to match a run's variants with the thesis's numbers."""
    display: Callable[[Any], str]
    """A value as printed in tables."""
    apply: Apply
    of_config: Callable[[OPIConfig], Any]
    """The baseline's value on this axis, spelled like the tested values."""
    figures: tuple[FigureSpec, ...] = ()
    findings: tuple[Finding, ...] = ()
    symbol: str = ""
    """The axis's quantity as mathtext, for figures ("$\\gamma$"; default: the name)."""
    thesis_names: Mapping[str, str] = field(default_factory=dict)
    """The thesis's names of tested values (key spelling -> name, "1,1,5" -> "Ra_tau5"),
    shown beside ours in figures; config keys and data files keep our spelling."""

    def figure_label(self, value: Any) -> str:
        """A tested value as figures label it: the symbol, the value, and the thesis's name
        of the configuration where it has one ("$R_a$ = (1,1,5), thesis Ra_tau5")."""
        shown = self.display(value)
        if self.name == "R_a_per_dim_scale":
            shown = f"({shown})"
        text = f"{self.symbol or self.name} = {shown}"
        name = self.thesis_names.get(self.key(value))
        return f"{text}, thesis {name}" if name else text

    def parse_values(self, values: str | float | Sequence[Any]) -> list[Any]:
        """Tested values from params.yaml: a ';'-separated string (an R_a triplet keeps its
        commas; "0.80;0.85;0.95" -> [0.8, 0.85, 0.95]), a list, or one number (papermill
        passes `-p gamma 0.95` as a float)."""
        if isinstance(values, str):
            items: list[Any] = values.split(";")
        elif isinstance(values, Sequence):
            items = list(values)
        else:
            items = [values]
        parsed = [self.parse(str(v).strip()) for v in items if str(v).strip()]
        if not parsed:
            raise ValueError(f"ablations.{self.name}: no values")
        return parsed

    def thesis_value(self, value: Any, metric: str) -> float:
        """The thesis's number for one metric of one variant (the baseline when value is
        the thesis's baseline value), NaN when the thesis does not report it."""
        k = self.key(value)
        if k == self.key(self.thesis_baseline):
            return tn.BASELINE.get(metric, math.nan)
        return self.reported.get(k, {}).get(metric, math.nan)

    def thesis_metrics(self) -> tuple[Metrics, list[tuple[str, Metrics]]]:
        """The thesis's baseline and variants on the table rows, in the shape `judge` reads."""
        keys = [k for k, _ in TABLE_ROWS]
        base = {k: self.thesis_value(self.thesis_baseline, k) for k in keys}
        variants = [(v, {k: self.thesis_value(v, k) for k in keys}) for v in self.reported]
        return base, variants

    def judge(
        self, base_value: Any, base: Metrics, variants: Sequence[tuple[Any, Metrics]]
    ) -> list[tuple[str, Evidence]]:
        """Each finding of this axis on one set of metrics (flat_metrics keys): (claim,
        (evidence, holds) or None when these metrics lack the numbers it needs)."""
        keyed = [(self.key(v), m) for v, m in variants]
        return [(x.claim, x.test(base_value, base, keyed)) for x in self.findings]

    @property
    def figures_note(self) -> str:
        """One sentence on the figures the book draws for this axis."""
        if not self.figures:
            return f"The thesis shows this axis only in its table ({self.table_name})."
        ids = ", ".join(s.figure for s in self.figures)
        return f"Figures {ids} of the thesis, regenerated from this run."


# --------------------------------------------------------------------------- value kinds


def float_key(value: Any) -> str:
    """Floats as the shortest repr ("0.80" -> "0.8", "1e-2" -> "0.01", "10.0" -> "10")."""
    x = float(value)
    return str(int(x)) if x.is_integer() else repr(x)


def _float_display(value: Any) -> str:
    return f"{float(value):g}"


def _set_field(name: str) -> Apply:
    def apply(
        config: OPIConfig, value: Any, data: TransitionSet | None, norm: Normalisers | None
    ) -> OPIConfig:
        return config.replace(**{name: float(value)})

    return apply


def _numeric_axis(name: str, **info: Any) -> Axis:
    """An axis whose values are plain floats of the OPIConfig field `name`."""
    return Axis(
        name=name,
        parse=float,
        key=float_key,
        display=_float_display,
        apply=_set_field(name),
        of_config=lambda config: getattr(config, name),
        **info,
    )


def _triplet(text: str) -> str:
    scales = [s for s in text.replace(" ", "").split(",") if s]
    if len(scales) != 3:
        raise ValueError(f"ablations.R_a_per_dim_scale: {text!r} needs three scales")
    for s in scales:
        float(s)  # a non-number raises ValueError here
    return ",".join(scales)


def _apply_triplet(
    config: OPIConfig, value: Any, data: TransitionSet | None, norm: Normalisers | None
) -> OPIConfig:
    return config.replace(R_a_per_dim_scale=tuple(float(s) for s in str(value).split(",")))


def _preset(text: str) -> str:
    if text != "inverse_variance":
        raise ValueError(f"ablations.feature_weights: unknown preset {text!r}")
    return text


def _apply_preset(
    config: OPIConfig, value: Any, data: TransitionSet | None, norm: Normalisers | None
) -> OPIConfig:
    if data is None or norm is None:
        raise ValueError("the inverse-variance preset needs the training data and normalisers")
    return config.replace(feature_weights=inverse_variance_weights(data, norm, config))


def _no_spaces(value: Any) -> str:
    return str(value).replace(" ", "")


# --------------------------------------------------------------------------- the registry

AXES: tuple[Axis, ...] = (
    Axis(
        name="feature_weights",
        title="Feature weights W",
        thesis_material="Appendix F, Table F.1, Figures F.1-F.2",
        section="F (Table F.1)",
        table_name="Table F.1",
        thesis_values=("inverse_variance",),
        thesis_baseline="uniform",
        reported=tn.TABLE_F_1,
        parse=_preset,
        key=_no_spaces,
        display=str,
        apply=_apply_preset,
        of_config=lambda c: "uniform" if all(w == 1.0 for w in c.feature_weights) else "custom",
        figures=(
            FigureSpec(
                "F.1", "Figure F.1 - per-feature share of the feature cost", "fig_feature_shares"
            ),
            FigureSpec(
                "F.2",
                "Figure F.2 - sensitivity CDFs, uniform vs inverse-variance $W$",
                "fig_sensitivity_cdfs",
            ),
        ),
        findings=f.FEATURE_WEIGHTS_FINDINGS,
        symbol="$W$",
    ),
    Axis(
        name="R_a_per_dim_scale",
        title="Action-cost rescaling R_a",
        thesis_material="Section 8.2, Figures 8.7-8.9, Appendix C, Figure C.1",
        section="8.2 / C",
        table_name="Section 8.2 and Appendix C",
        thesis_values=("1,1,5", "1,3,5", "1,5,5"),
        thesis_baseline="1,1,1",
        reported=tn.SECTION_8_2,
        parse=_triplet,
        key=_no_spaces,
        display=str,
        apply=_apply_triplet,
        of_config=lambda c: ",".join(f"{s:g}" for s in c.R_a_per_dim_scale),
        figures=(
            FigureSpec(
                "8.7",
                "Figure 8.7 - saturation per parameter across the $R_a$ sweep",
                "fig_saturation_by_config",
            ),
            FigureSpec(
                "8.8",
                "Figure 8.8 - sensitivity CDFs across the $R_a$ sweep",
                "fig_sensitivity_cdfs",
            ),
            FigureSpec(
                "8.9",
                "Figure 8.9 - saturation budget per configuration",
                "fig_saturation_budget",
            ),
            FigureSpec(
                "C.1",
                r"Figure C.1 - $S_{abl} - S_{base}$ across the $R_a$ sweep",
                "fig_s_differences",
            ),
        ),
        findings=f.R_A_FINDINGS,
        symbol="$R_a$",
        thesis_names={"1,1,5": "Ra_tau5", "1,3,5": "Ra_tau5_theta3", "1,5,5": "Ra_tau5_theta5"},
    ),
    _numeric_axis(
        "gamma",
        title="Discount factor gamma",
        thesis_material="Appendix E, Table E.1, Figure E.1",
        section="E (Table E.1)",
        table_name="Table E.1",
        thesis_values=("0.80", "0.85", "0.95"),
        thesis_baseline="0.9",
        reported=tn.TABLE_E_1,
        figures=(
            FigureSpec(
                "E.1",
                r"Figure E.1 - $S_{abl} - S_{base}$ across the $\gamma$ sweep",
                "fig_s_differences",
            ),
        ),
        findings=f.GAMMA_FINDINGS,
        symbol="$\\gamma$",
    ),
    _numeric_axis(
        "lambda_reg",
        title="Tikhonov regularisation lambda_reg",
        thesis_material="Appendix G, Table G.1, Figures G.1-G.2",
        section="G (Table G.1)",
        table_name="Table G.1",
        thesis_values=("1e-5", "1e-4", "1e-3", "1e-2", "1e-1", "1", "10"),
        thesis_baseline="0",
        reported=tn.TABLE_G_1,
        figures=(
            FigureSpec(
                "G.1",
                "Figure G.1 - data fit vs regulariser in the objective",
                "fig_regulariser_share",
            ),
            FigureSpec(
                "G.2", r"Figure G.2 - convergence across the $\lambda_{reg}$ sweep", "fig_histories"
            ),
        ),
        findings=f.LAMBDA_REG_FINDINGS,
        symbol="$\\lambda_{reg}$",
    ),
    _numeric_axis(
        "lambda_h",
        title="Human/prosthesis balance lambda_h",
        thesis_material="Section 8.3, Table 8.1, Figure 8.10",
        section="8.3 (Table 8.1)",
        table_name="Table 8.1 and Section 8.3.1",
        thesis_values=("0", "0.25", "0.75", "1"),
        thesis_baseline="0.5",
        reported=tn.TABLE_8_1,
        figures=(
            FigureSpec(
                "8.10",
                r"Figure 8.10 - $S(\lambda_h = 1) - S_{base}$",
                "fig_s_differences",
                options={"only": ("1",)},
            ),
        ),
        findings=f.LAMBDA_H_FINDINGS,
        symbol="$\\lambda_h$",
    ),
    _numeric_axis(
        "alpha",
        title="Comfort/assistance balance alpha",
        thesis_material="Appendix D, Table D.1",
        section="D (Table D.1)",
        table_name="Table D.1",
        thesis_values=("0", "0.25", "0.75", "1"),
        thesis_baseline="0.5",
        reported=tn.TABLE_D_1,
        findings=f.ALPHA_FINDINGS,
        symbol="$\\alpha$",
    ),
)
"""Every ablation axis, in the order of the campaign (and of params.yaml's `ablations`)."""

AXIS_NAMES = tuple(a.name for a in AXES)


def get_axis(name: str) -> Axis:
    """The registered axis called `name` (ValueError naming the axes otherwise)."""
    for a in AXES:
        if a.name == name:
            return a
    raise ValueError(f"ablations: unknown axis {name!r} (axes: {', '.join(AXIS_NAMES)})")


def thesis_grid() -> dict[str, tuple[str, ...]]:
    """Table 7.1: per axis, the tested values as the thesis writes them."""
    return {a.name: a.thesis_values for a in AXES}
