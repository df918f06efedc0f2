"""Statistics of Likert user studies on generated clips (docs/study-analysis.md), pure NumPy/SciPy.

The input is a long table of ratings (one row per answer: participant, stimulus, method, question,
Likert value) plus per-stimulus metrics (SRGR, L1 diversity, …). Every public function returns
plain JSON-serialisable data (dicts, lists, str, int, float, bool, None). A statistic that is
undefined for the data is None with a non-empty ``reason``; degenerate data (one method, constant
ratings, fewer than three clips, nothing left after exclusions) never raises. Malformed input
(arrays of different lengths, a stimulus listed under two methods) raises ValueError.

Bootstrap scheme (docs/study-analysis.md): each replicate draws the question's participants with
replacement and, independently, its clips with replacement within each method; a participant drawn
k times counts k times in every clip mean, a clip drawn k times counts k times in the correlation.
Replicates are weight matrices (bincount of the drawn indices), so a whole batch of replicates is a
few sparse/dense matrix products: no Python loop over ratings, participants or clips per replicate.
A clip-level interval and its p-value come from the same replicates (p inverts the interval);
method-level correlations treat the methods as the units (MODELS says each level's model).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse, stats

from core_model.labels.agreement import krippendorff_alpha

CONFIDENCE = 0.95
KINDS: tuple[str, ...] = ("pearson", "spearman", "kendall")
DEFAULT_COMPARE: tuple[str, str] = ("srgr", "l1div")
# Correlation p-values are exact permutation p-values up to this n (9! = 362,880 orderings).
EXACT_MAX_N = 9
# Mann–Whitney with ties and a small sample: exhaustive permutations when there are at most this
# many splits (scipy's PermutationMethod default n_resamples, so the enumeration is complete).
MWU_PERMUTATION_MAX_SPLITS = 9999
# Cells of one batch of the O(b·n²) Kendall kernel (float32): bounds its memory to ~16 MiB.
_KENDALL_BATCH_CELLS = 1 << 22
# A weighted variance below this fraction of Σw·x² is rounding noise: the values are constant.
_CONSTANT_RTOL = 1e-20
# How a bootstrap p was computed (the page, the CLI and the JSON say it in these words).
BOOT_P_METHOD = "two-way bootstrap, {n} resamples (the test the interval inverts)"
# What each level's numbers assume about the data, stated with the report.
MODELS: dict[str, str] = {
    "clip_level": (
        "Clip level: one point per clip. Raters are a sample (resampled with replacement) and "
        "each method's clips a sample of that method's clips (resampled within the method); the "
        "methods themselves are fixed, so the pooled correlation speaks about these methods' "
        "clips, not about other methods. Interval and p come from the same two-way bootstrap: p "
        "is the test the bias-shifted interval inverts (p < 0.05 exactly when the 95% interval "
        "excludes 0, up to 4/(resamples + 1))."
    ),
    "within_method": (
        "Within method: the same clips with each method's mean removed from the metric and from "
        "the rating (the repeated-measures correlation): does the metric rank clips of one "
        "method as the raters do? Method differences cannot drive it, so it holds whether the "
        "methods are fixed or a sample; interval and p from the same two-way bootstrap."
    ),
    "method_level": (
        "Method level: one point per method, the methods the units. p is the exact permutation "
        "test over the methods' orderings up to 9 methods, where no interval is given; from 10 "
        "methods on, a Fisher-z interval and the p it inverts."
    ),
    "williams": (
        "Williams' t treats the clips as independent (t with n − 3 df), which clips of one "
        "method are not; the paired bootstrap beside it uses the clip level's two-way model, "
        "so where the two disagree the bootstrap is the one that respects the design."
    ),
    "pairwise": (
        "Method tests: participant means are the units (one per participant and method), and the "
        "study's clips are fixed: a significant pair says that raters like these participants "
        "rate these clips of A and B differently, not that other clips of the methods would "
        "differ. With few clips per method, clip-to-clip differences alone make pairs "
        "significant, more often the more participants there are (the study planner shows the "
        "rate: 27 % at 40 participants with 20 clips per method and a between-clip SD of 0.5); "
        "only more clips per method make the result speak for the methods."
    ),
}

Seed = int | np.random.SeedSequence | None
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


# --------------------------------------------------------------------------------------------
# Input handling
# --------------------------------------------------------------------------------------------


def _native(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def _f(value: Any) -> float | None:
    """A finite float, or None (NaN/inf are not JSON)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _ci(lo: Any, hi: Any) -> list[float] | None:
    lo, hi = _f(lo), _f(hi)
    return None if lo is None or hi is None else [lo, hi]


def _as_1d(values: npt.ArrayLike, name: str) -> np.ndarray:
    if isinstance(values, np.ndarray):
        arr = values
    else:
        values = list(values)  # type: ignore[arg-type]
        arr = np.empty(len(values), dtype=object)
        # Element-wise so that tuple ids stay ids instead of becoming a second axis.
        for i, v in enumerate(values):
            arr[i] = v
        if all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in values):
            arr = arr.astype(np.int64)
        elif all(isinstance(v, str) for v in values):
            arr = arr.astype(str)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    return arr


def _encode(values: npt.ArrayLike, name: str) -> tuple[list[Any], IntArray]:
    """Return (labels, codes): sorted unique labels (first-appearance order if unorderable)."""
    arr = _as_1d(values, name)
    try:
        uniq, codes = np.unique(arr, return_inverse=True)
    except TypeError:
        # Mixed id types (e.g. ints and strings) cannot be sorted.
        index: dict[Any, int] = {}
        codes = np.fromiter(
            (index.setdefault(_native(v), len(index)) for v in arr.tolist()),
            dtype=np.intp,
            count=arr.size,
        )
        return list(index), codes
    return [_native(u) for u in uniq.tolist()], codes.astype(np.intp).reshape(-1)


@dataclass(frozen=True, eq=False)
class _Table:
    """The ratings, coded: labels per axis and one code per rating."""

    participants: list[Any]
    stimuli: list[Any]
    methods: list[Any]
    questions: list[Any]
    participant: IntArray
    stimulus: IntArray
    method: IntArray
    question: IntArray
    value: FloatArray
    stimulus_method: IntArray  # method code of each stimulus
    dropped: int  # ratings with a non-finite value


