"""Tests for core_model.stats.study_analysis: intervals and p-values from one model (the two-way bootstrap,
the within-method correlation, method-level tests), their agreement and their size on clustered
designs, the p-value text, and the report's added sections."""

from __future__ import annotations

import math
import re
import statistics

import numpy as np
import pytest
from scipy import stats

from core_model.stats import study_analysis as sa

N_METHODS, CLIPS, RATERS, PER_METHOD = 4, 12, 30, 4


def clustered_study(rng, *, effect=0.0, metric_offsets=None, quality=None):
    """A study whose clips are clustered by method: 4 methods × 12 clips, 30 raters each rating
    4 clips of every method. Ratings: method quality + clip effect + rater bias + noise. The
    metric: a per-method offset + noise + `effect` × the clip effect (0: no association within
    methods). Offsets and quality default to fresh random draws (methods a sample)."""
    quality = rng.standard_normal(N_METHODS) if quality is None else np.asarray(quality)
    offsets = rng.standard_normal(N_METHODS) if metric_offsets is None else metric_offsets
    method = np.repeat(np.arange(N_METHODS), CLIPS)
    clip_effect = 0.5 * rng.standard_normal(method.size)
    metric = np.asarray(offsets)[method] + rng.standard_normal(method.size) + effect * clip_effect
    bias = 0.5 * rng.standard_normal(RATERS)
    participant, stimulus = [], []
    for p in range(RATERS):
        for m in range(N_METHODS):
            picks = m * CLIPS + rng.choice(CLIPS, PER_METHOD, replace=False)
            participant += [p] * PER_METHOD
            stimulus += picks.tolist()
    participant, stimulus = np.array(participant), np.array(stimulus)
    latent = quality[method] + clip_effect
    value = np.clip(
        np.rint(
            3 + latent[stimulus] + bias[participant] + 0.8 * rng.standard_normal(stimulus.size)
        ),
        1,
        5,
    )
    return participant, stimulus, method[stimulus], value, metric


def analyse(data, *, n_boot, seed, compare=None):
    participant, stimulus, method, value, metric = data
    columns = {"stimulus": np.arange(metric.size), "x": metric}
    if compare:
        columns["z"] = np.random.default_rng(seed).normal(size=metric.size)
    return sa.question_correlations(
        participant,
        stimulus,
        method,
        value,
        columns,
        compare=("x", "z") if compare else None,
        n_boot=n_boot,
        seed=seed,
    )


def excludes_zero(ci) -> bool:
    return ci[0] > 0 or ci[1] < 0


def bootstrap_entries(result):
    """Every entry with a bootstrap interval and p: clip level, within method, paired Δ."""
    for kinds in result["correlations"].values():
        yield from kinds.values()
    yield from result["correlations_within_method"].values()
    if result["comparison"].get("paired_bootstrap"):
        yield from result["comparison"]["paired_bootstrap"].values()


# --------------------------------------------------------------------------------------------
# The p-value text
# --------------------------------------------------------------------------------------------


def test_format_p_never_prints_zero():
    assert sa.format_p(None) == "—" and sa.format_p(math.nan) == "—"
    assert sa.format_p(0.0) == "< 0.001" and sa.format_p(3e-12) == "< 0.001"
    assert sa.format_p(0.000999) == "< 0.001" and sa.format_p(0.001) == "0.001"
    assert sa.format_p(0.04712) == "0.047" and sa.format_p(1.0) == "1.000"
    # A bootstrap p no resample reached: at most the floor 2/(B + 1).
    assert sa.format_p(2 / 1001, floor=2 / 1001) == "≤ 0.002"
    assert sa.format_p(2 / 2001, floor=2 / 2001) == "< 0.001"
    assert sa.format_p(0.3, floor=2 / 1001) == "0.300"


