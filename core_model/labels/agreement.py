"""Inter-rater agreement on the frame grid and between segments (docs/design/annotation.md#agreement), pure NumPy/SciPy.

Frame-level measures take a *label matrix*: one row per rater, one column per grid frame (see
``core_model.labels.fusion.label_matrix``). Missing ratings are negative values in an integer matrix or
NaN in a float matrix; an optional boolean ``observed`` mask can hide more.

Nominal measures are computed from :class:`NominalStats`, additive sufficient statistics of one
take (pair confusion counts, the Krippendorff coincidence matrix, Fleiss unit sums): pooling takes
is adding their stats (raters aligned by id), so project-level and per-rater numbers and
bootstrap resamples over takes never revisit frames.

Every measure returns a :class:`Measure`. Its ``value`` is None exactly when the measure is
undefined for the data (one rater, no shared frames, a single label in use, …), and ``reason``
then says why; nothing here raises on degenerate data. Proportions are fractions in [0, 1].
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from core_model.labels.fusion import Segments

Level = Literal["nominal", "ordinal", "interval"]
LEVELS: tuple[Level, ...] = ("nominal", "ordinal", "interval")
IOU_THRESHOLDS: tuple[float, ...] = (0.3, 0.5, 0.7)
# Integer-valued float ratings are coded by offset (no sort) when their range is at most this.
_DIRECT_CODE_RANGE = 1 << 16

T = TypeVar("T")
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Measure:
    """One agreement number: ``value`` (None when undefined, with ``reason``) and ``n``, the count
    of units it rests on (frames, frame pairs, rater pairs or segment pairs: each function says)."""

    value: float | None
    reason: str = ""
    n: int = 0

    @property
    def defined(self) -> bool:
        """Return whether the measure has a value."""
        return self.value is not None


def _undefined(reason: str, n: int = 0) -> Measure:
    return Measure(None, reason, n)


@dataclass(frozen=True, eq=False)
class PairwiseMeasure:
    """A measure for every rater pair: ``values[r, s]`` (NaN where undefined, and on the
    diagonal) with ``reasons[(r, s)]`` (r < s) for the undefined ones, ``frames[r, s]`` frames
    both rated, and ``mean``, the unweighted mean over the pairs with a value (``mean.n`` = those
    pairs)."""

    raters: tuple[Hashable, ...]
    values: FloatArray
    frames: IntArray
    reasons: dict[tuple[int, int], str]
    mean: Measure

    def pair(self, a: Hashable, b: Hashable) -> Measure:
        """Return the measure of raters ``a`` and ``b`` (ids as in ``raters``)."""
        r, s = sorted((self.raters.index(a), self.raters.index(b)))
        frames = int(self.frames[r, s])
        if np.isnan(self.values[r, s]):
            return _undefined(self.reasons.get((r, s), "a rater with itself"), frames)
        return Measure(float(self.values[r, s]), "", frames)


@dataclass(frozen=True)
class ClassAgreement:
    """One-vs-rest agreement on one class: its share of all ratings, the raw agreement on
    "class vs not class" pooled over rater pairs, the positive specific agreement
    2·both/(r-said + s-said), and binary nominal Krippendorff's α."""

    label: int
    prevalence: Measure
    percent: Measure
    specific: Measure
    alpha: Measure


@dataclass(frozen=True)
class RaterAgreement:
    """One rater against the other raters' per-frame plurality label (their most common label,
    used only where no other label has as many of their votes; frames where the others tie or
    nobody else rated are left out): raw agreement and Cohen's κ."""

    rater: Hashable
    percent: Measure
    kappa: Measure


@dataclass(frozen=True, eq=False)
class NominalStats:
    """Additive sufficient statistics of nominal labels 0..n_classes−1 for one take or a pool.

    ``pair_confusion[r, s, a, b]``: frames where rater r said a and rater s said b;
    ``consensus_confusion[r, a, b]``: frames where r said a and the unique plurality label of the
    others (their most common label, with no tie; not necessarily more than half) was b;
    ``coincidences``: Krippendorff's coincidence matrix (values = class ids);
    ``fleiss_*``: over frames every rater of the take rated, the unit count, Σ P_i and the per-class
    rating totals; ``label_counts``: ratings per class; ``frames``: grid frames.
    """

    raters: tuple[Hashable, ...]
    n_classes: int
    frames: int
    label_counts: IntArray
    pair_confusion: IntArray
    consensus_confusion: IntArray
    coincidences: FloatArray
    fleiss_units: int
    fleiss_agreement_sum: float
    fleiss_category_totals: IntArray

    def __add__(self, other: NominalStats) -> NominalStats:
        return pool([self, other])


def observed_mask(labels: npt.ArrayLike, observed: npt.ArrayLike | None = None) -> np.ndarray:
    """Return the boolean raters × frames mask of present ratings (not NaN / not negative, and
    ``observed`` where given)."""
    labels = _as_matrix(labels)
    mask = ~np.isnan(labels) if labels.dtype.kind in "fc" else labels >= 0
    if observed is not None:
        observed = np.asarray(observed, dtype=bool)
        if observed.shape != labels.shape:
            raise ValueError(f"observed has shape {observed.shape}, labels {labels.shape}")
        mask &= observed
    return mask