def _parse_ratings(ratings: Mapping[str, npt.ArrayLike]) -> _Table:
    missing = [
        k for k in ("participant", "stimulus", "method", "question", "value") if k not in ratings
    ]
    if missing:
        raise ValueError(f"ratings lack the column(s) {missing}")
    value = np.asarray(ratings["value"], dtype=np.float64).reshape(-1)
    columns = {k: _as_1d(ratings[k], k) for k in ("participant", "stimulus", "method", "question")}
    for k, col in columns.items():
        if col.size != value.size:
            raise ValueError(f"ratings[{k!r}] has {col.size} rows, value has {value.size}")
    keep = np.isfinite(value)
    dropped = int(value.size - keep.sum())
    columns = {k: col[keep] for k, col in columns.items()}
    value = value[keep]
    participants, p = _encode(columns["participant"], "participant")
    stimuli, s = _encode(columns["stimulus"], "stimulus")
    methods, m = _encode(columns["method"], "method")
    questions, q = _encode(columns["question"], "question")
    stimulus_method = np.full(len(stimuli), -1, dtype=np.intp)
    stimulus_method[s] = m
    if len(stimuli) and np.any(stimulus_method[s] != m):
        bad = int(s[np.flatnonzero(stimulus_method[s] != m)[0]])
        raise ValueError(f"stimulus {stimuli[bad]!r} appears under more than one method")
    return _Table(
        participants, stimuli, methods, questions, p, s, m, q, value, stimulus_method, dropped
    )


def _parse_metrics(
    stimulus_metrics: Mapping[str, npt.ArrayLike] | None,
) -> tuple[dict[Any, int], dict[str, FloatArray]]:
    if not stimulus_metrics:
        return {}, {}
    if "stimulus" not in stimulus_metrics:
        raise ValueError("stimulus_metrics needs a 'stimulus' column")
    ids = [_native(v) for v in _as_1d(stimulus_metrics["stimulus"], "stimulus").tolist()]
    index = {sid: i for i, sid in enumerate(ids)}
    if len(index) != len(ids):
        raise ValueError("stimulus_metrics lists a stimulus twice")
    columns: dict[str, FloatArray] = {}
    for name, col in stimulus_metrics.items():
        if name in ("stimulus", "method"):
            continue
        arr = np.asarray(col, dtype=np.float64).reshape(-1)
        if arr.size != len(ids):
            raise ValueError(f"stimulus_metrics[{name!r}] has {arr.size} rows, not {len(ids)}")
        columns[str(name)] = arr
    return index, columns


@dataclass(frozen=True, eq=False)
class _Question:
    """One question's ratings with local participant/stimulus codes and global method codes."""

    participants: list[Any]
    stimuli: list[Any]
    methods: list[Any]
    participant: IntArray
    stimulus: IntArray
    value: FloatArray
    stimulus_method: IntArray  # per local stimulus, its method code in ``methods``

    @property
    def n_participants(self) -> int:
        return len(self.participants)

    @property
    def n_stimuli(self) -> int:
        return len(self.stimuli)

    @property
    def rating_method(self) -> IntArray:
        return self.stimulus_method[self.stimulus]


def _question(table: _Table, code: int | None) -> _Question:
    rows = np.flatnonzero(table.question == code) if code is not None else np.arange(0)
    p_global, p = np.unique(table.participant[rows], return_inverse=True)
    s_global, s = np.unique(table.stimulus[rows], return_inverse=True)
    return _Question(
        participants=[table.participants[i] for i in p_global],
        stimuli=[table.stimuli[i] for i in s_global],
        methods=table.methods,
        participant=p.astype(np.intp).reshape(-1),
        stimulus=s.astype(np.intp).reshape(-1),
        value=table.value[rows],
        stimulus_method=table.stimulus_method[s_global],
    )


def _question_from_arrays(
    participant: npt.ArrayLike,
    stimulus: npt.ArrayLike | None,
    method: npt.ArrayLike | None,
    value: npt.ArrayLike,
) -> _Question:
    value = np.asarray(value, dtype=np.float64).reshape(-1)
    n = value.size
    participant = _as_1d(participant, "participant")
    stimulus = np.arange(n) if stimulus is None else _as_1d(stimulus, "stimulus")
    method = np.zeros(n, dtype=np.intp) if method is None else _as_1d(method, "method")
    table = _parse_ratings(
        {
            "participant": participant,
            "stimulus": stimulus,
            "method": method,
            "question": np.zeros(n, dtype=np.intp),
            "value": value,
        }
    )
    return _question(table, 0 if table.questions else None)


def _question_seed(seed: Seed, question: Any) -> np.random.SeedSequence:
    # Keyed by the label, so a question's resamples do not depend on which other questions ran.
    base = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    key = zlib.crc32(repr(question).encode())
    return np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, key))


# --------------------------------------------------------------------------------------------
# Text of p-values (page, CLI and JSON share it)
# --------------------------------------------------------------------------------------------

_P_KEYS = ("p", "p_holm", "p_one_sided", "p_independent")


def format_p(p: float | None, *, floor: float | None = None) -> str:
    """Return p as text: "—" if undefined, "< 0.001" below 0.001, "≤ floor" at a resampling
    floor, else three decimals."""
    if p is None or not math.isfinite(p):
        return "—"
    if floor is not None and p <= floor * (1 + 1e-9):
        return "< 0.001" if floor < 0.001 else f"≤ {math.ceil(floor * 1000) / 1000:.3f}"
    if p < 0.001:
        return "< 0.001"
    return f"{p:.3f}"


def add_p_texts(data: Any) -> Any:
    """Add `<key>_text` (format_p) beside every p-value key of the nested dicts; return data."""
    if isinstance(data, dict):
        for key in _P_KEYS:
            if key in data and (data[key] is None or isinstance(data[key], float | int)):
                floor = data.get("p_floor") if key == "p" else None
                data[f"{key}_text"] = format_p(data[key], floor=floor)
        for value in list(data.values()):
            add_p_texts(value)
    elif isinstance(data, list):
        for value in data:
            add_p_texts(value)
    return data


# --------------------------------------------------------------------------------------------
# Resampling
# --------------------------------------------------------------------------------------------