def test_every_p_in_a_report_has_its_text():
    ratings, metrics, attention = sa.synthetic_study(
        n_methods=4, clips_per_method=10, n_participants=30, clips_per_participant=8, seed=2
    )
    report = sa.study_report(ratings, metrics, n_boot=200, seed=0, attention=attention)
    texts = []

    def walk(node):
        if isinstance(node, dict):
            for key in ("p", "p_holm", "p_one_sided", "p_independent"):
                if key in node:
                    floor = node.get("p_floor") if key == "p" else None
                    assert node[f"{key}_text"] == sa.format_p(node[key], floor=floor)
                    texts.append(node[f"{key}_text"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(report)
    assert len(texts) > 50
    pattern = re.compile(r"^(—|< 0\.001|≤ 0\.\d{3}|[01]\.\d{3})$")
    assert all(pattern.match(t) and t != "0.000" for t in texts), set(texts)


# --------------------------------------------------------------------------------------------
# The bootstrap p against an independent loop
# --------------------------------------------------------------------------------------------


def _loop_replicates(data, n_boot, seed):
    """Pooled and within-method Pearson r per replicate, one replicate at a time with plain
    Python (clip means from the drawn raters, clips repeated as drawn)."""
    participant, stimulus, method, value, metric = data
    n_clips = metric.size
    strata = np.repeat(np.arange(N_METHODS), CLIPS)
    pidx, sidx = sa.draw_resamples(RATERS, strata, n_boot, seed)
    pooled, within = [], []
    for b in range(n_boot):
        raters = np.bincount(pidx[b], minlength=RATERS)
        num, den = [0.0] * n_clips, [0.0] * n_clips
        for p, s, v in zip(participant, stimulus, value, strict=True):
            num[s] += raters[p] * v
            den[s] += raters[p]
        xs, ys, ms = [], [], []
        for s in sidx[b]:
            if den[s] > 0:
                xs.append(metric[s])
                ys.append(num[s] / den[s])
                ms.append(s // CLIPS)
        pooled.append(stats.pearsonr(xs, ys).statistic)
        xc, yc = list(xs), list(ys)
        for m in set(ms):
            rows = [i for i, mm in enumerate(ms) if mm == m]
            mx = sum(xs[i] for i in rows) / len(rows)
            my = sum(ys[i] for i in rows) / len(rows)
            for i in rows:
                xc[i], yc[i] = xs[i] - mx, ys[i] - my
        within.append(
            sum(a * b for a, b in zip(xc, yc, strict=True))
            / math.sqrt(sum(a * a for a in xc) * sum(b * b for b in yc))
        )
    return np.array(pooled), np.array(within)


def _loop_test(replicates, estimate):
    """The bias-shifted percentile interval and the two-sided p that inverts it, by hand."""
    bias = replicates.mean() - estimate
    centred = replicates - bias
    below = sum(1 for t in centred if t <= 0)
    above = sum(1 for t in centred if t >= 0)
    p = min(1.0, 2 * (1 + min(below, above)) / (1 + len(centred)))
    lo, hi = np.quantile(replicates, [0.025, 0.975])
    return [max(-1.0, lo - bias), min(1.0, hi - bias)], p


@pytest.mark.parametrize("effect", [0.0, 1.5])
def test_bootstrap_p_and_interval_match_a_loop(effect):
    data = clustered_study(np.random.default_rng(4), effect=effect)
    n_boot = 300
    result = analyse(data, n_boot=n_boot, seed=9)
    pooled, within = _loop_replicates(data, n_boot, seed=9)
    for entry, replicates in (
        (result["correlations"]["x"]["pearson"], pooled),
        (result["correlations_within_method"]["x"], within),
    ):
        ci, p = _loop_test(replicates, entry["r"])
        assert entry["ci"] == pytest.approx(ci, abs=1e-9)
        assert entry["p"] == pytest.approx(p, abs=1e-12)
        assert entry["p_floor"] == pytest.approx(2 / (n_boot + 1))
        assert entry["p_method"].startswith(f"two-way bootstrap, {n_boot} resamples")


def test_within_method_correlation_matches_a_loop():
    rng = np.random.default_rng(3)
    method = np.repeat(["a", "b", "c"], [5, 7, 4])
    x = rng.normal(size=16) + (method == "b") * 3
    y = 0.5 * x + rng.normal(size=16) - (method == "c") * 2
    x[2] = np.nan  # one clip without the metric
    got = sa.within_method_correlation(x, y, method)
    keep = ~np.isnan(x)
    xs, ys, ms = x[keep], y[keep], method[keep]
    xc, yc = [], []
    for m in ("a", "b", "c"):
        rows = [i for i in range(xs.size) if ms[i] == m]
        mx, my = sum(xs[rows]) / len(rows), sum(ys[rows]) / len(rows)
        xc += [xs[i] - mx for i in rows]
        yc += [ys[i] - my for i in rows]
    r = sum(a * b for a, b in zip(xc, yc, strict=True)) / math.sqrt(
        sum(a * a for a in xc) * sum(b * b for b in yc)
    )
    df = 15 - 3 - 1
    t = r * math.sqrt(df / (1 - r * r))
    assert got["r"] == pytest.approx(r, abs=1e-12)
    assert got["n"] == 15 and got["n_methods"] == 3 and got["df"] == df
    assert got["p"] == pytest.approx(2 * stats.t.sf(abs(t), df), rel=1e-10)
    few = sa.within_method_correlation([1, 2, 3], [1, 3, 2], ["a", "b", "b"])
    assert few["r"] is None and "more clips than methods" in few["reason"]


# --------------------------------------------------------------------------------------------
# Interval ⇔ p, and the size of the tests on clustered designs
# --------------------------------------------------------------------------------------------


def test_interval_excludes_zero_exactly_when_p_is_below_alpha():
    # p < 0.05 ⇒ the interval excludes 0; the converse up to the +1 of the p (≤ 4/(B + 1)).
    n_boot, seen = 200, {"excludes": 0, "includes": 0}
    slack = 4 / (n_boot + 1)
    for i, effect in enumerate([0.0, 0.0, 0.5, 1.0, 1.5, 2.0] * 4):
        result = analyse(
            clustered_study(np.random.default_rng(100 + i), effect=effect),
            n_boot=n_boot,
            seed=i,
            compare=True,
        )
        for entry in bootstrap_entries(result):
            if entry["ci"] is None:
                continue
            if entry["p"] < 0.05:
                assert excludes_zero(entry["ci"]), entry
            if excludes_zero(entry["ci"]):
                assert entry["p"] < 0.05 + slack, entry
                seen["excludes"] += 1
            else:
                assert entry["p"] >= 0.05, entry
                seen["includes"] += 1
    assert min(seen.values()) > 20  # both outcomes were exercised


def _rejections(datasets, key, n_boot=200):
    hits = defined = 0
    for i, data in enumerate(datasets):
        result = analyse(data, n_boot=n_boot, seed=i)
        entry = (
            result["correlations_within_method"]["x"]
            if key == "within"
            else result["correlations"]["x"]["pearson"]
        )
        if entry["p"] is not None:
            defined += 1
            hits += entry["p"] < 0.05
    return hits / defined


@pytest.mark.slow
def test_within_method_test_keeps_its_size_when_methods_are_a_sample():
    # No association within methods; each study draws fresh method offsets for the metric and
    # the ratings, so the 4 method points line up by chance. The within-method test stays at α
    # (binomial margin for 120 studies); the pooled clip-level correlation, which holds the
    # methods fixed, rejects far more often — which is what its stated model says.
    rng = np.random.default_rng(17)
    datasets = [clustered_study(rng) for _ in range(120)]
    assert _rejections(datasets, "within") <= 0.05 + 2 * math.sqrt(0.05 * 0.95 / 120)
    assert _rejections(datasets, "pooled") > 0.2


@pytest.mark.slow
def test_pooled_test_keeps_its_size_when_the_methods_are_fixed_and_unrelated():
    # Fixed methods whose quality and metric offsets are orthogonal: the pooled ρ is 0.
    rng = np.random.default_rng(23)
    fixed = {"quality": [-1.0, 1.0, -1.0, 1.0], "metric_offsets": [-1.0, -1.0, 1.0, 1.0]}
    datasets = [clustered_study(rng, **fixed) for _ in range(120)]
    assert _rejections(datasets, "pooled") <= 0.05 + 2 * math.sqrt(0.05 * 0.95 / 120)


def test_a_planted_within_method_effect_is_found():
    rng = np.random.default_rng(29)
    datasets = [clustered_study(rng, effect=1.5) for _ in range(40)]
    assert _rejections(datasets, "within") > 0.6


# --------------------------------------------------------------------------------------------
# Method level: an interval only where n allows one
# --------------------------------------------------------------------------------------------


def test_method_level_has_no_interval_for_four_methods():
    result = analyse(clustered_study(np.random.default_rng(5)), n_boot=100, seed=0)
    for kind, entry in result["correlations_method_level"]["x"].items():
        assert entry["n"] == 4 and entry["ci"] is None
        assert entry["reason"] == "4 methods: too few for an interval (smallest possible p 0.083)"
        assert entry["p_method"] == "exact permutation (24 orderings)", kind


def test_method_level_fisher_interval_and_p_from_ten_methods():
    rng = np.random.default_rng(6)
    n_methods = 12
    clip_method = np.repeat(np.arange(n_methods), 3)
    metric = np.linspace(0, 1, n_methods)[clip_method] + 0.3 * rng.normal(size=clip_method.size)
    participant = np.tile(np.arange(5), clip_method.size)
    stimulus = np.repeat(np.arange(clip_method.size), 5)
    value = np.clip(np.rint(2 + 2 * metric[stimulus] + rng.normal(size=stimulus.size)), 1, 5)
    result = sa.question_correlations(
        participant,
        stimulus,
        clip_method[stimulus],
        value,
        {"stimulus": np.arange(clip_method.size), "x": metric},
        compare=None,
        n_boot=0,
    )
    entry = result["correlations_method_level"]["x"]["pearson"]
    x = [metric[clip_method == m].mean() for m in range(n_methods)]
    y = [value[clip_method[stimulus] == m].mean() for m in range(n_methods)]
    r = stats.pearsonr(x, y).statistic
    half = 1.959963984540054 / math.sqrt(n_methods - 3)
    assert entry["r"] == pytest.approx(r)
    assert entry["ci"] == pytest.approx(
        [math.tanh(math.atanh(r) - half), math.tanh(math.atanh(r) + half)]
    )
    assert entry["p"] == pytest.approx(
        2 * stats.norm.sf(abs(math.atanh(r)) * math.sqrt(n_methods - 3))
    )
    assert (entry["p"] < 0.05) == excludes_zero(entry["ci"])


# --------------------------------------------------------------------------------------------
# The report's added sections
# --------------------------------------------------------------------------------------------


def test_extra_comparisons_and_clips_without_a_metric():
    ratings, metrics, _ = sa.synthetic_study(
        n_methods=3, clips_per_method=8, n_participants=20, clips_per_participant=6, seed=4
    )
    metrics["srgr_beat"] = [2 * v for v in metrics["srgr"]]
    metrics["srgr"][5] = float("nan")  # a window without semantic weight
    report = sa.study_report(
        ratings,
        metrics,
        n_boot=100,
        extra_compare=[("srgr_beat", "l1div"), ("nope", "l1div")],
    )
    q = report["questions"][0]
    assert report["metric_missing"][q]["srgr"] == [metrics["stimulus"][5]]
    assert report["metric_missing"][q]["srgr_beat"] == []
    assert report["correlations"][q]["srgr"]["pearson"]["n_missing"] == 1
    assert report["correlations"][q]["srgr"]["pearson"]["n"] == 23
    main, (beat, lacking) = report["comparison"][q], report["comparison_extra"][q]
    assert main["metrics"] == ["srgr", "l1div"] and main["n"] == 23
    assert beat["metrics"] == ["srgr_beat", "l1div"] and beat["n"] == 24
    assert beat["paired_bootstrap"]["pearson"]["p"] is not None
    assert lacking["metrics"] is None and "nope" in lacking["reason"]
    assert report["settings"]["extra_compare"] == [["srgr_beat", "l1div"]]
    assert set(report["settings"]["models"]) >= {"clip_level", "within_method", "method_level"}


def test_pairwise_rows_name_their_statistic():
    participant = [f"p{i}" for i in range(8) for _ in range(2)]
    method = ["A", "B"] * 8
    value = [4, 2, 5, 3, 3, 3, 4, 1, 5, 2, 2, 3, 4, 2, 5, 1]
    (pair,) = sa.compare_methods(participant, method, value)
    a, b = np.array(value[0::2], float), np.array(value[1::2], float)
    assert pair["test"] == "wilcoxon" and pair["n_pairs"] == 8
    d = (a - b)[a != b]
    ranks = stats.rankdata(np.abs(d))
    assert pair["statistic"] == min(ranks[d > 0].sum(), ranks[d < 0].sum())
    assert pair["statistic_name"].startswith("W = min(T+, T−)")


def test_duration_summary_matches_statistics():
    minutes = [12.0, 7.5, 30.25, 9.0, 15.0, 11.0, float("nan")]
    got = sa.duration_summary(minutes)
    finite = [m for m in minutes if m == m]
    q1, median, q3 = statistics.quantiles(finite, n=4, method="inclusive")
    assert got["n"] == 6 and got["median"] == pytest.approx(median)
    assert got["iqr"] == pytest.approx([q1, q3]) and got["range"] == [7.5, 30.25]
    assert sa.duration_summary([]) == {"n": 0, "median": None, "iqr": None, "range": None}