def nominal_stats(
    labels: npt.ArrayLike,
    *,
    n_classes: int | None = None,
    raters: Sequence[Hashable] | None = None,
    observed: npt.ArrayLike | None = None,
) -> NominalStats:
    """Return the additive nominal statistics of one take's label matrix (classes 0..n_classes−1,
    default max + 1; raters default 0..n−1)."""
    matrix = _as_matrix(labels)
    mask = observed_mask(matrix, observed)
    n_raters, n_frames = matrix.shape
    rater_ids = tuple(range(n_raters)) if raters is None else tuple(raters)
    if len(rater_ids) != n_raters or len(set(rater_ids)) != n_raters:
        raise ValueError(f"need {n_raters} distinct rater ids, got {len(rater_ids)}")
    codes = np.full(matrix.shape, -1, dtype=np.int64)
    present = matrix[mask]
    if present.size:
        if matrix.dtype.kind in "fc" and np.any(present != np.round(present)):
            raise ValueError("nominal labels must be integer class ids")
        if present.min() < 0:
            raise ValueError("class ids must be ≥ 0")
        codes[mask] = present.astype(np.int64)
    top = int(codes.max(initial=-1)) + 1
    n_classes = max(top, 1) if n_classes is None else int(n_classes)
    if top > n_classes:
        raise ValueError(f"a label {top - 1} is outside 0..{n_classes - 1}")
    return _stats_from_codes(codes, mask, n_classes, rater_ids, n_frames)


def pool(stats: Iterable[NominalStats]) -> NominalStats:
    """Return the statistics of several takes together (frames pooled), raters aligned by id in
    order of first appearance."""
    stats = list(stats)
    if not stats:
        raise ValueError("pool needs at least one NominalStats")
    raters, n_classes = _union(stats)
    n_raters = len(raters)
    pair = np.zeros((n_raters, n_raters, n_classes, n_classes), dtype=np.int64)
    consensus = np.zeros((n_raters, n_classes, n_classes), dtype=np.int64)
    coincidences = np.zeros((n_classes, n_classes))
    label_counts = np.zeros(n_classes, dtype=np.int64)
    fleiss_totals = np.zeros(n_classes, dtype=np.int64)
    for item in stats:
        v = item.n_classes
        _add_aligned(pair, consensus, item, raters)
        coincidences[:v, :v] += item.coincidences
        label_counts[:v] += item.label_counts
        fleiss_totals[:v] += item.fleiss_category_totals
    return NominalStats(
        raters=tuple(raters),
        n_classes=n_classes,
        frames=sum(item.frames for item in stats),
        label_counts=label_counts,
        pair_confusion=pair,
        consensus_confusion=consensus,
        coincidences=coincidences,
        fleiss_units=sum(item.fleiss_units for item in stats),
        fleiss_agreement_sum=float(sum(item.fleiss_agreement_sum for item in stats)),
        fleiss_category_totals=fleiss_totals,
    )


@dataclass(frozen=True, eq=False)
class StackedStats:
    """Per-take NominalStats on one rater axis (all their raters, in order of first appearance)
    and one class axis, stacked along a leading take axis, so that a weighted pool of the takes
    (a bootstrap resample's multiplicities) is one matrix product per statistic.

    Memory is takes × raters² × classes² integers: build it for the usual few raters, and use
    :func:`pool` when there are many."""

    raters: tuple[Hashable, ...]
    n_classes: int
    frames: IntArray
    label_counts: IntArray
    pair_confusion: IntArray
    consensus_confusion: IntArray
    coincidences: FloatArray
    fleiss_units: IntArray
    fleiss_agreement_sum: FloatArray
    fleiss_category_totals: IntArray

    @classmethod
    def build(cls, stats: Sequence[NominalStats]) -> StackedStats:
        """Return the takes' statistics stacked (take t is entry t of every array)."""
        if not stats:
            raise ValueError("StackedStats needs at least one NominalStats")
        raters, v_all = _union(stats)
        n_takes, n_raters = len(stats), len(raters)
        pair = np.zeros((n_takes, n_raters, n_raters, v_all, v_all), dtype=np.int64)
        consensus = np.zeros((n_takes, n_raters, v_all, v_all), dtype=np.int64)
        coincidences = np.zeros((n_takes, v_all, v_all))
        label_counts = np.zeros((n_takes, v_all), dtype=np.int64)
        fleiss_totals = np.zeros((n_takes, v_all), dtype=np.int64)
        for t, item in enumerate(stats):
            v = item.n_classes
            _add_aligned(pair[t], consensus[t], item, raters)
            coincidences[t, :v, :v] = item.coincidences
            label_counts[t, :v] = item.label_counts
            fleiss_totals[t, :v] = item.fleiss_category_totals
        return cls(
            raters=tuple(raters),
            n_classes=v_all,
            frames=np.array([item.frames for item in stats], dtype=np.int64),
            label_counts=label_counts,
            pair_confusion=pair,
            consensus_confusion=consensus,
            coincidences=coincidences,
            fleiss_units=np.array([item.fleiss_units for item in stats], dtype=np.int64),
            fleiss_agreement_sum=np.array([item.fleiss_agreement_sum for item in stats]),
            fleiss_category_totals=fleiss_totals,
        )

    def pool(self, weights: npt.ArrayLike) -> NominalStats:
        """Return Σ_t weights[t] · (take t's statistics) with every rater kept (a rater of no
        weighted take has zero counts, so their measures are undefined); integer weights."""
        w = np.asarray(weights)
        if w.shape != self.frames.shape or w.dtype.kind not in "iu" or np.any(w < 0):
            raise ValueError(f"need {self.frames.size} non-negative integer weights")
        w = w.astype(np.int64)

        def total(array: np.ndarray) -> np.ndarray:
            return np.tensordot(w.astype(array.dtype), array, axes=1)

        return NominalStats(
            raters=self.raters,
            n_classes=self.n_classes,
            frames=int(w @ self.frames),
            label_counts=total(self.label_counts),
            pair_confusion=total(self.pair_confusion),
            consensus_confusion=total(self.consensus_confusion),
            coincidences=total(self.coincidences),
            fleiss_units=int(w @ self.fleiss_units),
            fleiss_agreement_sum=float(w @ self.fleiss_agreement_sum),
            fleiss_category_totals=total(self.fleiss_category_totals),
        )


