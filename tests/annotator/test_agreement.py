"""Agreement measures (docs/design/annotation.md#agreement): textbook examples worked by hand, oracle packages on random
data with missing ratings, degenerate inputs, pooling, segment matching and the bootstrap."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core_model.labels.agreement import (
    Measure,
    StackedStats,
    bootstrap_takes,
    cohen_kappa,
    coincidence_matrix,
    confusion_matrix,
    fleiss_kappa,
    krippendorff_alpha,
    match_segments,
    nominal_stats,
    per_class_agreement,
    percent_agreement,
    pool,
    pool_segment_agreement,
    rater_agreement,
    segment_agreement,
    temporal_iou,
)
from core_model.labels.fusion import Segments

nan = np.nan

# Krippendorff (2011), "Computing Krippendorff's alpha-reliability", section C: 4 observers,
# 12 units, missing data.
KRIPPENDORFF_2011 = np.array(
    [
        [1, 2, 3, 3, 2, 1, 4, 1, 2, nan, nan, nan],
        [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, nan, 3],
        [nan, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, nan],
        [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, nan],
    ]
)

# Fleiss (1971) as tabulated on Wikipedia ("Fleiss' kappa", worked example): 10 subjects,
# 14 raters, 5 categories; n_ij = raters who put subject i in category j.
FLEISS_TABLE = np.array(
    [
        [0, 0, 0, 0, 14],
        [0, 2, 6, 4, 2],
        [0, 0, 3, 5, 6],
        [0, 3, 9, 2, 0],
        [2, 2, 8, 1, 1],
        [7, 7, 0, 0, 0],
        [3, 2, 6, 3, 0],
        [2, 5, 3, 2, 2],
        [6, 5, 2, 1, 0],
        [0, 2, 2, 3, 7],
    ]
)


def table_to_matrix(table):
    """Raters × subjects labels with the table's category counts (who said what is irrelevant)."""
    return np.array([np.repeat(np.arange(table.shape[1]), row) for row in table]).T


def random_labels(rng, n_raters, n_frames, n_values, missing=0.3):
    labels = rng.integers(0, n_values, (n_raters, n_frames)).astype(float)
    # Correlate the raters a little so that the coefficients are not all near 0.
    shared = rng.integers(0, n_values, n_frames)
    copy = rng.random((n_raters, n_frames)) < 0.5
    labels[copy] = np.broadcast_to(shared, labels.shape)[copy]
    labels[rng.random(labels.shape) < missing] = nan
    return labels


# --- textbook examples --------------------------------------------------------------------------


def test_krippendorff_2011_coincidences_and_alphas_by_hand():
    values = np.arange(1.0, 6.0)
    # o_ck worked unit by unit: e.g. unit 6 (values 1, 2, 3, 4, m = 4) adds 1/3 to every
    # off-diagonal cell among 1..4; unit 2 (2, 2, 3, 2) adds 3·2/3 to o_22 and 1 to o_23, o_32.
    third = 1 / 3
    by_hand = np.array(
        [
            [7, 4 * third, third, third, 0],
            [4 * third, 10, 4 * third, third, 0],
            [third, 4 * third, 8, third, 0],
            [third, third, third, 4, 0],
            [0, 0, 0, 0, 3],
        ]
    )
    np.testing.assert_allclose(coincidence_matrix(KRIPPENDORFF_2011, values), by_hand)
    # n = 40 pairable values, n_c = 9, 13, 10, 5, 3, Σ o_cc = 32.
    nominal = 1 - (40 - 1) * (40 - 32) / (40**2 - (9**2 + 13**2 + 10**2 + 5**2 + 3**2))
    # interval: Σ_{c≠k} o_ck (c−k)² = 52/3 and Σ_{c≠k} n_c n_k (c−k)² = 4480.
    interval = 1 - (40 - 1) * (52 / 3) / 4480
    alpha = krippendorff_alpha(KRIPPENDORFF_2011)
    assert alpha == Measure(pytest.approx(nominal, abs=1e-12), "", 40)
    assert round(alpha.value, 3) == 0.743
    assert krippendorff_alpha(KRIPPENDORFF_2011, level="interval").value == pytest.approx(
        interval, abs=1e-12
    )
    assert round(interval, 3) == 0.849
    assert round(krippendorff_alpha(KRIPPENDORFF_2011, level="ordinal").value, 3) == 0.815
    # The same data as integers with −1 for missing.
    as_ints = np.nan_to_num(KRIPPENDORFF_2011, nan=-1).astype(int)
    assert krippendorff_alpha(as_ints).value == pytest.approx(nominal, abs=1e-12)


