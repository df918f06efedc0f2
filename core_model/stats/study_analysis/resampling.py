"""Resampling: the two-way bootstrap's draws (participants; clips within each method), as counts."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from core_model.stats.study_analysis.base import FloatArray, IntArray, Seed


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