def _union(stats: Sequence[NominalStats]) -> tuple[dict[Hashable, int], int]:
    """Return every rater of the takes → its position (first appearance first), and the classes."""
    raters: dict[Hashable, int] = {}
    for item in stats:
        for rater in item.raters:
            raters.setdefault(rater, len(raters))
    return raters, max(item.n_classes for item in stats)


def _add_aligned(
    pair: IntArray, consensus: IntArray, item: NominalStats, raters: dict[Hashable, int]
) -> None:
    """Add one take's rater-indexed counts into arrays on the union's rater axis."""
    v, k = item.n_classes, len(item.raters)
    index = np.array([raters[rater] for rater in item.raters], dtype=np.int64)
    if np.array_equal(index, np.arange(k)):
        # The usual case (every take has the first raters in the same order): plain slices,
        # several times cheaper than fancy indexing in a bootstrap that pools thousands of times.
        pair[:k, :k, :v, :v] += item.pair_confusion
        consensus[:k, :v, :v] += item.consensus_confusion
    else:
        pair[index[:, None], index[None, :], :v, :v] += item.pair_confusion
        consensus[index, :v, :v] += item.consensus_confusion


def percent_agreement(data: npt.ArrayLike | NominalStats) -> PairwiseMeasure:
    """Return, per rater pair, the share of frames both rated on which they give the same label
    (the BEAT appendix measure), and its mean over pairs."""
    return _pairwise(_as_stats(data), _percent, "agreement")


def cohen_kappa(data: npt.ArrayLike | NominalStats) -> PairwiseMeasure:
    """Return Cohen's κ per rater pair over the frames both rated, and its mean over pairs."""
    return _pairwise(_as_stats(data), _kappa, "κ")


def fleiss_kappa(data: npt.ArrayLike | NominalStats) -> Measure:
    """Return Fleiss' κ over the frames every rater rated (``n`` = those frames).

    Pooled takes with different rater counts use each frame's own count in P_i and
    p_k = Σ n_ik / Σ n_i, which is Fleiss' formula when the counts are equal."""
    stats = _as_stats(data)
    units = stats.fleiss_units
    if units == 0:
        if len(stats.raters) < 2:
            return _undefined("fewer than two raters")
        return _undefined("no frame was rated by every rater")
    totals = stats.fleiss_category_totals
    shares = totals / totals.sum()
    expected = float(np.sum(shares**2))
    observed = stats.fleiss_agreement_sum / units
    if expected >= 1.0:
        return _undefined("only one label occurs: κ undefined (raw agreement 1)", units)
    return Measure((observed - expected) / (1.0 - expected), "", units)


