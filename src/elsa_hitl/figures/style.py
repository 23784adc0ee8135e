"""One style for every figure of the book, and the line that says whose data a figure shows.

- `STYLE`: the rcParams of the book (applied by `apply_style`, called at the top of every
  notebook). Figures are served as SVG with text kept as text (`svg.fonttype: none`, so the
  browser test can measure it), fixed ids (`svg.hashsalt`) and no date, so a rerun writes
  byte-identical images.
- Legibility at the book's width: the book's main column is `BOOK_CONTENT_PX` CSS pixels wide
  (measured in the rendered book at a 1280 px viewport); an SVG wider than that is scaled
  down to it, so text of `s` points in a figure `w` inches wide renders at
  `s * min(BOOK_CONTENT_PX / (72 w), 96 / 72)` px. `book_figure` keeps figures at most
  `MAX_WIDTH_IN` wide, which keeps every font of the style (>= 7 pt) above `MIN_TEXT_PX`.
- The stamp: one line of small grey text in the lower right corner of every figure that says
  what the data are ("simulated participant VP01 ..." for the virtual participant or cohort,
  "recorded participant ..." for a lab's own recordings), derived from the data
  (`raw_data_stamp`, `participant_stamp`, `COHORT_STAMP`), so a copied figure cannot pass for
  the thesis's and a lab's real recordings are not labelled simulated.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.legend import Legend

PARAM_COLORS = {"d_plant": "#1b9e77", "theta_trig": "#d95f02", "tau_lim": "#7570b3"}
RATING_COLORS = {"comfort": "#e7298a", "assistance": "#66a61e"}
FSM_COLORS = {0: "#ffffff", 1: "#fde0c5", 2: "#d6eaf8", 3: "#d5f5e3"}
FSM_LABELS = {0: "swing", 1: "early stance", 2: "rollover", 3: "push-off"}
HEALTHY_COLOR = "#4d4d4d"
SIM_COLOR = "#2166ac"

PARAM_MATH = {
    "d_plant": r"$d_{plant}$",
    "theta_trig": r"$\theta_{trig}$",
    "tau_lim": r"$\tau_{lim}$",
}
"""The tuned parameters as mathtext, for titles, axis labels and legends."""

BOOK_CONTENT_PX = 688
"""Width of the book page's main column in CSS px (pydata theme, 1280 px viewport: article
752 px less 2 x 32 px padding), measured in book/_build/html with headless Chromium."""
MIN_TEXT_PX = 8.0
"""No text of a figure renders smaller than this (CSS px) at the book's width
(scripts/check_book.py checks the rendered book against the same number)."""
MAX_WIDTH_IN = 8.0
"""Widest figure: at 8 in (576 pt shown at 688 px, x 1.19) a 7 pt text renders at 8.4 px."""
STAMP_GID = "elsa-hitl-stamp"
"""gid of the stamp's Text artist (and id of its group in the SVG)."""
SIMULATED_MARK = "SIMULATED"
"""A virtual participant's participant.json `notes` start with this word (sim.participant)."""

STYLE: dict[str, Any] = {
    "figure.dpi": 110,
    "savefig.dpi": 110,
    "figure.figsize": (8.0, 4.5),
    "figure.hooks": ["elsa_hitl.figures.style:stamp_figure"],
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "figure.titlesize": 12,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "font.family": "DejaVu Sans",
    "mathtext.fontset": "dejavusans",
    "svg.fonttype": "none",
    "svg.hashsalt": "elsa-hitl",
}
SVG_METADATA: dict[str, str | None] = {"Date": None}
"""savefig metadata of every SVG: no date, so reruns are byte-identical."""


@dataclass(frozen=True)
class Stamp:
    """The provenance line drawn in a corner of every figure.

    text: what the data are, one line; simulated: whether they are simulated (the text then
    says so); fontsize [pt] and color of the line."""

    text: str
    simulated: bool
    fontsize: float = 7.5
    color: str = "#707070"

    def __post_init__(self) -> None:
        if not self.text.strip() or "\n" in self.text:
            raise ValueError(f"a stamp is one non-empty line, not {self.text!r}")
        if self.simulated and "simulated" not in self.text.lower():
            raise ValueError(f"a simulated stamp must say so: {self.text!r}")


COHORT_STAMP = Stamp(
    "Simulated participants (elsa-hitl virtual cohort), not the thesis's data", simulated=True
)
"""Stamp of every cohort / closed-loop figure: the study runs on the virtual cohort only."""

_current: list[Stamp | None] = [None]


def is_simulated(participant: dict[str, Any]) -> bool:
    """Whether a participant.json (as a dict) describes a simulated participant: its `notes`
    start with SIMULATED (case-insensitive), as every virtual participant's do."""
    notes = str(participant.get("notes") or "")
    return notes.lstrip().upper().startswith(SIMULATED_MARK)


