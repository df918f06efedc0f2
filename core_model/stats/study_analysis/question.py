"""One question: per-method descriptives and correlations with metrics on the two-way bootstrap.

One draw of replicates serves every interval and bootstrap p of the question: the method means,
the clip-level and within-method correlations, and the paired comparison of two metrics.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse, stats

from core_model.stats.study_analysis.base import (
    _KENDALL_BATCH_CELLS,
    CONFIDENCE,
    DEFAULT_COMPARE,
    EXACT_MAX_N,
    KINDS,
    FloatArray,
    IntArray,
    Seed,
    _ci,
    _f,
    _key,
)
from core_model.stats.study_analysis.descriptives import (
    _median_ci,
    _percentile_ci,
    likert_distribution,
)
from core_model.stats.study_analysis.inputs import _parse_metrics, _Question, _question_from_arrays
from core_model.stats.study_analysis.kernel import (
    _by_method,
    _correlation_batch,
    _within_method_pearson,
)
from core_model.stats.study_analysis.p_text import add_p_texts, format_p
from core_model.stats.study_analysis.point_correlations import (
    correlations,
    williams_test,
    within_method_correlation,
)
from core_model.stats.study_analysis.resampling import _counts, _sum_by, draw_resamples

# How a bootstrap p was computed (the page, the CLI and the JSON say it in these words).
BOOT_P_METHOD = "two-way bootstrap, {n} resamples (the test the interval inverts)"


@dataclass(frozen=True, eq=False)
class _MetricPlan:
    """The metrics one question correlates: per-clip values and which clips have each."""

    names: list[str]
    values: dict[str, FloatArray]  # per local stimulus (NaN = missing)
    compare: tuple[str, str] | None
    compare_reason: str = ""
    extra: tuple[tuple[str, str], ...] = ()  # further pairs compared as `compare` is

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """Every pair compared: the main one first."""
        return ([self.compare] if self.compare else []) + list(self.extra)


def _resolve_pair(
    columns: Mapping[str, FloatArray], pair: Sequence[str] | None
) -> tuple[tuple[str, str] | None, str]:
    """The pair of metric names if both columns exist, else None and why not."""
    if not pair:
        return None, "no pair of metrics requested"
    lacking = [c for c in pair if c not in columns]
    if lacking:
        return None, f"stimulus_metrics lack {lacking}"
    return (str(pair[0]), str(pair[1])), ""


def _resolve_metrics(
    columns: Mapping[str, FloatArray],
    metrics: Sequence[str] | None,
    compare: tuple[str, str] | None,
    extra: Sequence[Sequence[str]] = (),
) -> tuple[
    list[str], tuple[str, str] | None, str, list[tuple[list[str], tuple[str, str] | None, str]]
]:
    """The metric names to correlate, the pair to compare (None if unavailable) and why not,
    and per further requested pair (requested names, the pair or None, why not)."""
    names = list(columns) if metrics is None else [str(m) for m in metrics]
    pair, reason = _resolve_pair(columns, compare)
    extras = []
    for requested in extra:
        resolved, why = _resolve_pair(columns, requested)
        extras.append(([str(c) for c in requested], resolved, why))
    for resolved in [pair, *(e[1] for e in extras)]:
        if resolved:
            names += [c for c in resolved if c not in names]
    return names, pair, reason, extras


def _metric_plan(
    question: _Question,
    metric_index: Mapping[Any, int],
    metric_columns: Mapping[str, FloatArray],
    names: Sequence[str],
    compare: tuple[str, str] | None,
    compare_reason: str = "",
    extra: Sequence[tuple[str, str]] = (),
) -> _MetricPlan:
    rows = np.array([metric_index.get(sid, -1) for sid in question.stimuli], dtype=np.intp)
    values = {}
    for name in names:
        col = metric_columns.get(name)
        v = np.full(question.n_stimuli, np.nan)
        if col is not None and rows.size:
            known = rows >= 0
            v[known] = col[rows[known]]
        values[name] = v
    return _MetricPlan(list(names), values, compare, compare_reason, tuple(extra))


def _clip_sums(question: _Question) -> tuple[sparse.csr_matrix, sparse.csr_matrix]:
    """Stimulus × participant matrices of rating sums and rating counts."""
    shape = (question.n_stimuli, question.n_participants)
    coords = (question.stimulus, question.participant)
    sums = sparse.csr_matrix((question.value, coords), shape=shape)
    counts = sparse.csr_matrix((np.ones(question.value.size), coords), shape=shape)
    return sums, counts


def _bootstrap_question(
    question: _Question, plan: _MetricPlan, n_boot: int, seed: Seed
) -> dict[str, Any]:
    """All bootstrap replicates one question needs, from one two-way draw."""
    methods = len(question.methods)
    n_clips = question.n_stimuli
    pidx, sidx = draw_resamples(question.n_participants, question.stimulus_method, n_boot, seed)
    sums, counts = _clip_sums(question)
    member = np.zeros((n_clips, methods))
    member[np.arange(n_clips), question.stimulus_method] = 1.0
    present = {name: np.isfinite(v) for name, v in plan.values.items()}
    # Metrics sharing a presence mask share one kernel call (ranks and comparisons of y reused).
    groups: dict[bytes, tuple[np.ndarray, list[str]]] = {}
    for name in plan.names:
        groups.setdefault(present[name].tobytes(), (present[name], []))[1].append(name)
    pair_keys: dict[tuple[str, str], bytes] = {}
    for pair in plan.pairs:
        both = present[pair[0]] & present[pair[1]]
        if all(np.array_equal(present[c], both) for c in pair):
            pair_keys[pair] = both.tobytes()
        else:
            # Williams and the paired difference need the clips that have both metrics.
            key = pair_keys[pair] = b"pair:" + "\0".join(pair).encode()
            groups[key] = (both, list(pair))
    pair_only = {key for key in pair_keys.values() if key.startswith(b"pair:")}
    out: dict[str, Any] = {
        "method_mean": [],
        "method_mean_two_way": [],
        "clip": {name: {kind: [] for kind in KINDS} for name in plan.names},
        "within": {name: [] for name in plan.names},
        "pairs": {pair: {kind: [] for kind in KINDS} for pair in plan.pairs},
    }
    batch = max(1, min(n_boot, _KENDALL_BATCH_CELLS // max(n_clips * n_clips, 1)))
    workspace: dict[str, np.ndarray] = {}
    for lo in range(0, n_boot, batch):
        hi = min(n_boot, lo + batch)
        wp = _counts(pidx[lo:hi], question.n_participants)
        ws = _counts(sidx[lo:hi], n_clips)
        num = np.asarray(sums @ wp.T).T  # (b, clips): Σ over a clip's ratings of weight·value
        den = np.asarray(counts @ wp.T).T
        rated = den > 0
        means = np.divide(num, den, out=np.full_like(num, np.nan), where=rated)
        with np.errstate(invalid="ignore", divide="ignore"):
            out["method_mean"].append(_by_method(num, member) / _by_method(den, member))
            out["method_mean_two_way"].append(
                _by_method(ws * num, member) / _by_method(ws * den, member)
            )
        weight = ws * rated
        results: dict[bytes, dict[str, dict[str, FloatArray]]] = {}
        for key, (mask, names) in groups.items():
            res = _correlation_batch(
                [plan.values[n] for n in names], means, weight * mask, workspace
            )
            results[key] = dict(zip(names, res, strict=True))
            if key not in pair_only:
                for name in names:
                    for kind in KINDS:
                        out["clip"][name][kind].append(results[key][name][kind])
        for (a, b), key in pair_keys.items():
            for kind in KINDS:
                diff = results[key][a][kind] - results[key][b][kind]
                out["pairs"][(a, b)][kind].append(diff)
        for key, (mask, names) in groups.items():
            if key in pair_only:
                continue
            rs = _within_method_pearson(
                [np.where(mask, plan.values[n], 0.0) for n in names],
                np.where(rated, means, 0.0),
                weight * mask,
                question.stimulus_method,
                methods,
            )
            for name, r in zip(names, rs, strict=True):
                out["within"][name].append(r)

    def cat(parts: list[FloatArray]) -> FloatArray:
        return np.concatenate(parts) if parts else np.zeros(0)

    for key in ("method_mean", "method_mean_two_way"):
        parts = out[key]
        out[key] = np.concatenate(parts, axis=0) if parts else np.zeros((0, methods))
    for name in plan.names:
        out["within"][name] = cat(out["within"][name])
        for kind in KINDS:
            out["clip"][name][kind] = cat(out["clip"][name][kind])
    for pair in plan.pairs:
        for kind in KINDS:
            out["pairs"][pair][kind] = cat(out["pairs"][pair][kind])
    return out


def _t_interval(values: FloatArray, confidence: float) -> tuple[list[float] | None, str]:
    n = values.size
    if n < 2:
        return None, "a t-interval needs at least 2 ratings"
    mean = values.mean()
    half = stats.t.ppf((1 + confidence) / 2, n - 1) * values.std(ddof=1) / math.sqrt(n)
    return _ci(mean - half, mean + half), ""


def _method_summary(
    values: FloatArray,
    participants: IntArray,
    stimuli: IntArray,
    boot_mean: FloatArray | None,
    boot_mean_two_way: FloatArray | None,
    levels: Sequence[float] | None,
    confidence: float,
) -> dict[str, Any]:
    n = int(values.size)
    n_participants = int(np.unique(participants).size)
    out: dict[str, Any] = {
        "n": n,
        "n_participants": n_participants,
        "n_stimuli": int(np.unique(stimuli).size),
        "mean": None,
        "sd": None,
        "median": None,
        "median_ci": None,
        "ci": None,
        "ci_two_way": None,
        "ci_t": None,
        "distribution": likert_distribution(values, levels),
        "reason": "",
    }
    if n == 0:
        out["reason"] = "no ratings"
        return out
    median_ci, median_reason = _median_ci(values, confidence)
    ci_t, t_reason = _t_interval(values, confidence)
    out.update(
        mean=float(values.mean()),
        sd=float(values.std(ddof=1)) if n > 1 else None,
        median=float(np.median(values)),
        median_ci=median_ci,
        ci_t=ci_t,
    )
    reasons = [r for r in (median_reason, t_reason) if r]
    if n_participants < 2:
        reasons.append("a participant bootstrap needs at least 2 participants")
    elif boot_mean is not None:
        out["ci"], _, r1 = _percentile_ci(boot_mean, confidence)
        out["ci_two_way"], _, r2 = _percentile_ci(boot_mean_two_way, confidence)
        reasons += [r for r in (r1, r2) if r]
    out["reason"] = "; ".join(dict.fromkeys(reasons))
    return out


def _boot_p(diff: FloatArray) -> float | None:
    """Two-sided bootstrap p of H0 Δ = 0: 2·(1 + #{Δ* on the far side of 0})/(1 + B), ≤ 1."""
    valid = diff[np.isfinite(diff)]
    if valid.size == 0:
        return None
    far = min(np.count_nonzero(valid <= 0), np.count_nonzero(valid >= 0))
    return float(min(1.0, 2.0 * (1 + far) / (1 + valid.size)))


def _clip_means(question: _Question) -> tuple[FloatArray, FloatArray]:
    counts = _sum_by(question.stimulus, None, question.n_stimuli)
    sums = _sum_by(question.stimulus, question.value, question.n_stimuli)
    return np.divide(sums, counts, out=np.full_like(sums, np.nan), where=counts > 0), counts


def _method_level_points(
    question: _Question, metric: FloatArray
) -> tuple[FloatArray, FloatArray, list[Any]]:
    """Per method: mean of the ratings of its clips that have the metric, and mean metric."""
    methods = len(question.methods)
    has = np.isfinite(metric)
    rows = has[question.stimulus]
    rm = question.rating_method[rows]
    n = _sum_by(rm, None, methods)
    total = _sum_by(rm, question.value[rows], methods)
    clips = np.unique(question.stimulus[rows])
    cm = question.stimulus_method[clips]
    x_sum = _sum_by(cm, metric[clips], methods)
    x_n = _sum_by(cm, None, methods)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / n, x_sum / x_n, question.methods


def _shifted_ci(
    samples: FloatArray, estimate: float, confidence: float, bound: float
) -> dict[str, Any]:
    """Percentile interval of the replicates and the same interval shifted by the bootstrap bias
    (mean replicate − estimate), clipped to ±bound."""
    ci, n_valid, reason = _percentile_ci(samples, confidence)
    out: dict[str, Any] = {
        "ci": None,
        "ci_percentile": ci,
        "boot_bias": None,
        "n_boot_valid": n_valid,
        "reason": reason,
    }
    if ci is not None:
        bias = float(np.mean(samples[np.isfinite(samples)]) - estimate)
        out["boot_bias"] = bias
        out["ci"] = [max(-bound, ci[0] - bias), min(bound, ci[1] - bias)]
    return out


def _boot_test(samples: FloatArray, bias: float) -> dict[str, Any]:
    """The two-sided bootstrap p that the bias-shifted percentile interval inverts."""
    centred = samples[np.isfinite(samples)] - bias
    return {
        "p": _boot_p(centred),
        "p_floor": 2.0 / (1 + centred.size),
        "p_method": BOOT_P_METHOD.format(n=centred.size),
    }


def _clip_correlation_entry(
    point: dict[str, Any], boot: FloatArray | None, confidence: float
) -> dict[str, Any]:
    """A clip-level correlation: r, its two-way bootstrap interval and the p that inverts it."""
    entry = dict(point)
    entry.update(
        p=None,
        p_method=None,
        p_floor=None,
        p_independent=point["p"],
        p_independent_method=point["p_method"],
        ci=None,
        ci_percentile=None,
        boot_bias=None,
        n_boot_valid=0,
    )
    if point["r"] is None:
        return entry
    if boot is None:
        entry["reason"] = "no bootstrap (n_boot = 0)"
        return entry
    interval = _shifted_ci(boot, point["r"], confidence, 1.0)
    reason = interval.pop("reason")
    entry.update(interval)
    if entry["ci"] is not None:
        entry.update(_boot_test(boot, entry["boot_bias"]))
    if reason:
        entry["reason"] = reason
    return entry


# Large-sample standard errors of atanh(r): Pearson (Fisher 1921), Spearman (Bonett & Wright
# 2000), Kendall τ (Fieller, Hartley & Pearson 1957).
def _fisher_se(kind: str, r: float, n: int) -> float:
    if kind == "pearson":
        return 1.0 / math.sqrt(n - 3)
    if kind == "spearman":
        return math.sqrt((1 + r * r / 2) / (n - 3))
    return math.sqrt(0.437 / (n - 4))


def _method_correlation_entry(
    point: dict[str, Any], kind: str, confidence: float
) -> dict[str, Any]:
    """A method-level correlation over n methods as the units; an interval only when n allows."""
    entry = dict(point)
    entry["ci"] = None
    n, r = point["n"], point["r"]
    if r is None:
        return entry
    if n <= EXACT_MAX_N:
        entry["reason"] = (
            f"{n} methods: too few for an interval (smallest possible p "
            f"{format_p(min(1.0, 2 / math.factorial(n)))})"
        )
        return entry
    if abs(r) >= 1.0:
        entry["reason"] = f"r = {r:g}: no Fisher-z interval"
        return entry
    z, se = math.atanh(r), _fisher_se(kind, r, n)
    half = stats.norm.ppf((1 + confidence) / 2) * se
    entry.update(
        ci=[math.tanh(z - half), math.tanh(z + half)],
        p=float(2 * stats.norm.sf(abs(z) / se)),
        p_method=f"Fisher z (se {se:.3f}), the test its interval inverts",
    )
    return entry


def _analyse_question(
    question: _Question,
    plan: _MetricPlan,
    *,
    levels: Sequence[float] | None,
    n_boot: int,
    seed: Seed,
    confidence: float,
) -> dict[str, Any]:
    boot = _bootstrap_question(question, plan, n_boot, seed) if n_boot > 0 else None
    rating_method = question.rating_method
    summaries = {}
    for code, label in enumerate(question.methods):
        rows = rating_method == code
        summaries[label] = _method_summary(
            question.value[rows],
            question.participant[rows],
            question.stimulus[rows],
            None if boot is None else boot["method_mean"][:, code],
            None if boot is None else boot["method_mean_two_way"][:, code],
            levels,
            confidence,
        )
    means, n_ratings = _clip_means(question)
    clip_level: dict[str, Any] = {}
    within: dict[str, Any] = {}
    method_level: dict[str, Any] = {}
    missing: dict[str, list[Any]] = {}
    clip_methods = [question.methods[m] for m in question.stimulus_method.tolist()]
    for name in plan.names:
        x = plan.values[name]
        missing[name] = [question.stimuli[i] for i in np.flatnonzero(~np.isfinite(x))]
        point = correlations(x, means, x_name=name, y_name="the clip mean rating")
        clip_level[name] = {
            kind: _clip_correlation_entry(
                point[kind], None if boot is None else boot["clip"][name][kind], confidence
            )
            for kind in KINDS
        }
        within[name] = _clip_correlation_entry(
            within_method_correlation(x, means, clip_methods),
            None if boot is None else boot["within"][name],
            confidence,
        )
        for entry in [*clip_level[name].values(), within[name]]:
            entry["n_missing"] = len(missing[name])
            if not np.isfinite(x).any():
                entry["reason"] = f"no clip has {name}"
        y_m, x_m, _ = _method_level_points(question, x)
        point = correlations(
            x_m, y_m, x_name=f"the method mean {name}", y_name="the method mean rating"
        )
        method_level[name] = {
            kind: _method_correlation_entry(point[kind], kind, confidence) for kind in KINDS
        }
    clips = {
        "stimulus": question.stimuli,
        "method": clip_methods,
        "mean": [_f(v) for v in means],
        "n": [int(c) for c in n_ratings],
        **{name: [_f(v) for v in plan.values[name]] for name in plan.names},
    }
    return {
        "methods": summaries,
        "correlations": clip_level,
        "correlations_within_method": within,
        "correlations_method_level": method_level,
        "comparison": _comparison(
            question, plan, plan.compare, plan.compare_reason, means, boot, confidence
        ),
        "comparison_extra": [
            _comparison(question, plan, pair, "", means, boot, confidence) for pair in plan.extra
        ],
        "metric_missing": missing,
        "clips": clips,
    }


def _comparison(
    question: _Question,
    plan: _MetricPlan,
    pair: tuple[str, str] | None,
    reason: str,
    means: FloatArray,
    boot: dict[str, Any] | None,
    confidence: float,
) -> dict[str, Any]:
    if pair is None:
        return {"metrics": None, "reason": reason or "no pair of metrics to compare"}
    a, b = pair
    out: dict[str, Any] = {"metrics": [a, b], "level": "clip", "reason": ""}
    xa, xb = plan.values[a], plan.values[b]
    keep = np.isfinite(xa) & np.isfinite(xb) & np.isfinite(means)
    n = int(keep.sum())
    out["n"] = n
    ra = correlations(xa[keep], means[keep], x_name=a, y_name="the clip mean rating")
    rb = correlations(xb[keep], means[keep], x_name=b, y_name="the clip mean rating")
    rab = correlations(xa[keep], xb[keep], x_name=a, y_name=b)
    for key, kind in (("williams", "pearson"), ("williams_spearman", "spearman")):
        test = williams_test(_nan(ra[kind]["r"]), _nan(rb[kind]["r"]), _nan(rab[kind]["r"]), n)
        test["correlation"] = kind
        if test["t"] is None:
            reasons = [ra[kind]["reason"], rb[kind]["reason"], rab[kind]["reason"], test["reason"]]
            test["reason"] = "; ".join(dict.fromkeys(r for r in reasons if r))
        out[key] = test
    paired: dict[str, Any] = {}
    for kind in KINDS:
        diff = None
        if ra[kind]["r"] is not None and rb[kind]["r"] is not None:
            diff = ra[kind]["r"] - rb[kind]["r"]
        entry: dict[str, Any] = {
            "diff": _f(diff),
            "ci": None,
            "ci_percentile": None,
            "boot_bias": None,
            "p": None,
            "p_floor": None,
            "p_method": None,
            "n_boot_valid": 0,
            "reason": "" if diff is not None else (ra[kind]["reason"] or rb[kind]["reason"]),
        }
        if diff is not None and boot is not None:
            samples = boot["pairs"][pair][kind]
            entry.update(_shifted_ci(samples, diff, confidence, 2.0))
            if entry["ci"] is not None:
                entry.update(_boot_test(samples, entry["boot_bias"]))
        elif diff is not None:
            entry["reason"] = "no bootstrap (n_boot = 0)"
        paired[kind] = entry
    out["paired_bootstrap"] = paired
    return out


def _nan(value: float | None) -> float:
    return math.nan if value is None else value


def summarize_ratings(
    value: npt.ArrayLike,
    participant: npt.ArrayLike,
    stimulus: npt.ArrayLike | None = None,
    *,
    levels: Sequence[float] | None = None,
    n_boot: int = 2000,
    seed: Seed = 0,
    confidence: float = CONFIDENCE,
) -> dict[str, Any]:
    """Return n, mean, sd, median with CIs and the distribution of one group's ratings."""
    question = _question_from_arrays(participant, stimulus, None, value)
    plan = _MetricPlan([], {}, None)
    boot = (
        _bootstrap_question(question, plan, n_boot, seed)
        if n_boot > 0 and question.value.size
        else None
    )
    return _method_summary(
        question.value,
        question.participant,
        question.stimulus,
        None if boot is None else boot["method_mean"][:, 0],
        None if boot is None else boot["method_mean_two_way"][:, 0],
        levels,
        confidence,
    )


def question_correlations(
    participant: npt.ArrayLike,
    stimulus: npt.ArrayLike,
    method: npt.ArrayLike,
    value: npt.ArrayLike,
    stimulus_metrics: Mapping[str, npt.ArrayLike],
    *,
    metrics: Sequence[str] | None = None,
    compare: tuple[str, str] | None = DEFAULT_COMPARE,
    n_boot: int = 2000,
    seed: Seed = 0,
    confidence: float = CONFIDENCE,
) -> dict[str, Any]:
    """Return one question's correlations (clip, method level), comparison and clip means."""
    question = _question_from_arrays(participant, stimulus, method, value)
    index, columns = _parse_metrics(stimulus_metrics)
    names, pair, why, _ = _resolve_metrics(columns, metrics, compare)
    plan = _metric_plan(question, index, columns, names, pair, why)
    result = _analyse_question(
        question, plan, levels=None, n_boot=n_boot, seed=seed, confidence=confidence
    )
    result["methods"] = {_key(label): summary for label, summary in result["methods"].items()}
    return add_p_texts(result)
