"""Study planner: the power of a Likert study's tests by simulation, pure NumPy/SciPy (issue 14).

Given a study's design (its clips, each a method's clip of one speech segment, and how many clips a
participant rates) and a model of one question's ratings, simulate many studies of n participants,
run on each the tests the analysis runs (core_model/stats/study_analysis/comparisons.py: per method pair a Wilcoxon
signed-rank or Mann–Whitney test on participant means, Holm's correction; Williams' test of
whether the clip mean rating follows SRGR better than L1 diversity) and report, per n, the share
of simulated studies in which each test rejects at α: its power, with a Clopper–Pearson interval
for the Monte Carlo error.

The model of one rating, in points of the question's scale (docs/STUDIES.md, "Planning a study"):

    latent = μ_method + c_clip + b_participant + e,  c ~ N(0, clip_sd²), b ~ N(0, rater_sd²),
             e ~ N(0, residual_sd²);   rating = latent rounded to the nearest point, 1 … points.

A clip's SRGR and L1 diversity are jointly normal with its latent quality q = μ_method + c_clip
(standardised over the design's clips) with the assumed correlations.

Vectorisation: playlists do not depend on the ratings, so they are drawn once per plan with the
study's own rule (core_model.stats.playlists.playlist_build, least-rated clips first) for the largest n,
and every smaller n analyses the first n participants of the same simulated studies (common
random numbers). Everything else is batched over simulated studies: no Python loop over
participants, ratings or studies. The tests are vectorised re-implementations of the ones
analysis.py calls through scipy, with the same choice of exact, permutation or asymptotic
p-values; tests/studies/test_power.py checks them against analysis.py.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache
from itertools import combinations
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import special, stats

from core_model.stats.playlists import Candidate, playlist_build

ALPHA = 0.05
TARGET_POWER = 0.8
CONFIDENCE = 0.95
DEFAULT_PARTICIPANTS: tuple[int, ...] = (10, 20, 40, 80, 160)
# Assumptions when nothing else is said: close to a crowdsourced 5-point study.
DEFAULT_RATER_SD = 0.5
DEFAULT_CLIP_SD = 0.5
DEFAULT_RESIDUAL_SD = 0.8
DEFAULT_EFFECT_SIZE = 0.3
DEFAULT_RHO_SRGR = 0.4
DEFAULT_RHO_L1DIV = 0.2
DEFAULT_RHO_SRGR_L1DIV = 0.3
# Correlations estimated from a pilot are kept inside this bound (a disattenuated r can pass ±1).
PILOT_RHO_BOUND = 0.95
# Below this reliability the pilot's clip means are too noisy to disattenuate a correlation.
PILOT_MIN_RELIABILITY = 0.1
PILOT_MIN_CLIPS = 4
# The branch points of analysis.py's tests (scipy 1.17's method="auto").
WILCOXON_ASYMPTOTIC_ABOVE_N = 50
WILCOXON_PERMUTATION_MAX_N = 13
MWU_SMALL_MAX_N = 8
MWU_PERMUTATION_MAX_SPLITS = 9999
# scipy.stats.permutation_test's tolerance for "equal" statistics.
_PERMUTATION_RTOL = 100 * np.finfo(np.float64).eps
# Simulated studies per batch: bounds memory at ~(batch × participants × clips) floats.
_BATCH = 200

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


# --------------------------------------------------------------------------------------------
# Design and assumptions
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Design:
    """A study's clips (method and speech segment of each) and the clips per participant."""

    methods: tuple[str, ...]
    clip_method: tuple[int, ...]
    clip_segment: tuple[str, ...]
    clips_per_participant: int

    def __post_init__(self) -> None:
        if not self.methods:
            raise ValueError("a design needs at least one method")
        if len(self.clip_method) != len(self.clip_segment):
            raise ValueError("clip_method and clip_segment differ in length")
        if any(not 0 <= m < len(self.methods) for m in self.clip_method):
            raise ValueError("a clip's method index is out of range")
        missing = sorted(set(range(len(self.methods))) - set(self.clip_method))
        if missing:
            raise ValueError(f"method {self.methods[missing[0]]!r} has no clip")
        if self.clips_per_participant < 1:
            raise ValueError("clips_per_participant must be at least 1")

    @classmethod
    def grid(
        cls, methods: Sequence[str], clips_per_method: int, clips_per_participant: int
    ) -> Design:
        """Return the design where each of clips_per_method segments has a clip of every method."""
        if clips_per_method < 1:
            raise ValueError("clips_per_method must be at least 1")
        return cls(
            methods=tuple(methods),
            clip_method=tuple(m for _ in range(clips_per_method) for m in range(len(methods))),
            clip_segment=tuple(
                f"segment-{g}" for g in range(clips_per_method) for _ in range(len(methods))
            ),
            clips_per_participant=clips_per_participant,
        )

    @property
    def n_clips(self) -> int:
        """Return the number of clips."""
        return len(self.clip_method)

    @property
    def playlist_length(self) -> int:
        """Return the clips a playlist holds: clips_per_participant, at most one per segment."""
        return min(self.clips_per_participant, len(set(self.clip_segment)))

    def summary(self) -> dict[str, Any]:
        """Return the design as JSON data."""
        per_method = np.bincount(np.asarray(self.clip_method), minlength=len(self.methods))
        return {
            "methods": list(self.methods),
            "clips": self.n_clips,
            "clips_per_method": {m: int(c) for m, c in zip(self.methods, per_method, strict=True)},
            "segments": len(set(self.clip_segment)),
            "clips_per_participant": self.clips_per_participant,
            "playlist_length": self.playlist_length,
        }


