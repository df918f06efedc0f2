"""Agreement reports of a project: pooled with bootstrap CIs, per take, per rater, against gold.

Every number of the report is named in words (``measures[key]["name"]``), says which way is
better and what it rests on (``n``: frames, rater pairs, matched segments, takes), and every
interval comes from one set of resamples of takes whose count and seed the report states.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from django.core.cache import caches

from annotator.models import AnnotationProject, Assignment, ProjectTake, Qualification
from annotator.selectors import projects as selectors
from annotator.selectors.annotations import TakeAnnotations, project_annotations
from annotator.selectors.gold import gold_agreement, gold_score
from core_model.formats import BEAT_LABEL_FPS, EMOTION_NAMES, SEM_LEVEL_LABELS
from core_model.labels import agreement, fusion

# The page and `manage.py agreement` both default to these, so their intervals are the same.
DEFAULT_RESAMPLES = 1000
DEFAULT_SEED = 0
CONFIDENCE = 0.95
# Raters whose κ against the others' consensus falls below this are flagged on the page.
DEFAULT_FLAG_BELOW = 0.4
SEGMENT_IOU = 0.5
# Stack the takes' statistics for the bootstrap (one product per resample) up to this many
# entries (takes × raters² × classes², 32 MiB of int64); more raters pool take by take.
_STACK_LIMIT = 1 << 22
# Bump when the report's structure changes, so that no cached report of the old shape is shown.
_REPORT_VERSION = 2


@dataclass(frozen=True)
class MeasureInfo:
    """What a report key means: its name in words, a short column title, and which way is better."""

    name: str
    short: str
    higher_is_better: bool = True


_PAIR_MEAN = "mean over rater pairs"
EMOTION_MEASURES = {
    "percent_agreement": MeasureInfo(
        f"Raw agreement, emotion class (share of frames both raters labelled where they agree), "
        f"{_PAIR_MEAN}",
        "raw agreement",
    ),
    "cohen_kappa_mean": MeasureInfo(f"Cohen's κ, emotion class, {_PAIR_MEAN}", "Cohen's κ"),
    "fleiss_kappa": MeasureInfo(
        "Fleiss' κ, emotion class, over the frames every rater of the take labelled", "Fleiss' κ"
    ),
    "alpha_nominal": MeasureInfo(
        "Krippendorff's α (nominal), emotion class, frames pooled", "Krippendorff's α"
    ),
}
SEMANTIC_MEASURES = {
    "percent_agreement_presence": MeasureInfo(
        f"Raw agreement, gesture presence (share of frames where both raters mark a gesture or "
        f"both mark none), {_PAIR_MEAN}",
        "raw agreement (presence)",
    ),
    "cohen_kappa_presence_mean": MeasureInfo(
        f"Cohen's κ, gesture presence, {_PAIR_MEAN}", "Cohen's κ (presence)"
    ),
    "fleiss_kappa_presence": MeasureInfo(
        "Fleiss' κ, gesture presence, over the frames of every take", "Fleiss' κ (presence)"
    ),
    "alpha_nominal_presence": MeasureInfo(
        "Krippendorff's α (nominal), gesture presence, frames pooled", "α (presence)"
    ),
    "alpha_interval_level": MeasureInfo(
        "Krippendorff's α (interval), semantic level 0–10 (0 = no gesture), frames pooled",
        "α (level)",
    ),
    **{
        f"segment_f1_iou{round(t * 100):02d}": MeasureInfo(
            f"Segment F1 at temporal IoU ≥ {t:g} (optimal one-to-one matching), pooled over "
            "rater pairs",
            f"segment F1 @{t:g}",
        )
        for t in agreement.IOU_THRESHOLDS
    },
    "keyword_jaccard": MeasureInfo(
        f"Keyword Jaccard of matched segments (IoU ≥ {SEGMENT_IOU:g}), mean over matched pairs "
        "where either names a keyword",
        "keyword Jaccard",
    ),
    "onset_error_ms": MeasureInfo(
        f"Onset error of matched segments (IoU ≥ {SEGMENT_IOU:g}), median |difference| in ms",
        "onset error (ms)",
        higher_is_better=False,
    ),
    "offset_error_ms": MeasureInfo(
        f"Offset error of matched segments (IoU ≥ {SEGMENT_IOU:g}), median |difference| in ms",
        "offset error (ms)",
        higher_is_better=False,
    ),
}
# What each count in a measure's ``n`` counts.
COUNT_UNITS = {
    "rater_pairs": "rater pairs",
    "frames": "frames",
    "pairable_ratings": "pairable ratings",
    "matched_segment_pairs": "matched segment pairs",
    "segments": "segments compared",
    "keyword_pairs": "matched pairs naming a keyword (each rater pair in both directions)",
    "takes": "takes",
}
_SINGULAR_UNITS = {
    "rater_pairs": "rater pair",
    "frames": "frame",
    "pairable_ratings": "pairable rating",
    "matched_segment_pairs": "matched segment pair",
    "segments": "segment compared",
    "keyword_pairs": "matched pair naming a keyword (each rater pair in both directions)",
    "takes": "take",
}
PER_RATER_MEASURES = {
    "percent": MeasureInfo(
        "Raw agreement with the others' per-frame plurality label (their most common label; "
        "frames where they tie are left out)",
        "raw agreement",
    ),
    "kappa": MeasureInfo(
        "Cohen's κ against the others' per-frame plurality label (their most common label; "
        "frames where they tie are left out)",
        "Cohen's κ",
    ),
}
GOLD_MEASURES: dict[str, str] = {
    AnnotationProject.Kind.SEMANTIC: (
        "Cohen's κ, gesture presence, the rater against the gold annotation (raw agreement "
        "where κ is undefined)"
    ),
    AnnotationProject.Kind.EMOTION: (
        "Accuracy: share of the frames both labelled where the rater gives the gold class"
    ),
}


def counts_text(counts: dict[str, int]) -> str:
    """Return a measure's counts in words, e.g. "3 rater pairs · 5,400 frames · 4 takes"."""
    return " · ".join(
        f"{value:,} {(_SINGULAR_UNITS if value == 1 else COUNT_UNITS)[unit]}"
        for unit, value in counts.items()
    )


