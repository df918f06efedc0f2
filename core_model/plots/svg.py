"""Small SVG plots for the staff pages (no plotting dependency; text is escaped)."""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

import numpy as np

from core_model.formats import EMOTION_CLASSES, EMOTION_NAMES, SEM_LEVEL_TYPES

_PALETTE = (
    "#9aa4b2", "#2463eb", "#0e9384", "#0e9384", "#0e9384", "#c11574", "#c11574", "#c11574",
    "#dc6803", "#dc6803", "#dc6803",
)  # fmt: skip
EMOTION_COLOURS = (
    "#9aa4b2",
    "#fdb022",
    "#d92d20",
    "#2e90fa",
    "#7a5af8",
    "#16b364",
    "#344054",
    "#669f2a",
)


def svg_document(width: int, height: int, body: list[str], label: str) -> str:
    """Return an <svg> element of the given size around the body, labelled for screen readers."""
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" '
        f'width="{width}" height="{height}" role="img" aria-label="{escape(label)}">'
        + "".join(body)
        + "</svg>"
    )


def svg_legend(
    entries: Sequence[tuple[str, str]], *, x: float, y: float, row_height: int = 16
) -> list[str]:
    """Return SVG elements of a legend: one colour swatch and label per (label, colour) entry."""
    body = [f'<g class="legend" transform="translate({x:.1f} {y:.1f})">']
    for i, (label, colour) in enumerate(entries):
        top = i * row_height
        body.append(
            f'<rect x="0" y="{top}" width="10" height="10" fill="{escape(colour)}"/>'
            f'<text x="14" y="{top + 9}" font-size="11">{escape(label)}</text>'
        )
    body.append("</g>")
    return body


def rater_bars(rows: Sequence[dict], *, threshold: float, width: int = 640) -> str:
    """Return horizontal bars of each rater's κ against the others on a labelled κ axis, with
    the bootstrap interval as a whisker (``kappa_ci``) and flagged raters in red."""
    bar, gap, left, right = 18, 8, 170, 70
    lows = [
        value
        for row in rows
        for value in (row.get("kappa"), (row.get("kappa_ci") or {}).get("low"))
        if value is not None
    ]
    # The axis starts at 0 unless a κ or an interval reaches below it (then at the next 0.2).
    low_end = min(0.0, np.floor(min(lows, default=0.0) * 5.0) / 5.0)
    plot = width - left - right
    to_x = lambda value: left + plot * (value - low_end) / (1.0 - low_end)  # noqa: E731
    top = 10
    axis_y = top + len(rows) * (bar + gap)
    height = axis_y + 46
    body = []
    for tick in np.round(np.arange(low_end, 1.0 + 1e-9, 0.2), 1) + 0.0:
        x = to_x(tick)
        body.append(
            f'<line x1="{x:.1f}" y1="{top - 4}" x2="{x:.1f}" y2="{axis_y}" stroke="#eaecf0"/>'
            f'<text x="{x:.1f}" y="{axis_y + 14}" font-size="10" text-anchor="middle">{tick:.1f}</text>'
        )
    zero = to_x(0.0)
    for i, row in enumerate(rows):
        y = top + i * (bar + gap)
        kappa = row.get("kappa")
        colour = "#d92d20" if row.get("flagged") else "#2463eb"
        takes = row.get("takes")
        name = str(row["rater"]) + (f" ({takes} take{'s' if takes != 1 else ''})" if takes else "")
        body.append(
            f'<text x="{left - 8}" y="{y + 13}" text-anchor="end" font-size="12">{escape(name)}</text>'
        )
        if kappa is None:
            body.append(
                f'<text x="{zero + 4:.1f}" y="{y + 13}" font-size="11" fill="#667085">undefined</text>'
            )
            continue
        x0, x1 = sorted((zero, to_x(kappa)))
        body.append(
            f'<rect x="{x0:.1f}" y="{y}" width="{max(x1 - x0, 1.0):.1f}" height="{bar}" fill="{colour}"/>'
        )
        ci = row.get("kappa_ci") or {}
        label_x = x1
        if ci.get("low") is not None:
            a, b = to_x(ci["low"]), to_x(ci["high"])
            middle = y + bar / 2
            body.append(
                f'<path d="M{a:.1f} {middle - 5}v10M{a:.1f} {middle}H{b:.1f}M{b:.1f} {middle - 5}v10" '
                f'stroke="#1d2330" fill="none"><title>{ci["low"]:.3f} – {ci["high"]:.3f}</title></path>'
            )
            label_x = max(label_x, b)
        body.append(f'<text x="{label_x + 4:.1f}" y="{y + 13}" font-size="11">κ {kappa:.2f}</text>')
    x = to_x(threshold)
    body.append(
        f'<line x1="{x:.1f}" y1="{top - 4}" x2="{x:.1f}" y2="{axis_y}" stroke="#b42318" stroke-dasharray="4 3"/>'
        f'<line x1="{left}" y1="{axis_y}" x2="{left + plot}" y2="{axis_y}" stroke="#98a2b3"/>'
        f'<text x="{left + plot / 2:.1f}" y="{axis_y + 30}" font-size="11" text-anchor="middle">'
        "Cohen's κ against the others' per-frame plurality label "
        f"(dashed: flag below {threshold:.2f}; whisker: interval)</text>"
    )
    return svg_document(width, height, body, "κ of each rater against the others")