@dataclass(frozen=True)
class Assumptions:
    """The model of one question's ratings, in points of its scale (see the module docstring)."""

    points: int
    method_means: tuple[float, ...]
    rater_sd: float = DEFAULT_RATER_SD
    clip_sd: float = DEFAULT_CLIP_SD
    residual_sd: float = DEFAULT_RESIDUAL_SD
    rho_srgr: float = DEFAULT_RHO_SRGR
    rho_l1div: float = DEFAULT_RHO_L1DIV
    rho_srgr_l1div: float = DEFAULT_RHO_SRGR_L1DIV

    def __post_init__(self) -> None:
        if self.points < 2:
            raise ValueError("a Likert scale needs at least 2 points")
        if not all(math.isfinite(m) for m in self.method_means):
            raise ValueError("method means must be finite")
        for name in ("rater_sd", "clip_sd", "residual_sd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number ≥ 0, not {value}")
        for name in ("rho_srgr", "rho_l1div", "rho_srgr_l1div"):
            if not abs(getattr(self, name)) < 1:
                raise ValueError(f"{name} must lie strictly between −1 and 1")
        if correlation_determinant(self.rho_srgr, self.rho_l1div, self.rho_srgr_l1div) <= 0:
            raise ValueError(
                "these three correlations cannot hold together (their correlation matrix is "
                "not positive definite): make SRGR and L1 diversity's correlation with each "
                "other agree with their correlations with the ratings"
            )

    @property
    def rating_sd(self) -> float:
        """Return the SD of a single latent rating around its method's mean."""
        return math.sqrt(self.rater_sd**2 + self.clip_sd**2 + self.residual_sd**2)


def correlation_determinant(rho_srgr: float, rho_l1div: float, rho_srgr_l1div: float) -> float:
    """Return the determinant of the 3 × 3 correlation matrix of quality, SRGR and L1 diversity."""
    a, b, c = rho_srgr, rho_l1div, rho_srgr_l1div
    return 1 - a * a - b * b - c * c + 2 * a * b * c


def means_from_effect_size(
    n_methods: int, effect_size: float, *, points: int, rating_sd: float
) -> tuple[float, ...]:
    """Return method means spaced effect_size × rating_sd apart around the scale's centre
    (the first method lowest)."""
    centre = (points + 1) / 2
    step = effect_size * rating_sd
    return tuple(float(centre + step * (i - (n_methods - 1) / 2)) for i in range(n_methods))


# --------------------------------------------------------------------------------------------
# Assumptions from a pilot's ratings
# --------------------------------------------------------------------------------------------