def draw_resamples(
    n_participants: int, strata: npt.ArrayLike, n_boot: int, seed: Seed = 0
) -> tuple[IntArray, IntArray]:
    """Return (participant, stimulus) index draws of a two-way bootstrap, stimuli stratified."""
    rng = np.random.default_rng(seed)
    strata = np.asarray(strata).reshape(-1)
    participants = rng.integers(0, max(n_participants, 1), size=(n_boot, n_participants))
    stimuli = np.empty((n_boot, strata.size), dtype=np.intp)
    col = 0
    for stratum in np.unique(strata):
        members = np.flatnonzero(strata == stratum)
        draws = rng.integers(0, members.size, size=(n_boot, members.size))
        stimuli[:, col : col + members.size] = members[draws]
        col += members.size
    return participants.astype(np.intp), stimuli


def _sum_by(codes: IntArray, weights: npt.ArrayLike | None, n: int) -> FloatArray:
    """Float bincount (an empty weighted bincount is int64 in NumPy)."""
    return np.bincount(codes, weights=weights, minlength=n).astype(np.float64, copy=False)


def _counts(indices: IntArray, n: int) -> FloatArray:
    """Per-row multiplicities of drawn indices: (B × draws) → (B × n)."""
    b = indices.shape[0]
    if n == 0 or b == 0:
        return np.zeros((b, n))
    offsets = indices + n * np.arange(b)[:, None]
    return np.bincount(offsets.ravel(), minlength=b * n).reshape(b, n).astype(np.float64)


# --------------------------------------------------------------------------------------------
# Vectorised weighted correlations (the bootstrap kernel)
# --------------------------------------------------------------------------------------------