def interval_text(ci: dict | None) -> str:
    """Return an interval as "[low, high]", or its reason in brackets when there is none."""
    if not ci:
        return ""
    if ci.get("low") is None:
        return f"(no interval: {ci.get('reason') or 'not computed'})"
    return f"[{ci['low']:.3f}, {ci['high']:.3f}]"


def measure_info(kind: str) -> dict[str, MeasureInfo]:
    """Return the report's pooled and per-take measures of a project kind, by key."""
    return EMOTION_MEASURES if kind == AnnotationProject.Kind.EMOTION else SEMANTIC_MEASURES


@dataclass
class _TakeStats:
    stem: str
    raters: list[str]
    nominal: agreement.NominalStats  # emotion classes, or semantic presence
    levels: agreement.NominalStats | None  # semantic levels 0–10
    segments: dict[float, agreement.SegmentAgreement] | None


@dataclass
class _Pooled:
    """Everything one set of takes gives: the measures by key, their counts, and each rater."""

    measures: dict[str, agreement.Measure]
    counts: dict[str, dict[str, int]]
    raters: dict[str, agreement.RaterAgreement]


def _value(measure: agreement.Measure) -> float | None:
    return None if measure.value is None else float(measure.value)


def _take_stats(ratings: TakeAnnotations, kind: str, fps: float) -> _TakeStats:
    if kind == AnnotationProject.Kind.EMOTION:
        labels = fusion.label_matrix(ratings.segments, n_frames=ratings.n_frames, fps=fps)
        nominal = agreement.nominal_stats(
            labels, n_classes=len(EMOTION_NAMES), raters=ratings.raters
        )
        return _TakeStats(ratings.take.stem, ratings.raters, nominal, None, None)
    levels = fusion.label_matrix(ratings.segments, n_frames=ratings.n_frames, fps=fps, fill=0)
    presence = agreement.nominal_stats(
        (levels >= 1).astype(np.int16), n_classes=2, raters=ratings.raters
    )
    level_stats = agreement.nominal_stats(
        levels, n_classes=len(SEM_LEVEL_LABELS), raters=ratings.raters
    )
    pairs: dict[float, list[agreement.SegmentAgreement]] = {t: [] for t in agreement.IOU_THRESHOLDS}
    # Both orders of every pair: pooled precision = recall = F1, symmetric in the raters.
    for r, reference in enumerate(ratings.segments):
        for c, candidate in enumerate(ratings.segments):
            if r != c:
                for result in agreement.segment_agreement(reference, candidate):
                    pairs[result.threshold].append(result)
    segments = {
        threshold: agreement.pool_segment_agreement(results)
        for threshold, results in pairs.items()
        if results
    }
    return _TakeStats(ratings.take.stem, ratings.raters, presence, level_stats, segments)


