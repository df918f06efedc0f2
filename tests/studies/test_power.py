"""The study planner's core (core_model.stats.power): its vectorised tests against core_model.stats.study_analysis, its
simulation against a plain loop of analysis calls, and the checks a power simulation must pass
(power rises with n under an effect; rejections stay near α without one)."""

from __future__ import annotations

import math
from collections import Counter
from itertools import combinations

import numpy as np
import pytest

from core_model.stats import power as pw
from core_model.stats import study_analysis as analysis

# Four binomial standard errors: a correct simulation fails this about once in 16,000 runs, and
# with fixed seeds it either always passes or always fails.
TOLERANCE_SE = 4


def _binomial_tolerance(alpha: float, n: int) -> float:
    return TOLERANCE_SE * math.sqrt(alpha * (1 - alpha) / n)


def _paired_table(a: np.ndarray, b: np.ndarray) -> tuple[list, list, list]:
    """Ratings where participant i rated method a once (value a[i]) and method b once (b[i])."""
    n = a.size
    return (
        [f"p{i}" for i in range(n)] * 2,
        ["a"] * n + ["b"] * n,
        np.concatenate([a, b]).tolist(),
    )


def test_wilcoxon_matches_the_analysis_in_each_of_its_branches():
    rng = np.random.default_rng(0)
    labels = Counter()
    # scipy's sign-flip permutations cost about a second a call at n = 13: small n there.
    for n in (6, 9, 14, 30, 50, 51, 70):
        rows, expected = [], []
        for trial in range(12):
            if trial % 3 == 0:  # participant means of 3 clips: ties and zeros
                a, b = rng.integers(1, 6, (2, n, 3)).mean(axis=2)
            elif trial % 3 == 1:  # continuous: no ties, no zeros
                a, b = rng.standard_normal((2, n))
            else:
                a, b = rng.integers(1, 6, (2, n)) / 2.0
            [result] = analysis.compare_methods(*_paired_table(a, b))
            assert result["test"] == "wilcoxon"
            labels[result["p_method"] or result["reason"]] += 1
            rows.append(a - b)
            expected.append(np.nan if result["p"] is None else result["p"])
        ours = pw.wilcoxon_pvalues(np.array(rows))
        np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=0)
    assert {"exact", "normal approximation (tie-corrected)"} <= set(labels)
    assert any(label.startswith("exact permutation") for label in labels)


def test_wilcoxon_of_all_zero_differences_is_undefined_like_the_analysis():
    [result] = analysis.compare_methods(*_paired_table(np.ones(8), np.ones(8)))
    assert result["p"] is None
    assert np.isnan(pw.wilcoxon_pvalues(np.zeros((1, 8)))[0])


@pytest.mark.parametrize("sizes", [(3, 5), (6, 8), (8, 30), (9, 9), (12, 20), (2, 11)])
def test_mann_whitney_matches_the_analysis_in_each_of_its_branches(sizes):
    rng = np.random.default_rng(sum(sizes))
    n1, n2 = sizes
    xs, ys, expected, labels = [], [], [], set()
    for trial in range(20):
        if trial % 2:
            x, y = rng.standard_normal(n1), rng.standard_normal(n2) + 0.4
        else:
            x, y = rng.integers(1, 6, n1) / 2.0, rng.integers(1, 6, n2) / 2.0
        participant = [f"x{i}" for i in range(n1)] + [f"y{i}" for i in range(n2)]
        method = ["a"] * n1 + ["b"] * n2
        [result] = analysis.compare_methods(participant, method, np.concatenate([x, y]))
        assert result["test"] == "mannwhitney"
        labels.add(result["p_method"])
        xs.append(x)
        ys.append(y)
        expected.append(np.nan if result["p"] is None else result["p"])
    ours = pw.mannwhitney_pvalues(np.array(xs), np.array(ys))
    np.testing.assert_allclose(ours, expected, rtol=1e-12, atol=0)
    if min(sizes) <= 8:
        assert "exact" in labels
    if min(sizes) <= 8 and math.comb(n1 + n2, n1) <= pw.MWU_PERMUTATION_MAX_SPLITS:
        assert any(label.startswith("exact permutation") for label in labels)


