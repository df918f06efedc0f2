"""The study planner's link to the database: a study's design and pilot ratings for core_model.stats.power,
and the plot of its power curves (the page and `manage.py study_power` share all of it)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape
from typing import Any

from core_model.plots.study import method_colour
from core_model.plots.svg import svg_document, svg_legend
from core_model.stats import power
from studies.models import Participant, Study
from studies.report import participant_label, study_analysis_inputs

WILLIAMS_COLOUR = "#1d2330"


def study_design(study: Study) -> power.Design:
    """Return the study's design: its stimuli (method and segment) and clips per participant."""
    stimuli = list(study.stimuli.order_by("source_segment", "method", "pk"))
    methods = sorted({s.method for s in stimuli})
    index = {m: i for i, m in enumerate(methods)}
    return power.Design(
        methods=tuple(methods),
        clip_method=tuple(index[s.method] for s in stimuli),
        clip_segment=tuple(s.source_segment for s in stimuli),
        clips_per_participant=study.clips_per_participant,
    )


def study_pilot(study: Study, question: str) -> tuple[dict[str, list], dict[str, list]]:
    """Return (ratings, clip metrics) of one question as the analysis reads them, without the
    participants excluded by attention checks."""
    ratings, metrics, _ = study_analysis_inputs(study)
    excluded = {
        participant_label(p)
        for p in study.participants.filter(status=Participant.Status.EXCLUDED).only("pk")
    }
    keep = [
        q == question and p not in excluded
        for q, p in zip(ratings["question"], ratings["participant"], strict=True)
    ]
    rows = {k: [v for v, ok in zip(col, keep, strict=True) if ok] for k, col in ratings.items()}
    return rows, metrics


def study_power(
    study: Study,
    *,
    question: str,
    source: str,
    method_means: Sequence[float] | None,
    effect_size: float,
    rater_sd: float,
    clip_sd: float,
    residual_sd: float,
    rho_srgr: float,
    rho_l1div: float,
    rho_srgr_l1div: float,
    participants: Sequence[int],
    simulations: int,
    seed: int,
    alpha: float,
    excluded_share: float,
) -> dict[str, Any]:
    """Return core_model.stats.power.power_simulate of the study's design for one question, under the
    assumed effects or those its pilot ratings estimate, with the study and question named."""
    target = study.questions.get(key=question)
    design = study_design(study)
    rating_sd = math.sqrt(rater_sd**2 + clip_sd**2 + residual_sd**2)
    means = tuple(method_means) if method_means else None
    if means is None:
        means = power.means_from_effect_size(
            len(design.methods), effect_size, points=target.points, rating_sd=rating_sd
        )
    assumed = power.Assumptions(
        points=target.points,
        method_means=means,
        rater_sd=rater_sd,
        clip_sd=clip_sd,
        residual_sd=residual_sd,
        rho_srgr=rho_srgr,
        rho_l1div=rho_l1div,
        rho_srgr_l1div=rho_srgr_l1div,
    )
    pilot = None
    if source == "pilot":
        ratings, metrics = study_pilot(study, question)
        assumed, pilot = power.assumptions_from_pilot(
            ratings, metrics, methods=design.methods, points=target.points, fallback=assumed
        )
    result = power.power_simulate(
        design,
        assumed,
        participants=participants,
        simulations=simulations,
        alpha=alpha,
        seed=seed,
        excluded_share=excluded_share,
    )
    result["study"] = {
        "slug": study.slug,
        "title": study.title,
        "question": {"key": target.key, "prompt": target.prompt, "points": target.points},
        "source": source,
        "effect_size": None if method_means or source == "pilot" else effect_size,
        "pilot": pilot,
    }
    return result


