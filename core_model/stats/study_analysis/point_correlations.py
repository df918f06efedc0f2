"""Point correlations and p-values: exact permutations up to 9 pairs, within method, Williams."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from core_model.stats.study_analysis.base import EXACT_MAX_N, KINDS, _f
from core_model.stats.study_analysis.inputs import _encode
from core_model.stats.study_analysis.kernel import _within_method_pearson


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