def test_fleiss_wikipedia_example_by_hand():
    n = 14
    p_i = ((FLEISS_TABLE**2).sum(axis=1) - n) / (n * (n - 1))  # 1.000, 0.253, …, 0.286
    p_j = FLEISS_TABLE.sum(axis=0) / FLEISS_TABLE.sum()  # 0.143, 0.200, 0.279, 0.150, 0.229
    p_bar, p_e = p_i.mean(), (p_j**2).sum()  # 0.378, 0.213
    by_hand = (p_bar - p_e) / (1 - p_e)
    kappa = fleiss_kappa(table_to_matrix(FLEISS_TABLE))
    assert kappa.value == pytest.approx(by_hand, abs=1e-12) and kappa.n == 10
    assert round(kappa.value, 3) == 0.210


def test_cohen_two_by_two_example_by_hand():
    # 50 items: both yes 20, A yes B no 5, A no B yes 10, both no 15.
    a = np.array([1] * 20 + [1] * 5 + [0] * 10 + [0] * 15)
    b = np.array([1] * 20 + [0] * 5 + [1] * 10 + [0] * 15)
    # p_o = 35/50 = 0.7, p_e = 0.5·0.6 + 0.5·0.4 = 0.5, κ = (0.7 − 0.5)/(1 − 0.5) = 0.4.
    kappa = cohen_kappa(np.stack([a, b]))
    assert kappa.pair(0, 1).value == pytest.approx(0.4, abs=1e-12)
    assert kappa.mean == Measure(pytest.approx(0.4, abs=1e-12), "", 1)
    assert percent_agreement(np.stack([a, b])).pair(0, 1).value == pytest.approx(0.7)


def test_percent_agreement_pairs_over_shared_frames_only():
    labels = np.array(
        [
            [0, 1, 1, 2, -1, 3],
            [0, 1, 2, 2, 4, -1],
            [-1, -1, 2, 2, 4, 3],
        ]
    )
    result = percent_agreement(labels)
    # (0,1): frames 0..4 shared → 0,1,✗,2 agree 3 of 4; (0,2): frames 2,3,5 → ✗,2,3 → 2 of 3;
    # (1,2): frames 2,3,4 → all 3 agree.
    assert result.pair(0, 1) == Measure(0.75, "", 4)
    assert result.pair(0, 2) == Measure(pytest.approx(2 / 3), "", 3)
    assert result.pair(1, 2) == Measure(1.0, "", 3)
    assert result.mean.value == pytest.approx((0.75 + 2 / 3 + 1) / 3) and result.mean.n == 3
    assert result.frames[0, 1] == 4 and np.isnan(result.values[0, 0])


def test_confusion_and_per_class_by_hand():
    labels = np.array([[0, 0, 1, 1, 2], [0, 1, 1, 1, 2]])
    expected_pair = np.array([[1, 1, 0], [0, 2, 0], [0, 0, 1]])
    np.testing.assert_array_equal(confusion_matrix(labels), expected_pair + expected_pair.T)
    by_class = per_class_agreement(labels)
    # Class 1 one-vs-rest: rater 0 says 1 on frames 2, 3; rater 1 on 1, 2, 3 → agree on 4 of 5;
    # specific agreement 2·2/(2 + 3) = 0.8; share of ratings 5/10.
    one = by_class[1]
    assert one.percent.value == pytest.approx(0.8) and one.specific.value == pytest.approx(0.8)
    assert one.prevalence.value == pytest.approx(0.5)
    assert by_class[2].percent.value == 1.0 and by_class[2].specific.value == 1.0