def krippendorff_alpha(
    data: npt.ArrayLike | Sequence[npt.ArrayLike] | NominalStats,
    *,
    level: Level = "nominal",
    observed: npt.ArrayLike | None = None,
) -> Measure:
    """Return Krippendorff's α for a label matrix, a sequence of matrices (one per take, frames
    pooled) or NominalStats (values = class ids); ``n`` = pairable ratings (frames with ≥ 2).

    Missing ratings are allowed; the coincidence matrix is built with bincount in O(frames)
    memory. Ordinal and interval use the numeric values (ranks of the values for ordinal)."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    if isinstance(data, NominalStats):
        return alpha_from_coincidences(
            data.coincidences, np.arange(data.n_classes, dtype=np.float64), level=level
        )
    if _is_one_matrix(data):
        takes: list[np.ndarray] = [_as_matrix(data)]
        masks = [observed]
    else:
        takes = [_as_matrix(take) for take in data]  # type: ignore[union-attr]
        if observed is not None:
            raise ValueError("pass observed only with a single label matrix")
        masks = [None] * len(takes)
    masks = [observed_mask(take, mask) for take, mask in zip(takes, masks, strict=True)]
    values = _value_domain(takes, masks)
    coincidences = np.zeros((values.size, values.size))
    for take, mask in zip(takes, masks, strict=True):
        codes = _encode(take, mask, values, checked=True)
        coincidences += _coincidences(codes, mask, values.size)
    return alpha_from_coincidences(coincidences, values, level=level)


def coincidence_matrix(
    labels: npt.ArrayLike, values: npt.ArrayLike, *, observed: npt.ArrayLike | None = None
) -> FloatArray:
    """Return Krippendorff's V×V coincidence matrix of one label matrix over the value domain
    ``values`` (sorted; every present rating must be in it): o_ck = Σ_u pairs(c, k in u)/(m_u − 1).

    Built from per-rater-pair bincounts (or per-frame value counts when raters outnumber values)
    so memory stays O(frames), never frames × V × V."""
    matrix = _as_matrix(labels)
    mask = observed_mask(matrix, observed)
    domain = np.asarray(values, dtype=np.float64).reshape(-1)
    return _coincidences(_encode(matrix, mask, domain), mask, domain.size)


def _encode(
    matrix: np.ndarray, mask: np.ndarray, domain: FloatArray, *, checked: bool = False
) -> IntArray:
    """Return each present rating's index in ``domain`` (−1 where missing), row by row with dense
    operations (boolean gathers are several times slower than a where). ``checked``: the domain
    was built from these very ratings, so skip validating them."""
    codes = np.full(matrix.shape, -1, dtype=np.intp)
    lookup = _integer_lookup(domain)
    for row in range(matrix.shape[0]):
        rated = mask[row]
        if not rated.any():
            continue
        ratings = matrix[row]
        if lookup is not None and (
            checked
            or ratings.dtype.kind not in "fc"
            or np.all(ratings == np.round(ratings), where=rated)
        ):
            offset = (np.where(rated, ratings, domain[0]) - domain[0]).astype(np.intp)
            if not checked and (offset.min() < 0 or offset.max() >= lookup.size):
                raise ValueError("a rating is not in the value domain")
            position = lookup[offset]
        else:
            filled = np.where(rated, ratings, domain[0] if domain.size else 0.0)
            position = np.minimum(np.searchsorted(domain, filled), max(domain.size - 1, 0))
            if domain.size == 0 or not np.all(domain[position] == filled, where=rated):
                raise ValueError("a rating is not in the value domain")
        if not checked and not np.all(position >= 0, where=rated):
            raise ValueError("a rating is not in the value domain")
        codes[row] = np.where(rated, position, -1)
    return codes


def alpha_from_coincidences(
    coincidences: npt.ArrayLike, values: npt.ArrayLike, *, level: Level = "nominal"
) -> Measure:
    """Return Krippendorff's α = 1 − (n−1)·Σ o_ck δ²_ck / Σ n_c n_k δ²_ck from a coincidence
    matrix over the sorted numeric ``values``."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
    o = np.asarray(coincidences, dtype=np.float64)
    domain = np.asarray(values, dtype=np.float64)
    marginals = o.sum(axis=1)
    total = float(marginals.sum())
    pairable = int(round(total))
    if total <= 0:
        return _undefined("no frame has two or more ratings")
    if level == "nominal":
        delta = 1.0 - np.eye(domain.size)
    elif level == "interval":
        delta = (domain[:, None] - domain[None, :]) ** 2
    else:
        cumulative = np.cumsum(marginals)
        low = np.minimum.outer(np.arange(domain.size), np.arange(domain.size))
        high = np.maximum.outer(np.arange(domain.size), np.arange(domain.size))
        between = cumulative[high] - cumulative[low] + marginals[low]
        delta = (between - (marginals[:, None] + marginals[None, :]) / 2.0) ** 2
    expected = float(marginals @ delta @ marginals)
    if expected <= 0:
        return _undefined(
            "only one value occurs: no variation, α undefined (raw agreement 1)", pairable
        )
    observed_disagreement = float(np.sum(o * delta))
    return Measure(1.0 - (total - 1.0) * observed_disagreement / expected, "", pairable)


def per_class_agreement(data: npt.ArrayLike | NominalStats) -> list[ClassAgreement]:
    """Return one-vs-rest agreement for every class (share, raw, specific, binary α)."""
    stats = _as_stats(data)
    n_raters = len(stats.raters)
    upper = np.triu(np.ones((n_raters, n_raters), dtype=bool), k=1)
    pairs = stats.pair_confusion[upper].sum(axis=0)  # unordered pairs, V×V
    pair_frames = int(pairs.sum())
    ratings = int(stats.label_counts.sum())
    o = stats.coincidences
    results = []
    for label in range(stats.n_classes):
        both = int(pairs[label, label])
        first_said = int(pairs[label].sum())
        second_said = int(pairs[:, label].sum())
        neither = pair_frames - first_said - second_said + both
        if ratings:
            prevalence = Measure(int(stats.label_counts[label]) / ratings, "", ratings)
        else:
            prevalence = _undefined("no ratings")
        if pair_frames:
            percent = Measure((both + neither) / pair_frames, "", pair_frames)
        else:
            percent = _undefined("no frame was rated by two raters")
        said = first_said + second_said
        if said:
            specific = Measure(2 * both / said, "", said)
        else:
            specific = _undefined("no rater pair used this class on a shared frame", pair_frames)
        rest = np.ones(stats.n_classes, dtype=bool)
        rest[label] = False
        binary = np.array(
            [
                [o[label, label], o[label, rest].sum()],
                [o[rest, label].sum(), o[np.ix_(rest, rest)].sum()],
            ]
        )
        alpha = alpha_from_coincidences(binary, np.array([0.0, 1.0]))
        results.append(ClassAgreement(label, prevalence, percent, specific, alpha))
    return results


def confusion_matrix(data: npt.ArrayLike | NominalStats) -> IntArray:
    """Return the V×V confusion counts pooled over ordered rater pairs (each unordered pair
    counted both ways, so the matrix is symmetric and sums to twice the frame pairs)."""
    stats = _as_stats(data)
    n_raters = len(stats.raters)
    off_diagonal = ~np.eye(n_raters, dtype=bool)
    return stats.pair_confusion[off_diagonal].sum(axis=0)


