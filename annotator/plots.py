"""Small SVG plots for the staff pages (no plotting dependency; text is escaped)."""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

import numpy as np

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
    """Return horizontal bars of each rater's κ against the others (flagged ones in red)."""
    bar, gap, left = 18, 8, 150
    height = len(rows) * (bar + gap) + 30
    scale = (width - left - 60) / 1.0
    body = []
    for i, row in enumerate(rows):
        y = 10 + i * (bar + gap)
        kappa = row.get("kappa")
        colour = "#d92d20" if row.get("flagged") else "#2463eb"
        body.append(
            f'<text x="{left - 8}" y="{y + 13}" text-anchor="end" font-size="12">{escape(str(row["rater"]))}</text>'
        )
        if kappa is not None:
            length = max(0.0, kappa) * scale
            body.append(
                f'<rect x="{left}" y="{y}" width="{length:.1f}" height="{bar}" fill="{colour}"/>'
            )
            body.append(
                f'<text x="{left + length + 4:.1f}" y="{y + 13}" font-size="11">κ {kappa:.2f}</text>'
            )
        else:
            body.append(
                f'<text x="{left}" y="{y + 13}" font-size="11" fill="#667085">undefined</text>'
            )
    x = left + threshold * scale
    body.append(
        f'<line x1="{x:.1f}" y1="4" x2="{x:.1f}" y2="{height - 20}" stroke="#b42318" stroke-dasharray="4 3"/>'
    )
    body.append(
        f'<text x="{x:.1f}" y="{height - 6}" font-size="11" text-anchor="middle">flag below {threshold:.2f}</text>'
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
    left, top = 130, 140
    size = len(names) * cell
    body = []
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
    return svg_document(left + size + 100, top + size + 10, body, "confusion matrix")


def take_timeline(
    *,
    duration: float,
    raters: Sequence[tuple[str, Sequence[tuple[float, float, int]]]],
    fused: np.ndarray | None,
    fps: float,
    kind: str,
    width: int = 960,
) -> str:
    """Return every rater's segments as rows and the fused score (or class) below them."""
    left, row_height, top = 110, 22, 10
    plot = width - left - 10
    height = top + len(raters) * row_height + 90
    to_x = lambda t: left + plot * t / max(duration, 1e-9)  # noqa: E731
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
            colours = _PALETTE if kind == "semantic" else EMOTION_COLOURS
            colour = colours[int(value) % len(colours)]
            body.append(
                f'<rect x="{to_x(start):.1f}" y="{y}" width="{max(1.0, to_x(end) - to_x(start)):.1f}" height="{row_height - 4}" fill="{colour}"><title>{start:.2f}–{end:.2f} s: {int(value)}</title></rect>'
            )
    base = top + len(raters) * row_height + 60
    body.append(
        f'<text x="{left - 6}" y="{base - 20}" text-anchor="end" font-size="11">fused</text>'
    )
    if fused is not None and fused.size:
        xs = left + plot * np.arange(fused.size) / fps / max(duration, 1e-9)
        if kind == "semantic":
            ys = base - 50 * np.asarray(fused, dtype=float)
            points = " ".join(f"{x:.1f},{y:.1f}" for x, y in zip(xs, ys, strict=True))
            body.append(
                f'<polyline points="{points}" fill="none" stroke="#2463eb" stroke-width="1.5"/>'
            )
            body.append(
                f'<line x1="{left}" y1="{base}" x2="{left + plot}" y2="{base}" stroke="#d0d5dd"/>'
            )
        else:
            step = plot / fused.size
            for x, value in zip(xs, fused, strict=True):
                body.append(
                    f'<rect x="{x:.1f}" y="{base - 30}" width="{step + 0.5:.1f}" height="30" fill="{EMOTION_COLOURS[int(value) % 8]}"/>'
                )
    for second in range(0, int(duration) + 1, max(1, int(duration // 10) or 1)):
        body.append(
            f'<text x="{to_x(second):.1f}" y="{height - 4}" font-size="10" text-anchor="middle">{second}s</text>'
        )
    return svg_document(width, height, body, "raters' segments and the fused labels")