def _pooled(
    takes: Sequence[_TakeStats],
    kind: str,
    *,
    nominal: agreement.NominalStats | None = None,
    levels: agreement.NominalStats | None = None,
) -> _Pooled:
    """Return the measures of the takes together (``nominal`` and ``levels``: their pooled
    statistics when the caller already has them)."""
    if nominal is None:
        nominal = agreement.pool([t.nominal for t in takes])
    raters = {str(row.rater): row for row in agreement.rater_agreement(nominal)}
    frames, n_takes = int(nominal.frames), len(takes)
    percent = agreement.percent_agreement(nominal).mean
    kappa = agreement.cohen_kappa(nominal).mean
    fleiss = agreement.fleiss_kappa(nominal)
    alpha = agreement.krippendorff_alpha(nominal)
    # The frame-level measures in the order of the kind's keys.
    values = [percent, kappa, fleiss, alpha]
    counts_of = [
        {"rater_pairs": percent.n, "frames": frames, "takes": n_takes},
        {"rater_pairs": kappa.n, "frames": frames, "takes": n_takes},
        {"frames": fleiss.n, "takes": n_takes},
        {"pairable_ratings": alpha.n, "frames": frames, "takes": n_takes},
    ]
    if kind == AnnotationProject.Kind.SEMANTIC:
        if levels is None:
            levels = agreement.pool([t.levels for t in takes if t.levels is not None])
        level_alpha = agreement.krippendorff_alpha(levels, level="interval")
        values.append(level_alpha)
        counts_of.append({"pairable_ratings": level_alpha.n, "frames": frames, "takes": n_takes})
    keys = list(measure_info(kind))[: len(values)]
    measures = dict(zip(keys, values, strict=True))
    counts = dict(zip(keys, counts_of, strict=True))
    if kind == AnnotationProject.Kind.EMOTION:
        return _Pooled(measures, counts, raters)
    undefined = agreement.Measure(None, "fewer than two raters on every take")
    pooled_segments = {}
    for threshold in agreement.IOU_THRESHOLDS:
        results = [t.segments[threshold] for t in takes if t.segments and threshold in t.segments]
        pooled_segments[threshold] = agreement.pool_segment_agreement(results) if results else None
    for threshold, pooled in pooled_segments.items():
        key = f"segment_f1_iou{round(threshold * 100):02d}"
        measures[key] = pooled.f1 if pooled is not None else undefined
        # Both directions of every pair are pooled, and a matching has as many pairs either way.
        counts[key] = {
            "matched_segment_pairs": pooled.matched // 2 if pooled else 0,
            "segments": (pooled.n_reference + pooled.n_candidate) // 2 if pooled else 0,
            "takes": n_takes,
        }
    at_iou = pooled_segments[SEGMENT_IOU]
    measures["keyword_jaccard"] = at_iou.keyword_jaccard if at_iou else undefined
    measures["onset_error_ms"] = at_iou.onset_error_ms if at_iou else undefined
    measures["offset_error_ms"] = at_iou.offset_error_ms if at_iou else undefined
    counts["keyword_jaccard"] = {
        "keyword_pairs": int(at_iou.keyword_jaccards.size) if at_iou else 0,
        "takes": n_takes,
    }
    for key in ("onset_error_ms", "offset_error_ms"):
        counts[key] = {
            "matched_segment_pairs": int(at_iou.onset_errors_ms.size) // 2 if at_iou else 0,
            "takes": n_takes,
        }
    return _Pooled(measures, counts, raters)


def _interval(interval: agreement.Interval) -> dict:
    return {
        "low": interval.low,
        "high": interval.high,
        "undefined_resamples": interval.undefined,
        "reason": interval.reason,
    }