def rater_agreement(data: npt.ArrayLike | NominalStats) -> list[RaterAgreement]:
    """Return each rater's raw agreement and κ against the others' per-frame unique plurality
    label (``n`` = the frames where the others have one)."""
    stats = _as_stats(data)
    results = []
    for index, rater in enumerate(stats.raters):
        confusion = stats.consensus_confusion[index]
        frames = int(confusion.sum())
        if frames:
            percent = Measure(float(np.trace(confusion)) / frames, "", frames)
        else:
            percent = _undefined("no frame where the other raters have a unique most common label")
        results.append(RaterAgreement(rater, percent, _kappa(confusion)))
    return results


@dataclass(frozen=True, eq=False)
class SegmentMatch:
    """An optimal one-to-one matching of reference and candidate segments at IoU ≥ threshold:
    pair k is ``reference[k]`` ↔ ``candidate[k]`` with temporal IoU ``iou[k]``."""

    threshold: float
    reference: IntArray
    candidate: IntArray
    iou: FloatArray


@dataclass(frozen=True, eq=False)
class SegmentAgreement:
    """Event-level agreement of a candidate rater with a reference at one IoU threshold.

    Counts and per-pair errors are kept so that results pool by :func:`pool_segment_agreement`.
    Signed errors are candidate − reference in ms; ``keyword_jaccard`` holds one value per
    matched pair where at least one side names keywords (pairs where both name none are only
    counted in ``keyword_both_empty``)."""

    threshold: float
    n_reference: int
    n_candidate: int
    matched: int
    onset_errors_ms: FloatArray
    offset_errors_ms: FloatArray
    keyword_jaccards: FloatArray
    keyword_both_empty: int

    @property
    def precision(self) -> Measure:
        """Return matched / candidate segments."""
        if self.n_candidate == 0:
            return _undefined("the candidate has no segments")
        return Measure(self.matched / self.n_candidate, "", self.n_candidate)

    @property
    def recall(self) -> Measure:
        """Return matched / reference segments."""
        if self.n_reference == 0:
            return _undefined("the reference has no segments")
        return Measure(self.matched / self.n_reference, "", self.n_reference)

    @property
    def f1(self) -> Measure:
        """Return 2·matched / (reference + candidate segments), the harmonic mean of P and R."""
        total = self.n_reference + self.n_candidate
        if total == 0:
            return _undefined("neither side has segments")
        return Measure(2 * self.matched / total, "", total)

    @property
    def onset_error_ms(self) -> Measure:
        """Return the median absolute onset error of matched pairs in ms."""
        return _median_abs(self.onset_errors_ms)

    @property
    def offset_error_ms(self) -> Measure:
        """Return the median absolute offset error of matched pairs in ms."""
        return _median_abs(self.offset_errors_ms)

    @property
    def keyword_jaccard(self) -> Measure:
        """Return the mean keyword Jaccard over matched pairs that name any keyword."""
        if self.keyword_jaccards.size == 0:
            reason = "no matched pair names keywords" if self.matched else "no matched segments"
            return _undefined(reason)
        return Measure(float(self.keyword_jaccards.mean()), "", int(self.keyword_jaccards.size))


def temporal_iou(
    a_starts: npt.ArrayLike, a_ends: npt.ArrayLike, b_starts: npt.ArrayLike, b_ends: npt.ArrayLike
) -> FloatArray:
    """Return the elementwise temporal IoU of intervals a and b (0 where the union is empty)."""
    a_starts, a_ends = np.asarray(a_starts, float), np.asarray(a_ends, float)
    b_starts, b_ends = np.asarray(b_starts, float), np.asarray(b_ends, float)
    inter = np.clip(np.minimum(a_ends, b_ends) - np.maximum(a_starts, b_starts), 0.0, None)
    union = np.clip(a_ends - a_starts, 0, None) + np.clip(b_ends - b_starts, 0, None) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def match_segments(
    reference: Segments, candidate: Segments, *, threshold: float = 0.5
) -> SegmentMatch:
    """Return the matching with the most pairs of IoU ≥ threshold, and among those the largest
    total IoU (linear_sum_assignment per connected group of overlapping segments)."""
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    ref_index, cand_index = _overlapping_pairs(reference, candidate)
    iou = temporal_iou(
        reference.starts[ref_index],
        reference.ends[ref_index],
        candidate.starts[cand_index],
        candidate.ends[cand_index],
    )
    eligible = iou >= threshold
    ref_index, cand_index, iou = ref_index[eligible], cand_index[eligible], iou[eligible]
    empty = np.zeros(0, dtype=np.int64)
    if iou.size == 0:
        return SegmentMatch(threshold, empty, empty, np.zeros(0))
    n_ref = len(reference)
    graph = coo_matrix(
        (np.ones(iou.size), (ref_index, n_ref + cand_index)),
        shape=(n_ref + len(candidate),) * 2,
    )
    _, component = connected_components(graph, directed=False)
    edge_component = component[ref_index]
    order = np.argsort(edge_component, kind="stable")
    ref_index, cand_index, iou = ref_index[order], cand_index[order], iou[order]
    bounds = np.flatnonzero(np.diff(edge_component[order])) + 1
    matched_ref, matched_cand, matched_iou = [], [], []
    for rows, cols, weights in zip(
        np.split(ref_index, bounds),
        np.split(cand_index, bounds),
        np.split(iou, bounds),
        strict=True,
    ):
        if rows.size == 1:
            matched_ref.append(rows)
            matched_cand.append(cols)
            matched_iou.append(weights)
            continue
        row_ids, row_pos = np.unique(rows, return_inverse=True)
        col_ids, col_pos = np.unique(cols, return_inverse=True)
        # Weight ≥ 1 + IoU beats any number of non-edges, so the optimum has the most pairs first.
        bonus = min(row_ids.size, col_ids.size) + 1
        gain = np.zeros((row_ids.size, col_ids.size))
        gain[row_pos, col_pos] = bonus + weights
        chosen_rows, chosen_cols = linear_sum_assignment(gain, maximize=True)
        real = gain[chosen_rows, chosen_cols] > 0
        chosen_rows, chosen_cols = chosen_rows[real], chosen_cols[real]
        matched_ref.append(row_ids[chosen_rows])
        matched_cand.append(col_ids[chosen_cols])
        matched_iou.append(gain[chosen_rows, chosen_cols] - bonus)
    ref_out = np.concatenate(matched_ref)
    order = np.argsort(ref_out, kind="stable")
    return SegmentMatch(
        threshold,
        ref_out[order],
        np.concatenate(matched_cand)[order],
        np.concatenate(matched_iou)[order],
    )