def power_plot(result: dict[str, Any], *, width: int = 760) -> str:
    """Return an SVG of simulated power against participants: one line per method pair and
    one for Williams' test, Monte Carlo intervals as whiskers, and the target power."""
    points = result["points"]
    # Tall enough for the legend: one row per pair, Williams' test and the target.
    height = max(340, 40 + 16 * (len(result["pairs"]) + 2))
    grid = [p["participants"] for p in points]
    left, right, top, bottom = 56, 230, 14, 46
    plot_w, plot_h = width - left - right, height - top - bottom
    lo, hi = math.log(grid[0]), math.log(grid[-1])
    span = hi - lo or 1.0
    to_x = lambda n: left + plot_w * ((math.log(n) - lo) / span if hi > lo else 0.5)  # noqa: E731
    to_y = lambda v: top + plot_h * (1 - v)  # noqa: E731
    alpha = result["settings"]["alpha"]
    body = [
        f'<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="#fff" stroke="#d0d5dd"/>',
        f'<text x="{left + plot_w / 2}" y="{height - 8}" text-anchor="middle" font-size="12">participants analysed (log scale)</text>',
        f'<text x="14" y="{top + plot_h / 2}" text-anchor="middle" font-size="12" transform="rotate(-90 14 {top + plot_h / 2})">power (share of simulated studies, p &lt; {alpha:g})</text>',
    ]
    for tick in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0):
        y = to_y(tick)
        body.append(
            f'<line x1="{left}" y1="{y:.1f}" x2="{left + plot_w}" y2="{y:.1f}" stroke="#eaecf0"/>'
            f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end" font-size="10">{tick:.1f}</text>'
        )
    for n in grid:
        body.append(
            f'<text x="{to_x(n):.1f}" y="{top + plot_h + 14}" text-anchor="middle" font-size="10">{n}</text>'
        )
    target = result["settings"]["target_power"]
    body.append(
        f'<line class="target" x1="{left}" y1="{to_y(target):.1f}" x2="{left + plot_w}" y2="{to_y(target):.1f}" stroke="#b42318" stroke-dasharray="6 4"/>'
    )
    series = [
        (f"{p['a']} vs {p['b']} (Holm)", method_colour(k), [pt["pairs"][k] for pt in points], "")
        for k, p in enumerate(result["pairs"])
    ]
    series.append(
        (
            "Williams: SRGR vs L1 div.",
            WILLIAMS_COLOUR,
            [pt["williams"] for pt in points],
            ' stroke-dasharray="3 2"',
        )
    )
    for label, colour, values, dash in series:
        xy = [(to_x(n), v) for n, v in zip(grid, values, strict=True) if v["power"] is not None]
        path = " ".join(f"{x:.1f},{to_y(v['power']):.1f}" for x, v in xy)
        body.append(
            f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="2"{dash}/>'
        )
        for x, v in xy:
            a, b = to_y(v["ci"][0]), to_y(v["ci"][1])
            body.append(
                f'<line x1="{x:.1f}" y1="{a:.1f}" x2="{x:.1f}" y2="{b:.1f}" stroke="{colour}" stroke-opacity="0.6"/>'
                f'<circle cx="{x:.1f}" cy="{to_y(v["power"]):.1f}" r="3" fill="{colour}"><title>{escape(label)}: {v["power"]:.2f} [{v["ci"][0]:.2f}, {v["ci"][1]:.2f}]</title></circle>'
            )
    legend = [(label, colour) for label, colour, _, _ in series]
    legend.append((f"target power {target:.0%}", "#b42318"))
    body += svg_legend(legend, x=left + plot_w + 14, y=top + 4)
    return svg_document(width, height, body, "simulated power against participants")


def power_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Return the page's table: per test its label, assumed difference and one cell per n."""
    points = result["points"]
    rows = [
        {
            "key": f"{pair['a']}|{pair['b']}",
            "label": f"{pair['a']} vs {pair['b']}",
            "what": "p (Holm) < α",
            "assumed": f"Δ {pair['assumed_difference']:+.2f}",
            "cells": [{**point["pairs"][k], "note": point["pairs"][k]["test"]} for point in points],
        }
        for k, pair in enumerate(result["pairs"])
    ]
    rows.append(
        {
            "key": "any",
            "label": "at least one pair",
            "what": "p (Holm) < α",
            "assumed": "",
            "cells": [{**point["any_pair"], "note": ""} for point in points],
        }
    )
    if points[0]["all_different_pairs"] is not None:
        rows.append(
            {
                "key": "all",
                "label": "every pair with Δ ≠ 0",
                "what": "p (Holm) < α",
                "assumed": "",
                "cells": [{**point["all_different_pairs"], "note": ""} for point in points],
            }
        )
    a = result["assumptions"]
    rows.append(
        {
            "key": "williams",
            "label": "Williams' test (Pearson), SRGR vs L1 diversity",
            "what": "two-sided p < α",
            "assumed": f"ρ {a['rho_srgr']:.2f} vs {a['rho_l1div']:.2f}",
            "cells": [
                {**point["williams"], "note": f"{point['clips_rated']} clips"} for point in points
            ],
        }
    )
    return rows


def assumption_rows(result: dict[str, Any]) -> list[tuple[str, str, str]]:
    """Return (parameter, value, where it came from) for each assumption the plan simulated."""
    a = result["assumptions"]
    pilot = result["study"]["pilot"]
    sources = pilot["sources"] if pilot else {}
    effect = result["study"]["effect_size"]
    means = ", ".join(
        f"{m} {v:.2f}" for m, v in zip(result["design"]["methods"], a["method_means"], strict=True)
    )
    if pilot:
        means_source = sources["method_means"]
    elif effect is not None:
        means_source = (
            f"effect size {effect:g} × rating SD {a['rating_sd']:.3f} between adjacent methods"
        )
    else:
        means_source = "assumed"
    rows = [("Method means (latent, scale points)", means, means_source)]
    for name, label in (
        ("rater_sd", "Between-participant SD"),
        ("clip_sd", "Between-clip SD"),
        ("residual_sd", "Residual SD"),
        ("rho_srgr", "Correlation of clip quality with SRGR"),
        ("rho_l1div", "Correlation of clip quality with L1 diversity"),
        ("rho_srgr_l1div", "Correlation of SRGR with L1 diversity"),
    ):
        rows.append((label, f"{a[name]:.3f}", sources.get(name, "assumed")))
    return rows