def test_holm_matches_the_analysis_row_by_row():
    rng = np.random.default_rng(1)
    p = rng.random((60, 6)) ** 2
    p[rng.random(p.shape) < 0.2] = np.nan
    p[0, :3] = p[0, 3]  # ties
    ours = pw.holm_adjust(p)
    for row, adjusted in zip(p, ours, strict=True):
        expected = analysis.holm([None if np.isnan(v) else float(v) for v in row])
        np.testing.assert_allclose(
            adjusted, [np.nan if v is None else v for v in expected], rtol=1e-15
        )


def test_pearson_and_williams_match_the_analysis():
    rng = np.random.default_rng(2)
    n = 24
    x, y, z = rng.standard_normal((3, 40, n))
    y = y + 0.6 * x
    z = z + 0.3 * x
    ours = pw.williams_pvalues(pw.row_pearson(x, y), pw.row_pearson(z, y), pw.row_pearson(x, z), n)
    for k in range(40):
        r12 = analysis.correlations(x[k], y[k])["pearson"]["r"]
        r13 = analysis.correlations(z[k], y[k])["pearson"]["r"]
        r23 = analysis.correlations(x[k], z[k])["pearson"]["r"]
        assert pw.row_pearson(x[k], y[k])[0] == pytest.approx(r12, abs=1e-14)
        expected = analysis.williams_test(r12, r13, r23, n)["p"]
        assert ours[k] == pytest.approx(expected, rel=1e-10)
    # Undefined like the analysis: a constant variable, too few clips.
    assert np.isnan(pw.row_pearson(np.ones(5), np.arange(5.0))[0])
    assert np.isnan(pw.williams_pvalues(0.5, 0.2, 0.1, 3))


def test_clopper_pearson_interval_has_its_defining_tail_probabilities():
    from scipy import stats

    lo, hi = pw.clopper_pearson(37, 200)
    assert stats.binom.sf(36, 200, lo) == pytest.approx(0.025, rel=1e-6)
    assert stats.binom.cdf(37, 200, hi) == pytest.approx(0.025, rel=1e-6)
    assert pw.clopper_pearson(0, 50)[0] == 0.0 and pw.clopper_pearson(50, 50)[1] == 1.0


def test_playlists_follow_the_studys_rule():
    design = pw.Design.grid(["a", "b", "c"], 10, 7)
    playlists = pw.playlists_draw(design, 30, seed=5)
    segments = np.asarray(design.clip_segment)[playlists]
    methods = np.asarray(design.clip_method)[playlists]
    for row_segments, row_methods in zip(segments, methods, strict=True):
        assert len(set(row_segments)) == 7  # no segment twice
        shares = np.bincount(row_methods, minlength=3)
        assert shares.min() >= 2 and shares.max() <= 3  # 7 = 2 + 2 + 3
    counts = np.bincount(playlists.ravel(), minlength=design.n_clips)
    # Least-rated clips first, within the method quotas: 210 ratings on 30 clips, 7 each ± 1.
    assert counts.min() >= 6 and counts.max() <= 8
    # Fewer segments than clips per participant: one clip per segment.
    assert pw.playlists_draw(pw.Design.grid(["a", "b"], 4, 6), 3, seed=0).shape == (3, 4)


def _loop_study(batch: pw.SimulatedBatch, design: pw.Design, study: int, n: int):
    """One simulated study's pair and Williams p-values, by the analysis' own functions."""
    participant, method, value, stimulus = [], [], [], []
    for p in range(n):
        for slot, clip in enumerate(batch.playlists[p]):
            participant.append(p)
            stimulus.append(int(clip))
            method.append(design.methods[design.clip_method[clip]])
            value.append(float(batch.ratings[study, p, slot]))
    pairs = analysis.compare_methods(participant, method, value)
    clips = sorted(set(stimulus))
    means = [np.mean([v for v, s in zip(value, stimulus, strict=True) if s == c]) for c in clips]
    srgr, l1div = batch.srgr[study, clips], batch.l1div[study, clips]
    r12 = analysis.correlations(srgr, means)["pearson"]["r"]
    r13 = analysis.correlations(l1div, means)["pearson"]["r"]
    r23 = analysis.correlations(srgr, l1div)["pearson"]["r"]
    williams = analysis.williams_test(
        math.nan if r12 is None else r12, math.nan if r13 is None else r13, r23, len(clips)
    )
    return pairs, williams