def confusion_heatmap(
    labels: Sequence[str], matrix: Sequence[Sequence[float]], *, cell: int = 34
) -> str:
    """Return a heat map of a confusion matrix, rows normalised, counts in the cells."""
    counts = np.asarray(matrix, dtype=float)
    used = np.flatnonzero((counts.sum(axis=0) + counts.sum(axis=1)) > 0)
    if used.size == 0:
        return svg_document(
            200, 30, ['<text x="4" y="20" font-size="12">no ratings</text>'], "empty"
        )
    counts = counts[np.ix_(used, used)]
    names = [labels[i] for i in used]
    rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    # Room above the grid for the column names, written at 45°.
    left, top = 150, 40 + 5 * max(len(name) for name in names)
    size = len(names) * cell
    # The row title (about 140 px, turned upright) is centred on the grid and kept inside.
    row_title_y = max(top + size / 2, 75.0)
    body = [
        f'<text x="{left + size / 2:.1f}" y="14" font-size="12" text-anchor="middle">'
        "label of the other rater (columns)</text>",
        f'<text x="14" y="{row_title_y:.1f}" font-size="12" text-anchor="middle" '
        f'transform="rotate(-90 14 {row_title_y:.1f})">label of one rater (rows)</text>',
    ]
    for i, name in enumerate(names):
        body.append(
            f'<text x="{left - 6}" y="{top + i * cell + cell / 2 + 4}" text-anchor="end" font-size="11">{escape(name)}</text>'
        )
        x = left + i * cell + cell / 2
        body.append(
            f'<text x="{x}" y="{top - 6}" font-size="11" transform="rotate(-45 {x} {top - 6})">{escape(name)}</text>'
        )
        for j in range(len(names)):
            shade = int(255 - 200 * rows[i, j])
            body.append(
                f'<rect x="{left + j * cell}" y="{top + i * cell}" width="{cell - 1}" height="{cell - 1}" fill="rgb({shade},{shade},255)"><title>{escape(name)} → {escape(names[j])}: {int(counts[i, j])}</title></rect>'
            )
            if counts[i, j]:
                colour = "#fff" if rows[i, j] > 0.6 else "#1d2330"
                body.append(
                    f'<text x="{left + j * cell + cell / 2}" y="{top + i * cell + cell / 2 + 4}" text-anchor="middle" font-size="9" fill="{colour}">{int(counts[i, j])}</text>'
                )
    key_y = top + size + 14
    body.append(
        f'<text x="{left - 6}" y="{key_y + 10}" font-size="11" text-anchor="end">share of the row</text>'
    )
    for k, share in enumerate((0.0, 0.25, 0.5, 0.75, 1.0)):
        shade = int(255 - 200 * share)
        body.append(
            f'<rect x="{left + k * 48}" y="{key_y}" width="14" height="12" stroke="#98a2b3" '
            f'fill="rgb({shade},{shade},255)"/><text x="{left + k * 48 + 18}" y="{key_y + 10}" '
            f'font-size="10">{share:g}</text>'
        )
    height = max(top + size + 34, int(row_title_y) + 75)
    return svg_document(max(left + size + 100, left + 250), height, body, "confusion matrix")


_FUSED_COLOUR = "#101828"


def _semantic_key() -> tuple[tuple[str, str], ...]:
    """Return one legend entry per gesture type with its level range and first level's colour."""
    entries = []
    for kind in dict.fromkeys(SEM_LEVEL_TYPES):
        levels = [n for n, t in enumerate(SEM_LEVEL_TYPES) if t == kind]
        span = str(levels[0]) if len(levels) == 1 else f"{levels[0]}–{levels[-1]}"
        entries.append(
            (f"{'no gesture' if kind == 'none' else kind} ({span})", _PALETTE[levels[0]])
        )
    return tuple(entries)