def test_rater_against_the_unique_plurality_of_the_others_by_hand():
    labels = np.array(
        [
            [0, 1, 1, 2, 2],
            [0, 1, 2, 2, -1],
            [0, 1, 2, 0, 2],
        ]
    )
    first, second, _ = rater_agreement(labels)
    # Rater 0: others' most common label 0, 1, 2, (2 vs 0 tie → left out), 2 → agrees 3 of 4.
    assert first.percent == Measure(0.75, "", 4)
    # Rater 1: others 0, 1, (1 vs 2 tie), (2 vs 0 tie) → agrees 2 of 2.
    assert second.percent == Measure(1.0, "", 2) and second.kappa.value == pytest.approx(1.0)


def test_the_others_consensus_is_a_plurality_not_a_strict_majority():
    # Rater 0 against four others: frame 0 the others say 1, 1, 2, 3 (label 1 has two of four
    # votes, not more than half, and still counts); frame 1 they tie 1, 1, 2, 2 (left out).
    labels = np.array([[1, 1], [1, 1], [1, 1], [2, 2], [3, 2]])
    first = rater_agreement(labels)[0]
    assert first.percent == Measure(1.0, "", 1)


# --- degenerate inputs: a value or None with a reason, never an exception -----------------------


@pytest.mark.parametrize(
    ("labels", "reason"),
    [
        (np.array([[0, 1, 2]]), "fewer than two raters"),
        (np.array([[0, 1, -1, -1], [-1, -1, 1, 0]]), "no two raters share a frame"),
        (np.zeros((3, 0), dtype=int), "no two raters share a frame"),
        (np.full((2, 4), -1), "no two raters share a frame"),
    ],
)
def test_degenerate_inputs_give_reasons(labels, reason):
    assert percent_agreement(labels).mean == Measure(None, reason, 0)
    assert cohen_kappa(labels).mean.value is None
    assert fleiss_kappa(labels).value is None and fleiss_kappa(labels).reason
    alpha = krippendorff_alpha(labels)
    assert alpha == Measure(None, "no frame has two or more ratings", 0)
    for item in per_class_agreement(labels):
        assert item.alpha.value is None
    for item in rater_agreement(labels):
        assert item.percent.value is None and item.kappa.value is None


def test_a_single_label_in_use_leaves_chance_corrected_measures_undefined():
    labels = np.full((3, 10), 2)
    assert percent_agreement(labels).mean == Measure(1.0, "", 3)
    assert cohen_kappa(labels).mean == Measure(None, "κ is undefined for every rater pair", 0)
    assert "one and the same label" in cohen_kappa(labels).pair(0, 1).reason
    assert fleiss_kappa(labels).reason.startswith("only one label occurs")
    assert krippendorff_alpha(labels).reason.startswith("only one value occurs")
    assert krippendorff_alpha(labels, level="interval").value is None
    assert fleiss_kappa(np.array([[0, -1], [-1, 1]])).reason == "no frame was rated by every rater"


def test_an_observed_mask_hides_ratings_like_nan():
    rng = np.random.default_rng(2)
    labels = rng.integers(0, 4, (3, 200))
    hidden = rng.random(labels.shape) < 0.3
    as_nan = np.where(hidden, nan, labels)
    for level in ("nominal", "ordinal", "interval"):
        masked = krippendorff_alpha(labels, level=level, observed=~hidden)
        assert masked == krippendorff_alpha(as_nan, level=level)
    stats = nominal_stats(labels, observed=~hidden)
    assert fleiss_kappa(stats) == fleiss_kappa(as_nan)
    np.testing.assert_array_equal(stats.pair_confusion, nominal_stats(as_nan).pair_confusion)