def segment_agreement(
    reference: Segments,
    candidate: Segments,
    *,
    thresholds: Sequence[float] = IOU_THRESHOLDS,
) -> list[SegmentAgreement]:
    """Return event-level agreement (P/R/F1, onset/offset errors, keyword Jaccard) of a
    candidate rater's segments with a reference's, one result per IoU threshold."""
    results = []
    for threshold in thresholds:
        match = match_segments(reference, candidate, threshold=threshold)
        onset = (candidate.starts[match.candidate] - reference.starts[match.reference]) * 1000.0
        offset = (candidate.ends[match.candidate] - reference.ends[match.reference]) * 1000.0
        jaccards = []
        both_empty = 0
        for r, c in zip(match.reference, match.candidate, strict=True):
            words_r, words_c = reference.keywords(int(r)), candidate.keywords(int(c))
            if words_r.size == 0 and words_c.size == 0:
                both_empty += 1
                continue
            shared = np.intersect1d(words_r, words_c, assume_unique=True).size
            jaccards.append(shared / (words_r.size + words_c.size - shared))
        results.append(
            SegmentAgreement(
                threshold=float(threshold),
                n_reference=len(reference),
                n_candidate=len(candidate),
                matched=int(match.reference.size),
                onset_errors_ms=onset,
                offset_errors_ms=offset,
                keyword_jaccards=np.asarray(jaccards, dtype=np.float64),
                keyword_both_empty=both_empty,
            )
        )
    return results


def pool_segment_agreement(results: Iterable[SegmentAgreement]) -> SegmentAgreement:
    """Return the pooled result of several pairs or takes at one threshold (counts summed, errors
    and Jaccards concatenated; pooling both orders of each pair gives P = R = F1)."""
    results = list(results)
    if not results:
        raise ValueError("pool_segment_agreement needs at least one result")
    thresholds = {item.threshold for item in results}
    if len(thresholds) != 1:
        raise ValueError(f"cannot pool different IoU thresholds {sorted(thresholds)}")
    return SegmentAgreement(
        threshold=results[0].threshold,
        n_reference=sum(item.n_reference for item in results),
        n_candidate=sum(item.n_candidate for item in results),
        matched=sum(item.matched for item in results),
        onset_errors_ms=np.concatenate([item.onset_errors_ms for item in results]),
        offset_errors_ms=np.concatenate([item.offset_errors_ms for item in results]),
        keyword_jaccards=np.concatenate([item.keyword_jaccards for item in results]),
        keyword_both_empty=sum(item.keyword_both_empty for item in results),
    )


@dataclass(frozen=True)
class Interval:
    """A percentile bootstrap confidence interval from resampling takes: ``estimate`` on all
    takes, ``low``/``high`` (None when no interval can be formed, see ``reason``), and how many of
    the ``resamples`` gave an undefined statistic (left out of the percentiles)."""

    estimate: Measure
    low: float | None
    high: float | None
    confidence: float
    resamples: int
    undefined: int
    reason: str = ""