@pytest.mark.parametrize(
    ("methods", "per_participant"), [(3, 6), (4, 3)], ids=["paired", "unpaired"]
)
def test_simulated_tests_equal_the_analysis_run_on_each_simulated_study(methods, per_participant):
    design = pw.Design.grid([f"m{i}" for i in range(methods)], 8, per_participant)
    assumptions = pw.Assumptions(
        points=5, method_means=tuple(3.0 + 0.4 * i for i in range(methods))
    )
    [batch] = pw.studies_simulate(design, assumptions, participants=16, simulations=6, seed=9)
    for n in (5, 16):  # permutation p-values, normal ones
        found = pw.batch_pvalues(batch, design, n)
        for study in range(6):
            pairs, williams = _loop_study(batch, design, study, n)
            assert found["tests"] == [pair["test"] for pair in pairs]
            expected = [np.nan if pair["p"] is None else pair["p"] for pair in pairs]
            np.testing.assert_allclose(found["pairs"][study], expected, rtol=1e-12)
            significant = pw.holm_adjust(found["pairs"][study : study + 1])[0] < pw.ALPHA
            assert significant.tolist() == [pair["significant"] for pair in pairs]
            expected = np.nan if williams["p"] is None else williams["p"]
            np.testing.assert_allclose(found["williams"][study], expected, rtol=1e-9)


def test_power_counts_the_rejections_of_the_simulated_studies():
    design = pw.Design.grid(["a", "b", "c"], 6, 6)
    assumptions = pw.Assumptions(points=7, method_means=(3.5, 4.0, 4.6))
    result = pw.power_simulate(design, assumptions, participants=(8, 16), simulations=40, seed=4)
    batches = list(
        pw.studies_simulate(design, assumptions, participants=16, simulations=40, seed=4)
    )
    for point in result["points"]:
        found = [pw.batch_pvalues(b, design, point["participants"]) for b in batches]
        p = np.concatenate([f["pairs"] for f in found])
        holm = pw.holm_adjust(p) < 0.05
        for k, row in enumerate(point["pairs"]):
            assert row["rejections"] == holm[:, k].sum()
            assert row["power"] == holm[:, k].mean()
            assert row["power_unadjusted"] == (p[:, k] < 0.05).mean()
            assert row["ci"] == pw.clopper_pearson(int(holm[:, k].sum()), 40)
        williams = np.concatenate([f["williams"] for f in found])
        assert point["williams"]["power"] == (williams < 0.05).mean()
        assert point["all_different_pairs"]["power"] == holm.all(axis=1).mean()
        assert point["any_pair"]["power"] == holm.any(axis=1).mean()


def test_a_planted_effect_gives_power_that_rises_with_participants():
    design = pw.Design.grid(["a", "b", "c"], 20, 9)
    assumptions = pw.Assumptions(
        points=5,
        method_means=(2.8, 3.1, 3.6),
        clip_sd=0.2,
        rho_srgr=0.6,
        rho_l1div=0.1,
        rho_srgr_l1div=0.2,
    )
    simulations = 400
    result = pw.power_simulate(
        design, assumptions, participants=(10, 20, 40, 80), simulations=simulations, seed=1
    )
    slack = 2 * _binomial_tolerance(0.5, simulations)  # two points' Monte Carlo errors
    for k in range(3):
        curve = [point["pairs"][k]["power"] for point in result["points"]]
        assert all(b >= a - slack for a, b in zip(curve, curve[1:], strict=False)), curve
        assert curve[-1] > curve[0] + 0.2 or curve[0] > 0.9, curve
    strongest = [point["pairs"][2]["power"] for point in result["points"]]  # a vs c: Δ 0.8
    assert strongest[-1] > 0.95
    williams = [point["williams"]["power"] for point in result["points"]]
    assert williams[-1] > williams[0] + 0.1, williams
    assert result["participants_for_target"]["pairs"][2]["participants"] is not None