def participant_stamp(files: Path | Iterable[Path]) -> Stamp:
    """The stamp of figures drawn from the participants whose participant.json are `files`.

    All simulated: "Simulated participant VP01 (elsa-hitl), not the thesis's data"; all
    recorded: "Recorded participant(s) ... (elsa-hitl)"; a mix names which are which."""
    paths = [files] if isinstance(files, Path) else sorted(files)
    if not paths:
        raise FileNotFoundError("no participant.json to derive the figure stamp from")
    found = [json.loads(p.read_text()) for p in paths]
    ids = [str(d.get("id", p.parent.name)) for d, p in zip(found, paths, strict=True)]
    sim = [is_simulated(d) for d in found]
    many = "s" if len(ids) > 1 else ""
    if all(sim):
        return Stamp(
            f"Simulated participant{many} {', '.join(ids)} (elsa-hitl), not the thesis's data",
            simulated=True,
        )
    if not any(sim):
        return Stamp(f"Recorded participant{many} {', '.join(ids)} (elsa-hitl)", simulated=False)
    named = ", ".join(
        f"{i} ({'simulated' if s else 'recorded'})" for i, s in zip(ids, sim, strict=True)
    )
    return Stamp(f"Participants {named} (elsa-hitl)", simulated=True)


def raw_data_stamp(raw_root: Path | None = None) -> Stamp:
    """The stamp of figures drawn from every participant under `raw_root` (default:
    data/raw of the project), i.e. what the stages after `acquire` read."""
    if raw_root is None:
        from elsa_hitl.paths import raw_dir

        raw_root = raw_dir()
    return participant_stamp(raw_root.glob("*/participant.json"))


def current_stamp() -> Stamp | None:
    """The stamp new figures get (set by `apply_style(stamp=...)`; None: no stamp)."""
    return _current[0]


def set_stamp(stamp: Stamp | None) -> None:
    """Set the stamp new figures get (None: figures get no stamp)."""
    _current[0] = stamp


def stamp_figure(fig: Figure, stamp: Stamp | None = None) -> Figure:
    """Draw the stamp (default: the current one) in the figure's lower right corner, once.

    Under constrained layout the axes are laid out above a strip of the stamp's height, so
    the stamp never overlaps an axis label. Also the `figure.hooks` entry of STYLE, so
    figures made with pyplot get it too."""
    stamp = stamp or current_stamp()
    if stamp is None or any(t.get_gid() == STAMP_GID for t in fig.texts):
        return fig
    height_in = fig.get_size_inches()[1]
    strip = min(0.2, 1.7 * stamp.fontsize / 72 / height_in)
    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):
        engine.set(rect=(0.0, strip, 1.0, 1.0 - strip))
    pad = 0.25 * stamp.fontsize / 72
    fig.text(
        1 - pad / fig.get_size_inches()[0],
        pad / height_in,
        stamp.text,
        ha="right",
        va="bottom",
        fontsize=stamp.fontsize,
        color=stamp.color,
        gid=STAMP_GID,
    )
    return fig


def book_figure(width_in: float, height_in: float) -> Figure:
    """A new figure of the book: constrained layout, at most MAX_WIDTH_IN wide, stamped."""
    if width_in > MAX_WIDTH_IN:
        raise ValueError(
            f"figure {width_in} in wide: at most {MAX_WIDTH_IN} in keeps its text legible "
            "at the book's width"
        )
    return stamp_figure(Figure(figsize=(width_in, height_in), layout="constrained"))


def rendered_scale(width_in: float, page_px: float = BOOK_CONTENT_PX) -> float:
    """CSS px per point of a figure `width_in` wide shown in the book (an SVG is shown at its
    natural size, 96 px per inch, or scaled down to the page's width)."""
    return min(page_px / (72.0 * width_in), 96.0 / 72.0)


def _serve_svg() -> None:
    """In IPython (a notebook), display figures as SVG without a date (papermill keeps the
    inline backend's formats in the executed notebook)."""
    try:
        from IPython import get_ipython
        from IPython.core.pylabtools import select_figure_formats
    except ImportError:  # pragma: no cover - IPython is part of the environment
        return
    shell = get_ipython()
    if shell is None or not hasattr(shell, "display_formatter"):
        return
    select_figure_formats(  # type: ignore[no-untyped-call]  # IPython leaves it untyped
        shell, {"svg"}, bbox_inches="tight", metadata=SVG_METADATA
    )


def apply_style(stamp: Stamp | None = None) -> None:
    """Apply the book style to matplotlib (call once per notebook, before any figure).

    stamp: whose data the notebook's figures show (`raw_data_stamp()`, `COHORT_STAMP`...);
    None keeps the current one. In a notebook, figures are then displayed as SVG."""
    mpl.rcParams.update(STYLE)  # type: ignore[arg-type]  # keys are checked by matplotlib
    if stamp is not None:
        set_stamp(stamp)
    _serve_svg()


def legend_beside(ax: Axes, **kwargs: Any) -> Legend:
    """The axes' legend to the right of the axes, outside them, so it never covers data
    (constrained layout narrows the axes to make room)."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


def legend_above(fig: Figure, ax: Axes, ncols: int, **kwargs: Any) -> Legend:
    """One legend for the figure, outside and above its axes (handles from `ax`)."""
    return fig.legend(
        *ax.get_legend_handles_labels(), loc="outside upper center", ncols=ncols, **kwargs
    )