_SEMANTIC_KEY = _semantic_key()


def take_timeline(
    *,
    duration: float,
    raters: Sequence[tuple[str, Sequence[tuple[float, float, int]]]],
    fused: np.ndarray | None,
    fps: float,
    kind: str,
    width: int = 960,
) -> str:
    """Return every rater's segments as rows and the fused score (or class) below them, on a
    time axis in seconds, with a legend of the colours."""
    left, row_height, top = 110, 22, 10
    plot = width - left - 10
    base = top + len(raters) * row_height + 60
    axis_y = base + 8
    if kind == "semantic":
        entries = [*_SEMANTIC_KEY, ("fused score (line, 0–1)", _FUSED_COLOUR)]
    else:
        entries = [(name, EMOTION_COLOURS[i]) for i, name in enumerate(EMOTION_NAMES)]
    per_column = 3
    legend_y = axis_y + 34
    height = legend_y + per_column * 16 + 4
    to_x = lambda t: left + plot * t / max(duration, 1e-9)  # noqa: E731
    colours = _PALETTE if kind == "semantic" else EMOTION_COLOURS
    body = []
    for i, (name, segments) in enumerate(raters):
        y = top + i * row_height
        body.append(
            f'<text x="{left - 6}" y="{y + 14}" text-anchor="end" font-size="11">{escape(name)}</text>'
        )
        body.append(
            f'<rect x="{left}" y="{y}" width="{plot}" height="{row_height - 4}" fill="#f2f4f7"/>'
        )
        for start, end, value in segments:
            colour = colours[int(value) % len(colours)]
            body.append(
                f'<rect x="{to_x(start):.1f}" y="{y}" width="{max(1.0, to_x(end) - to_x(start)):.1f}" height="{row_height - 4}" fill="{colour}"><title>{start:.2f}–{end:.2f} s: {int(value)}</title></rect>'
            )
    fused_label = "fused score" if kind == "semantic" else "fused class"
    body.append(
        f'<text x="{left - 6}" y="{base - 20}" text-anchor="end" font-size="11">{fused_label}</text>'
    )
    if fused is not None and fused.size:
        xs = left + plot * np.arange(fused.size) / fps / max(duration, 1e-9)
        if kind == "semantic":
            ys = base - 50 * np.asarray(fused, dtype=float)
            points = " ".join(f"{x:.1f},{y:.1f}" for x, y in zip(xs, ys, strict=True))
            body.append(
                f'<line x1="{left}" y1="{base}" x2="{left + plot}" y2="{base}" stroke="#d0d5dd"/>'
                f'<line x1="{left}" y1="{base - 50}" x2="{left + plot}" y2="{base - 50}" '
                'stroke="#eaecf0" stroke-dasharray="2 3"/>'
                f'<text x="{left - 6}" y="{base + 3}" text-anchor="end" font-size="9">0</text>'
                f'<text x="{left - 6}" y="{base - 47}" text-anchor="end" font-size="9">1</text>'
            )
            body.append(
                f'<polyline points="{points}" fill="none" stroke="{_FUSED_COLOUR}" stroke-width="1.5"/>'
            )
        else:
            step = plot / fused.size
            for x, value in zip(xs, fused, strict=True):
                body.append(
                    f'<rect x="{x:.1f}" y="{base - 30}" width="{step + 0.5:.1f}" height="30" fill="{EMOTION_COLOURS[int(value) % EMOTION_CLASSES]}"/>'
                )
    body.append(
        f'<line x1="{left}" y1="{axis_y}" x2="{left + plot}" y2="{axis_y}" stroke="#98a2b3"/>'
    )
    for second in range(0, int(duration) + 1, max(1, int(duration // 10) or 1)):
        body.append(
            f'<text x="{to_x(second):.1f}" y="{axis_y + 13}" font-size="10" text-anchor="middle">{second}</text>'
        )
    body.append(
        f'<text x="{left + plot / 2:.1f}" y="{axis_y + 27}" font-size="11" text-anchor="middle">time (s)</text>'
    )
    for column in range(0, len(entries), per_column):
        body += svg_legend(
            entries[column : column + per_column], x=left + (column // per_column) * 190, y=legend_y
        )
    return svg_document(width, height, body, "raters' segments and the fused labels")
