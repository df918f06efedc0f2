"""The run page's training curves as inline SVG: losses, validation FGD and the adversarial
losses per epoch, with the evaluated epochs marked."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

from core_model.plots.svg import svg_document, svg_legend

PANEL_WIDTH, PANEL_HEIGHT = 330, 250
_LEFT, _RIGHT, _TOP, _BOTTOM = 56, 12, 28, 96

Series = tuple[str, str, list[tuple[int, float]]]


def history_series(epochs: Sequence[dict], group: str, key: str) -> list[tuple[int, float]]:
    """Return (epoch, value) of one number of the history's epochs, skipping missing ones."""
    points = []
    for entry in epochs:
        value = (entry.get(group) or {}).get(key)
        if isinstance(value, int | float) and math.isfinite(value):
            points.append((int(entry["epoch"]), float(value)))
    return points


def _panel(
    series: Sequence[Series],
    *,
    x0: float,
    title: str,
    y_label: str,
    epochs: tuple[int, int],
    marks: Sequence[tuple[int, str, str]],
) -> list[str]:
    plot_w = PANEL_WIDTH - _LEFT - _RIGHT
    plot_h = PANEL_HEIGHT - _TOP - _BOTTOM
    left, top = x0 + _LEFT, _TOP
    body = [
        f'<text x="{x0 + PANEL_WIDTH / 2:.0f}" y="16" text-anchor="middle" font-size="13">'
        f"{escape(title)}</text>",
        f'<rect x="{left:.0f}" y="{top}" width="{plot_w}" height="{plot_h}" fill="#fff" '
        'stroke="#d0d5dd"/>',
        f'<text x="{left + plot_w / 2:.0f}" y="{top + plot_h + 30}" text-anchor="middle" '
        'font-size="11">epoch</text>',
        f'<text x="{x0 + 12:.0f}" y="{top + plot_h / 2:.0f}" text-anchor="middle" font-size="11" '
        f'transform="rotate(-90 {x0 + 12:.0f} {top + plot_h / 2:.0f})">{escape(y_label)}</text>',
    ]
    values = [v for _, _, points in series for _, v in points]
    if not values:
        body.append(
            f'<text x="{left + 8:.0f}" y="{top + 20}" font-size="11" fill="#667085">'
            "not recorded in this run</text>"
        )
        return body
    first, last = epochs
    span_x = max(last - first, 1)
    low, high = min(values), max(values)
    if high - low < 1e-12 * max(abs(high), 1.0):
        low, high = low - 0.5, high + 0.5

    def sx(epoch: float) -> float:
        return left + plot_w * (epoch - first) / span_x

    def sy(value: float) -> float:
        return top + plot_h * (1 - (value - low) / (high - low))

    for value in (low, (low + high) / 2, high):
        body.append(
            f'<text x="{left - 4:.0f}" y="{sy(value) + 4:.1f}" text-anchor="end" '
            f'font-size="10">{value:.3g}</text>'
        )
    ticks = sorted({first, last, *(m[0] for m in marks)})
    for tick in ticks:
        body.append(
            f'<text x="{sx(tick):.1f}" y="{top + plot_h + 14}" text-anchor="middle" '
            f'font-size="10">{tick}</text>'
        )
    for epoch, _, colour in marks:
        body.append(
            f'<line x1="{sx(epoch):.1f}" y1="{top}" x2="{sx(epoch):.1f}" y2="{top + plot_h}" '
            f'stroke="{escape(colour)}" stroke-dasharray="4 3"/>'
        )
    for label, colour, points in series:
        if not points:
            continue
        path = " ".join(f"{sx(e):.1f},{sy(v):.1f}" for e, v in points)
        body.append(
            f'<polyline points="{path}" fill="none" stroke="{escape(colour)}" stroke-width="2">'
            f"<title>{escape(label)}</title></polyline>"
        )
        body += [
            f'<circle cx="{sx(e):.1f}" cy="{sy(v):.1f}" r="2.5" fill="{escape(colour)}">'
            f"<title>{escape(label)}, epoch {e}: {v:.4g}</title></circle>"
            for e, v in points
        ]
    entries = [(label, colour) for label, colour, points in series if points]
    entries += [(label, colour) for _, label, colour in marks]
    body += svg_legend(entries, x=left, y=top + plot_h + 40, row_height=14)
    return body


def history_svg(history: dict, *, marks: Sequence[tuple[int, str, str]] = ()) -> str:
    """Return the training curves of a run's history (losses, validation FGD, adversarial
    losses per epoch); each mark (epoch, label, colour) is a dashed line, e.g. an evaluated
    epoch."""
    epochs = list(history.get("epochs") or [])
    numbers = [int(e["epoch"]) for e in epochs] or [1]
    span = (min(numbers), max(numbers))
    panels: list[tuple[str, str, list[Series]]] = [
        (
            "Loss per epoch",
            "loss (Huber × weight)",
            [
                ("train loss", "#2463eb", history_series(epochs, "train", "loss")),
                ("validation loss", "#dc6803", history_series(epochs, "val", "loss")),
            ],
        ),
        (
            "Validation FGD per epoch",
            "FGD ↓",
            [("validation FGD", "#7a5af8", history_series(epochs, "val", "fgd"))],
        ),
    ]
    adversarial = [
        ("discriminator loss", "#d92d20", history_series(epochs, "train", "d_loss")),
        ("generator adversarial loss", "#0e9384", history_series(epochs, "train", "adv")),
    ]
    if any(points for _, _, points in adversarial):
        panels.append(("Adversarial losses per epoch", "loss", adversarial))
    body: list[str] = []
    for k, (title, y_label, series) in enumerate(panels):
        body += _panel(
            series, x0=k * PANEL_WIDTH, title=title, y_label=y_label, epochs=span, marks=marks
        )
    return svg_document(PANEL_WIDTH * len(panels), PANEL_HEIGHT, body, "training curves per epoch")
