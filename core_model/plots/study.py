"""Small SVG plots for a study's analysis page (no plotting dependency; text is escaped)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

import numpy as np

from core_model.plots.svg import svg_document, svg_legend

# Likert levels from the worst (red) to the best (green); 7-point scales use all seven.
_LEVEL_COLOURS_7 = ("#b42318", "#f04438", "#fda29b", "#d0d5dd", "#a6f4c5", "#32d583", "#087443")
_LEVEL_COLOURS_5 = ("#b42318", "#fda29b", "#d0d5dd", "#32d583", "#087443")
METHOD_COLOURS = (
    "#2463eb", "#dc6803", "#0e9384", "#c11574", "#7a5af8", "#667085", "#16b364", "#d92d20",
)  # fmt: skip


def level_colours(points: int) -> tuple[str, ...]:
    """Return one colour per Likert level, red (lowest) to green (highest)."""
    if points == 5:
        return _LEVEL_COLOURS_5
    if points == 7:
        return _LEVEL_COLOURS_7
    return tuple(_LEVEL_COLOURS_7[round(i * 6 / max(points - 1, 1))] for i in range(points))


def method_colour(index: int) -> str:
    """Return the colour of the index-th method in every plot of the page."""
    return METHOD_COLOURS[index % len(METHOD_COLOURS)]


def _finite(value) -> bool:
    return value is not None and math.isfinite(float(value))


def rating_bars(rows: Sequence[tuple[str, Sequence[int]]], *, points: int, width: int = 640) -> str:
    """Return one stacked bar per method: the share of its ratings at each level, and n."""
    bar, gap, left, right, top = 20, 8, 150, 50, 28
    height = top + len(rows) * (bar + gap) + 10
    plot = width - left - right
    colours = level_colours(points)
    body = []
    for level in range(points):
        x = left + level * plot / points
        body.append(
            f'<rect x="{x:.1f}" y="4" width="12" height="12" fill="{colours[level]}"/>'
            f'<text x="{x + 16:.1f}" y="14" font-size="11">{level + 1}</text>'
        )
    for i, (method, counts) in enumerate(rows):
        y = top + i * (bar + gap)
        total = sum(counts)
        body.append(
            f'<text x="{left - 8}" y="{y + 14}" text-anchor="end" font-size="12">{escape(str(method))}</text>'
        )
        x = float(left)
        for level, count in enumerate(counts):
            if not total or not count:
                continue
            share = count / total
            body.append(
                f'<rect x="{x:.1f}" y="{y}" width="{share * plot:.1f}" height="{bar}" fill="{colours[level % len(colours)]}"><title>{escape(str(method))}: {level + 1} × {count} ({share:.0%})</title></rect>'
            )
            x += share * plot
        body.append(f'<text x="{left + plot + 6}" y="{y + 14}" font-size="11">n {total}</text>')
    return svg_document(width, height, body, "distribution of ratings per method")


def scatter_fit(
    points: Sequence[tuple[float | None, float | None, int]],
    *,
    x_label: str,
    y_label: str,
    y_range: tuple[float, float],
    legend: Sequence[tuple[str, str]] = (),
    width: int = 440,
    height: int = 300,
) -> str:
    """Return a scatter of (x, y, method index) with the least-squares line through it, and a
    legend of (label, colour) entries to the right of the plot."""
    kept = [(float(x), float(y), m) for x, y, m in points if _finite(x) and _finite(y)]
    entries = [*legend, ("least-squares fit", "#1d2330")] if legend else []
    legend_w = 16 + 7 * max((len(label) for label, _ in entries), default=0) if entries else 0
    width += legend_w
    left, bottom, top, right = 48, 40, 12, 12 + legend_w
    plot_w, plot_h = width - left - right, height - top - bottom
    body = [
        f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="#fff" stroke="#d0d5dd"/>',
        f'<text x="{left + plot_w / 2}" y="{height - 6}" text-anchor="middle" font-size="12">{escape(x_label)}</text>',
        f'<text x="12" y="{top + plot_h / 2}" text-anchor="middle" font-size="12" transform="rotate(-90 12 {top + plot_h / 2})">{escape(y_label)}</text>',
    ]
    if entries:
        body += svg_legend(entries, x=left + plot_w + 12, y=top)
    if not kept:
        body.append(
            f'<text x="{left + 10}" y="{top + 24}" font-size="12" fill="#667085">no clip has both values</text>'
        )
        return svg_document(width, height, body, f"{y_label} against {x_label}")
    xs = np.array([p[0] for p in kept])
    ys = np.array([p[1] for p in kept])
    x_lo, x_hi = float(xs.min()), float(xs.max())
    if x_hi - x_lo < 1e-12:
        x_lo, x_hi = x_lo - 0.5, x_hi + 0.5
    pad = 0.05 * (x_hi - x_lo)
    x_lo, x_hi = x_lo - pad, x_hi + pad
    y_lo, y_hi = y_range
    to_x = lambda v: left + plot_w * (v - x_lo) / (x_hi - x_lo)  # noqa: E731
    to_y = lambda v: top + plot_h * (1 - (v - y_lo) / (y_hi - y_lo))  # noqa: E731
    span = x_hi - x_lo
    for tick in np.linspace(x_lo + pad, x_hi - pad, 5):
        tick = 0.0 if abs(tick) < 1e-9 * span else float(tick)
        body.append(
            f'<text x="{to_x(tick):.1f}" y="{top + plot_h + 14}" text-anchor="middle" font-size="10">{tick:.3g}</text>'
        )
    for tick in range(math.ceil(y_lo), math.floor(y_hi) + 1):
        body.append(
            f'<text x="{left - 6}" y="{to_y(tick) + 4:.1f}" text-anchor="end" font-size="10">{tick}</text>'
        )
    for x, y, method in kept:
        body.append(
            f'<circle cx="{to_x(x):.1f}" cy="{to_y(y):.1f}" r="3.5" fill="{method_colour(method)}" fill-opacity="0.75"><title>{x:.3g}, {y:.2f}</title></circle>'
        )
    if len(kept) >= 2 and np.ptp(xs) > 0:
        slope, intercept = np.polyfit(xs, ys, 1)
        a, b = x_lo + pad, x_hi - pad
        body.append(
            f'<line class="fit" x1="{to_x(a):.1f}" y1="{to_y(slope * a + intercept):.1f}" x2="{to_x(b):.1f}" y2="{to_y(slope * b + intercept):.1f}" stroke="#1d2330" stroke-width="1.5" stroke-dasharray="5 3"/>'
        )
    return svg_document(width, height, body, f"{y_label} against {x_label}")


def means_ci(
    rows: Sequence[tuple[str, float | None, Sequence[float] | None]],
    *,
    y_range: tuple[float, float],
    colours: Sequence[str] | None = None,
    width: int = 640,
) -> str:
    """Return each method's mean rating as a dot with its 95% CI as whiskers (one colour per
    row: `colours`, or the row's index)."""
    row_h, left, right, top = 26, 150, 30, 10
    height = top + len(rows) * row_h + 46
    plot = width - left - right
    lo, hi = y_range
    to_x = lambda v: left + plot * (v - lo) / (hi - lo)  # noqa: E731
    body = []
    for tick in range(math.ceil(lo), math.floor(hi) + 1):
        x = to_x(tick)
        body.append(
            f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{height - 40}" stroke="#eaecf0"/>'
            f'<text x="{x:.1f}" y="{height - 26}" text-anchor="middle" font-size="10">{tick}</text>'
        )
    body.append(
        f'<text x="{left + plot / 2:.1f}" y="{height - 6}" text-anchor="middle" font-size="12">mean rating (dot) and 95% CI (whiskers)</text>'
    )
    for i, (method, mean, ci) in enumerate(rows):
        y = top + i * row_h + row_h / 2
        colour = colours[i] if colours is not None else method_colour(i)
        body.append(
            f'<text x="{left - 8}" y="{y + 4:.1f}" text-anchor="end" font-size="12">{escape(str(method))}</text>'
        )
        if ci is not None and all(_finite(v) for v in ci):
            a, b = to_x(float(ci[0])), to_x(float(ci[1]))
            body.append(
                f'<line x1="{a:.1f}" y1="{y:.1f}" x2="{b:.1f}" y2="{y:.1f}" stroke="{colour}" stroke-width="2"/>'
                f'<line x1="{a:.1f}" y1="{y - 5:.1f}" x2="{a:.1f}" y2="{y + 5:.1f}" stroke="{colour}" stroke-width="2"/>'
                f'<line x1="{b:.1f}" y1="{y - 5:.1f}" x2="{b:.1f}" y2="{y + 5:.1f}" stroke="{colour}" stroke-width="2"/>'
            )
        if _finite(mean):
            body.append(
                f'<circle cx="{to_x(float(mean)):.1f}" cy="{y:.1f}" r="5" fill="{colour}"><title>{escape(str(method))}: {float(mean):.2f}</title></circle>'
            )
    return svg_document(width, height, body, "mean rating per method with 95% CI")