def test_without_an_effect_rejections_stay_near_alpha():
    # No method difference and no clip variance (the analysis' tests treat clips as fixed),
    # SRGR and L1 diversity equally correlated with quality.
    design = pw.Design.grid(["a", "b"], 16, 8)
    assumptions = pw.Assumptions(
        points=5, method_means=(3.0, 3.0), clip_sd=0.0, rho_srgr=0.3, rho_l1div=0.3
    )
    simulations = 2000
    result = pw.power_simulate(
        design, assumptions, participants=(20, 40, 80), simulations=simulations, seed=11
    )
    tolerance = _binomial_tolerance(0.05, simulations)
    for point in result["points"]:
        [pair] = point["pairs"]
        assert abs(pair["power"] - 0.05) < tolerance, point
        assert abs(point["williams"]["power"] - 0.05) < tolerance, point
    assert result["points"][0]["all_different_pairs"] is None


def test_holm_keeps_the_familywise_rate_at_most_alpha_without_an_effect():
    design = pw.Design.grid(["a", "b", "c", "d"], 8, 8)
    assumptions = pw.Assumptions(points=5, method_means=(3.0,) * 4, clip_sd=0.0)
    simulations = 1000
    result = pw.power_simulate(
        design, assumptions, participants=(30, 60), simulations=simulations, seed=2
    )
    for point in result["points"]:
        assert point["any_pair"]["power"] < 0.05 + _binomial_tolerance(0.05, simulations)


def test_clip_variance_alone_makes_the_method_tests_reject_more_often_with_more_participants():
    # Documented behaviour of the analysis' test (docs/STUDIES.md): equal method means, but each
    # study's clips of a method are a sample, and the test compares these clips.
    design = pw.Design.grid(["a", "b"], 6, 6)
    assumptions = pw.Assumptions(points=5, method_means=(3.0, 3.0), clip_sd=0.6)
    result = pw.power_simulate(design, assumptions, participants=(10, 160), simulations=400, seed=3)
    low, high = (point["pairs"][0]["power"] for point in result["points"])
    assert high > 0.05 + _binomial_tolerance(0.05, 400) and high > low


def test_same_seed_same_plan_and_another_seed_another():
    design = pw.Design.grid(["a", "b"], 6, 4)
    assumptions = pw.Assumptions(points=5, method_means=(3.0, 3.4))
    run = lambda seed: pw.power_simulate(  # noqa: E731
        design, assumptions, participants=(6, 12), simulations=300, seed=seed
    )
    assert run(7) == run(7)
    assert run(7)["points"] != run(8)["points"]


def test_assumptions_refuse_correlations_that_cannot_hold_together():
    with pytest.raises(ValueError, match="positive definite"):
        pw.Assumptions(
            points=5, method_means=(3.0,), rho_srgr=0.9, rho_l1div=-0.9, rho_srgr_l1div=0.9
        )
    with pytest.raises(ValueError, match="rater_sd"):
        pw.Assumptions(points=5, method_means=(3.0,), rater_sd=-1)
    with pytest.raises(ValueError, match="method means"):
        pw.power_simulate(
            pw.Design.grid(["a", "b"], 3, 2), pw.Assumptions(points=5, method_means=(3.0,))
        )


def test_means_from_an_effect_size_are_that_many_rating_sds_apart():
    means = pw.means_from_effect_size(4, 0.5, points=7, rating_sd=1.2)
    assert np.allclose(np.diff(means), 0.6)
    assert np.mean(means) == pytest.approx(4.0)