def _between_covariance(codes: IntArray, residual: FloatArray) -> tuple[float, int]:
    """Mean product of residuals of two different ratings sharing a code, and how many pairs."""
    n = int(codes.max(initial=-1)) + 1
    sums = np.bincount(codes, weights=residual, minlength=n)
    squares = np.bincount(codes, weights=residual * residual, minlength=n)
    counts = np.bincount(codes, minlength=n).astype(np.float64)
    pairs = float(np.sum(counts * (counts - 1)))
    if pairs == 0:
        return math.nan, 0
    return float(np.sum(sums * sums - squares) / pairs), int(pairs // 2)


def _pearson(x: FloatArray, y: FloatArray) -> float:
    if x.size < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    dx, dy = x - x.mean(), y - y.mean()
    return float(np.clip(dx @ dy / math.sqrt((dx @ dx) * (dy @ dy)), -1.0, 1.0))


def assumptions_from_pilot(
    ratings: Mapping[str, npt.ArrayLike],
    metrics: Mapping[str, npt.ArrayLike] | None,
    *,
    methods: Sequence[str],
    points: int,
    fallback: Assumptions,
) -> tuple[Assumptions, dict[str, Any]]:
    """Return the assumptions a pilot's ratings of one question estimate, and how each came about.

    ratings: columns participant, stimulus, method, value (one question); metrics: stimulus,
    srgr, l1div per clip. Method means are the pilot's; the SDs are moment estimates (the mean
    product of two ratings' residuals from their method's mean, over pairs by one participant
    of different clips: rater_sd²; over pairs of one clip by different participants: clip_sd²;
    the rest of the residual variance: residual_sd²); a clip-level correlation is the pilot's,
    divided by √(reliability of its clip means) to remove their rating noise. What the pilot
    cannot estimate comes from fallback, and the provenance says so.
    """
    value = np.asarray(ratings["value"], dtype=np.float64).reshape(-1)
    keep = np.isfinite(value)
    value = value[keep]
    labels = [str(m) for m in np.asarray(ratings["method"], dtype=object)[keep].tolist()]
    index = {m: i for i, m in enumerate(methods)}
    unknown = sorted(set(labels) - set(index))
    if unknown:
        raise ValueError(f"the pilot rated method(s) {unknown} that the design does not have")
    method = np.fromiter((index[m] for m in labels), dtype=np.intp, count=len(labels))
    _, participant = np.unique(
        np.asarray(ratings["participant"], dtype=str)[keep], return_inverse=True
    )
    stimulus_ids = np.asarray(ratings["stimulus"], dtype=object)[keep]
    clip_labels, stimulus = np.unique(stimulus_ids.astype(str), return_inverse=True)
    participant = participant.reshape(-1).astype(np.intp)
    stimulus = stimulus.reshape(-1).astype(np.intp)
    n_methods = len(methods)
    counts = np.bincount(method, minlength=n_methods)
    if value.size == 0:
        raise ValueError("the pilot has no ratings of this question")
    unrated = [methods[i] for i in np.flatnonzero(counts == 0)]
    if unrated:
        raise ValueError(f"the pilot has no rating of {', '.join(unrated)}")
    means = np.bincount(method, weights=value, minlength=n_methods) / counts
    residual = value - means[method]
    total = float(residual @ residual / max(value.size - n_methods, 1))
    sources: dict[str, str] = {"method_means": "pilot"}
    rater_var, rater_pairs = _between_covariance(participant, residual)
    clip_var, clip_pairs = _between_covariance(stimulus, residual)
    estimates: dict[str, Any] = {
        "participants": int(participant.max(initial=-1) + 1),
        "ratings": int(value.size),
        "clips": int(clip_labels.size),
        "method_ratings": {m: int(c) for m, c in zip(methods, counts, strict=True)},
        "total_sd": math.sqrt(total),
        "rater_pairs": rater_pairs,
        "clip_pairs": clip_pairs,
    }
    sds = {}
    for name, var, pairs, what in (
        ("rater_sd", rater_var, rater_pairs, "no participant rated two clips"),
        ("clip_sd", clip_var, clip_pairs, "no clip was rated twice"),
    ):
        if pairs == 0:
            sds[name] = getattr(fallback, name)
            sources[name] = f"assumed ({what})"
        else:
            sds[name] = math.sqrt(max(var, 0.0))
            sources[name] = "pilot" if var >= 0 else "pilot (negative estimate, set to 0)"
    residual_var = total - sds["rater_sd"] ** 2 - sds["clip_sd"] ** 2
    sds["residual_sd"] = math.sqrt(max(residual_var, 0.0))
    sources["residual_sd"] = "pilot" if residual_var >= 0 else "pilot (negative estimate, set to 0)"

    rhos = {
        "rho_srgr": fallback.rho_srgr,
        "rho_l1div": fallback.rho_l1div,
        "rho_srgr_l1div": fallback.rho_srgr_l1div,
    }
    reason = _pilot_correlations(
        metrics, clip_labels, stimulus, value, sds, rhos, sources, estimates
    )
    for name in rhos:
        sources.setdefault(name, f"assumed ({reason})")
    if correlation_determinant(**rhos) <= 0:
        # Disattenuation can leave three correlations that cannot hold together: shrink the two
        # with the ratings until they can.
        for factor in np.linspace(0.99, 0.0, 100):
            if (
                correlation_determinant(
                    rhos["rho_srgr"] * factor, rhos["rho_l1div"] * factor, rhos["rho_srgr_l1div"]
                )
                > 1e-6
            ):
                break
        rhos["rho_srgr"] *= float(factor)
        rhos["rho_l1div"] *= float(factor)
        for name in ("rho_srgr", "rho_l1div"):
            sources[name] += f", × {factor:.2f} so that the three correlations can hold together"
    assumptions = Assumptions(
        points=points,
        method_means=tuple(float(m) for m in means),
        **sds,
        **rhos,
    )
    estimates["sources"] = sources
    return assumptions, estimates


def _pilot_correlations(
    metrics: Mapping[str, npt.ArrayLike] | None,
    clip_labels: npt.NDArray[np.str_],
    stimulus: IntArray,
    value: FloatArray,
    sds: Mapping[str, float],
    rhos: dict[str, float],
    sources: dict[str, str],
    estimates: dict[str, Any],
) -> str:
    """Fill rhos and sources with what the pilot's clip means estimate; return why not, if not."""
    if not metrics or not {"stimulus", "srgr", "l1div"} <= set(metrics):
        return "the pilot has no clip metrics"
    ids = np.asarray(metrics["stimulus"], dtype=object).astype(str)
    row = {sid: i for i, sid in enumerate(ids.tolist())}
    srgr_all = np.asarray(metrics["srgr"], dtype=np.float64)
    l1_all = np.asarray(metrics["l1div"], dtype=np.float64)
    rows = np.array([row.get(c, -1) for c in clip_labels.tolist()], dtype=np.intp)
    srgr = np.where(rows >= 0, srgr_all[rows], np.nan)
    l1div = np.where(rows >= 0, l1_all[rows], np.nan)
    n_ratings = np.bincount(stimulus, minlength=clip_labels.size).astype(np.float64)
    clip_mean = np.bincount(stimulus, weights=value, minlength=clip_labels.size) / n_ratings
    ok = np.isfinite(srgr) & np.isfinite(l1div) & (n_ratings > 0)
    estimates["clips_with_metrics"] = int(ok.sum())
    # Two metrics of the same clips have no rating noise: their correlation is the pilot's.
    all_metrics = np.isfinite(srgr_all) & np.isfinite(l1_all)
    if all_metrics.sum() >= PILOT_MIN_CLIPS:
        r = _pearson(srgr_all[all_metrics], l1_all[all_metrics])
        if math.isfinite(r):
            rhos["rho_srgr_l1div"] = float(np.clip(r, -PILOT_RHO_BOUND, PILOT_RHO_BOUND))
            sources["rho_srgr_l1div"] = f"pilot (r over {int(all_metrics.sum())} clips)"
    if ok.sum() < PILOT_MIN_CLIPS:
        return f"fewer than {PILOT_MIN_CLIPS} rated clips have both metrics"
    y = clip_mean[ok]
    var_y = float(np.var(y, ddof=1))
    noise = float(np.mean((sds["rater_sd"] ** 2 + sds["residual_sd"] ** 2) / n_ratings[ok]))
    reliability = 1 - noise / var_y if var_y > 0 else 0.0
    estimates["clip_mean_reliability"] = reliability
    if reliability < PILOT_MIN_RELIABILITY:
        return f"the pilot's clip means are mostly noise (reliability {reliability:.2f})"
    for name, x in (("rho_srgr", srgr[ok]), ("rho_l1div", l1div[ok])):
        r = _pearson(x, y)
        estimates[f"{name}_observed"] = r
        if math.isfinite(r):
            rhos[name] = float(
                np.clip(r / math.sqrt(reliability), -PILOT_RHO_BOUND, PILOT_RHO_BOUND)
            )
            sources[name] = (
                f"pilot (r {r:.3f} over {int(ok.sum())} clips ÷ √reliability {reliability:.2f})"
            )
    return "the pilot's clip correlation is undefined (a constant)"


# --------------------------------------------------------------------------------------------
# Vectorised tests (rows = simulated studies), mirroring analysis.py's scipy calls
# --------------------------------------------------------------------------------------------


def _row_midranks(values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Row-wise average ranks (1-based, ties share their mean rank) and Σ (t³ − t) over ties."""
    b, n = values.shape
    order = np.argsort(values, axis=1, kind="stable")
    ordered = np.take_along_axis(values, order, axis=1)
    starts = np.ones((b, n), dtype=bool)
    starts[:, 1:] = ordered[:, 1:] != ordered[:, :-1]
    group = np.cumsum(starts, axis=1) - 1
    flat = (group + n * np.arange(b)[:, None]).ravel()
    size = np.bincount(flat, minlength=b * n).reshape(b, n).astype(np.float64)
    first = np.cumsum(size, axis=1) - size
    rank_of_group = first + (size + 1) / 2
    ranks = np.empty_like(ordered)
    np.put_along_axis(ranks, order, np.take_along_axis(rank_of_group, group, axis=1), axis=1)
    return ranks, np.sum(size**3 - size, axis=1)


@lru_cache(maxsize=64)
def _wilcoxon_pmf(n: int) -> FloatArray:
    """P(W⁺ = k), k = 0 … n(n+1)/2, for n untied non-zero differences."""
    counts = np.zeros(n * (n + 1) // 2 + 1, dtype=np.int64)
    counts[0] = 1
    top = 0
    for k in range(1, n + 1):
        counts[k : top + k + 1] += counts[: top + 1].copy()
        top += k
    return counts / 2.0**n


@lru_cache(maxsize=16)
def _sign_patterns(n: int) -> FloatArray:
    """All 2ⁿ patterns of which differences are positive, as an (n × 2ⁿ) 0/1 matrix."""
    codes = np.arange(2**n)
    return ((codes[None, :] >> np.arange(n)[:, None]) & 1).astype(np.float64)


def _permutation_p(null: FloatArray, observed: FloatArray) -> FloatArray:
    """scipy.stats.permutation_test's exhaustive two-sided p, row by row."""
    gamma = np.abs(_PERMUTATION_RTOL * observed)[:, None]
    less = np.mean(null <= observed[:, None] + gamma, axis=1)
    greater = np.mean(null >= observed[:, None] - gamma, axis=1)
    return np.clip(2 * np.minimum(less, greater), 0.0, 1.0)


def wilcoxon_pvalues(differences: npt.ArrayLike) -> FloatArray:
    """Return the two-sided Wilcoxon signed-rank p of each row of paired differences (NaN when
    every difference is zero), choosing exact, sign-flip permutation or normal p as
    analysis.py does."""
    d = np.atleast_2d(np.asarray(differences, dtype=np.float64))
    b, n = d.shape
    p = np.full(b, np.nan)
    if n == 0:
        return p
    zeros = np.sum(d == 0, axis=1)
    count = n - zeros
    ranks, ties = _row_midranks(np.abs(d))
    # Zeros rank lowest and are dropped (zero_method="wilcox"): shift the others down.
    nonzero_ranks = np.where(d != 0, ranks - zeros[:, None], 0.0)
    ties = ties - (zeros.astype(np.float64) ** 3 - zeros)
    r_plus = np.sum(np.where(d > 0, nonzero_ranks, 0.0), axis=1)
    live = count > 0
    has_ties = ties > 0
    if n > WILCOXON_ASYMPTOTIC_ABOVE_N:
        asymptotic = live
        exact = permutation = np.zeros(b, dtype=bool)
    else:
        exact = live & ~has_ties & (zeros == 0)
        permutation = live & ~exact & (n <= WILCOXON_PERMUTATION_MAX_N)
        asymptotic = live & ~exact & ~permutation
    if exact.any():
        pmf = _wilcoxon_pmf(n)
        cdf = np.cumsum(pmf)
        sf = np.cumsum(pmf[::-1])[::-1]
        k = r_plus[exact]
        p[exact] = np.clip(
            2 * np.minimum(sf[np.floor(k).astype(int)], cdf[np.ceil(k).astype(int)]), 0.0, 1.0
        )
    if permutation.any():
        # einsum, not @: OpenBLAS threads competing with other jobs made @ 3–20× slower here.
        null = np.einsum("bn,nk->bk", nonzero_ranks[permutation], _sign_patterns(n))
        p[permutation] = _permutation_p(null, r_plus[permutation])
    if asymptotic.any():
        c = count[asymptotic].astype(np.float64)
        se = np.sqrt((c * (c + 1) * (2 * c + 1) - ties[asymptotic] / 2) / 24)
        z = (r_plus[asymptotic] - c * (c + 1) / 4) / se
        p[asymptotic] = 2 * special.ndtr(-np.abs(z))
    return p


def _gaussian_binomial(n1: int, n2: int) -> list[int]:
    """Number of splits with U = u, u = 0 … n1·n2: the coefficients of [n1 + n2 choose n1]_q."""
    poly = [1]
    for i in range(1, n1 + 1):
        # × (1 − q^(n2 + i)), then ÷ (1 − q^i): a strided running sum, exact in integers.
        grown = poly + [0] * (n2 + i)
        for k, c in enumerate(poly):
            grown[k + n2 + i] -= c
        for k in range(i, len(grown)):
            grown[k] += grown[k - i]
        poly = grown[: n1 * n2 + 1] if len(grown) > n1 * n2 + 1 else grown
    return (poly + [0] * (n1 * n2 + 1))[: n1 * n2 + 1]


@lru_cache(maxsize=64)
def _mwu_tail(n1: int, n2: int) -> FloatArray:
    """P(U ≥ k), k = 0 … n1·n2, for untied samples of sizes n1 and n2."""
    counts = _gaussian_binomial(min(n1, n2), max(n1, n2))
    total = math.comb(n1 + n2, n1)
    tail = []
    running = 0
    for c in reversed(counts):
        running += c
        tail.append(running / total)
    return np.array(tail[::-1])


@lru_cache(maxsize=16)
def _splits(n1: int, n: int) -> FloatArray:
    """All C(n, n1) choices of the first sample among n pooled values, as an (n × splits) matrix."""
    picks = np.array(list(combinations(range(n), n1)), dtype=np.intp)
    member = np.zeros((n, picks.shape[0]))
    member[picks, np.arange(picks.shape[0])[:, None]] = 1.0
    return member


def mannwhitney_pvalues(x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
    """Return the two-sided Mann–Whitney U p of each row of x against the same row of y (NaN
    when all values are equal), choosing exact, permutation or normal p as analysis.py does."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    y = np.atleast_2d(np.asarray(y, dtype=np.float64))
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"x has {x.shape[0]} rows, y has {y.shape[0]}")
    n1, n2 = x.shape[1], y.shape[1]
    p = np.full(x.shape[0], np.nan)
    if n1 == 0 or n2 == 0:
        return p
    pooled = np.concatenate((x, y), axis=1)
    ranks, ties = _row_midranks(pooled)
    n = n1 + n2
    u1 = ranks[:, :n1].sum(axis=1) - n1 * (n1 + 1) / 2
    u = np.maximum(u1, n1 * n2 - u1)
    live = np.ptp(pooled, axis=1) > 0
    small = min(n1, n2) <= MWU_SMALL_MAX_N
    has_ties = ties > 0
    exact = live & small & ~has_ties
    splits = math.comb(n, n1)
    permutation = live & small & has_ties & (splits <= MWU_PERMUTATION_MAX_SPLITS)
    asymptotic = live & ~exact & ~permutation
    if exact.any():
        tail = _mwu_tail(n1, n2)
        p[exact] = np.clip(2 * tail[np.rint(u[exact]).astype(int)], 0.0, 1.0)
    if permutation.any():
        null = np.einsum("bn,nk->bk", ranks[permutation], _splits(n1, n)) - n1 * (n1 + 1) / 2
        p[permutation] = _permutation_p(null, u1[permutation])
    if asymptotic.any():
        s = np.sqrt(n1 * n2 / 12 * ((n + 1) - ties[asymptotic] / (n * (n - 1))))
        z = (u[asymptotic] - n1 * n2 / 2 - 0.5) / s
        p[asymptotic] = np.clip(2 * special.ndtr(-z), 0.0, 1.0)
    return p


def holm_adjust(pvalues: npt.ArrayLike) -> FloatArray:
    """Return Holm-adjusted p-values row by row; NaN stays NaN and is not counted in m."""
    p = np.atleast_2d(np.asarray(pvalues, dtype=np.float64))
    b, m = p.shape
    finite = np.isfinite(p)
    defined = finite.sum(axis=1)
    order = np.argsort(np.where(finite, p, np.inf), axis=1, kind="stable")
    ordered = np.take_along_axis(p, order, axis=1)
    factor = defined[:, None] - np.arange(m)[None, :]
    scaled = np.where(np.arange(m)[None, :] < defined[:, None], factor * ordered, -np.inf)
    adjusted = np.minimum(1.0, np.maximum.accumulate(scaled, axis=1))
    adjusted[np.arange(m)[None, :] >= defined[:, None]] = np.nan
    out = np.empty_like(p)
    np.put_along_axis(out, order, adjusted, axis=1)
    return out


def row_pearson(x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
    """Return Pearson's r of each row of x with the same row of y (NaN when one is constant)."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    y = np.atleast_2d(np.asarray(y, dtype=np.float64))
    dx = x - x.mean(axis=1, keepdims=True)
    dy = y - y.mean(axis=1, keepdims=True)
    sxy = np.einsum("ij,ij->i", dx, dy)
    sxx = np.einsum("ij,ij->i", dx, dx)
    syy = np.einsum("ij,ij->i", dy, dy)
    ok = (np.ptp(x, axis=1) > 0) & (np.ptp(y, axis=1) > 0) & (x.shape[1] >= 2)
    r = np.full(sxy.shape, np.nan)
    r[ok] = sxy[ok] / np.sqrt(sxx[ok] * syy[ok])
    return np.clip(r, -1.0, 1.0)


def williams_pvalues(
    r12: npt.ArrayLike, r13: npt.ArrayLike, r23: npt.ArrayLike, n: int
) -> FloatArray:
    """Return the two-sided p of Williams' t (Steiger 1980, eq. 7) per row; NaN when undefined."""
    r12, r13, r23 = (np.asarray(r, dtype=np.float64) for r in (r12, r13, r23))
    p = np.full(np.broadcast(r12, r13, r23).shape, np.nan)
    if n <= 3:
        return p
    with np.errstate(invalid="ignore"):
        det = 1 - r12**2 - r13**2 - r23**2 + 2 * r12 * r13 * r23
        denom = 2 * det * (n - 1) / (n - 3) + ((r12 + r13) ** 2 / 4) * (1 - r23) ** 3
        ok = np.isfinite(denom) & (denom > 0)
        t = (r12 - r13) * np.sqrt((n - 1) * (1 + r23)) / np.sqrt(np.where(ok, denom, 1.0))
    p[ok] = np.minimum(1.0, 2 * stats.t.sf(np.abs(t[ok]), n - 3))
    return p


def clopper_pearson(successes: int, trials: int, confidence: float = CONFIDENCE) -> list[float]:
    """Return the exact (Clopper–Pearson) interval of a binomial proportion."""
    if trials == 0:
        return [0.0, 1.0]
    tail = (1 - confidence) / 2
    lo = 0.0 if successes == 0 else stats.beta.ppf(tail, successes, trials - successes + 1)
    hi = 1.0 if successes == trials else stats.beta.ppf(1 - tail, successes + 1, trials - successes)
    return [float(lo), float(hi)]


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------


def playlists_draw(design: Design, n_participants: int, seed: int) -> IntArray:
    """Return the (participants × playlist length) clip indices of participants arriving one
    after another, each playlist drawn by the study's own rule from the clips' rating counts."""
    rng = random.Random(seed)
    counts = [0] * design.n_clips
    out = np.empty((n_participants, design.playlist_length), dtype=np.intp)
    methods = [design.methods[m] for m in design.clip_method]
    # A loop per participant here is the design, drawn once per plan, not per simulated study.
    for p in range(n_participants):
        candidates = [
            Candidate(id=i, method=methods[i], segment=design.clip_segment[i], count=counts[i])
            for i in range(design.n_clips)
        ]
        picked = [c.id for c in playlist_build(candidates, design.clips_per_participant, rng)]
        out[p] = picked
        for i in picked:
            counts[i] += 1
    return out


@dataclass(frozen=True)
class SimulatedBatch:
    """A batch of simulated studies of one design: the shared playlists, and per study the
    ratings of every playlist slot and the clips' metrics."""

    playlists: IntArray  # (participants × playlist length) clip indices, shared by the batch
    ratings: FloatArray  # (studies × participants × playlist length) Likert points
    srgr: FloatArray  # (studies × clips)
    l1div: FloatArray  # (studies × clips)


def _quality_to_metrics(
    design: Design, assumptions: Assumptions
) -> tuple[FloatArray, float, FloatArray]:
    """Per clip its method mean, the design's mean and SD of quality, and the Cholesky factor."""
    mu = np.asarray(assumptions.method_means, dtype=np.float64)[np.asarray(design.clip_method)]
    sd = math.sqrt(float(np.var(mu)) + assumptions.clip_sd**2)
    a, b, c = assumptions.rho_srgr, assumptions.rho_l1div, assumptions.rho_srgr_l1div
    chol = np.linalg.cholesky(np.array([[1, a, b], [a, 1, c], [b, c, 1]], dtype=np.float64))
    return mu, sd, chol


def _simulate_batch(
    rng: np.random.Generator,
    size: int,
    design: Design,
    assumptions: Assumptions,
    playlists: IntArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return (ratings (B × n × K), SRGR (B × clips), L1 diversity (B × clips)) of B studies."""
    mu, sd, chol = _quality_to_metrics(design, assumptions)
    n, k = playlists.shape
    clip = mu + assumptions.clip_sd * rng.standard_normal((size, design.n_clips))
    standard = (clip - mu.mean()) / sd if sd > 0 else np.zeros_like(clip)
    z = rng.standard_normal((2, size, design.n_clips))
    srgr = chol[1, 0] * standard + chol[1, 1] * z[0]
    l1div = chol[2, 0] * standard + chol[2, 1] * z[0] + chol[2, 2] * z[1]
    latent = clip[:, playlists] + assumptions.rater_sd * rng.standard_normal((size, n, 1))
    latent += assumptions.residual_sd * rng.standard_normal((size, n, k))
    ratings = np.clip(np.rint(latent), 1, assumptions.points)
    return ratings, srgr, l1div


def _pair_pvalues(
    means: FloatArray, rated: npt.NDArray[np.bool_], pairs: Sequence[tuple[int, int]]
) -> tuple[FloatArray, list[str]]:
    """Per pair the p of analysis.py's test on participant means (B × n × M), and its name."""
    out = np.full((means.shape[0], len(pairs)), np.nan)
    names = []
    for index, (i, j) in enumerate(pairs):
        a, b = rated[:, i], rated[:, j]
        both = a & b
        either = int((a | b).sum())
        if either > 0 and both.sum() >= max(1, either):
            out[:, index] = wilcoxon_pvalues(means[:, both, i] - means[:, both, j])
            names.append("wilcoxon")
        else:
            out[:, index] = mannwhitney_pvalues(means[:, a, i], means[:, b, j])
            names.append("mannwhitney")
    return out, names


def _clip_means(ratings: FloatArray, playlists: IntArray, n_clips: int) -> FloatArray:
    """(B × clips) mean rating of each clip over the given participants' ratings."""
    b = ratings.shape[0]
    flat = playlists.ravel()
    counts = np.bincount(flat, minlength=n_clips).astype(np.float64)
    offsets = (flat[None, :] + n_clips * np.arange(b)[:, None]).ravel()
    sums = np.bincount(offsets, weights=ratings.reshape(b, -1).ravel(), minlength=b * n_clips)
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums.reshape(b, n_clips) / counts


def studies_simulate(
    design: Design,
    assumptions: Assumptions,
    *,
    participants: int,
    simulations: int,
    seed: int = 0,
) -> Iterator[SimulatedBatch]:
    """Yield the simulated studies of participants participants each, in batches."""
    playlist_seed, simulation_seed = np.random.SeedSequence(seed).spawn(2)
    playlists = playlists_draw(design, participants, int(playlist_seed.generate_state(1)[0]))
    starts = range(0, simulations, _BATCH)
    for start, child in zip(starts, simulation_seed.spawn(len(starts)), strict=True):
        size = min(_BATCH, simulations - start)
        ratings, srgr, l1div = _simulate_batch(
            np.random.default_rng(child), size, design, assumptions, playlists
        )
        yield SimulatedBatch(playlists, ratings, srgr, l1div)


def batch_pvalues(batch: SimulatedBatch, design: Design, n: int) -> dict[str, Any]:
    """Return, for the first n participants of each study in the batch, the p of every method
    pair's test before Holm (studies × pairs, in itertools.combinations order) and of Williams'
    test (studies), the tests' names and the number of clips rated."""
    playlists = batch.playlists[:n]
    ratings = batch.ratings[:, :n]
    one_hot = (
        np.asarray(design.clip_method)[playlists][:, :, None] == np.arange(len(design.methods))
    ).astype(np.float64)
    counts = one_hot.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.einsum("bpk,pkm->bpm", ratings, one_hot) / counts
    pairs = list(combinations(range(len(design.methods)), 2))
    p, tests = _pair_pvalues(means, counts > 0, pairs)
    clip_mean = _clip_means(ratings, playlists, design.n_clips)
    rated = np.isfinite(clip_mean[0])
    y, srgr, l1div = clip_mean[:, rated], batch.srgr[:, rated], batch.l1div[:, rated]
    williams = williams_pvalues(
        row_pearson(srgr, y), row_pearson(l1div, y), row_pearson(srgr, l1div), int(rated.sum())
    )
    return {"pairs": p, "tests": tests, "williams": williams, "clips_rated": int(rated.sum())}


def _point(successes: int, trials: int) -> dict[str, Any]:
    return {
        "power": successes / trials if trials else None,
        "ci": clopper_pearson(successes, trials),
        "rejections": int(successes),
    }


def power_simulate(
    design: Design,
    assumptions: Assumptions,
    *,
    participants: Sequence[int] = DEFAULT_PARTICIPANTS,
    simulations: int = 200,
    alpha: float = ALPHA,
    seed: int = 0,
    excluded_share: float = 0.0,
) -> dict[str, Any]:
    """Return the simulated power of each method pair's test (after Holm) and of Williams' test
    of SRGR against L1 diversity, per number of participants, as JSON data."""
    grid = sorted({int(n) for n in participants})
    if not grid or grid[0] < 2:
        raise ValueError("every number of participants must be at least 2")
    if simulations < 1:
        raise ValueError("simulations must be at least 1")
    if not 0 < alpha < 1:
        raise ValueError("alpha must lie between 0 and 1")
    if not 0 <= excluded_share < 1:
        raise ValueError("excluded_share must lie in [0, 1)")
    if len(assumptions.method_means) != len(design.methods):
        raise ValueError(
            f"{len(assumptions.method_means)} method means for {len(design.methods)} methods"
        )
    n_methods = len(design.methods)
    pairs = list(combinations(range(n_methods), 2))
    differs = [assumptions.method_means[i] != assumptions.method_means[j] for i, j in pairs]
    shape = (len(grid), len(pairs))
    holm_hits = np.zeros(shape, dtype=np.int64)
    raw_hits = np.zeros(shape, dtype=np.int64)
    undefined = np.zeros(shape, dtype=np.int64)
    any_hits = np.zeros(len(grid), dtype=np.int64)
    all_hits = np.zeros(len(grid), dtype=np.int64)
    williams_hits = np.zeros(len(grid), dtype=np.int64)
    williams_undefined = np.zeros(len(grid), dtype=np.int64)
    tests: list[list[str]] = [[] for _ in grid]
    clips_rated = [0] * len(grid)
    batches = studies_simulate(
        design, assumptions, participants=grid[-1], simulations=simulations, seed=seed
    )
    for batch in batches:
        for g, n in enumerate(grid):
            found = batch_pvalues(batch, design, n)
            tests[g], clips_rated[g] = found["tests"], found["clips_rated"]
            p = found["pairs"]
            significant = holm_adjust(p) < alpha
            holm_hits[g] += significant.sum(axis=0)
            raw_hits[g] += (p < alpha).sum(axis=0)
            undefined[g] += np.isnan(p).sum(axis=0)
            any_hits[g] += significant.any(axis=1).sum()
            if any(differs):
                all_hits[g] += significant[:, differs].all(axis=1).sum()
            williams_hits[g] += (found["williams"] < alpha).sum()
            williams_undefined[g] += np.isnan(found["williams"]).sum()

    points = []
    for g, n in enumerate(grid):
        pair_rows = []
        for index, (i, j) in enumerate(pairs):
            row = {
                "a": design.methods[i],
                "b": design.methods[j],
                "test": tests[g][index],
                **_point(int(holm_hits[g, index]), simulations),
                "power_unadjusted": int(raw_hits[g, index]) / simulations,
                "undefined": int(undefined[g, index]),
            }
            pair_rows.append(row)
        points.append(
            {
                "participants": n,
                "recruit": math.ceil(n / (1 - excluded_share) - 1e-9),
                "ratings_per_clip": n * design.playlist_length / design.n_clips,
                "clips_rated": clips_rated[g],
                "pairs": pair_rows,
                "any_pair": _point(int(any_hits[g]), simulations),
                "all_different_pairs": _point(int(all_hits[g]), simulations)
                if any(differs)
                else None,
                "williams": {
                    **_point(int(williams_hits[g]), simulations),
                    "undefined": int(williams_undefined[g]),
                },
            }
        )
    return {
        "settings": {
            "participants": grid,
            "simulations": int(simulations),
            "alpha": float(alpha),
            "seed": int(seed),
            "excluded_share": float(excluded_share),
            "confidence": CONFIDENCE,
            "target_power": TARGET_POWER,
            "interval": "Clopper–Pearson (exact binomial) interval of the simulated power",
        },
        "design": design.summary(),
        "assumptions": {
            **asdict(assumptions),
            "method_means": list(assumptions.method_means),
            "rating_sd": assumptions.rating_sd,
        },
        "pairs": [
            {
                "a": design.methods[i],
                "b": design.methods[j],
                "assumed_difference": assumptions.method_means[i] - assumptions.method_means[j],
            }
            for i, j in pairs
        ],
        "points": points,
        "participants_for_target": _first_reaching(points, pairs, design.methods),
    }


def _first_reaching(
    points: Sequence[Mapping[str, Any]], pairs: Sequence[tuple[int, int]], methods: Sequence[str]
) -> dict[str, Any]:
    """The smallest n of the grid whose simulated power reaches the target (None: none does)."""

    def first(values: Sequence[float | None]) -> int | None:
        for point, value in zip(points, values, strict=True):
            if value is not None and value >= TARGET_POWER:
                return int(point["participants"])
        return None

    return {
        "pairs": [
            {
                "a": methods[i],
                "b": methods[j],
                "participants": first([p["pairs"][k]["power"] for p in points]),
            }
            for k, (i, j) in enumerate(pairs)
        ],
        "williams": first([p["williams"]["power"] for p in points]),
    }