def test_invalid_arguments_raise():
    with pytest.raises(ValueError):
        krippendorff_alpha(np.zeros((2, 3)), level="ratio")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        nominal_stats(np.array([[0.5, 1.0]]))
    with pytest.raises(ValueError):
        nominal_stats(np.array([[0, 3]]), n_classes=2)
    with pytest.raises(ValueError):
        coincidence_matrix(np.array([[1.0, 2.0], [1.0, 7.0]]), np.array([1.0, 2.0]))


# --- oracle packages on random data with missing ratings ----------------------------------------


@pytest.mark.parametrize("level", ["nominal", "ordinal", "interval"])
@pytest.mark.parametrize("n_raters", [2, 4, 12])
def test_alpha_matches_the_krippendorff_package(level, n_raters):
    krippendorff = pytest.importorskip("krippendorff")
    rng = np.random.default_rng(n_raters)
    for _ in range(5):
        labels = random_labels(rng, n_raters, 300, int(rng.integers(2, 9)))
        expected = krippendorff.alpha(labels, level_of_measurement=level)
        assert krippendorff_alpha(labels, level=level).value == pytest.approx(expected, abs=1e-9)
    # Non-integer interval values take the sorting path.
    scores = np.round(rng.normal(size=(n_raters, 200)), 1)
    scores[rng.random(scores.shape) < 0.2] = nan
    expected = krippendorff.alpha(scores, level_of_measurement=level)
    assert krippendorff_alpha(scores, level=level).value == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("distance", ["binary", "interval"])
def test_alpha_matches_nltk(distance):
    agreement = pytest.importorskip("nltk.metrics.agreement")
    distances = pytest.importorskip("nltk.metrics.distance")
    rng = np.random.default_rng(7)
    labels = random_labels(rng, 4, 150, 5, missing=0.2)
    triples = [
        (f"c{r}", f"u{u}", int(labels[r, u]))
        for r in range(labels.shape[0])
        for u in range(labels.shape[1])
        if not np.isnan(labels[r, u])
    ]
    task = agreement.AnnotationTask(
        data=triples, distance=getattr(distances, f"{distance}_distance")
    )
    level = "nominal" if distance == "binary" else "interval"
    assert krippendorff_alpha(labels, level=level).value == pytest.approx(task.alpha(), abs=1e-9)
    # On complete data NLTK's average pairwise observed agreement is our mean percent agreement.
    complete = labels[:, ~np.isnan(labels).any(axis=0)]
    task = agreement.AnnotationTask(
        data=[(r, u, int(v)) for r, row in enumerate(complete) for u, v in enumerate(row)]
    )
    assert percent_agreement(complete.astype(int)).mean.value == pytest.approx(task.avg_Ao())


def test_fleiss_matches_statsmodels_on_frames_every_rater_covered():
    inter_rater = pytest.importorskip("statsmodels.stats.inter_rater")
    rng = np.random.default_rng(3)
    for n_raters in (2, 3, 6):
        labels = random_labels(rng, n_raters, 400, 5, missing=0.1)
        complete = labels[:, ~np.isnan(labels).any(axis=0)].astype(int)
        table, _ = inter_rater.aggregate_raters(complete.T)
        expected = inter_rater.fleiss_kappa(table, method="fleiss")
        result = fleiss_kappa(labels)
        assert result.value == pytest.approx(expected, abs=1e-9)
        assert result.n == complete.shape[1]


def test_cohen_matches_scikit_learn_per_pair():
    metrics = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(4)
    labels = random_labels(rng, 4, 500, 6, missing=0.25)
    result = cohen_kappa(labels)
    for r, s in itertools.combinations(range(4), 2):
        both = ~np.isnan(labels[r]) & ~np.isnan(labels[s])
        expected = metrics.cohen_kappa_score(labels[r, both], labels[s, both])
        assert result.pair(r, s).value == pytest.approx(expected, abs=1e-9)
        assert result.pair(r, s).n == both.sum()


