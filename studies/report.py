"""A study's analysis: the long table from the database handed to core_model.stats.study_analysis.study_report."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from core_model.plots import study as plots
from core_model.stats.study_analysis import CONFIDENCE, duration_summary, study_report
from studies.models import Participant, Stimulus, Study
from studies.selectors import (
    fast_play_exclusion,
    metric_number,
    study_attention_rows,
    study_fast_plays,
    study_participant_counts,
    study_rating_rows,
)

# The page and `study_report` resample alike, so their numbers are the same numbers.
ANALYSIS_BOOT = 2000
ANALYSIS_SEED = 0

# The metrics handed to the analysis: analysis column → stored key of a stimulus' metrics.
# "srgr" is SRGR normalised by the clip's own mean semantic score (a perfect clip scores 1);
# "srgr_beat" is BEAT's ÷ 0.165, kept beside it for comparing with published numbers.
ANALYSIS_METRICS = {
    "srgr": "srgr_mean",
    "srgr_beat": "srgr",
    "l1div": "l1_diversity",
    "pck": "pck",
    "beat_align": "beat_align",
}
METRIC_LABELS = {
    "srgr": "SRGR per clip (÷ the clip's mean semantic score)",
    "srgr_beat": "SRGR ÷ 0.165 (BEAT's constant)",
    "l1div": "L1 diversity",
    "pck": "PCK",
    "beat_align": "BeatAlign",
}
# Why a clip can lack a metric (the page lists such clips instead of dropping them silently).
MISSING_REASONS = {
    "srgr": "its window carries no semantic label (mean semantic score 0), so it has no "
    "per-clip SRGR",
}
MISSING_DEFAULT = "the metric could not be computed for it (see the stimulus' metrics)"
# The pair every question compares first, and the same question asked with BEAT's constant.
COMPARE = ("srgr", "l1div")
EXTRA_COMPARE = [("srgr_beat", "l1div")]
DEMOGRAPHICS = {
    "age_range": ("Age range", Participant.AgeRange.choices),
    "gender": ("Gender", Participant.Gender.choices),
    "first_language": ("First language", None),
}
NOT_ANSWERED = "not answered"


def participant_label(participant: Participant) -> str:
    """Return the participant's name in reports and exports (never the token)."""
    return f"P{participant.pk}"


def _statuses(include_incomplete: bool) -> set[str]:
    statuses = {Participant.Status.COMPLETED, Participant.Status.EXCLUDED}
    if include_incomplete:
        statuses.add(Participant.Status.ACTIVE)
    return statuses


def study_analysis_inputs(
    study: Study, *, include_incomplete: bool = False
) -> tuple[dict[str, list], dict[str, list], dict[str, list]]:
    """Return (ratings, stimulus_metrics, attention) of the study in the analysis' long format.

    Completed participants count, and excluded ones (so the analysis lists them and why);
    participants still in progress only with include_incomplete. Attention clips are not ratings.
    The metrics are the columns of ANALYSIS_METRICS (both SRGR normalisations).
    """
    statuses = _statuses(include_incomplete)
    ratings: dict[str, list] = {
        k: [] for k in ("participant", "stimulus", "method", "question", "value")
    }
    for row in study_rating_rows(study, include_attention=False):
        if row.participant.status not in statuses:
            continue
        ratings["participant"].append(participant_label(row.participant))
        ratings["stimulus"].append(row.stimulus.pk)
        ratings["method"].append(row.stimulus.method)
        ratings["question"].append(row.question_key)
        ratings["value"].append(row.value)
    stimuli = list(study.stimuli.order_by("pk"))
    metrics: dict[str, list] = {"stimulus": [s.pk for s in stimuli]}
    for column, stored in ANALYSIS_METRICS.items():
        metrics[column] = [metric_number(s.metrics.get(stored)) for s in stimuli]
    attention: dict[str, list] = {"participant": [], "passed": []}
    for participant, passed in study_attention_rows(study):
        if participant.status in statuses:
            attention["participant"].append(participant_label(participant))
            attention["passed"].append(passed)
    return ratings, metrics, attention


def study_timing_exclusions(
    study: Study, *, include_incomplete: bool = False
) -> list[dict[str, str]]:
    """Return the analysed participants the study's fast-play rule excludes, with the reason."""
    if study.max_fast_plays is None:
        return []
    fast = study_fast_plays(study)
    participants = study.participants.filter(
        pk__in=fast, status__in=_statuses(include_incomplete)
    ).order_by("pk")
    return [
        {"participant": participant_label(p), "reason": reason}
        for p in participants
        if (reason := fast_play_exclusion(study, fast[p.pk]))
    ]