def project_agreement_report(
    project: AnnotationProject,
    *,
    fps: float = BEAT_LABEL_FPS,
    resamples: int = DEFAULT_RESAMPLES,
    flag_below: float = DEFAULT_FLAG_BELOW,
    seed: int = DEFAULT_SEED,
) -> dict:
    """Return the project's agreement as plain data: pooled (with CIs), per take, per rater (with
    CIs), each rater against the gold takes, and what every number is.

    `resamples=0` skips the bootstrap confidence intervals.
    """
    ratings = [r for r in project_annotations(project, fps=fps) if r.raters]
    takes = [_take_stats(r, project.kind, fps) for r in ratings]
    info = measure_info(project.kind)
    report: dict = {
        "project": project.slug,
        "kind": project.kind,
        "fps": fps,
        "raters": sorted({name for t in takes for name in t.raters}),
        "takes_rated": len(takes),
        "bootstrap": {
            "resamples": resamples,
            "seed": seed,
            "confidence": CONFIDENCE,
            "method": "percentile bootstrap over whole takes (the same resamples for every "
            "interval of the report)",
        },
        "measures": {
            key: {"name": item.name, "short": item.short, "higher_is_better": item.higher_is_better}
            for key, item in info.items()
        },
        "count_units": COUNT_UNITS,
        "pooled": {},
        "reasons": {},
        "ci": {},
        "takes": {},
        "per_rater_measures": {key: item.name for key, item in PER_RATER_MEASURES.items()},
        "flag_below": flag_below,
        "per_rater": [],
        "confusion": None,
        "gold": gold_report(project),
    }
    if not takes:
        report["reasons"]["all"] = "no submitted annotations yet"
        return report
    pooled = _pooled(takes, project.kind)
    report["pooled"] = {key: _value(m) for key, m in pooled.measures.items()}
    report["reasons"] = {key: m.reason for key, m in pooled.measures.items() if m.reason}
    for key, counts in pooled.counts.items():
        report["measures"][key]["n"] = counts
    resample = _resampler(takes, project.kind)

    def measure_of(key: str) -> Callable[[Sequence[_TakeStats]], agreement.Measure]:
        return lambda sample: resample(sample).measures[key]

    intervals = {key: measure_of(key) for key in pooled.measures}
    for key, statistic in intervals.items() if resamples > 0 else ():
        report["ci"][key] = _interval(_bootstrap(takes, statistic, resamples, seed))
    for take in takes:
        alone = _pooled([take], project.kind)
        report["takes"][take.stem] = {key: _value(m) for key, m in alone.measures.items()}
        report["takes"][take.stem]["raters"] = take.raters
        report["takes"][take.stem]["n"] = alone.counts
    for name, item in pooled.raters.items():
        kappa = _value(item.kappa)
        row: dict[str, Any] = {
            "rater": name,
            "percent": _value(item.percent),
            "kappa": kappa,
            "flagged": kappa is not None and kappa < flag_below,
            "takes": sum(1 for t in takes if name in t.raters),
            "frames": item.percent.n,
            "reason": item.kappa.reason,
        }
        for field in ("percent", "kappa") if resamples > 0 else ():
            missing = agreement.Measure(None, "the rater has no take in this resample")

            def statistic(sample, name=name, field=field, missing=missing):
                rater = resample(sample).raters.get(name)
                return getattr(rater, field) if rater is not None else missing

            row[f"{field}_ci"] = _interval(_bootstrap(takes, statistic, resamples, seed))
        report["per_rater"].append(row)
    nominal = agreement.pool([t.nominal for t in takes])
    if project.kind == AnnotationProject.Kind.EMOTION:
        labels, matrix = list(EMOTION_NAMES), agreement.confusion_matrix(nominal)
    else:
        levels = agreement.pool([t.levels for t in takes if t.levels is not None])
        labels, matrix = list(SEM_LEVEL_LABELS), agreement.confusion_matrix(levels)
    report["confusion"] = {"labels": labels, "matrix": np.asarray(matrix).tolist()}
    return report