def test_per_class_alpha_is_alpha_of_the_binarised_labels():
    krippendorff = pytest.importorskip("krippendorff")
    rng = np.random.default_rng(8)
    labels = random_labels(rng, 3, 400, 4)
    for item in per_class_agreement(nominal_stats(labels, n_classes=4)):
        binary = np.where(np.isnan(labels), nan, labels == item.label)
        expected = krippendorff.alpha(binary, level_of_measurement="nominal")
        assert item.alpha.value == pytest.approx(expected, abs=1e-9)
        shared = [
            (binary[r, both], binary[s, both])
            for r, s in itertools.combinations(range(3), 2)
            for both in [~np.isnan(labels[r]) & ~np.isnan(labels[s])]
        ]
        same = sum(int((a == b).sum()) for a, b in shared)
        assert item.percent.value == pytest.approx(same / sum(a.size for a, _ in shared))


# --- pooling over takes -------------------------------------------------------------------------


def test_pooled_stats_equal_stats_of_the_concatenated_takes():
    rng = np.random.default_rng(9)
    everyone = ["ana", "bo", "cy", "di"]
    takes, columns = [], []
    for raters in (["ana", "bo", "cy"], ["cy", "ana"], ["di", "bo", "ana"]):
        labels = random_labels(rng, len(raters), int(rng.integers(50, 120)), 4, missing=0.2)
        takes.append(nominal_stats(labels, n_classes=4, raters=raters))
        aligned = np.full((len(everyone), labels.shape[1]), nan)
        for row, rater in enumerate(raters):
            aligned[everyone.index(rater)] = labels[row]
        columns.append(aligned)
    pooled = pool(takes)
    together = nominal_stats(np.hstack(columns), n_classes=4, raters=everyone)
    order = [pooled.raters.index(rater) for rater in everyone]
    for measure in (percent_agreement, cohen_kappa):
        np.testing.assert_allclose(
            measure(pooled).values[np.ix_(order, order)], measure(together).values, atol=1e-12
        )
    np.testing.assert_allclose(pooled.coincidences, together.coincidences, atol=1e-9)
    assert krippendorff_alpha(pooled).value == pytest.approx(
        krippendorff_alpha(together).value, abs=1e-12
    )
    assert krippendorff_alpha([np.nan_to_num(c, nan=-1).astype(int) for c in columns]).value == (
        pytest.approx(krippendorff_alpha(together).value, abs=1e-12)
    )
    np.testing.assert_array_equal(confusion_matrix(pooled), confusion_matrix(together))
    # Each rater against the others' plurality follows the rater across takes (and orders).
    by_rater = {row.rater: row for row in rater_agreement(pooled)}
    for row in rater_agreement(together):
        assert by_rater[row.rater] == row
    assert (takes[0] + takes[1]).raters == ("ana", "bo", "cy")


