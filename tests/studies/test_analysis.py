"""Tests for core_model.stats.study_analysis: hand-computed examples, scipy/statsmodels cross-checks, the
two-way bootstrap (reproducibility, equivalence with repeated data, coverage) and the report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from core_model.stats import study_analysis as sa


def small_study(**overrides):
    params = dict(
        n_methods=4,
        clips_per_method=15,
        n_participants=40,
        clips_per_participant=8,
        seed=3,
    )
    params.update(overrides)
    return sa.synthetic_study(**params)


# --------------------------------------------------------------------------------------------
# Descriptives
# --------------------------------------------------------------------------------------------


def test_likert_distribution_counts_every_point_and_fractions():
    d = sa.likert_distribution([1, 2, 2, 5])
    assert d["levels"] == [1, 2, 3, 4, 5]
    assert d["counts"] == [1, 2, 0, 0, 1]
    assert d["fractions"] == [0.25, 0.5, 0.0, 0.0, 0.25]
    assert d["other"] == 0
    seven = sa.likert_distribution([2, 2, 8], levels=range(1, 8))
    assert seven["counts"] == [0, 2, 0, 0, 0, 0, 0] and seven["other"] == 1
    assert sa.likert_distribution([])["fractions"] is None


def test_summary_mean_median_and_t_interval_by_hand():
    s = sa.summarize_ratings([1, 2, 3, 4, 5], ["a", "b", "c", "d", "e"], n_boot=0)
    assert s["n"] == 5 and s["mean"] == 3.0 and s["median"] == 3.0
    assert s["sd"] == pytest.approx(math.sqrt(2.5))
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)  # t(0.975, 4)
    assert s["ci_t"] == pytest.approx([3 - half, 3 + half])
    # 5 values cannot give a 95 % order-statistic interval: P(Bin(5, ½) = 0) = 1/32 > 0.025.
    assert s["median_ci"] is None and "median" in s["reason"]


def test_median_interval_uses_binomial_order_statistics():
    values = [7, 1, 9, 3, 5, 2, 8, 4, 6, 10]
    s = sa.summarize_ratings(values, list(range(10)), n_boot=0)
    # n = 10: P(Bin ≤ 1) = 11/1024 ≤ 0.025 < P(Bin ≤ 2) = 56/1024, so [x(2), x(9)].
    assert s["median_ci"] == [2.0, 9.0]


def test_participant_bootstrap_by_hand():
    # Two raters, each constant: a resample's mean is 1, 2 or 3 with probability ¼, ½, ¼.
    s = sa.summarize_ratings([1, 1, 1, 3, 3, 3], ["p", "p", "p", "q", "q", "q"], n_boot=4000)
    assert s["mean"] == 2.0
    assert s["ci"] == [1.0, 3.0]
    half = 2.570581835636314 * math.sqrt(1.2) / math.sqrt(6)  # t(0.975, 5)·sd/√n
    assert s["ci_t"] == pytest.approx([2 - half, 2 + half])
    one = sa.summarize_ratings([2, 4], ["p", "p"], n_boot=100)
    assert one["ci"] is None and "2 participants" in one["reason"]


# --------------------------------------------------------------------------------------------
# Correlations and exact p-values
# --------------------------------------------------------------------------------------------


def test_correlations_tiny_example_by_hand():
    c = sa.correlations([1, 2, 3, 4], [1, 3, 2, 4])
    assert c["pearson"]["r"] == pytest.approx(0.8)
    assert c["spearman"]["r"] == pytest.approx(0.8)
    assert c["kendall"]["r"] == pytest.approx(2 / 3)
    # Of the 24 orderings, 4 reach S ≥ 4 (τ ≥ 2/3) and 4 reach Σd² ≤ 2 (ρ ≥ 0.8): p = 2·4/24.
    for kind in sa.KINDS:
        assert c[kind]["p"] == pytest.approx(1 / 3)
        assert c[kind]["p_method"].startswith("exact permutation (24")


def test_exact_pvalues_match_scipy_permutation_and_exact_kendall():
    rng = np.random.default_rng(0)
    exhaustive = stats.PermutationMethod(n_resamples=np.inf)
    for n in (5, 6, 7):
        x, y = rng.normal(size=n), rng.normal(size=n) + 0.5 * np.arange(n)
        ours = sa.correlations(x, y)
        assert ours["pearson"]["p"] == pytest.approx(
            stats.pearsonr(x, y, method=exhaustive).pvalue, rel=1e-12
        )
        # scipy 1.17's spearmanr has no `method`: Spearman's ρ is Pearson's r of the ranks.
        rx, ry = stats.rankdata(x), stats.rankdata(y)
        assert ours["spearman"]["p"] == pytest.approx(
            stats.pearsonr(rx, ry, method=exhaustive).pvalue, rel=1e-12
        )
        assert ours["kendall"]["p"] == pytest.approx(
            stats.kendalltau(x, y, method="exact").pvalue, rel=1e-12
        )


def test_exact_kendall_with_ties_matches_scipy_permutation_test():
    x = np.array([1.0, 2, 2, 3, 4, 4])
    y = np.array([2.0, 1, 3, 3, 5, 4])
    ours = sa.exact_permutation_pvalues(x, y)["kendall"]
    # One sample permuted (x fixed): 6! orderings; passing (x, y) would permute both.
    ref = stats.permutation_test(
        (y,),
        lambda b: stats.kendalltau(x, b).statistic,
        permutation_type="pairings",
        n_resamples=np.inf,
        vectorized=False,
    ).pvalue
    assert ours == pytest.approx(ref, rel=1e-12)


def test_large_n_correlations_match_scipy():
    rng = np.random.default_rng(1)
    x = rng.normal(size=40)
    y = 0.4 * x + rng.normal(size=40)
    ours = sa.correlations(x, y)
    assert ours["pearson"]["r"] == pytest.approx(stats.pearsonr(x, y).statistic)
    assert ours["pearson"]["p"] == pytest.approx(stats.pearsonr(x, y).pvalue)
    assert ours["spearman"]["p"] == pytest.approx(stats.spearmanr(x, y).pvalue)
    assert ours["kendall"]["p"] == pytest.approx(stats.kendalltau(x, y).pvalue)
    tied = np.round(y)
    assert sa.correlations(x, tied)["kendall"]["p"] == pytest.approx(
        stats.kendalltau(x, tied).pvalue
    )


def test_degenerate_correlations_have_reasons():
    assert sa.correlations([1, 2], [3, 4])["pearson"]["reason"].startswith("fewer than 3")
    const = sa.correlations([1, 2, 3, 4], [2, 2, 2, 2], y_name="ratings")
    assert const["kendall"]["r"] is None and const["kendall"]["reason"] == "ratings is constant"
    nan = sa.correlations([1, np.nan, 3, 4, 5], [1, 2, 3, 5, 4])
    assert nan["spearman"]["n"] == 4


def test_weighted_correlations_equal_scipy_on_repeated_data():
    rng = np.random.default_rng(2)
    n = 12
    x = np.round(rng.normal(size=n), 1)
    x[3] = x[5]  # a tie in x
    y = np.round(rng.normal(size=(6, n)), 1)
    y[:, 0] = y[:, 1]  # ties in y
    w = rng.integers(0, 4, size=(6, n)).astype(float)
    w[:, :3] = np.maximum(w[:, :3], 1)
    got = sa.weighted_correlations(x, y, w)
    for row in range(6):
        rep = np.repeat(np.arange(n), w[row].astype(int))
        xs, ys = x[rep], y[row][rep]
        assert got["pearson"][row] == pytest.approx(stats.pearsonr(xs, ys).statistic, abs=1e-12)
        assert got["spearman"][row] == pytest.approx(stats.spearmanr(xs, ys).statistic, abs=1e-12)
        assert got["kendall"][row] == pytest.approx(stats.kendalltau(xs, ys).statistic, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 4), st.integers(0, 4), st.integers(0, 3)), min_size=3, max_size=9
    )
)
def test_weighted_correlations_property_repeated_data(rows):
    x, y, w = (np.array(col, dtype=float) for col in zip(*rows, strict=True))
    got = sa.weighted_correlations(x, y[None, :], w[None, :])
    rep = np.repeat(np.arange(x.size), w.astype(int))
    xs, ys = x[rep], y[rep]
    if np.unique(rep).size < 3 or np.ptp(xs) == 0 or np.ptp(ys) == 0:
        assert all(np.isnan(got[kind][0]) for kind in sa.KINDS)
        return
    assert got["pearson"][0] == pytest.approx(stats.pearsonr(xs, ys).statistic, abs=1e-12)
    assert got["spearman"][0] == pytest.approx(stats.spearmanr(xs, ys).statistic, abs=1e-12)
    assert got["kendall"][0] == pytest.approx(stats.kendalltau(xs, ys).statistic, abs=1e-12)


def test_weighted_correlations_are_scale_invariant_in_the_weights():
    # Large weights switch the Kendall kernel to float64; scaling weights changes none of r, ρ, τ-b.
    rng = np.random.default_rng(8)
    x, y = rng.normal(size=50), np.round(rng.normal(size=(3, 50)), 1)
    w = rng.integers(1, 4, size=(3, 50)).astype(float)
    small, large = sa.weighted_correlations(x, y, w), sa.weighted_correlations(x, y, w * 1e6)
    for kind in sa.KINDS:
        assert large[kind] == pytest.approx(small[kind], abs=1e-9)


def test_weighted_correlations_undefined_rows():
    got = sa.weighted_correlations(
        [1, 2, 3, 4], [[1, 1, 1, 1], [1, 2, 3, 4]], [[1, 1, 1, 1], [5, 5, 0, 0]]
    )
    for kind in sa.KINDS:
        assert np.isnan(got[kind]).all()  # constant y; only two distinct units


# --------------------------------------------------------------------------------------------
# Williams' test
# --------------------------------------------------------------------------------------------


def test_williams_matches_howell_worked_example():
    # Howell, Statistical Methods for Psychology (6th ed., p. 262): r12 = .80, r13 = .72,
    # r23 = .89, N = 26 → t(23) = 1.361, two-sided p = .187.
    w = sa.williams_test(0.80, 0.72, 0.89, 26)
    assert w["df"] == 23
    assert round(w["t"], 3) == 1.361
    assert round(w["p"], 3) == 0.187
    assert w["p_one_sided"] == pytest.approx(w["p"] / 2)


def test_williams_matches_nlp_williams_example():
    # Graham & Baldwin's nlp-williams README: r12 .65, r13 .55, r23 .3, n 50 → one-sided p.
    w = sa.williams_test(0.65, 0.55, 0.3, 50)
    assert w["p_one_sided"] == pytest.approx(0.20928617286753592, rel=1e-9)


def test_williams_degenerate_and_symmetric():
    assert sa.williams_test(0.5, 0.4, 0.3, 3)["t"] is None
    assert "undefined" in sa.williams_test(None, 0.4, 0.3, 30)["reason"]
    a, b = sa.williams_test(0.6, 0.3, 0.2, 40), sa.williams_test(0.3, 0.6, 0.2, 40)
    assert a["t"] == pytest.approx(-b["t"]) and a["p"] == pytest.approx(b["p"])
    assert sa.williams_test(0.5, 0.5, 0.1, 30)["p"] == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# Pairwise comparisons, Holm, effect sizes
# --------------------------------------------------------------------------------------------


def test_holm_by_hand_and_keeps_none():
    assert sa.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert sa.holm([0.02, None, 0.5]) == [pytest.approx(0.04), None, pytest.approx(0.5)]
    assert sa.holm([]) == []


def test_holm_matches_statsmodels():
    multitest = pytest.importorskip("statsmodels.stats.multitest")
    rng = np.random.default_rng(4)
    for m in (1, 2, 7, 15):
        p = rng.uniform(0, 0.2, size=m)
        p[0] = p[-1]  # a tie
        expected = multitest.multipletests(p, method="holm")[1]
        assert sa.holm(list(p)) == pytest.approx(list(expected), rel=1e-12)


def test_rank_biserial_by_hand():
    assert sa.rank_biserial([2, 3, 1, 5], [1, 1, 4, 5], paired=True) == pytest.approx(0.0)
    assert sa.rank_biserial([2, 3, 4, 0.5], [1, 1, 1, 1], paired=True) == pytest.approx(0.8)
    assert sa.rank_biserial([3, 4], [1, 2], paired=False) == 1.0
    assert sa.rank_biserial([1, 3], [2, 2], paired=False) == 0.0
    assert sa.rank_biserial([1, 1], [1, 1], paired=True) is None


def _long(means_by_participant):
    participant, method, value = [], [], []
    for pid, per_method in means_by_participant.items():
        for label, values in per_method.items():
            for v in values:
                participant.append(pid)
                method.append(label)
                value.append(v)
    return participant, method, value


def test_paired_design_uses_wilcoxon_on_participant_means():
    rng = np.random.default_rng(5)
    data = {
        f"p{i}": {"A": rng.integers(1, 6, 3).tolist(), "B": rng.integers(2, 6, 2).tolist()}
        for i in range(30)
    }
    participant, method, value = _long(data)
    (pair,) = sa.compare_methods(participant, method, value)
    assert pair["test"] == "wilcoxon" and pair["n_pairs"] == 30
    a = np.array([np.mean(d["A"]) for d in data.values()])
    b = np.array([np.mean(d["B"]) for d in data.values()])
    ref = stats.wilcoxon(a, b)
    assert pair["p"] == pytest.approx(ref.pvalue) and pair["statistic"] == ref.statistic
    assert pair["rank_biserial"] == pytest.approx(sa.rank_biserial(a, b, paired=True))
    assert pair["p_holm"] == pair["p"]  # one pair: Holm changes nothing


def test_small_paired_design_with_ties_uses_exact_permutation():
    participant, method, value = _long(
        {
            f"p{i}": {"A": [a], "B": [b]}
            for i, (a, b) in enumerate([(3, 1), (4, 2), (5, 3), (2, 2), (4, 1), (3, 2)])
        }
    )
    (pair,) = sa.compare_methods(participant, method, value)
    a, b = np.array([3, 4, 5, 2, 4, 3.0]), np.array([1, 2, 3, 2, 1, 2.0])
    assert pair["p"] == pytest.approx(stats.wilcoxon(a, b).pvalue)
    assert pair["p_method"].startswith("exact permutation")


def test_between_design_uses_mann_whitney_and_holm_across_pairs():
    rng = np.random.default_rng(6)
    data = {}
    for i in range(45):
        label = "ABC"[i % 3]
        shift = {"A": 0, "B": 1, "C": 1}[label]
        data[f"p{i}"] = {label: np.clip(rng.integers(1, 5, 4) + shift, 1, 5).tolist()}
    participant, method, value = _long(data)
    pairs = sa.compare_methods(participant, method, value)
    assert [(p["a"], p["b"]) for p in pairs] == [("A", "B"), ("A", "C"), ("B", "C")]
    means = {lab: [np.mean(d[lab]) for d in data.values() if lab in d] for lab in "ABC"}
    for pair in pairs:
        assert pair["test"] == "mannwhitney" and pair["note"] == ""
        ref = stats.mannwhitneyu(means[pair["a"]], means[pair["b"]])
        assert pair["p"] == pytest.approx(ref.pvalue)
        assert pair["rank_biserial"] == pytest.approx(
            2 * ref.statistic / (len(means[pair["a"]]) * len(means[pair["b"]])) - 1
        )
    assert [p["p_holm"] for p in pairs] == pytest.approx(sa.holm([p["p"] for p in pairs]))


def test_partial_overlap_switches_to_mann_whitney_unless_allowed():
    data = {f"p{i}": {"A": [3 + i % 2], "B": [2 + i % 3]} for i in range(10)}
    data["solo"] = {"A": [5]}
    participant, method, value = _long(data)
    (strict,) = sa.compare_methods(participant, method, value)
    assert strict["test"] == "mannwhitney" and "overlap" in strict["note"]
    (loose,) = sa.compare_methods(participant, method, value, paired_min_overlap=0.9)
    assert loose["test"] == "wilcoxon" and loose["n_pairs"] == 10 and loose["n_dropped"] == 1


def test_pairwise_degenerate_cases():
    (same,) = sa.compare_methods(["a", "a", "b", "b"], ["A", "B", "A", "B"], [3, 3, 2, 2])
    assert same["p"] is None and same["rank_biserial"] == 0.0 and "zero" in same["reason"]
    assert sa.compare_methods(["a", "b"], ["A", "A"], [1, 2]) == []


# --------------------------------------------------------------------------------------------
# Reliability and exclusions
# --------------------------------------------------------------------------------------------


def test_reliability_matches_krippendorff_package_and_averages_repeats():
    kr = pytest.importorskip("krippendorff")
    rng = np.random.default_rng(7)
    truth = rng.integers(1, 6, 30)
    participant, stimulus, value = [], [], []
    matrix = np.full((6, 30), np.nan)
    for r in range(6):
        for s in rng.choice(30, 18, replace=False):
            v = int(np.clip(truth[s] + rng.integers(-1, 2), 1, 5))
            participant.append(r)
            stimulus.append(int(s))
            value.append(v)
            matrix[r, s] = v
    got = sa.rater_reliability(participant, stimulus, value)
    for level in ("ordinal", "interval"):
        ref = kr.alpha(reliability_data=matrix, level_of_measurement=level)
        assert got[f"alpha_{level}"] == pytest.approx(ref, abs=1e-9)
    perfect = sa.rater_reliability([0, 0, 1, 1, 1], [0, 1, 0, 1, 1], [1, 5, 1, 5, 5])
    assert perfect["alpha_interval"] == pytest.approx(1.0)
    single = sa.rater_reliability([0, 0], [0, 1], [1, 2])
    assert single["alpha_ordinal"] is None and single["reason"]


def test_attention_exclusions():
    out = sa.attention_exclusions(
        ["a", "a", "a", "b", "b", "c", "c", "c", "c"],
        [False, False, True, True, False, False, False, False, True],
    )
    assert [e["participant"] for e in out] == ["a", "c"]
    assert out[1]["failures"] == 3 and out[1]["checks"] == 4
    assert "3 of 4" in out[1]["reason"]
    strict = sa.attention_exclusions(["a", "b"], [False, True], max_failures=1)
    assert [e["participant"] for e in strict] == ["a"]
    with pytest.raises(ValueError):
        sa.attention_exclusions(["a"], [True], max_failures=0)


# --------------------------------------------------------------------------------------------
# The two-way bootstrap
# --------------------------------------------------------------------------------------------


def test_draw_resamples_are_stratified_and_seeded():
    strata = np.array([0, 0, 0, 1, 1, 2])
    p1, s1 = sa.draw_resamples(5, strata, 50, seed=9)
    p2, s2 = sa.draw_resamples(5, strata, 50, seed=9)
    assert np.array_equal(p1, p2) and np.array_equal(s1, s2)
    assert p1.shape == (50, 5) and p1.max() < 5
    assert (strata[s1] == np.sort(strata)).all()  # each row keeps every method's clip count


def test_bootstrap_intervals_reproducible_with_seed():
    ratings, metrics, _ = small_study()
    a = sa.study_report(ratings, metrics, n_boot=300, seed=11)
    b = sa.study_report(ratings, metrics, n_boot=300, seed=11)
    c = sa.study_report(ratings, metrics, n_boot=300, seed=12)
    assert json.dumps(a) == json.dumps(b)
    q = a["questions"][0]
    assert (
        a["correlations"][q]["srgr"]["spearman"]["ci"]
        != c["correlations"][q]["srgr"]["spearman"]["ci"]
    )
    # Keyed by question label: asking for one question does not change its resamples.
    only = sa.study_report(ratings, metrics, n_boot=300, seed=11, questions=[q])
    assert only["correlations"][q] == a["correlations"][q]


def _simulated_clips(rng, n_clips, k, rho, rater_sd=0.5, noise_sd=1.0):
    """Each clip rated by k raters (cyclic design); true r of the metric with k-rater means."""
    latent = rng.standard_normal(n_clips)
    metric = rho * latent + math.sqrt(1 - rho**2) * rng.standard_normal(n_clips)
    bias = rater_sd * rng.standard_normal(n_clips)
    stimulus = np.repeat(np.arange(n_clips), k)
    participant = (stimulus + 7 * np.tile(np.arange(k), n_clips)) % n_clips
    value = latent[stimulus] + bias[participant] + noise_sd * rng.standard_normal(stimulus.size)
    true_r = rho / math.sqrt(1 + (rater_sd**2 + noise_sd**2) / k)
    return participant, stimulus, value, metric, true_r


@pytest.mark.slow
def test_two_way_bootstrap_covers_the_true_correlation():
    rng = np.random.default_rng(13)
    covered = {"pearson": 0, "spearman": 0}
    widths = []
    datasets = 200
    for i in range(datasets):
        participant, stimulus, value, metric, true_r = _simulated_clips(rng, 30, 4, 0.6)
        truth = {"pearson": true_r, "spearman": 6 / math.pi * math.asin(true_r / 2)}
        res = sa.question_correlations(
            participant,
            stimulus,
            stimulus % 3,
            value,
            {"stimulus": np.arange(30), "m": metric},
            compare=None,
            n_boot=150,
            seed=i,
        )
        for kind in covered:
            lo, hi = res["correlations"]["m"][kind]["ci"]
            covered[kind] += lo <= truth[kind] <= hi
        widths.append(hi - lo)
    for kind, hits in covered.items():
        assert 0.88 <= hits / datasets <= 1.0, (kind, hits)
    assert np.mean(widths) < 0.75  # not covering by being uninformative


def test_bias_adjustment_recentres_attenuated_replicates():
    # Many clips and a strong correlation: duplicated raters attenuate every replicate (bias
    # ≈ −0.05 here against a width of ≈ 0.18); the adjusted interval is re-centred on r.
    rng = np.random.default_rng(0)
    participant, stimulus, value, metric, _ = _simulated_clips(rng, 150, 3, 0.85, noise_sd=0.7)
    res = sa.question_correlations(
        participant,
        stimulus,
        stimulus % 5,
        value,
        {"stimulus": np.arange(150), "m": metric},
        compare=None,
        n_boot=200,
        seed=0,
    )
    entry = res["correlations"]["m"]["pearson"]
    assert entry["boot_bias"] < -0.02
    (lo, hi), (plo, phi) = entry["ci"], entry["ci_percentile"]
    assert lo < entry["r"] < hi
    assert abs((lo + hi) / 2 - entry["r"]) < abs((plo + phi) / 2 - entry["r"])
    assert hi - lo == pytest.approx(phi - plo)


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def synthetic_report():
    ratings, metrics, attention = sa.synthetic_study(
        n_methods=5,
        clips_per_method=24,
        n_participants=60,
        clips_per_participant=10,
        attention_failures=3,
        seed=21,
    )
    return ratings, sa.study_report(ratings, metrics, n_boot=400, seed=1, attention=attention)


def test_report_is_json_and_has_the_documented_keys(synthetic_report):
    _, report = synthetic_report
    json.dumps(report, allow_nan=False)
    q = report["questions"][0]
    for label in report["method_labels"]:
        summary = report["methods"][label][q]
        for key in ("n", "mean", "median", "ci", "ci_t", "ci_two_way", "median_ci", "distribution"):
            assert key in summary
        assert sum(summary["distribution"]["counts"]) == summary["n"]
    for section in ("correlations", "correlations_method_level"):
        for metric in ("srgr", "l1div"):
            for kind in sa.KINDS:
                entry = report[section][q][metric][kind]
                assert {"r", "p", "ci", "p_method", "n"} <= entry.keys()
    comparison = report["comparison"][q]
    assert {"t", "df", "p", "r12", "r13", "r23"} <= comparison["williams"].keys()
    assert {"diff", "ci", "p"} <= comparison["paired_bootstrap"]["spearman"].keys()
    assert {"alpha_ordinal", "alpha_interval"} <= report["reliability"][q].keys()
    assert len(report["pairwise"][q]) == 10
    assert report["correlations_method_level"][q]["srgr"]["kendall"]["n"] == 5
    assert report["correlations_method_level"][q]["srgr"]["kendall"]["p_method"].startswith("exact")
    assert len(report["clips"][q]["mean"]) == report["correlations"][q]["srgr"]["pearson"]["n"]


def test_synthetic_study_srgr_tracks_ratings_and_beats_l1div(synthetic_report):
    _, report = synthetic_report
    for q in report["questions"]:
        srgr = report["correlations"][q]["srgr"]["spearman"]
        # No resample reached 0: p is the smallest 400 resamples can give, 2/401.
        assert srgr["r"] > 0.3 and srgr["p"] == srgr["p_floor"] == 2 / 401 and srgr["ci"][0] > 0
        assert srgr["p_text"] == "≤ 0.005" and srgr["p_independent"] < 1e-3
        l1 = report["correlations"][q]["l1div"]["spearman"]
        assert l1["ci"][0] < 0.15
        comparison = report["comparison"][q]
        assert comparison["williams"]["t"] > 0 and comparison["williams"]["p"] < 0.01
        assert comparison["williams_spearman"]["p"] < 0.01
        paired = comparison["paired_bootstrap"]["spearman"]
        assert paired["ci"][0] > 0 and paired["p"] < 0.01
        assert report["reliability"][q]["alpha_ordinal"] > 0.2
    means = [report["methods"][m][report["questions"][0]]["mean"] for m in report["method_labels"]]
    assert means == sorted(means)  # hidden quality rises with the method index


def test_exclusions_drop_the_participants_ratings(synthetic_report):
    ratings, report = synthetic_report
    excluded = {e["participant"] for e in report["excluded"]}
    assert len(excluded) >= 3
    dropped = sum(p in excluded for p in ratings["participant"])
    assert report["counts"]["excluded_ratings"] == dropped
    assert report["counts"]["ratings"] == len(ratings["value"]) - dropped


def test_method_level_correlation_matches_direct_computation(synthetic_report):
    ratings, report = synthetic_report
    q = report["questions"][0]
    clips = report["clips"][q]
    labels = report["method_labels"]
    x = [
        np.mean([v for v, m in zip(clips["srgr"], clips["method"], strict=True) if m == lab])
        for lab in labels
    ]
    y = [report["methods"][lab][q]["mean"] for lab in labels]
    entry = report["correlations_method_level"][q]["srgr"]["pearson"]
    assert entry["r"] == pytest.approx(stats.pearsonr(x, y).statistic)
    exhaustive = stats.PermutationMethod(n_resamples=np.inf)
    assert entry["p"] == pytest.approx(stats.pearsonr(x, y, method=exhaustive).pvalue)


def _ratings(rows):
    keys = ("participant", "stimulus", "method", "question", "value")
    return {k: [r[i] for r in rows] for i, k in enumerate(keys)}


def test_degenerate_studies_never_raise():
    metrics = {"stimulus": ["s1", "s2", "s3"], "srgr": [0.1, 0.2, 0.3], "l1div": [1.0, 2.0, 3.0]}
    one_method = _ratings(
        [(p, s, "A", "q", v) for p in ("a", "b") for s, v in (("s1", 1), ("s2", 3), ("s3", 4))]
    )
    report = sa.study_report(one_method, metrics, n_boot=50)
    json.dumps(report, allow_nan=False)
    assert report["pairwise"]["q"] == []
    assert report["correlations_method_level"]["q"]["srgr"]["spearman"]["r"] is None
    assert "fewer than 3" in report["correlations_method_level"]["q"]["srgr"]["spearman"]["reason"]
    constant = _ratings([(p, s, "A", "q", 3) for p in ("a", "b") for s in ("s1", "s2", "s3")])
    report = sa.study_report(constant, metrics, n_boot=50)
    assert report["correlations"]["q"]["srgr"]["pearson"]["reason"].endswith("is constant")
    assert report["comparison"]["q"]["williams"]["t"] is None
    assert report["reliability"]["q"]["alpha_ordinal"] is None
    two_clips = _ratings([("a", "s1", "A", "q", 2), ("a", "s2", "B", "q", 4)])
    report = sa.study_report(two_clips, metrics, n_boot=50)
    assert "fewer than 3" in report["correlations"]["q"]["srgr"]["kendall"]["reason"]
    empty = sa.study_report(_ratings([]), metrics, questions=["q"], n_boot=50)
    json.dumps(empty, allow_nan=False)
    assert empty["counts"]["ratings"] == 0
    everyone_out = sa.study_report(
        one_method,
        metrics,
        n_boot=50,
        attention={"participant": ["a", "b"] * 2, "passed": [False] * 4},
    )
    assert everyone_out["counts"]["ratings"] == 0
    assert everyone_out["methods"]["A"]["q"]["reason"] == "no ratings"
    no_l1 = sa.study_report(
        one_method, {"stimulus": ["s1", "s2", "s3"], "srgr": [1, 2, 3]}, n_boot=0
    )
    assert "l1div" in no_l1["comparison"]["q"]["reason"]
    assert no_l1["correlations"]["q"]["srgr"]["spearman"]["reason"] == "no bootstrap (n_boot = 0)"


def test_malformed_input_raises():
    with pytest.raises(ValueError):
        sa.study_report({"participant": [1], "stimulus": [1], "method": ["A"], "question": ["q"]})
    with pytest.raises(ValueError, match="more than one method"):
        sa.study_report(_ratings([("a", "s", "A", "q", 1), ("b", "s", "B", "q", 2)]))
