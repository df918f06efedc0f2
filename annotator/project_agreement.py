"""Agreement reports of a project (DESIGN §4): pooled with bootstrap CIs, per take, per rater."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from django.core.cache import caches

from annotator import agreement, fusion, selectors
from annotator.models import AnnotationProject
from annotator.ratings import TakeRatings, project_ratings
from core_model.formats import EMOTION_NAMES, SEM_LEVEL_LABELS

DEFAULT_RESAMPLES = 1000
# Raters whose κ against the others' consensus falls below this are flagged on the page.
DEFAULT_FLAG_BELOW = 0.4
SEGMENT_IOU = 0.5


@dataclass
class _TakeStats:
    stem: str
    raters: list[str]
    nominal: agreement.NominalStats  # emotion classes, or semantic presence
    levels: agreement.NominalStats | None  # semantic levels 0–10
    segments: dict[float, agreement.SegmentAgreement] | None


def _value(measure: agreement.Measure) -> float | None:
    return None if measure.value is None else float(measure.value)


def _take_stats(ratings: TakeRatings, kind: str, fps: float) -> _TakeStats:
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


def _measures(takes: Sequence[_TakeStats], kind: str) -> dict[str, agreement.Measure]:
    nominal = agreement.pool([t.nominal for t in takes])
    if kind == AnnotationProject.Kind.EMOTION:
        return {
            "percent_agreement": agreement.percent_agreement(nominal).mean,
            "cohen_kappa_mean": agreement.cohen_kappa(nominal).mean,
            "fleiss_kappa": agreement.fleiss_kappa(nominal),
            "alpha_nominal": agreement.krippendorff_alpha(nominal),
        }
    levels = agreement.pool([t.levels for t in takes])
    measures = {
        "percent_agreement_presence": agreement.percent_agreement(nominal).mean,
        "cohen_kappa_presence_mean": agreement.cohen_kappa(nominal).mean,
        "fleiss_kappa_presence": agreement.fleiss_kappa(nominal),
        "alpha_nominal_presence": agreement.krippendorff_alpha(nominal),
        "alpha_interval_level": agreement.krippendorff_alpha(levels, level="interval"),
    }
    pooled_segments = {}
    for threshold in agreement.IOU_THRESHOLDS:
        results = [t.segments[threshold] for t in takes if t.segments and threshold in t.segments]
        pooled_segments[threshold] = agreement.pool_segment_agreement(results) if results else None
    undefined = agreement.Measure(None, "fewer than two raters on every take")
    for threshold, pooled in pooled_segments.items():
        key = f"segment_f1_iou{round(threshold * 100):02d}"
        measures[key] = pooled.f1 if pooled is not None else undefined
    at_iou = pooled_segments[SEGMENT_IOU]
    measures["keyword_jaccard"] = at_iou.keyword_jaccard if at_iou else undefined
    measures["onset_error_ms"] = at_iou.onset_error_ms if at_iou else undefined
    measures["offset_error_ms"] = at_iou.offset_error_ms if at_iou else undefined
    return measures


def project_agreement_report(
    project: AnnotationProject,
    *,
    fps: float = 15.0,
    resamples: int = DEFAULT_RESAMPLES,
    flag_below: float = DEFAULT_FLAG_BELOW,
    seed: int = 0,
) -> dict:
    """Return the project's agreement as plain data: pooled (with CIs), per take, per rater.

    `resamples=0` skips the bootstrap confidence intervals.
    """
    ratings = [r for r in project_ratings(project, fps=fps) if r.raters]
    takes = [_take_stats(r, project.kind, fps) for r in ratings]
    report: dict = {
        "project": project.slug,
        "kind": project.kind,
        "fps": fps,
        "raters": sorted({name for t in takes for name in t.raters}),
        "takes_rated": len(takes),
        "pooled": {},
        "reasons": {},
        "ci": {},
        "takes": {},
        "per_rater": [],
        "confusion": None,
    }
    if not takes:
        report["reasons"]["all"] = "no submitted annotations yet"
        return report
    pooled = _measures(takes, project.kind)
    report["pooled"] = {key: _value(m) for key, m in pooled.items()}
    report["reasons"] = {key: m.reason for key, m in pooled.items() if m.reason}
    cache: dict[tuple[int, ...], dict[str, agreement.Measure]] = {}
    for key in pooled if resamples > 0 else ():
        interval = agreement.bootstrap_takes(
            takes, _statistic(key, project.kind, cache), n_resamples=resamples, seed=seed
        )
        report["ci"][key] = {"low": interval.low, "high": interval.high, "reason": interval.reason}
    for take in takes:
        measures = _measures([take], project.kind)
        report["takes"][take.stem] = {key: _value(m) for key, m in measures.items()}
        report["takes"][take.stem]["raters"] = take.raters
    nominal = agreement.pool([t.nominal for t in takes])
    for item in agreement.rater_agreement(nominal):
        kappa = _value(item.kappa)
        report["per_rater"].append(
            {
                "rater": item.rater,
                "percent": _value(item.percent),
                "kappa": kappa,
                "flagged": kappa is not None and kappa < flag_below,
                "takes": sum(1 for t in takes if item.rater in t.raters),
            }
        )
    if project.kind == AnnotationProject.Kind.EMOTION:
        labels, matrix = list(EMOTION_NAMES), agreement.confusion_matrix(nominal)
    else:
        levels = agreement.pool([t.levels for t in takes])
        labels, matrix = list(SEM_LEVEL_LABELS), agreement.confusion_matrix(levels)
    report["confusion"] = {"labels": labels, "matrix": np.asarray(matrix).tolist()}
    return report


def project_agreement_report_cached(project: AnnotationProject, *, resamples: int) -> dict:
    """Return the project's agreement report, computed once per state of its labels.

    The bootstrap takes seconds on a large project; staff reload the page far more often than
    raters submit, so the report is kept in the cache under the labels' stamp.
    """
    key = f"agreement-report:{project.pk}:{resamples}:{selectors.project_labels_stamp(project)}"
    report = caches["default"].get(key)
    if report is None:
        report = project_agreement_report(project, resamples=resamples)
        caches["default"].set(key, report, timeout=24 * 3600)
    return report


def _statistic(
    key: str, kind: str, cache: dict[tuple[int, ...], dict[str, agreement.Measure]]
) -> Callable[[Sequence[_TakeStats]], agreement.Measure]:
    # Every key's bootstrap uses the same seed, so it draws the same resamples: all measures of
    # a resample are computed once and shared between the keys.
    def statistic(sample: Sequence[_TakeStats]) -> agreement.Measure:
        signature = tuple(id(take) for take in sample)
        if signature not in cache:
            cache[signature] = _measures(sample, kind)
        return cache[signature][key]

    return statistic