def test_a_weighted_stack_pools_like_the_takes_repeated():
    rng = np.random.default_rng(11)
    takes = [
        nominal_stats(random_labels(rng, len(raters), 60, 3, missing=0.2), n_classes=3, raters=r)
        for raters in (["ana", "bo"], ["bo", "cy", "ana"], ["cy", "bo"])
        for r in [raters]
    ]
    stacked = StackedStats.build(takes)
    weights = np.array([2, 0, 1])
    got = stacked.pool(weights)
    want = pool([takes[0], takes[0], takes[2]])
    order = [got.raters.index(rater) for rater in want.raters]
    np.testing.assert_array_equal(got.pair_confusion[np.ix_(order, order)], want.pair_confusion)
    np.testing.assert_array_equal(got.consensus_confusion[order], want.consensus_confusion)
    np.testing.assert_allclose(got.coincidences, want.coincidences, atol=1e-12)
    for name in ("label_counts", "fleiss_category_totals"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert (got.frames, got.fleiss_units) == (want.frames, want.fleiss_units)
    assert got.fleiss_agreement_sum == pytest.approx(want.fleiss_agreement_sum)
    assert krippendorff_alpha(got) == krippendorff_alpha(want)
    assert cohen_kappa(got).mean.value == pytest.approx(cohen_kappa(want).mean.value)
    # A rater of no weighted take is kept, with nothing to agree on.
    only_last = stacked.pool(np.array([0, 0, 1]))
    assert only_last.raters == ("ana", "bo", "cy")
    ana = rater_agreement(only_last)[0]
    assert ana.rater == "ana" and not ana.kappa.defined and ana.percent.n == 0
    assert cohen_kappa(only_last).mean.value == pytest.approx(cohen_kappa(takes[2]).mean.value)
    with pytest.raises(ValueError, match="non-negative integer"):
        stacked.pool([1.5, 0, 1])


def test_pooled_fleiss_with_the_same_raters_is_fleiss_of_the_concatenation():
    rng = np.random.default_rng(10)
    takes = [random_labels(rng, 3, 80, 3, missing=0.1) for _ in range(4)]
    pooled = fleiss_kappa(pool(nominal_stats(t, n_classes=3) for t in takes))
    assert pooled.value == pytest.approx(fleiss_kappa(np.hstack(takes)).value, abs=1e-12)


# --- segment matching ---------------------------------------------------------------------------


def segs(pairs, keywords=None):
    starts, ends = zip(*pairs, strict=True) if pairs else ((), ())
    return Segments.build(starts, ends, [1] * len(pairs), keywords)


def test_temporal_iou_by_hand():
    iou = temporal_iou([0, 0, 0, 2], [2, 2, 1, 2], [1, 3, 0, 2], [3, 4, 1, 2])
    np.testing.assert_allclose(iou, [1 / 3, 0, 1, 0])


def test_optimal_assignment_beats_greedy_matching():
    # IoU: r0–c0 8/9, r0–c1 6/11, r1–c0 7/10, r1–c1 4/13. Greedy takes r0–c0 first and then
    # has nothing ≥ 0.5 for r1; the optimum pairs r0–c1 and r1–c0.
    reference = segs([(2, 10), (0, 8)])
    candidate = segs([(1, 10), (4, 13)])
    match = match_segments(reference, candidate, threshold=0.5)
    assert match.reference.tolist() == [0, 1] and match.candidate.tolist() == [1, 0]
    np.testing.assert_allclose(match.iou, [6 / 11, 7 / 10])
    assert match_segments(reference, candidate, threshold=0.8).candidate.tolist() == [0]


def test_segment_agreement_by_hand():
    reference = segs([(0.0, 1.0), (2.0, 3.0), (5.0, 6.0), (8.0, 9.0)], [[1, 2], [3], [], [7]])
    candidate = segs([(0.1, 1.0), (2.0, 3.6), (5.0, 6.0)], [[2], [4], []])
    # IoUs: 0.9, 1/1.6 = 0.625, 1.0; the fourth reference segment has no partner.
    by_threshold = {r.threshold: r for r in segment_agreement(reference, candidate)}
    assert [by_threshold[t].matched for t in (0.3, 0.5, 0.7)] == [3, 3, 2]
    loose = by_threshold[0.3]
    assert loose.precision == Measure(1.0, "", 3) and loose.recall == Measure(0.75, "", 4)
    assert loose.f1.value == pytest.approx(2 * 3 / 7)
    assert loose.onset_error_ms.value == pytest.approx(0.0)  # |errors| 100, 0, 0 ms
    assert loose.offset_error_ms.value == pytest.approx(0.0)  # |errors| 0, 600, 0 ms
    np.testing.assert_allclose(loose.onset_errors_ms, [100, 0, 0], atol=1e-9)
    # Keywords: {1,2}∩{2} → 1/2, {3} vs {4} → 0, both empty → left out and counted.
    assert loose.keyword_jaccard == Measure(0.25, "", 2) and loose.keyword_both_empty == 1
    strict = by_threshold[0.7]
    assert strict.offset_error_ms.value == pytest.approx(0.0)
    assert strict.onset_error_ms.value == pytest.approx(50.0)  # median of 100 and 0


def test_segment_agreement_degenerate_and_pooling():
    nothing, some = segs([]), segs([(0, 1)])
    (empty,) = segment_agreement(nothing, nothing, thresholds=[0.5])
    assert empty.f1.value is None and empty.precision.value is None
    assert empty.onset_error_ms == Measure(None, "no matched segments", 0)
    assert empty.keyword_jaccard.reason == "no matched segments"
    (one_sided,) = segment_agreement(some, nothing, thresholds=[0.5])
    assert one_sided.recall == Measure(0.0, "", 1) and one_sided.f1 == Measure(0.0, "", 1)
    a = segment_agreement(some, some, thresholds=[0.5])[0]
    pooled = pool_segment_agreement([a, one_sided])
    assert (pooled.matched, pooled.n_reference, pooled.n_candidate) == (1, 2, 1)
    with pytest.raises(ValueError):
        pool_segment_agreement(segment_agreement(some, some))


def test_matching_is_optimal_against_brute_force():
    rng = np.random.default_rng(12)
    for _ in range(60):

        def random_segments(n):
            starts = np.round(rng.uniform(0, 6, n), 2)
            return segs(
                list(zip(starts, starts + np.round(rng.uniform(0.2, 2, n), 2), strict=True))
            )

        reference, candidate = (
            random_segments(rng.integers(0, 5)),
            random_segments(rng.integers(0, 5)),
        )
        threshold = float(rng.choice([0.3, 0.5]))
        iou = temporal_iou(
            reference.starts[:, None], reference.ends[:, None], candidate.starts, candidate.ends
        )
        best = (0, 0.0)
        n_ref, n_cand = len(reference), len(candidate)
        for k in range(min(n_ref, n_cand) + 1):
            for rows in itertools.combinations(range(n_ref), k):
                for cols in itertools.permutations(range(n_cand), k):
                    values = [iou[r, c] for r, c in zip(rows, cols, strict=True)]
                    if all(v >= threshold for v in values):
                        best = max(best, (k, sum(values)), key=lambda x: (x[0], x[1] + 1e-12))
        match = match_segments(reference, candidate, threshold=threshold)
        assert match.reference.size == best[0]
        assert match.iou.sum() == pytest.approx(best[1], abs=1e-9)
        assert len(set(match.candidate.tolist())) == match.candidate.size


# --- bootstrap over takes -----------------------------------------------------------------------


def test_bootstrap_resamples_whole_takes_with_a_seed():
    per_take = [0.2, 0.9, 0.4, 0.7, 0.5]

    def mean(takes):
        return Measure(float(np.mean(takes)), "", len(takes))

    interval = bootstrap_takes(per_take, mean, n_resamples=500, seed=3)
    rng = np.random.default_rng(3)
    means = [np.mean(np.array(per_take)[rng.integers(0, 5, 5)]) for _ in range(500)]
    low, high = np.quantile(means, [0.025, 0.975])
    assert (interval.low, interval.high) == (pytest.approx(low), pytest.approx(high))
    assert interval.estimate.value == pytest.approx(0.54) and interval.undefined == 0
    assert bootstrap_takes(per_take, mean, n_resamples=500, seed=3) == interval
    assert bootstrap_takes(per_take, mean, n_resamples=500, seed=4) != interval


def test_bootstrap_of_pooled_stats_and_degenerate_cases():
    rng = np.random.default_rng(13)
    takes = [nominal_stats(random_labels(rng, 3, 60, 3), n_classes=3) for _ in range(8)]
    interval = bootstrap_takes(takes, lambda s: krippendorff_alpha(pool(s)), n_resamples=200)
    assert interval.low <= interval.estimate.value <= interval.high
    single = bootstrap_takes(takes[:1], lambda s: krippendorff_alpha(pool(s)))
    assert single.low is None and single.reason == "one take: cannot resample takes"
    assert bootstrap_takes([], lambda s: Measure(1.0)).estimate.value is None
    never = bootstrap_takes([1, 2], lambda s: Measure(None, "no"), n_resamples=10)
    assert never.undefined == 10 and never.low is None
