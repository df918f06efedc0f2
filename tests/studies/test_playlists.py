"""Balanced playlists (pure): methods balanced, no segment twice, least-rated first, spread."""

from __future__ import annotations

import random
from collections import Counter

from hypothesis import given, settings
from hypothesis import strategies as st

from core_model.stats.playlists import Candidate, attention_positions, playlist_build


def factorial(methods: int, segments: int, counts=None) -> list[Candidate]:
    """Every method on every segment (the BEAT design: 5 methods × 40 clips)."""
    return [
        Candidate(
            id=m * segments + s,
            method=f"m{m}",
            segment=f"seg{s}",
            count=0 if counts is None else counts[m * segments + s],
        )
        for m in range(methods)
        for s in range(segments)
    ]


@settings(max_examples=60, deadline=None)
@given(
    methods=st.integers(1, 6),
    segments=st.integers(1, 12),
    n=st.integers(1, 20),
    seed=st.integers(0, 2**32),
    loads=st.lists(st.integers(0, 5), min_size=72, max_size=72),
)
def test_methods_balanced_and_no_segment_twice(methods, segments, n, seed, loads):
    candidates = factorial(methods, segments, loads)
    picked = playlist_build(candidates, n, random.Random(seed))
    assert len({c.segment for c in picked}) == len(picked), "a segment appears twice"
    assert len({c.id for c in picked}) == len(picked)
    # As many clips as segments allow, and methods within one clip of each other.
    assert len(picked) == min(n, segments)
    per_method = Counter(c.method for c in picked)
    shares = [per_method.get(f"m{m}", 0) for m in range(methods)]
    assert max(shares) - min(shares) <= 1
    # Least-rated first: no picked clip could give way to a less-rated clip of its method on a
    # segment the playlist does not use.
    used = {c.segment for c in picked}
    for chosen in picked:
        for other in candidates:
            if other.method == chosen.method and other.segment not in used:
                assert other.count >= chosen.count


def test_least_rated_clips_go_first():
    counts = [3, 0, 2, 1, 5, 0, 4, 2]  # one method, 8 clips on distinct segments
    candidates = [Candidate(i, "m", f"s{i}", c) for i, c in enumerate(counts)]
    picked = playlist_build(candidates, 3, random.Random(1))
    assert sorted(c.count for c in picked) == [0, 0, 1]


def test_the_remainder_goes_to_the_least_rated_method():
    candidates = [Candidate(i, "a", f"s{i}", 4) for i in range(5)] + [
        Candidate(10 + i, "b", f"t{i}", 0) for i in range(5)
    ]
    picked = playlist_build(candidates, 3, random.Random(0))
    assert Counter(c.method for c in picked) == {"b": 2, "a": 1}


def test_a_method_with_few_segments_keeps_them():
    # Method "rare" exists on two segments only; the others on all six.
    candidates = [Candidate(i, "rare", f"s{i}", 0) for i in range(2)]
    candidates += [Candidate(10 + i, "common", f"s{i}", 0) for i in range(6)]
    for seed in range(20):
        picked = playlist_build(candidates, 4, random.Random(seed))
        assert Counter(c.method for c in picked) == {"rare": 2, "common": 2}


def test_successive_playlists_spread_ratings_evenly():
    methods, segments, n = 4, 6, 4
    for seed in range(5):
        counts = [0] * (methods * segments)
        rng = random.Random(seed)
        for _ in range(30):
            picked = playlist_build(factorial(methods, segments, counts), n, rng)
            for candidate in picked:
                counts[candidate.id] += 1
            # The segment rule can force one clip a rating ahead; never more.
            assert max(counts) - min(counts) <= 2
        # 30 × 4 = 120 ratings over 24 clips, 30 per method.
        assert sum(counts) == 120
        assert [sum(counts[m * segments : (m + 1) * segments]) for m in range(methods)] == [30] * 4


def test_playlist_order_is_shuffled():
    candidates = factorial(3, 10)
    orders = {
        tuple(c.id for c in playlist_build(candidates, 6, random.Random(s))) for s in range(10)
    }
    assert len(orders) > 5


def test_attention_positions_are_never_first_and_distinct():
    for seed in range(50):
        positions = attention_positions(15, 4, random.Random(seed))
        assert len(positions) == len(set(positions)) == 4
        assert all(1 <= p < 19 for p in positions)
    assert attention_positions(5, 0, random.Random(0)) == []