def answer_counts(
    answers: list[str], choices: list[tuple[str, str]] | None
) -> list[dict[str, Any]]:
    """Return [{answer, label, count}] of one demographics question: every choice in order
    (free text: by count), then the blank answers as "not answered" if any."""
    counts = Counter(a.strip() for a in answers)
    blank = counts.pop("", 0)
    if choices is None:
        rows = [{"answer": a, "label": a, "count": n} for a, n in counts.most_common()]
    else:
        labels = dict(choices)
        rows = [{"answer": v, "label": labels[v], "count": counts.pop(v, 0)} for v, _ in choices]
        rows += [{"answer": a, "label": a, "count": n} for a, n in counts.most_common()]
    if blank:
        rows.append({"answer": "", "label": NOT_ANSWERED, "count": blank})
    return rows


def sample_summary(participants: list[Participant]) -> dict[str, Any]:
    """Return the analysed participants' demographics (counts per answer) and completion time."""
    minutes = [
        (p.finished_at - p.started_at).total_seconds() / 60
        for p in participants
        if p.finished_at is not None and p.status == Participant.Status.COMPLETED
    ]
    return {
        "n": len(participants),
        "demographics": {
            field: {
                "label": label,
                "answers": answer_counts([getattr(p, field) for p in participants], choices),
            }
            for field, (label, choices) in DEMOGRAPHICS.items()
        },
        "completion_minutes": duration_summary(minutes),
    }


def srgr_ranges(study: Study, methods: list) -> dict[str, Any]:
    """Return per method the range of each SRGR normalisation over its clips, the clips
    lacking the per-clip one, and how many clips score above the lowest ground-truth clip."""
    stimuli = list(study.stimuli.order_by("pk"))
    truth = [s for s in stimuli if s.kind == Stimulus.Kind.GROUND_TRUTH]
    lowest = {
        column: min(
            (v for s in truth if np.isfinite(v := metric_number(s.metrics.get(stored)))),
            default=None,
        )
        for column, stored in (("srgr", "srgr_mean"), ("srgr_beat", "srgr"))
    }
    rows = []
    for method in methods:
        clips = [s for s in stimuli if s.method == method]
        row: dict[str, Any] = {"method": method, "n": len(clips)}
        for column, stored in (("srgr", "srgr_mean"), ("srgr_beat", "srgr")):
            values = np.array([metric_number(s.metrics.get(stored)) for s in clips])
            known = values[np.isfinite(values)]
            row[column] = [float(known.min()), float(known.max())] if known.size else None
            row[f"{column}_missing"] = int(values.size - known.size)
            row[f"{column}_above_truth"] = (
                None if lowest[column] is None else int((known > lowest[column] + 1e-9).sum())
            )
        rows.append(row)
    truth_methods = sorted({s.method for s in truth})
    others = [r for r in rows if r["method"] not in truth_methods]
    return {
        "methods": rows,
        "truth_methods": truth_methods,
        "truth_beat": next((r["srgr_beat"] for r in rows if r["method"] in truth_methods), None),
        "above_truth_beat": sum(r["srgr_beat_above_truth"] or 0 for r in others),
        "others": sum(r["n"] for r in others),
    }


def study_analysis_report(
    study: Study,
    *,
    n_boot: int = ANALYSIS_BOOT,
    seed: int = ANALYSIS_SEED,
    include_incomplete: bool = False,
) -> dict[str, Any]:
    """Return core_model.stats.study_analysis.study_report of the study, plus its participants' statuses,
    the analysed sample's demographics and completion time, and the SRGR ranges per method."""
    ratings, metrics, attention = study_analysis_inputs(
        study, include_incomplete=include_incomplete
    )
    questions = list(study.questions.order_by("order", "pk"))
    report = study_report(
        ratings,
        metrics,
        questions=[q.key for q in questions],
        compare=COMPARE,
        extra_compare=EXTRA_COMPARE,
        levels={q.key: list(range(1, q.points + 1)) for q in questions},
        n_boot=n_boot,
        seed=seed,
        confidence=CONFIDENCE,
        attention=attention,
        max_attention_failures=study.max_attention_failures,
        exclusions=study_timing_exclusions(study, include_incomplete=include_incomplete),
    )
    out = {e["participant"] for e in report["excluded"]}
    rated = set(ratings["participant"]) - out
    analysed = [
        p
        for p in study.participants.filter(status__in=_statuses(include_incomplete)).order_by("pk")
        if participant_label(p) in rated
    ]
    excluded = study.participants.filter(status=Participant.Status.EXCLUDED).order_by("pk")
    report["study"] = {
        "slug": study.slug,
        "title": study.title,
        "status": study.status,
        "include_incomplete": include_incomplete,
        "metric_labels": {m: METRIC_LABELS.get(m, m) for m in report["metrics"]},
        "participants": study_participant_counts(study),
        "excluded_in_study": [
            {
                "participant": participant_label(p),
                "external_id": p.external_id,
                "failures": p.attention_failures,
                "reason": p.exclusion_reason,
            }
            for p in excluded
        ],
        "questions": [
            {"key": q.key, "prompt": q.prompt, "points": q.points, "audio": q.audio}
            for q in questions
        ],
    }
    report["sample"] = sample_summary(analysed)
    report["srgr_ranges"] = srgr_ranges(study, report["method_labels"])
    return report