def test_between_covariance_equals_a_loop_over_pairs_of_ratings():
    rng = np.random.default_rng(3)
    codes = rng.integers(0, 7, 60)
    residual = rng.standard_normal(60)
    products = [
        residual[i] * residual[j] for i, j in combinations(range(60), 2) if codes[i] == codes[j]
    ]
    value, pairs = pw._between_covariance(codes, residual)
    assert pairs == len(products)
    assert value == pytest.approx(np.mean(products), rel=1e-12)


def _long_table(batch: pw.SimulatedBatch, design: pw.Design, study: int = 0):
    """The first simulated study of a batch as the analysis' long table and clip metrics."""
    n, k = batch.playlists.shape
    clip = batch.playlists.ravel()
    ratings = {
        "participant": np.repeat(np.arange(n), k).tolist(),
        "stimulus": clip.tolist(),
        "method": [design.methods[design.clip_method[c]] for c in clip],
        "value": batch.ratings[study].ravel().tolist(),
    }
    metrics = {
        "stimulus": list(range(design.n_clips)),
        "srgr": batch.srgr[study].tolist(),
        "l1div": batch.l1div[study].tolist(),
    }
    return ratings, metrics


def test_a_large_pilot_recovers_the_assumptions_it_was_simulated_from():
    design = pw.Design.grid(["a", "b", "c"], 60, 12)
    truth = pw.Assumptions(
        points=7,
        method_means=(3.0, 3.8, 4.5),
        rater_sd=0.6,
        clip_sd=0.4,
        residual_sd=0.7,
        rho_srgr=0.6,
        rho_l1div=0.1,
        rho_srgr_l1div=0.3,
    )
    [batch] = pw.studies_simulate(design, truth, participants=300, simulations=1, seed=0)
    ratings, metrics = _long_table(batch, design)
    fallback = pw.Assumptions(points=7, method_means=(0.0, 0.0, 0.0))
    estimated, info = pw.assumptions_from_pilot(
        ratings, metrics, methods=design.methods, points=7, fallback=fallback
    )
    assert np.allclose(estimated.method_means, truth.method_means, atol=0.1)
    # Rounding to the scale adds about 1/12 point² of residual variance.
    assert estimated.rater_sd == pytest.approx(0.6, abs=0.08)
    assert estimated.clip_sd == pytest.approx(0.4, abs=0.08)
    assert estimated.residual_sd == pytest.approx(math.sqrt(0.49 + 1 / 12), abs=0.08)
    assert estimated.rho_srgr == pytest.approx(0.6, abs=0.12)
    assert estimated.rho_l1div == pytest.approx(0.1, abs=0.15)
    assert estimated.rho_srgr_l1div == pytest.approx(0.3, abs=0.15)
    assert set(info["sources"].values()) <= {"pilot"} | {
        v for v in info["sources"].values() if v.startswith("pilot (")
    }
    assert info["participants"] == 300 and info["clips"] == 180


def test_a_pilot_without_metrics_or_repeats_says_what_it_assumed():
    ratings = {
        "participant": ["p1", "p2", "p3", "p4"],
        "stimulus": [1, 2, 3, 4],
        "method": ["a", "b", "a", "b"],
        "value": [4, 2, 5, 3],
    }
    fallback = pw.Assumptions(points=5, method_means=(0.0, 0.0))
    estimated, info = pw.assumptions_from_pilot(
        ratings, None, methods=("a", "b"), points=5, fallback=fallback
    )
    assert estimated.method_means == (4.5, 2.5)
    assert estimated.rater_sd == fallback.rater_sd and estimated.clip_sd == fallback.clip_sd
    assert info["sources"]["rater_sd"].startswith("assumed")
    assert info["sources"]["rho_srgr"] == "assumed (the pilot has no clip metrics)"
    with pytest.raises(ValueError, match="no rating of b"):
        pw.assumptions_from_pilot(
            {k: v[:1] for k, v in ratings.items()},
            None,
            methods=("a", "b"),
            points=5,
            fallback=fallback,
        )