def _weighted_midranks(values: FloatArray, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Row-wise midranks of values repeated ``weights`` times, and Σ (tie-group weight)²."""
    b, n = values.shape
    order = np.argsort(values, axis=1, kind="stable")
    v = np.take_along_axis(values, order, axis=1)
    w = np.take_along_axis(weights, order, axis=1)
    starts = np.ones((b, n), dtype=bool)
    starts[:, 1:] = v[:, 1:] != v[:, :-1]
    group = np.cumsum(starts, axis=1) - 1
    flat = (group + n * np.arange(b)[:, None]).ravel()
    group_weight = _sum_by(flat, w.ravel(), b * n).reshape(b, n)
    before = np.cumsum(group_weight, axis=1) - group_weight
    group_rank = before + (group_weight + 1.0) / 2.0
    ranks = np.empty_like(v)
    np.put_along_axis(ranks, order, np.take_along_axis(group_rank, group, axis=1), axis=1)
    return ranks, np.einsum("ij,ij->i", group_weight, group_weight)


def _weighted_pearson(x: FloatArray, y: FloatArray, w: FloatArray, total: FloatArray) -> FloatArray:
    safe = np.where(total > 0, total, 1.0)
    dx = x - (np.einsum("ij,ij->i", w, x) / safe)[:, None]
    dy = y - (np.einsum("ij,ij->i", w, y) / safe)[:, None]
    wdx = w * dx
    sxy = np.einsum("ij,ij->i", wdx, dy)
    sxx = np.einsum("ij,ij->i", wdx, dx)
    syy = np.einsum("ij,ij->i", w * dy, dy)
    ok = (
        (total > 0)
        & (sxx > _CONSTANT_RTOL * np.einsum("ij,ij,ij->i", w, x, x))
        & (syy > _CONSTANT_RTOL * np.einsum("ij,ij,ij->i", w, y, y))
    )
    r = np.full(x.shape[0], np.nan)
    r[ok] = sxy[ok] / np.sqrt(sxx[ok] * syy[ok])
    return np.clip(r, -1.0, 1.0)


def _within_method_pearson(
    xs: Sequence[FloatArray], y: FloatArray, w: FloatArray, method: IntArray, n_methods: int
) -> list[FloatArray]:
    """Row-wise Pearson r of each x with y (b × n) after removing each method's weighted mean
    from both (the repeated-measures correlation); NaN where N − methods − 1 < 1 or a side is
    flat. The x share y's weights, so y is centred once for all of them."""
    live = w > 0
    member = np.zeros((method.size, n_methods))
    member[np.arange(method.size), method] = 1.0
    wm = _by_method(w, member)
    yw = np.where(live, y, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ym = np.nan_to_num(_by_method(w * yw, member) / wm)
    yc = np.where(live, yw - ym[:, method], 0.0)
    total = w.sum(axis=1)
    methods_present = (_by_method(live.astype(np.float64), member) > 0).sum(axis=1)
    too_few = live.sum(axis=1) - methods_present < 2
    out = []
    for x in xs:
        xw = np.where(live, np.broadcast_to(np.asarray(x, dtype=np.float64), y.shape), 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            xm = np.nan_to_num(_by_method(w * xw, member) / wm)
        xc = np.where(live, xw - xm[:, method], 0.0)
        r = _weighted_pearson(xc, yc, w, total)
        r[too_few] = np.nan
        out.append(r)
    return out


def _workspace(
    store: dict[str, np.ndarray] | None, name: str, shape: tuple[int, ...], dtype: type
) -> np.ndarray:
    """A scratch array of ``shape``, reused across batches (fresh pages are slow)."""
    if store is None:
        return np.empty(shape, dtype=dtype)
    buf = store.get(name)
    if buf is None or buf.dtype != dtype or buf.shape[0] < shape[0] or buf.shape[1:] != shape[1:]:
        buf = store[name] = np.empty(shape, dtype=dtype)
    return buf[: shape[0]]


def _correlation_batch(
    xs: Sequence[FloatArray],
    y: FloatArray,
    w: FloatArray,
    workspace: dict[str, np.ndarray] | None = None,
) -> list[dict[str, FloatArray]]:
    """Pearson, Spearman and Kendall τ-b of each x against y, row by row, with frequency weights.

    ``y`` and ``w`` are (b × n); each x is (n,) (the same for every row) or (b × n). A weight is
    how many times that unit is in the resample (0 = absent), so the result equals the unweighted
    statistic of the data with each unit repeated: midranks count the repeats, and τ-b counts
    pairs between repeats of one unit as tied in both variables. Rows with fewer than three
    present units, or a constant variable, are NaN."""
    live = w > 0
    y = np.where(live, y, 0.0)
    total = w.sum(axis=1)
    enough = live.sum(axis=1) >= 3
    ranks_y, ties_y = _weighted_midranks(y, w)
    b, n = y.shape
    # float32 halves the memory traffic of the O(b·n²) Kendall kernel; its partial sums are
    # integers, exact while they stay below 2²⁴ (always so for bootstrap multiplicities).
    dtype = np.float32 if float(w.max(initial=0.0)) * n < 2**24 else np.float64
    w_cast = w.astype(dtype)
    # Comparing straight into float scratch is several times faster than np.where on booleans.
    above = _workspace(workspace, "above", (b, n, n), dtype)
    np.greater(y[:, :, None], y[:, None, :], out=above, casting="unsafe")
    product = _workspace(workspace, "product", (b, n, n), dtype)
    results = []
    for x in xs:
        x = np.asarray(x, dtype=np.float64)
        xb = np.where(live, x, 0.0)
        ranks_x, ties_x = _weighted_midranks(xb, w)
        if x.ndim == 1:
            xf = np.where(np.isfinite(x), x, 0.0)
            sign_x = np.sign(xf[:, None] - xf[None, :]).astype(dtype)
        else:
            sign_x = np.sign(xb[:, :, None] - xb[:, None, :]).astype(dtype)
        # C − D over the repeated data = Σ_ij w_i w_j [y_i > y_j] sign(x_i − x_j).
        np.multiply(above, sign_x, out=product)
        # einsum, not matmul: OpenBLAS threads fighting other jobs on a shared box cost 1–2×.
        inner = np.einsum("bij,bj->bi", product, w_cast)
        s = np.einsum("ij,ij->i", inner.astype(np.float64), w)
        denom = (total**2 - ties_x) * (total**2 - ties_y)
        kendall = np.full(s.shape, np.nan)
        good = denom > 0
        kendall[good] = 2.0 * s[good] / np.sqrt(denom[good])
        out = {
            "pearson": _weighted_pearson(xb, y, w, total),
            "spearman": _weighted_pearson(ranks_x, ranks_y, w, total),
            "kendall": np.clip(kendall, -1.0, 1.0),
        }
        for kind in KINDS:
            out[kind][~enough] = np.nan
        results.append(out)
    return results


def weighted_correlations(
    x: npt.ArrayLike, y: npt.ArrayLike, weights: npt.ArrayLike | None = None
) -> dict[str, FloatArray]:
    """Return per-row Pearson, Spearman, Kendall τ-b of x vs y with frequency weights."""
    y = np.atleast_2d(np.asarray(y, dtype=np.float64))
    w = np.ones_like(y) if weights is None else np.asarray(weights, dtype=np.float64)
    w = np.broadcast_to(w, y.shape)
    x = np.asarray(x, dtype=np.float64)
    w = np.where(np.isfinite(y) & np.isfinite(np.broadcast_to(x, y.shape)), w, 0.0)
    out: dict[str, list[FloatArray]] = {kind: [] for kind in KINDS}
    n = y.shape[1]
    batch = max(1, _KENDALL_BATCH_CELLS // max(n * n, 1))
    workspace: dict[str, np.ndarray] = {}
    for lo in range(0, y.shape[0], batch):
        xs = x if x.ndim == 1 else x[lo : lo + batch]
        res = _correlation_batch([xs], y[lo : lo + batch], w[lo : lo + batch], workspace)[0]
        for kind in KINDS:
            out[kind].append(res[kind])
    return {kind: np.concatenate(v) if v else np.zeros(0) for kind, v in out.items()}


# --------------------------------------------------------------------------------------------
# Point correlations and p-values
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=EXACT_MAX_N + 1)
def _permutations(n: int) -> npt.NDArray[np.int8]:
    """All n! orderings of range(n), built by inserting k at every position of the (k)-orderings."""
    perms = np.zeros((1, 0), dtype=np.int8)
    for k in range(n):
        m = perms.shape[0]
        grown = np.empty((m * (k + 1), k + 1), dtype=np.int8)
        for pos in range(k + 1):
            block = grown[pos * m : (pos + 1) * m]
            block[:, :pos] = perms[:, :pos]
            block[:, pos] = k
            block[:, pos + 1 :] = perms[:, pos:]
        perms = grown
    perms.setflags(write=False)
    return perms


def _two_sided(null: np.ndarray, observed: float, tol: float) -> float:
    """scipy.stats.permutation_test's two-sided p: 2·min(P(T ≤ t), P(T ≥ t)), at most 1."""
    less = np.count_nonzero(null <= observed + tol) / null.size
    greater = np.count_nonzero(null >= observed - tol) / null.size
    return float(min(1.0, 2.0 * min(less, greater)))


def exact_permutation_pvalues(x: npt.ArrayLike, y: npt.ArrayLike) -> dict[str, float]:
    """Return two-sided exact permutation p-values of r, ρ and τ-b over all n! pairings."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = x.size
    if n > EXACT_MAX_N:
        raise ValueError(f"exact enumeration is limited to n ≤ {EXACT_MAX_N}, got {n}")
    perms = _permutations(n)
    out: dict[str, float] = {}
    # The denominators of r and ρ do not change under permutation: compare the numerators.
    for kind, (a, b) in {
        "pearson": (x, y),
        "spearman": (stats.rankdata(x), stats.rankdata(y)),
    }.items():
        centred = a - a.mean()
        null = b[perms] @ centred
        observed = float(b @ centred)
        tol = 1e-10 * max(float(np.abs(null).max()), 1e-300)
        out[kind] = _two_sided(null, observed, tol)
    i, j = np.triu_indices(n, 1)
    sign_x = np.sign(x[i] - x[j]).astype(np.int32)
    yp = y[perms]
    null_s = np.zeros(perms.shape[0], dtype=np.int32)
    for pair in range(i.size):
        if sign_x[pair]:
            null_s += sign_x[pair] * np.sign(yp[:, i[pair]] - yp[:, j[pair]]).astype(np.int32)
    observed_s = int(np.sum(sign_x * np.sign(y[i] - y[j]).astype(np.int32)))
    out["kendall"] = _two_sided(null_s, observed_s, 0.0)
    return out


def _undefined_correlations(reason: str, n: int) -> dict[str, dict[str, Any]]:
    return {
        kind: {"r": None, "p": None, "p_method": None, "n": n, "reason": reason} for kind in KINDS
    }


def correlations(
    x: npt.ArrayLike, y: npt.ArrayLike, *, x_name: str = "x", y_name: str = "y"
) -> dict[str, dict[str, Any]]:
    """Return {kind: {r, p, p_method, n, reason}} of x and y for Pearson, Spearman, Kendall."""
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    if x.size != y.size:
        raise ValueError(f"x has {x.size} values, y has {y.size}")
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = int(x.size)
    if n < 3:
        return _undefined_correlations(f"fewer than 3 pairs (n = {n})", n)
    for values, name in ((x, x_name), (y, y_name)):
        if np.ptp(values) == 0:
            return _undefined_correlations(f"{name} is constant", n)
    rs = {
        "pearson": float(stats.pearsonr(x, y).statistic),
        "spearman": float(stats.spearmanr(x, y).statistic),
        "kendall": float(stats.kendalltau(x, y).statistic),
    }
    if n <= EXACT_MAX_N:
        ps = exact_permutation_pvalues(x, y)
        methods = dict.fromkeys(KINDS, f"exact permutation ({math.factorial(n)} orderings)")
    else:
        no_ties = np.unique(x).size == n and np.unique(y).size == n
        kendall_method = "exact" if no_ties and n <= 33 else "asymptotic"
        ps = {
            "pearson": float(stats.pearsonr(x, y).pvalue),
            "spearman": float(stats.spearmanr(x, y).pvalue),
            "kendall": float(stats.kendalltau(x, y, method=kendall_method).pvalue),
        }
        methods = {
            "pearson": "t-test (exact under bivariate normality)",
            "spearman": "t-approximation (n − 2 df)",
            "kendall": "exact null distribution (no ties)"
            if kendall_method == "exact"
            else "normal approximation (tie-corrected)",
        }
    return {
        kind: {
            "r": _f(rs[kind]),
            "p": _f(ps[kind]),
            "p_method": methods[kind],
            "n": n,
            "reason": "",
        }
        for kind in KINDS
    }


def within_method_correlation(
    x: npt.ArrayLike, y: npt.ArrayLike, method: npt.ArrayLike
) -> dict[str, Any]:
    """Return {r, p, p_method, n, n_methods, df, reason}: Pearson r of x and y with each method's
    mean removed from both (repeated-measures correlation) and its t-test (N − methods − 1 df)."""
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    labels, codes = _encode(method, "method")
    if not x.size == y.size == codes.size:
        raise ValueError(f"x, y and method have {x.size}, {y.size} and {codes.size} values")
    keep = np.isfinite(x) & np.isfinite(y)
    n, k = int(keep.sum()), int(np.unique(codes[keep]).size)
    out: dict[str, Any] = {
        "r": None,
        "p": None,
        "p_method": None,
        "n": n,
        "n_methods": k,
        "df": n - k - 1,
        "reason": "",
    }
    if n - k - 1 < 1:
        out["reason"] = f"needs more clips than methods + 1 (n = {n}, {k} methods)"
        return out
    (r,) = _within_method_pearson(
        [x[keep][None, :]], y[keep][None, :], np.ones((1, n)), codes[keep], len(labels)
    )[0]
    if not np.isfinite(r):
        out["reason"] = "a variable does not vary within any method"
        return out
    df = n - k - 1
    t = r * math.sqrt(df / max(1.0 - r * r, 1e-300))
    out.update(
        r=float(r),
        p=float(min(1.0, 2 * stats.t.sf(abs(t), df))),
        p_method=f"t-test, {df} df (clips independent)",
    )
    return out


def williams_test(r12: float, r13: float, r23: float, n: int) -> dict[str, Any]:
    """Return Williams' t-test of ρ12 = ρ13 given r23 (Steiger 1980, eq. 7) as a dict."""
    out: dict[str, Any] = {
        "r12": _f(r12),
        "r13": _f(r13),
        "r23": _f(r23),
        "n": int(n),
        "t": None,
        "df": None,
        "p": None,
        "p_one_sided": None,
        "reason": "",
    }
    rs = (out["r12"], out["r13"], out["r23"])
    if any(r is None or abs(r) > 1 for r in rs):
        out["reason"] = "a correlation is undefined"
        return out
    if n <= 3:
        out["reason"] = f"Williams' test needs n > 3 (n = {n})"
        return out
    r12, r13, r23 = rs
    det = 1 - r12**2 - r13**2 - r23**2 + 2 * r12 * r13 * r23
    denom = 2 * det * (n - 1) / (n - 3) + ((r12 + r13) ** 2 / 4) * (1 - r23) ** 3
    if not denom > 0:
        out["reason"] = "the 3 × 3 correlation matrix is singular"
        return out
    t = (r12 - r13) * math.sqrt((n - 1) * (1 + r23)) / math.sqrt(denom)
    df = n - 3
    out.update(
        t=t,
        df=df,
        p=float(min(1.0, 2 * stats.t.sf(abs(t), df))),
        p_one_sided=float(stats.t.sf(t, df)),
    )
    return out


# --------------------------------------------------------------------------------------------
# Descriptives
# --------------------------------------------------------------------------------------------


def _default_levels(values: FloatArray) -> list[float]:
    if values.size == 0:
        return []
    if np.all(values == np.round(values)):
        return [float(v) for v in np.arange(values.min(), values.max() + 1)]
    return [float(v) for v in np.unique(values)]


def likert_distribution(
    values: npt.ArrayLike, levels: Sequence[float] | None = None
) -> dict[str, Any]:
    """Return {levels, counts, fractions, other} of Likert values for stacked bars."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    lv = np.asarray(_default_levels(v) if levels is None else levels, dtype=np.float64)
    counts = (v[:, None] == lv[None, :]).sum(axis=0) if lv.size else np.zeros(0, dtype=int)
    n = v.size
    return {
        "levels": [int(x) if float(x).is_integer() else float(x) for x in lv.tolist()],
        "counts": [int(c) for c in counts],
        "fractions": [float(c) / n for c in counts] if n else None,
        "other": int(n - counts.sum()),
    }


def _median_ci(values: FloatArray, confidence: float) -> tuple[list[float] | None, str]:
    """Distribution-free CI for the median from order statistics (binomial cdf), as GENEA."""
    n = values.size
    k = np.arange(n + 1)
    ok = k[stats.binom.cdf(k, n, 0.5) <= (1 - confidence) / 2]
    if ok.size == 0:
        return None, f"too few ratings (n = {n}) for a {confidence:.0%} median interval"
    lower = int(ok.max()) + 1  # 1-based order statistic
    ordered = np.sort(values)
    return [float(ordered[lower - 1]), float(ordered[n - lower])], ""


def _percentile_ci(samples: FloatArray, confidence: float) -> tuple[list[float] | None, int, str]:
    valid = samples[np.isfinite(samples)]
    if samples.size == 0:
        return None, 0, "no bootstrap (n_boot = 0)"
    if valid.size < 0.5 * samples.size:
        return None, int(valid.size), "undefined in most bootstrap resamples"
    lo, hi = np.quantile(valid, [(1 - confidence) / 2, (1 + confidence) / 2])
    return _ci(lo, hi), int(valid.size), ""


# --------------------------------------------------------------------------------------------
# One question: descriptives + correlations with the two-way bootstrap
# --------------------------------------------------------------------------------------------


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


def _by_method(values: FloatArray, member: FloatArray) -> FloatArray:
    """Sum (b × clips) columns into (b × methods); einsum avoids BLAS threads on tiny products."""
    return np.einsum("bs,sm->bm", values, member)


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


# --------------------------------------------------------------------------------------------
# Rater reliability, pairwise method comparisons, exclusions
# --------------------------------------------------------------------------------------------


def rater_reliability(
    participant: npt.ArrayLike, stimulus: npt.ArrayLike, value: npt.ArrayLike
) -> dict[str, Any]:
    """Return Krippendorff's α (ordinal, interval) of the raters × stimuli matrix."""
    question = _question_from_arrays(participant, stimulus, None, value)
    return _reliability(question)


def _reliability(question: _Question) -> dict[str, Any]:
    shape = (question.n_participants, question.n_stimuli)
    flat = question.participant * question.n_stimuli + question.stimulus
    size = shape[0] * shape[1]
    counts = _sum_by(flat, None, size).reshape(shape)
    sums = _sum_by(flat, question.value, size).reshape(shape)
    matrix = np.divide(sums, counts, out=np.full(shape, np.nan), where=counts > 0)
    out: dict[str, Any] = {
        "alpha_ordinal": None,
        "alpha_interval": None,
        "n_raters": shape[0],
        "n_stimuli": shape[1],
        "n_pairable": 0,
        "reason": "",
    }
    if shape[0] < 2 or shape[1] < 1:
        out["reason"] = "α needs at least 2 raters"
        return out
    reasons = []
    for level in ("ordinal", "interval"):
        measure = krippendorff_alpha(matrix, level=level)
        out[f"alpha_{level}"] = _f(measure.value)
        out["n_pairable"] = int(measure.n)
        if measure.value is None:
            reasons.append(measure.reason)
    out["reason"] = "; ".join(dict.fromkeys(reasons))
    return out


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Return Holm–Bonferroni adjusted p-values (None stays None and is not counted)."""
    index = [i for i, p in enumerate(pvalues) if p is not None and math.isfinite(p)]
    out: list[float | None] = [None] * len(pvalues)
    if not index:
        return out
    ps = np.array([pvalues[i] for i in index], dtype=np.float64)
    m = ps.size
    order = np.argsort(ps, kind="stable")
    adjusted = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * ps[order]))
    for rank, j in enumerate(order):
        out[index[j]] = float(adjusted[rank])
    return out


def rank_biserial(x: npt.ArrayLike, y: npt.ArrayLike, *, paired: bool) -> float | None:
    """Return the rank-biserial correlation of x vs y (> 0: x higher), matched if paired."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if paired:
        d = x - y
        d = d[d != 0]
        if d.size == 0:
            return None
        ranks = stats.rankdata(np.abs(d))
        return float((ranks[d > 0].sum() - ranks[d < 0].sum()) / ranks.sum())
    if x.size == 0 or y.size == 0:
        return None
    ranks = stats.rankdata(np.concatenate([x, y]))
    u = ranks[: x.size].sum() - x.size * (x.size + 1) / 2
    return float(2 * u / (x.size * y.size) - 1)


def _wilcoxon(a: FloatArray, b: FloatArray) -> tuple[float | None, float | None, str, str]:
    d = a - b
    n = d.size
    if n == 0 or np.all(d == 0):
        return None, None, "", "all paired differences are zero" if n else "no pairs"
    nonzero = np.abs(d[d != 0])
    has_ties = np.unique(nonzero).size < nonzero.size
    zeros = n - nonzero.size
    # Mirrors scipy 1.17's method="auto" so that the label says what was computed.
    if n > 50:
        method, label = "asymptotic", "normal approximation (tie-corrected)"
    elif not has_ties and zeros == 0:
        method, label = "exact", "exact"
    elif n <= 13:
        method, label = stats.PermutationMethod(), f"exact permutation (2^{n} sign flips)"
    else:
        method, label = "asymptotic", "normal approximation (tie-corrected)"
    res = stats.wilcoxon(a, b, zero_method="wilcox", method=method)
    return _f(res.statistic), _f(res.pvalue), label, ""


def _mannwhitney(a: FloatArray, b: FloatArray) -> tuple[float | None, float | None, str, str]:
    if a.size == 0 or b.size == 0:
        return None, None, "", "a method has no participants"
    pooled = np.concatenate([a, b])
    if np.ptp(pooled) == 0:
        return float(a.size * b.size / 2), None, "", "all participant means are equal"
    ties = np.unique(pooled).size < pooled.size
    small = min(a.size, b.size) <= 8
    if small and not ties:
        method, label = "exact", "exact"
    elif small and math.comb(a.size + b.size, a.size) <= MWU_PERMUTATION_MAX_SPLITS:
        splits = math.comb(a.size + b.size, a.size)
        method, label = stats.PermutationMethod(), f"exact permutation ({splits} splits)"
    else:
        method, label = "asymptotic", "normal approximation (tie-corrected, continuity)"
    res = stats.mannwhitneyu(a, b, method=method)
    return _f(res.statistic), _f(res.pvalue), label, ""


# What `statistic` of a pairwise row is (scipy's two-sided statistics).
_STATISTIC_NAMES = {
    "wilcoxon": "W = min(T+, T−), the smaller signed-rank sum",
    "mannwhitney": "U of method a",
}


def compare_methods(
    participant: npt.ArrayLike,
    method: npt.ArrayLike,
    value: npt.ArrayLike,
    *,
    paired_min_overlap: float = 1.0,
    alpha: float = 0.05,
) -> list[dict[str, Any]]:
    """Return a Wilcoxon or Mann–Whitney test per method pair, Holm-adjusted."""
    question = _question_from_arrays(participant, None, method, value)
    return _pairwise(question, paired_min_overlap=paired_min_overlap, alpha=alpha)


def _pairwise(
    question: _Question, *, paired_min_overlap: float, alpha: float
) -> list[dict[str, Any]]:
    methods = len(question.methods)
    shape = (question.n_participants, methods)
    flat = question.participant * methods + question.rating_method
    counts = _sum_by(flat, None, shape[0] * shape[1]).reshape(shape)
    sums = _sum_by(flat, question.value, shape[0] * shape[1]).reshape(shape)
    means = np.divide(sums, counts, out=np.full(shape, np.nan), where=counts > 0)
    rated = counts > 0
    results = []
    for i, j in combinations(range(methods), 2):
        a_raters, b_raters = rated[:, i], rated[:, j]
        both = a_raters & b_raters
        either = int((a_raters | b_raters).sum())
        paired = either > 0 and both.sum() >= max(1, paired_min_overlap * either)
        entry: dict[str, Any] = {
            "a": question.methods[i],
            "b": question.methods[j],
            "test": "wilcoxon" if paired else "mannwhitney",
            "unit": "participant mean",
            "n_a": int(a_raters.sum()),
            "n_b": int(b_raters.sum()),
            "n_pairs": int(both.sum()) if paired else 0,
            "n_dropped": int(either - both.sum()) if paired else 0,
            "mean_a": _f(np.nanmean(means[a_raters, i])) if a_raters.any() else None,
            "mean_b": _f(np.nanmean(means[b_raters, j])) if b_raters.any() else None,
        }
        note = ""
        if paired:
            xa, xb = means[both, i], means[both, j]
            stat, p, label, reason = _wilcoxon(xa, xb)
            effect = rank_biserial(xa, xb, paired=True)
            if effect is None and xa.size:
                effect = 0.0  # every difference is zero
        else:
            xa, xb = means[a_raters, i], means[b_raters, j]
            stat, p, label, reason = _mannwhitney(xa, xb)
            effect = rank_biserial(xa, xb, paired=False)
            if both.any():
                note = (
                    f"{int(both.sum())} of the {either} participants rated both methods: the "
                    "groups overlap, which Mann–Whitney does not model"
                )
        entry.update(
            statistic=stat,
            statistic_name=_STATISTIC_NAMES[entry["test"]],
            p=p,
            p_method=label or None,
            rank_biserial=effect,
        )
        entry["reason"] = reason
        entry["note"] = note
        results.append(entry)
    adjusted = holm([r["p"] if r["p"] is not None else None for r in results])
    for entry, p_holm in zip(results, adjusted, strict=True):
        entry["p_holm"] = p_holm
        entry["significant"] = bool(p_holm is not None and p_holm < alpha)
    return results


def attention_exclusions(
    participant: npt.ArrayLike, passed: npt.ArrayLike, *, max_failures: int = 2
) -> list[dict[str, Any]]:
    """Return the participants with at least max_failures failed attention checks."""
    if max_failures < 1:
        raise ValueError(f"max_failures must be at least 1, got {max_failures}")
    labels, codes = _encode(participant, "participant")
    ok = np.asarray(passed, dtype=bool).reshape(-1)
    if ok.size != codes.size:
        raise ValueError(f"passed has {ok.size} values, participant has {codes.size}")
    checks = np.bincount(codes, minlength=len(labels))
    failures = np.bincount(codes, weights=~ok, minlength=len(labels)).astype(int)
    return [
        {
            "participant": labels[i],
            "failures": int(failures[i]),
            "checks": int(checks[i]),
            "reason": (
                f"failed {failures[i]} of {checks[i]} attention checks "
                f"(excluded at {max_failures} or more)"
            ),
        }
        for i in np.flatnonzero(failures >= max_failures)
    ]


def _merge_exclusions(
    first: Sequence[Mapping[str, Any]], more: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """Return one entry per excluded participant, the reasons of both lists joined."""
    merged: dict[Any, dict[str, Any]] = {}
    for entry in [*first, *more]:
        key = _native(entry["participant"])
        if key in merged:
            merged[key]["reason"] += "; " + entry["reason"]
        else:
            merged[key] = dict(entry)
    return list(merged.values())


def duration_summary(minutes: npt.ArrayLike) -> dict[str, Any]:
    """Return n, median, quartiles (linear interpolation), min and max of durations in minutes."""
    values = np.asarray(minutes, dtype=np.float64).reshape(-1)
    values = values[np.isfinite(values)]
    out: dict[str, Any] = {"n": int(values.size), "median": None, "iqr": None, "range": None}
    if values.size:
        q1, median, q3 = np.percentile(values, [25, 50, 75])
        out.update(
            median=float(median),
            iqr=[float(q1), float(q3)],
            range=[float(values.min()), float(values.max())],
        )
    return out


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------


def _key(label: Any) -> str:
    return label if isinstance(label, str) else str(label)


def study_report(
    ratings: Mapping[str, npt.ArrayLike],
    stimulus_metrics: Mapping[str, npt.ArrayLike] | None = None,
    *,
    questions: Sequence[Hashable] | None = None,
    metrics: Sequence[str] | None = None,
    compare: tuple[str, str] | None = DEFAULT_COMPARE,
    extra_compare: Sequence[tuple[str, str]] = (),
    levels: Sequence[float] | Mapping[Hashable, Sequence[float]] | None = None,
    n_boot: int = 2000,
    seed: int = 0,
    confidence: float = CONFIDENCE,
    attention: Mapping[str, npt.ArrayLike] | None = None,
    max_attention_failures: int = 2,
    exclusions: Sequence[Mapping[str, Any]] = (),
    paired_min_overlap: float = 1.0,
    alpha: float = 0.05,
) -> dict[str, Any]:
    """Return the JSON-serialisable analysis of a Likert study (docs/study-analysis.md).

    ``exclusions`` are participants the caller's own rules exclude ({participant, reason}, e.g.
    the study's rule on fast plays); they are left out like those failing attention checks.
    """
    table = _parse_ratings(ratings)
    excluded: list[dict[str, Any]] = []
    if attention is not None:
        excluded = attention_exclusions(
            attention["participant"], attention["passed"], max_failures=max_attention_failures
        )
    excluded = _merge_exclusions(excluded, exclusions)
    out_ids = {_native(e["participant"]) for e in excluded}
    keep = np.ones(table.value.size, dtype=bool)
    if out_ids:
        dropped_codes = [i for i, label in enumerate(table.participants) if label in out_ids]
        keep = ~np.isin(table.participant, dropped_codes)
    excluded_ratings = int(table.value.size - keep.sum())
    table = _Table(
        table.participants,
        table.stimuli,
        table.methods,
        table.questions,
        table.participant[keep],
        table.stimulus[keep],
        table.method[keep],
        table.question[keep],
        table.value[keep],
        table.stimulus_method,
        table.dropped,
    )
    index, columns = _parse_metrics(stimulus_metrics)
    names, compare_pair, compare_reason, extras = _resolve_metrics(
        columns, metrics, compare, extra_compare
    )
    extra_pairs = [pair for _, pair, _ in extras if pair is not None]
    wanted = list(table.questions) if questions is None else [_native(q) for q in questions]
    code_of = {label: i for i, label in enumerate(table.questions)}

    report: dict[str, Any] = {
        "settings": {
            "n_boot": int(n_boot),
            "seed": int(seed),
            "confidence": float(confidence),
            "exact_max_n": EXACT_MAX_N,
            "bootstrap": (
                "two-way percentile bootstrap: participants resampled with replacement, clips "
                "resampled with replacement within each method; 'ci' of a method mean resamples "
                "participants only"
            ),
            "models": dict(MODELS),
            "max_attention_failures": int(max_attention_failures),
            "other_exclusions": len(exclusions),
            "paired_min_overlap": float(paired_min_overlap),
            "alpha": float(alpha),
            "compare": list(compare_pair) if compare_pair else None,
            "extra_compare": [list(pair) for pair in extra_pairs],
        },
        "counts": {
            "ratings": int(table.value.size),
            "participants": int(np.unique(table.participant).size),
            "stimuli": int(np.unique(table.stimulus).size),
            "methods": len(table.methods),
            "excluded_participants": len(excluded),
            "excluded_ratings": excluded_ratings,
            "dropped_ratings": table.dropped,
        },
        "questions": wanted,
        "method_labels": table.methods,
        "metrics": names,
        "excluded": excluded,
        "methods": {_key(m): {} for m in table.methods},
        "correlations": {},
        "correlations_within_method": {},
        "correlations_method_level": {},
        "comparison": {},
        "comparison_extra": {},
        "metric_missing": {},
        "reliability": {},
        "pairwise": {},
        "clips": {},
    }
    for q in wanted:
        qkey = _key(q)
        question = _question(table, code_of.get(q))
        plan = _metric_plan(
            question, index, columns, names, compare_pair, compare_reason, extra_pairs
        )
        q_levels = levels.get(q) if isinstance(levels, Mapping) else levels
        result = _analyse_question(
            question,
            plan,
            levels=q_levels,
            n_boot=n_boot,
            seed=_question_seed(seed, q),
            confidence=confidence,
        )
        for label, summary in result["methods"].items():
            report["methods"][_key(label)][qkey] = summary
        report["correlations"][qkey] = result["correlations"]
        report["correlations_within_method"][qkey] = result["correlations_within_method"]
        report["correlations_method_level"][qkey] = result["correlations_method_level"]
        report["comparison"][qkey] = result["comparison"]
        done = iter(result["comparison_extra"])
        report["comparison_extra"][qkey] = [
            next(done) if pair is not None else {"metrics": None, "requested": asked, "reason": why}
            for asked, pair, why in extras
        ]
        report["metric_missing"][qkey] = result["metric_missing"]
        report["clips"][qkey] = result["clips"]
        report["reliability"][qkey] = _reliability(question)
        report["pairwise"][qkey] = _pairwise(
            question, paired_min_overlap=paired_min_overlap, alpha=alpha
        )
    return add_p_texts(report)


# --------------------------------------------------------------------------------------------
# Synthetic studies (tests, benchmarks, demos)
# --------------------------------------------------------------------------------------------


def synthetic_study(
    *,
    n_methods: int = 6,
    clips_per_method: int = 40,
    n_participants: int = 100,
    clips_per_participant: int = 15,
    questions: Sequence[str] = ("human_likeness", "appropriateness"),
    points: int = 5,
    quality_spread: float = 1.0,
    clip_sd: float = 0.5,
    rater_sd: float = 0.4,
    noise_sd: float = 0.8,
    srgr_noise: float = 0.3,
    attention_failures: int = 0,
    seed: int = 0,
) -> tuple[dict[str, list[Any]], dict[str, list[Any]], dict[str, list[Any]]]:
    """Return (ratings, stimulus_metrics, attention) of a simulated Likert study."""
    rng = np.random.default_rng(seed)
    quality = np.linspace(-quality_spread, quality_spread, n_methods)
    clip_method = np.repeat(np.arange(n_methods), clips_per_method)
    latent = quality[clip_method] + clip_sd * rng.standard_normal(clip_method.size)
    stimuli = [f"m{m}-c{c}" for m in range(n_methods) for c in range(clips_per_method)]
    bias = rater_sd * rng.standard_normal(n_participants)
    ratings: dict[str, list[Any]] = {
        k: [] for k in ("participant", "stimulus", "method", "question", "value")
    }
    centre = (points + 1) / 2
    for p in range(n_participants):
        order = rng.permutation(np.resize(rng.permutation(n_methods), clips_per_participant))
        picks = [m * clips_per_method + rng.integers(clips_per_method) for m in order]
        for q_index, question in enumerate(questions):
            noise = noise_sd * rng.standard_normal(len(picks))
            raw = centre + latent[picks] * (1.0 - 0.2 * q_index) + bias[p] + noise
            values = np.clip(np.rint(raw), 1, points).astype(int)
            ratings["participant"] += [f"P{p:03d}"] * len(picks)
            ratings["stimulus"] += [stimuli[s] for s in picks]
            ratings["method"] += [f"method{clip_method[s]}" for s in picks]
            ratings["question"] += [question] * len(picks)
            ratings["value"] += values.tolist()
    metrics = {
        "stimulus": stimuli,
        "srgr": (0.5 + 0.1 * latent + 0.1 * srgr_noise * rng.standard_normal(latent.size)).tolist(),
        "l1div": rng.uniform(5.0, 12.0, latent.size).tolist(),
    }
    attention: dict[str, list[Any]] = {"participant": [], "passed": []}
    failing = set(
        rng.choice(
            n_participants, size=min(attention_failures, n_participants), replace=False
        ).tolist()
    )
    for p in range(n_participants):
        fails = 2 if p in failing else int(rng.random() < 0.1)
        attention["participant"] += [f"P{p:03d}"] * 4
        attention["passed"] += [i >= fails for i in range(4)]
    return ratings, metrics, attention