def missing_clips(report: dict[str, Any], question: str) -> list[dict[str, Any]]:
    """Return per metric the clips of the question that lack it, and why (never dropped
    silently: the page and the CLI list them)."""
    labels = report.get("study", {}).get("metric_labels", {})
    return [
        {
            "metric": metric,
            "label": labels.get(metric, metric),
            "stimuli": stimuli,
            "reason": MISSING_REASONS.get(metric, MISSING_DEFAULT),
        }
        for metric, stimuli in report["metric_missing"].get(question, {}).items()
        if stimuli
    ]


def _clip_scatter(
    clips: dict, metric: str, label: str, question, index: dict, methods: list
) -> str:
    points = [
        (x, y, index.get(m, 0))
        for x, y, m in zip(
            clips.get(metric, []), clips.get("mean", []), clips.get("method", []), strict=False
        )
    ]
    legend = [(str(m), plots.method_colour(index[m])) for m in methods if m in clips["method"]]
    return plots.scatter_fit(
        points,
        x_label=label,
        y_label=f"clip mean rating: {question.key}",
        y_range=(1, question.points),
        legend=legend,
    )


def analysis_sections(report: dict[str, Any], study: Study) -> list[dict[str, Any]]:
    """Return per question what the analysis page shows: summaries, SVG plots and the tests."""
    methods = report["method_labels"]
    index = {m: i for i, m in enumerate(methods)}
    labels = report["study"]["metric_labels"]
    sections = []
    for question in study.questions.order_by("order", "pk"):
        key = question.key
        summaries = [(m, report["methods"].get(str(m), {}).get(key)) for m in methods]
        summaries = [(m, s) for m, s in summaries if s and s["n"]]
        clips = report["clips"].get(key, {"method": []})
        y_range = (1, question.points)
        correlations = report["correlations"].get(key, {})
        within = report["correlations_within_method"].get(key, {})
        method_level = report["correlations_method_level"].get(key, {})
        comparisons = [report["comparison"].get(key, {})] + report["comparison_extra"].get(key, [])
        sections.append(
            {
                "question": question,
                "summaries": summaries,
                "bars_svg": plots.rating_bars(
                    [(m, s["distribution"]["counts"]) for m, s in summaries],
                    points=question.points,
                ),
                "means_svg": plots.means_ci(
                    [(m, s["mean"], s["ci"]) for m, s in summaries],
                    y_range=y_range,
                    colours=[plots.method_colour(index[m]) for m, _ in summaries],
                ),
                "scatters": [
                    (
                        labels[metric],
                        _clip_scatter(clips, metric, labels[metric], question, index, methods),
                    )
                    for metric in ("srgr", "srgr_beat", "l1div")
                    if metric in labels
                ],
                "correlations": [
                    {
                        "metric": metric,
                        "label": labels.get(metric, metric),
                        "clip": correlations[metric],
                        "within": within[metric],
                        "method": method_level[metric],
                    }
                    for metric in report["metrics"]
                    if metric in correlations
                ],
                "comparisons": [
                    {**c, "labels": [labels.get(m, m) for m in c["metrics"]]}
                    for c in comparisons
                    if c.get("metrics")
                ],
                "comparison_reason": comparisons[0].get("reason", ""),
                "missing": missing_clips(report, key),
                "reliability": report["reliability"].get(key, {}),
                "pairwise": report["pairwise"].get(key, []),
            }
        )
    return sections
