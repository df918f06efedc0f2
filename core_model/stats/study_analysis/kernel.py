"""Vectorised weighted correlations, the bootstrap kernel: a batch of replicates per call.

A replicate is a row of frequency weights (how often each unit was drawn), so Pearson, Spearman
and Kendall τ-b of the repeated data come from a few array products, with no loop per replicate.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from core_model.stats.study_analysis.base import _KENDALL_BATCH_CELLS, KINDS, FloatArray, IntArray
from core_model.stats.study_analysis.resampling import _sum_by

# A weighted variance below this fraction of Σw·x² is rounding noise: the values are constant.
_CONSTANT_RTOL = 1e-20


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


def _by_method(values: FloatArray, member: FloatArray) -> FloatArray:
    """Sum (b × clips) columns into (b × methods); einsum avoids BLAS threads on tiny products."""
    return np.einsum("bs,sm->bm", values, member)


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
