"""Measure a drawn figure as a reader of the book sees it: text size in CSS px at the book's
width, text labels that overprint each other, legends that cover plotted data."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from elsa_hitl.figures.style import BOOK_CONTENT_PX, SVG_METADATA


@dataclass(frozen=True)
class Measured:
    text: str
    px: float


def draw(fig: Figure) -> FigureCanvasAgg:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas


def shown_width_in(fig: Figure) -> float:
    """Width of the image the book shows: the tight bbox (+ 0.1 in padding each side), as
    IPython's inline backend saves it."""
    canvas = draw(fig)
    box = fig.get_tightbbox(canvas.get_renderer())
    return float(box.width) + 0.2


def px_per_point(fig: Figure, page_px: float = BOOK_CONTENT_PX) -> float:
    """CSS px per point of text when the figure's SVG is shown in the book's column."""
    width_in = shown_width_in(fig)
    return min(page_px / (72.0 * width_in), 96.0 / 72.0)


def _undrawn_tick_labels(fig: Figure) -> set[int]:
    """ids of tick labels the last draw left out (ticks outside the view, labels off)."""
    every, drawn = set(), set()
    for ax in fig.axes:
        for axis in ax._axis_map.values():
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                every |= {id(tick.label1), id(tick.label2)}
            for tick in axis._update_ticks():
                drawn |= {id(t) for t in (tick.label1, tick.label2) if t.get_visible()}
    return every - drawn


def _texts(fig: Figure) -> list[Text]:
    draw(fig)
    undrawn = _undrawn_tick_labels(fig)
    out = []
    for t in fig.findobj(Text):
        if not isinstance(t, Text) or not t.get_visible() or not t.get_text().strip():
            continue
        if id(t) in undrawn:
            continue
        if t.axes is not None and not t.axes.get_visible():
            continue
        out.append(t)
    return out


def text_sizes(fig: Figure, page_px: float = BOOK_CONTENT_PX) -> list[Measured]:
    """Every visible text of the figure and its rendered size in CSS px."""
    scale = px_per_point(fig, page_px)
    return [Measured(t.get_text(), t.get_fontsize() * scale) for t in _texts(fig)]


def smallest_text(fig: Figure, page_px: float = BOOK_CONTENT_PX) -> Measured:
    return min(text_sizes(fig, page_px), key=lambda m: m.px)


def text_overlaps(fig: Figure, tolerance_px: float = 1.0) -> list[tuple[str, str]]:
    """Pairs of texts (horizontal or vertical ones; a slanted tick label's box is not its
    outline) whose boxes overlap by more than tolerance_px in both directions."""
    canvas = draw(fig)
    renderer = canvas.get_renderer()
    boxes = []
    for t in _texts(fig):
        if t.get_rotation() % 90 != 0:
            continue
        boxes.append((t.get_text(), t.get_window_extent(renderer)))
    pairs = []
    for i, (a, ba) in enumerate(boxes):
        for b, bb in boxes[i + 1 :]:
            w = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
            h = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
            if w > tolerance_px and h > tolerance_px:
                pairs.append((a, b))
    return pairs


def _data_points(fig: Figure) -> np.ndarray:
    """Display coordinates of the plotted data: line vertices (segments sampled), scatter
    points, the four corners and the centre of every bar."""
    pts: list[np.ndarray] = []
    for ax in fig.axes:
        start = len(pts)
        for line in ax.get_lines():
            if not isinstance(line, Line2D) or not line.get_visible():
                continue
            xy = line.get_transform().transform(np.asarray(line.get_xydata(), float))
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if len(xy) > 1:
                t = np.linspace(0, 1, 12)[None, :, None]
                step = (xy[1:] - xy[:-1])[:, None, :]
                xy = np.vstack([xy, (xy[:-1, None, :] + t * step).reshape(-1, 2)])
            pts.append(xy)
        for coll in ax.collections:
            if isinstance(coll, PathCollection) and coll.get_visible():
                off = coll.get_offset_transform().transform(coll.get_offsets())
                pts.append(np.asarray(off, float))
        for container in ax.containers:
            for patch in getattr(container, "patches", []):
                box = patch.get_window_extent()
                if box.width > 0 and box.height > 0:
                    pts.append(
                        np.array(
                            [
                                [box.x0, box.y0],
                                [box.x1, box.y1],
                                [box.x0, box.y1],
                                [box.x1, box.y0],
                                [(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2],
                            ]
                        )
                    )
        box = ax.bbox  # what lies outside the axes is clipped, not drawn
        for k in range(start, len(pts)):
            p = pts[k]
            keep = (p[:, 0] >= box.x0) & (p[:, 0] <= box.x1)
            pts[k] = p[keep & (p[:, 1] >= box.y0) & (p[:, 1] <= box.y1)]
    return np.vstack(pts) if pts else np.zeros((0, 2))


def legends(fig: Figure) -> list[Legend]:
    found = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [*found, *fig.legends]


def legend_covers_data(fig: Figure) -> list[int]:
    """For every legend that covers plotted data, the number of data points under it."""
    canvas = draw(fig)
    renderer = canvas.get_renderer()
    pts = _data_points(fig)
    out = []
    for legend in legends(fig):
        box: Bbox = legend.get_window_extent(renderer)
        inside = (
            (pts[:, 0] > box.x0)
            & (pts[:, 0] < box.x1)
            & (pts[:, 1] > box.y0)
            & (pts[:, 1] < box.y1)
        )
        if inside.any():
            out.append(int(inside.sum()))
    return out


def inline_svg(fig: Figure) -> bytes:
    """The SVG IPython's inline backend writes for the figure (apply_style's settings)."""
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.canvas.print_figure(
        buf,
        format="svg",
        bbox_inches="tight",
        metadata=SVG_METADATA,
        facecolor=fig.get_facecolor(),
        edgecolor=fig.get_edgecolor(),
        dpi=fig.dpi,
    )
    return buf.getvalue()
