"""Balanced playlists (no Django): least-rated clips first, methods balanced, no segment twice."""

from __future__ import annotations

import math
import random
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

# Costs stay below 10**_MAX_COST_EXPONENT; a slot that cannot take a segment costs more.
_MAX_COST_EXPONENT = 100
_INFEASIBLE = 1e200


@dataclass(frozen=True)
class Candidate:
    """A stimulus that may go into a playlist, with how often it is rated or leased now."""

    id: int
    method: str
    segment: str
    count: int


def method_quotas(candidates: Sequence[Candidate], n: int, rng: random.Random) -> dict[str, int]:
    """Return how many clips of each method a playlist of n holds: equal shares, the remainder
    to the methods whose clips are least rated (ties at random)."""
    methods = sorted({c.method for c in candidates})
    if not methods or n <= 0:
        return {}
    base, extra = divmod(n, len(methods))
    order = sorted(
        methods,
        key=lambda m: (
            sum(c.count for c in candidates if c.method == m)
            / sum(1 for c in candidates if c.method == m),
            rng.random(),
        ),
    )
    return {m: base + (1 if i < extra else 0) for i, m in enumerate(order)}


def playlist_build(candidates: Sequence[Candidate], n: int, rng: random.Random) -> list[Candidate]:
    """Return up to n candidates in random order: each method its quota, no segment twice, and
    the least-rated clips first.

    Slots (a method's quota of copies) are matched to segments by a minimum-cost assignment
    whose cost grows by a factor n + 1 per rating above the least-rated clip, so a clip rated
    once more is taken only when no choice of less-rated clips fits the constraints; random
    jitter breaks ties. A method that runs out of segments gives its share to the others.
    """
    segments = sorted({c.segment for c in candidates})
    # A playlist never holds more clips than there are segments to show.
    n = min(n, len(segments))
    quotas = method_quotas(candidates, n, rng)
    slots = [m for m, q in sorted(quotas.items()) for _ in range(q)]
    if not slots:
        return []
    cells: dict[tuple[str, str], Candidate] = {}
    for c in candidates:
        known = cells.get((c.method, c.segment))
        if known is None or c.count < known.count:
            cells[(c.method, c.segment)] = c
    low = min(c.count for c in candidates)
    base = float(n + 1)
    top_level = int(_MAX_COST_EXPONENT / math.log10(base))
    cost = np.full((len(slots), len(segments)), _INFEASIBLE)
    for j, segment in enumerate(segments):
        for i, method in enumerate(slots):
            c = cells.get((method, segment))
            if c is not None:
                cost[i, j] = base ** min(c.count - low, top_level) + 0.5 * rng.random()
    rows, cols = linear_sum_assignment(cost)
    picked = [
        cells[(slots[i], segments[j])]
        for i, j in zip(rows, cols, strict=True)
        if cost[i, j] < _INFEASIBLE
    ]
    used = {c.segment for c in picked}
    per_method = Counter(c.method for c in picked)
    while len(picked) < n:
        rest = [c for c in candidates if c.segment not in used]
        if not rest:
            break
        choice = min(rest, key=lambda c: (per_method[c.method], c.count, rng.random()))
        picked.append(choice)
        used.add(choice.segment)
        per_method[choice.method] += 1
    rng.shuffle(picked)
    return picked


def attention_positions(n_clips: int, n_checks: int, rng: random.Random) -> list[int]:
    """Return the 0-based positions of n_checks attention clips among n_clips + n_checks clips,
    never first (the first clip shows what a trial is like)."""
    total = n_clips + n_checks
    if n_checks <= 0:
        return []
    slots = list(range(1, total)) if total > 1 else [0]
    return sorted(rng.sample(slots, min(n_checks, len(slots))))