def bootstrap_takes(
    takes: Sequence[T],
    statistic: Callable[[Sequence[T]], Measure],
    *,
    n_resamples: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
) -> Interval:
    """Return a seeded percentile bootstrap CI of ``statistic`` over resamples of whole takes
    (never frames: frames of one take are not independent).

    Pass per-take NominalStats (statistic e.g. ``lambda s: fleiss_kappa(pool(s))``) so that a
    resample only adds small matrices."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if n_resamples < 1:
        raise ValueError("n_resamples must be ≥ 1")
    takes = list(takes)
    if not takes:
        return Interval(_undefined("no takes"), None, None, confidence, 0, 0, "no takes")
    estimate = statistic(takes)
    if len(takes) < 2:
        return Interval(estimate, None, None, confidence, 0, 0, "one take: cannot resample takes")
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(n_resamples):
        picks = rng.integers(0, len(takes), size=len(takes))
        result = statistic([takes[index] for index in picks])
        if result.defined:
            values.append(result.value)
    undefined = n_resamples - len(values)
    if not values:
        return Interval(
            estimate,
            None,
            None,
            confidence,
            n_resamples,
            undefined,
            "the statistic is undefined on every resample",
        )
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(np.asarray(values), [tail, 1.0 - tail])
    reason = f"{undefined} of {n_resamples} resamples undefined" if undefined else ""
    return Interval(estimate, float(low), float(high), confidence, n_resamples, undefined, reason)


def _stats_from_codes(
    codes: IntArray,
    mask: np.ndarray,
    n_classes: int,
    raters: tuple[Hashable, ...],
    n_frames: int,
) -> NominalStats:
    n_raters = codes.shape[0]
    v = n_classes
    pair = np.zeros((n_raters, n_raters, v, v), dtype=np.int64)
    for r in range(n_raters):
        for s in range(r + 1, n_raters):
            both = mask[r] & mask[s]
            counts = np.bincount(codes[r, both] * v + codes[s, both], minlength=v * v)
            pair[r, s] = counts.reshape(v, v)
            pair[s, r] = pair[r, s].T
    class_counts = np.zeros((v, n_frames), dtype=np.int32)
    for label in range(v):
        class_counts[label] = (codes == label).sum(axis=0)
    consensus = np.zeros((n_raters, v, v), dtype=np.int64)
    for r in range(n_raters):
        others = class_counts.copy()
        rated = np.flatnonzero(mask[r])
        others[codes[r, rated], rated] -= 1
        top = others.max(axis=0, initial=0)
        unique_top = (others == top).sum(axis=0) == 1
        clear = mask[r] & (top > 0) & unique_top
        plurality = np.argmax(others[:, clear], axis=0)
        counts = np.bincount(codes[r, clear] * v + plurality, minlength=v * v)
        consensus[r] = counts.reshape(v, v)
    complete = mask.all(axis=0) if n_raters >= 2 else np.zeros(n_frames, dtype=bool)
    unit_counts = class_counts[:, complete].astype(np.int64)
    if n_raters >= 2 and unit_counts.shape[1]:
        agreement_sum = float(
            np.sum(((unit_counts**2).sum(axis=0) - n_raters) / (n_raters * (n_raters - 1)))
        )
    else:
        agreement_sum = 0.0
    return NominalStats(
        raters=raters,
        n_classes=v,
        frames=n_frames,
        label_counts=np.bincount(codes[mask], minlength=v).astype(np.int64),
        pair_confusion=pair,
        consensus_confusion=consensus,
        coincidences=_coincidences(codes, mask, v),
        fleiss_units=int(complete.sum()),
        fleiss_agreement_sum=agreement_sum,
        fleiss_category_totals=unit_counts.sum(axis=1),
    )


def _coincidences(codes: IntArray, mask: np.ndarray, n_values: int) -> FloatArray:
    """Return o_ck = Σ_u n_uc (n_uk − [c = k]) / (m_u − 1) over frames u with m_u ≥ 2 ratings."""
    v = n_values
    o = np.zeros((v, v))
    if v == 0:
        return o
    n_raters = codes.shape[0]
    ratings = mask.sum(axis=0, dtype=np.int32)
    pairable = ratings >= 2
    if not pairable.any():
        return o
    weight = np.divide(1.0, ratings - 1, out=np.zeros(ratings.shape), where=pairable)
    if n_raters * (n_raters - 1) // 2 <= max(v, 4):
        for r in range(n_raters):
            for s in range(r + 1, n_raters):
                both = mask[r] & mask[s]
                # Dense: frames not rated by both land in bin 0 with weight 0.
                pair_codes = np.where(both, codes[r] * v + codes[s], 0)
                counts = np.bincount(pair_codes, weights=weight * both, minlength=v * v)
                counts = counts.reshape(v, v)
                o += counts + counts.T
        return o
    # Many raters: per-frame value counts (frames × V, still linear in frames) and one product.
    units = np.flatnonzero(pairable)
    sub_mask = mask[:, units]
    unit_of = np.broadcast_to(np.arange(units.size), sub_mask.shape)[sub_mask]
    value_counts = (
        np.bincount(unit_of * v + codes[:, units][sub_mask], minlength=units.size * v)
        .reshape(units.size, v)
        .astype(np.float64)
    )
    unit_weight = weight[units]
    o = value_counts.T @ (value_counts * unit_weight[:, None])
    o -= np.diag(unit_weight @ value_counts)
    return o


def _value_domain(takes: Sequence[np.ndarray], masks: Sequence[np.ndarray]) -> FloatArray:
    """Return the sorted distinct values of all present ratings, row by row (small-range
    integers, the usual labels, are found by offset without sorting)."""
    rows = [
        (take[row], mask[row])
        for take, mask in zip(takes, masks, strict=True)
        for row in range(take.shape[0])
        if mask[row].any()
    ]
    if not rows:
        return np.zeros(0)
    # Any present rating is a valid start value for a masked minimum or maximum.
    starts = [ratings[np.argmax(rated)] for ratings, rated in rows]
    low = min(
        float(np.min(ratings, where=rated, initial=start))
        for (ratings, rated), start in zip(rows, starts, strict=True)
    )
    high = max(
        float(np.max(ratings, where=rated, initial=start))
        for (ratings, rated), start in zip(rows, starts, strict=True)
    )
    integral = all(
        ratings.dtype.kind not in "fc" or np.all(ratings == np.round(ratings), where=rated)
        for ratings, rated in rows
    )
    if integral and high - low <= _DIRECT_CODE_RANGE:
        span = int(high - low) + 1
        seen = np.zeros(span + 1, dtype=bool)  # the last slot takes the missing ratings
        for ratings, rated in rows:
            seen[np.where(rated, ratings - low, span).astype(np.intp)] = True
        return np.flatnonzero(seen[:span]).astype(np.float64) + low
    return np.unique(
        np.concatenate([np.unique(ratings[rated].astype(np.float64)) for ratings, rated in rows])
    )


def _integer_lookup(domain: FloatArray) -> IntArray | None:
    """Return value − min(domain) → code for a small-range integer domain, else None."""
    if domain.size == 0 or np.any(domain != np.round(domain)):
        return None
    span = int(domain[-1] - domain[0]) + 1
    if span > _DIRECT_CODE_RANGE:
        return None
    lookup = np.full(span, -1, dtype=np.int32)
    lookup[(domain - domain[0]).astype(np.int64)] = np.arange(domain.size, dtype=np.int32)
    return lookup


def _kappa(confusion: np.ndarray) -> Measure:
    total = int(confusion.sum())
    if total == 0:
        return _undefined("the raters share no frame")
    observed = float(np.trace(confusion)) / total
    expected = float(confusion.sum(axis=1) @ confusion.sum(axis=0)) / total**2
    if expected >= 1.0:
        return _undefined("both raters use one and the same label only: κ undefined", total)
    return Measure((observed - expected) / (1.0 - expected), "", total)


def _percent(confusion: np.ndarray) -> Measure:
    total = int(confusion.sum())
    if total == 0:
        return _undefined("the raters share no frame")
    return Measure(float(np.trace(confusion)) / total, "", total)


def _pairwise(
    stats: NominalStats, measure: Callable[[np.ndarray], Measure], name: str
) -> PairwiseMeasure:
    n_raters = len(stats.raters)
    values = np.full((n_raters, n_raters), np.nan)
    reasons = {}
    for r in range(n_raters):
        for s in range(r + 1, n_raters):
            result = measure(stats.pair_confusion[r, s])
            if result.defined:
                values[r, s] = values[s, r] = result.value
            else:
                reasons[(r, s)] = result.reason
    frames = stats.pair_confusion.sum(axis=(2, 3))
    np.fill_diagonal(frames, 0)
    return PairwiseMeasure(stats.raters, values, frames, reasons, _pair_mean(values, frames, name))


def _pair_mean(values: FloatArray, frames: IntArray, name: str) -> Measure:
    n_raters = values.shape[0]
    if n_raters < 2:
        return _undefined("fewer than two raters")
    upper = np.triu(np.ones_like(values, dtype=bool), k=1)
    pair_values = values[upper]
    defined = ~np.isnan(pair_values)
    n_pairs = int(upper.sum())
    if not defined.any():
        if not frames[upper].any():
            return _undefined("no two raters share a frame")
        return _undefined(f"{name} is undefined for every rater pair")
    skipped = n_pairs - int(defined.sum())
    reason = f"{skipped} of {n_pairs} pairs undefined and left out" if skipped else ""
    return Measure(float(pair_values[defined].mean()), reason, int(defined.sum()))


def _median_abs(errors: FloatArray) -> Measure:
    if errors.size == 0:
        return _undefined("no matched segments")
    return Measure(float(np.median(np.abs(errors))), "", int(errors.size))


def _overlapping_pairs(reference: Segments, candidate: Segments) -> tuple[IntArray, IntArray]:
    """Return all (reference, candidate) index pairs whose intervals overlap by more than zero."""
    empty = np.zeros(0, dtype=np.int64)
    if len(reference) == 0 or len(candidate) == 0:
        return empty, empty
    order = np.argsort(candidate.starts, kind="stable")
    cand_starts = candidate.starts[order]
    # Running max of ends over start order: every candidate before `first` ends at or before
    # the reference's start.
    reach = np.maximum.accumulate(candidate.ends[order])
    first = np.searchsorted(reach, reference.starts, side="right")
    stop = np.searchsorted(cand_starts, reference.ends, side="left")
    counts = np.maximum(stop - first, 0)
    ref_index = np.repeat(np.arange(len(reference), dtype=np.int64), counts)
    offsets = np.cumsum(counts) - counts
    within = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(offsets, counts)
    cand_sorted = np.repeat(first, counts) + within
    cand_index = order[cand_sorted]
    overlap = np.minimum(reference.ends[ref_index], candidate.ends[cand_index]) - np.maximum(
        reference.starts[ref_index], candidate.starts[cand_index]
    )
    keep = overlap > 0
    return ref_index[keep], cand_index[keep]


def _is_one_matrix(data: object) -> bool:
    if isinstance(data, np.ndarray):
        return data.ndim == 2
    first = next(iter(data), None)  # type: ignore[call-overload]
    return first is None or np.ndim(first) != 2


def _as_stats(data: npt.ArrayLike | NominalStats) -> NominalStats:
    return data if isinstance(data, NominalStats) else nominal_stats(data)


def _as_matrix(labels: npt.ArrayLike) -> np.ndarray:
    matrix = np.asarray(labels)
    if matrix.ndim != 2:
        raise ValueError(f"a label matrix is raters × frames (2-D), got shape {matrix.shape}")
    if matrix.dtype.kind not in "iufcb":
        raise ValueError(f"labels must be numeric, got dtype {matrix.dtype}")
    return matrix