def gold_report(project: AnnotationProject) -> dict:
    """Return each rater's agreement with the project's gold takes: the qualification measure per
    gold take, its mean as qualification scores it, the threshold and the recorded decision."""
    golds = list(
        ProjectTake.objects.filter(project=project, gold_assignment__isnull=False)
        .select_related("take", "gold_assignment__take", "gold_assignment__project")
        .order_by("take__stem")
    )
    report: dict[str, Any] = {
        "measure": GOLD_MEASURES[project.kind],
        "fps": BEAT_LABEL_FPS,
        "threshold": project.qualification_threshold,
        "takes": [gold.take.stem for gold in golds],
        "raters": [],
    }
    if not golds:
        return report
    candidates = (
        Assignment.objects.filter(
            project=project,
            take__in=[gold.take for gold in golds],
            status=Assignment.Status.SUBMITTED,
        )
        .exclude(purpose=Assignment.Purpose.GOLD)
        .exclude(pk__in=[gold.gold_assignment_id for gold in golds])
        .select_related("rater", "take", "project")
        .order_by("rater__username", "take__stem")
    )
    decisions = dict(
        Qualification.objects.filter(project=project).values_list("rater__username", "status")
    )
    by_rater: dict[str, dict[int, Assignment]] = {}
    for candidate in candidates:
        by_rater.setdefault(candidate.rater.username, {})[candidate.take_id] = candidate
    for name, done in by_rater.items():
        per_take: list[dict[str, Any]] = []
        measures: list[agreement.Measure] = []
        for gold in golds:
            submitted = done.get(gold.take_id)
            if submitted is None or gold.gold_assignment is None:  # gold: never None (the filter)
                per_take.append({"take": gold.take.stem, "value": None, "reason": "not submitted"})
                continue
            measure = gold_agreement(
                gold=gold.gold_assignment, candidate=submitted, kind=project.kind
            )
            measures.append(measure)
            per_take.append(
                {
                    "take": gold.take.stem,
                    "value": _value(measure),
                    "frames": measure.n,
                    "reason": measure.reason,
                }
            )
        complete = len(measures) == len(golds)
        score = gold_score(measures) if complete else None
        report["raters"].append(
            {
                "rater": name,
                "per_take": per_take,
                "score": score,
                "passes": None if score is None else score >= project.qualification_threshold,
                "qualification": decisions.get(name),
            }
        )
    return report


def project_agreement_report_cached(project: AnnotationProject, *, resamples: int) -> dict:
    """Return the project's agreement report, computed once per state of its labels.

    The bootstrap takes seconds on a large project; staff reload the page far more often than
    raters submit, so the report is kept in the cache under the labels' stamp (with the gold
    takes and the qualification threshold, which the gold section reads).
    """
    golds = list(
        ProjectTake.objects.filter(project=project, gold_assignment__isnull=False)
        .order_by("pk")
        .values_list("take_id", "gold_assignment_id")
    )
    gold_state = hashlib.sha256(
        repr((golds, project.qualification_threshold)).encode()
    ).hexdigest()[:12]
    key = (
        f"agreement-report:v{_REPORT_VERSION}:{project.pk}:{resamples}:{DEFAULT_SEED}:"
        f"{selectors.project_labels_stamp(project)}:{gold_state}"
    )
    report = caches["default"].get(key)
    if report is None:
        report = project_agreement_report(project, resamples=resamples)
        caches["default"].set(key, report, timeout=24 * 3600)
    return report


def _bootstrap(
    takes: Sequence[_TakeStats],
    statistic: Callable[[Sequence[_TakeStats]], agreement.Measure],
    resamples: int,
    seed: int,
) -> agreement.Interval:
    return agreement.bootstrap_takes(
        takes, statistic, n_resamples=resamples, confidence=CONFIDENCE, seed=seed
    )


def _resampler(takes: Sequence[_TakeStats], kind: str) -> Callable[[Sequence[_TakeStats]], _Pooled]:
    # Every bootstrap of the report uses the same seed, so it draws the same resamples: all
    # numbers of a resample are computed once and shared between the measures and the raters.
    cache: dict[tuple[int, ...], _Pooled] = {}
    position = {id(take): t for t, take in enumerate(takes)}
    n_raters = len({name for take in takes for name in take.raters})
    semantic = kind == AnnotationProject.Kind.SEMANTIC
    n_classes = len(SEM_LEVEL_LABELS) if semantic else len(EMOTION_NAMES)
    stacked = None
    if len(takes) * (n_raters * n_classes) ** 2 <= _STACK_LIMIT:
        stacked = (
            agreement.StackedStats.build([t.nominal for t in takes]),
            agreement.StackedStats.build([t.levels for t in takes if t.levels is not None])
            if semantic
            else None,
        )

    def resample(sample: Sequence[_TakeStats]) -> _Pooled:
        signature = tuple(id(take) for take in sample)
        if signature in cache:
            return cache[signature]
        if stacked is None:
            cache[signature] = _pooled(sample, kind)
            return cache[signature]
        # A resample is the takes with multiplicities: its statistics are a weighted sum.
        weights = np.bincount([position[key] for key in signature], minlength=len(takes))
        nominal_stack, level_stack = stacked
        cache[signature] = _pooled(
            sample,
            kind,
            nominal=nominal_stack.pool(weights),
            levels=level_stack.pool(weights) if level_stack is not None else None,
        )
        return cache[signature]

    return resample
