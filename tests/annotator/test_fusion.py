"""Frame-level fusion (docs/design/annotation.md#semantic-fusion) against plain per-frame loops that spell out the rules."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core_model.labels.fusion import (
    MAX_LEVEL,
    Segments,
    frame_count,
    frame_ranges,
    frames_to_runs,
    fuse_emotion,
    fuse_semantic,
    label_matrix,
    segments_to_frames,
)

# --- reference loops: BEAT's loader rule, frame by frame --------------------------------------


def beat_read(rows, n_frames, fps, fill):
    """BEAT's loader: frame i at t = i/fps gets the value of the first row with start ≤ t ≤ end."""
    out = []
    for i in range(n_frames):
        t = i / fps
        out.append(next((value for start, end, value in rows if start <= t <= end), fill))
    return out


def covering_row(segments, t):
    """Index of the first segment in start order covering t, or None."""
    order = sorted(range(len(segments)), key=lambda k: segments.starts[k])
    return next((k for k in order if segments.starts[k] <= t <= segments.ends[k]), None)


def loop_semantic(raters, n_frames, fps, mode):
    n = len(raters)
    rows = {name: [] for name in ("score", "S", "K", "c", "word", "level")}
    for i in range(n_frames):
        t = i / fps
        levels, votes, naming = [], Counter(), 0
        for segments in raters:
            k = covering_row(segments, t)
            if k is None:
                continue
            levels.append(int(segments.values[k]))
            words = set(segments.keywords(k).tolist())
            if words:
                naming += 1
                votes.update(words)
        s = sum(levels) / (10 * n) if n else 0.0
        top = max(votes.values(), default=0)
        k_score = top / naming if naming else 1.0
        score = {"product": s * k_score, "segment": s, "keyword": k_score if naming else 0.0}[mode]
        level_counts = Counter(levels)
        most = max(level_counts.values(), default=0)
        rows["score"].append(score)
        rows["S"].append(s)
        rows["K"].append(k_score)
        rows["c"].append(naming)
        rows["word"].append(min((w for w, v in votes.items() if v == top), default=-1))
        rows["level"].append(max((lv for lv, v in level_counts.items() if v == most), default=-1))
    return {name: np.array(values) for name, values in rows.items()}


def loop_emotion(raters, n_frames, fps, n_classes=8):
    n = len(raters)
    per_frame = [[None] * n for _ in range(n_frames)]
    for i in range(n_frames):
        for r, segments in enumerate(raters):
            k = covering_row(segments, i / fps)
            per_frame[i][r] = None if k is None else int(segments.values[k])
    weights = []
    for r in range(n):
        shares = []
        for s in range(n):
            if s == r:
                continue
            both = [f for f in per_frame if f[r] is not None and f[s] is not None]
            if both:
                shares.append(sum(f[r] == f[s] for f in both) / len(both))
        weights.append(sum(shares) / len(shares) if shares else 0.0)
    labels, ties, by_id, uncovered = [], 0, 0, 0
    for frame in per_frame:
        votes = Counter(c for c in frame if c is not None)
        if not votes:
            labels.append(0)
            uncovered += 1
            continue
        top = max(votes.values())
        tied = [c for c in range(n_classes) if votes.get(c) == top]
        if len(tied) > 1:
            ties += 1
            mass = {
                c: round(sum(w for w, x in zip(weights, frame, strict=True) if x == c), 12)
                for c in tied
            }
            best = max(mass.values())
            winners = [c for c in tied if mass[c] == best]
            by_id += len(winners) > 1
            labels.append(min(winners))
        else:
            labels.append(tied[0])
    return np.array(labels), ties, by_id, uncovered, weights


# --- random annotations -------------------------------------------------------------------------


def random_rater(rng, duration, fps, *, n_words=40, keywords=True, n_values=MAX_LEVEL + 1):
    """Non-overlapping segments whose edges are often shared and often exactly on a frame time."""
    n_edges = int(rng.integers(2, max(3, int(duration * 3))))
    on_frames = rng.integers(0, int(duration * fps) + 2, n_edges) / fps
    on_ms = np.round(rng.uniform(0, duration, n_edges), 3)
    edges = np.unique(np.where(rng.random(n_edges) < 0.5, on_frames, on_ms))
    starts, ends = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if rng.random() < 0.75:
            starts.append(a)
            ends.append(b if rng.random() < 0.8 else a + (b - a) * rng.uniform(0.2, 0.9))
    order = rng.permutation(len(starts))  # given in any order; fusion sorts by start
    starts, ends = np.array(starts)[order], np.array(ends)[order]
    values = rng.integers(0, n_values, len(starts))
    words = [
        rng.integers(0, n_words, rng.integers(0, 4)).tolist()
        if keywords and rng.random() < 0.7
        else []
        for _ in starts
    ]
    return Segments.build(starts, ends, values, words)


# --- grid and BEAT rule -------------------------------------------------------------------------


def test_frame_count_floors_and_tolerates_ms_float_error():
    assert frame_count(6.0, 15) == 90
    assert frame_count(6.06, 15) == 90
    assert frame_count(4.35, 100) == 435  # 4.35 * 100 = 434.99999999999994 in floats
    assert frame_count(0.0) == 0
    with pytest.raises(ValueError):
        frame_count(-1.0)


@pytest.mark.parametrize("fps", [15, 29.97, 120, 7])
def test_frame_ranges_follow_the_float_rule(fps):
    rng = np.random.default_rng(3)
    n_frames = 200
    times = np.concatenate(
        [np.arange(-3, n_frames + 3) / fps, rng.uniform(-1, n_frames / fps + 1, 300)]
    )
    starts = rng.choice(times, 400)
    ends = starts + rng.choice([0.0, 1 / fps, 0.5, 2.0, -0.1], 400)
    first, stop = frame_ranges(starts, ends, n_frames=n_frames, fps=fps)
    for a, b, lo, hi in zip(starts, ends, first, stop, strict=True):
        covered = [i for i in range(n_frames) if a <= i / fps <= b]
        assert (lo, hi) == ((covered[0], covered[-1] + 1) if covered else (lo, lo))


def test_segments_to_frames_matches_beat_loop_with_overlaps_in_row_order():
    rng = np.random.default_rng(11)
    fps, n_frames = 15.0, 300
    for _ in range(20):
        n_rows = int(rng.integers(0, 40))
        starts = np.round(rng.uniform(-1, 21, n_rows), 3)
        starts[: n_rows // 3] = rng.integers(0, n_frames, n_rows // 3) / fps  # on frame times
        ends = starts + rng.choice([0.0, 1 / fps, 0.4, 3.0], n_rows)
        values = rng.integers(1, 99, n_rows)
        got = segments_to_frames(starts, ends, values, n_frames=n_frames, fps=fps, fill=0)
        expected = beat_read(list(zip(starts, ends, values, strict=True)), n_frames, fps, 0)
        np.testing.assert_array_equal(got, expected)
        # Rows sorted by start take the linear path; overlaps still go to the first row.
        order = np.argsort(starts, kind="stable")
        rows = list(zip(starts[order], ends[order], values[order], strict=True))
        got = segments_to_frames(
            starts[order], ends[order], values[order], n_frames=n_frames, fps=fps
        )
        np.testing.assert_array_equal(got, beat_read(rows, n_frames, fps, 0))


def test_shared_edge_goes_to_the_earlier_segment():
    rater = Segments.build([1.0, 0.0], [2.0, 1.0], [7, 3])  # given later segment first
    frames = label_matrix([rater], n_frames=40, fps=15)[0]
    assert frames[15] == 3  # t = 1.0 lies on both; the earlier segment wins
    assert frames[14] == 3 and frames[16] == 7 and frames[30] == 7 and frames[31] == -1


def test_segments_dedupe_and_sort_keywords_and_keep_them_with_their_segment():
    rater = Segments.build([2.0, 0.0, 1.0], [3.0, 1.0, 2.0], [5, 2, 8], [[9, 4, 9], [], [1]])
    assert rater.keywords(0).tolist() == [4, 9]
    ordered = rater.sorted_by_start()
    assert ordered.starts.tolist() == [0.0, 1.0, 2.0]
    assert [ordered.keywords(k).tolist() for k in range(3)] == [[], [1], [4, 9]]
    with pytest.raises(ValueError):
        Segments(np.array([0.0]), np.array([np.nan]), np.array([1]))


# --- semantic fusion ----------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["product", "segment", "keyword"])
def test_semantic_fusion_matches_the_per_frame_loop(mode):
    rng = np.random.default_rng({"product": 1, "segment": 2, "keyword": 3}[mode])
    fps = 15.0
    disagreements = 0
    for _ in range(6):
        n_raters = int(rng.integers(1, 5))
        duration = rng.uniform(3, 12)
        raters = [random_rater(rng, duration, fps, n_words=6) for _ in range(n_raters)]
        raters.append(Segments.empty()) if rng.random() < 0.3 else None
        n_frames = frame_count(duration, fps)
        fused = fuse_semantic(raters, n_frames=n_frames, fps=fps, mode=mode)
        expected = loop_semantic(raters, n_frames, fps, mode)
        np.testing.assert_allclose(fused.score, expected["score"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(fused.segment_score, expected["S"], rtol=0, atol=1e-6)
        np.testing.assert_allclose(fused.keyword_score, expected["K"], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(fused.keyword_raters, expected["c"])
        np.testing.assert_array_equal(fused.consensus_keyword, expected["word"])
        np.testing.assert_array_equal(fused.consensus_level, expected["level"])
        assert fused.score.dtype == np.float32 and fused.n_frames == n_frames
        disagreements += int(np.sum(expected["K"] < 1))
    assert disagreements > 0  # the data did exercise keyword disagreement


def test_semantic_worked_example():
    # Three raters over 0..1 s at 10 fps. Frame 5 (t = 0.5): levels 8, 6, none → S = 14/30;
    # keywords {3}, {3, 4} → c = 2, votes 3:2, 4:1 → K = 1; consensus word 3; levels tie → 8.
    a = Segments.build([0.0], [1.0], [8], [[3]])
    b = Segments.build([0.3], [0.7], [6], [[4, 3]])
    c = Segments.build([0.8], [1.0], [1], [[]])
    fused = fuse_semantic([a, b, c], n_frames=11, fps=10)
    assert fused.segment_score[5] == np.float32(14 / 30)
    assert fused.keyword_score[5] == 1.0 and fused.keyword_raters[5] == 2
    assert fused.consensus_keyword[5] == 3 and fused.consensus_level[5] == 8
    # Frame 9 (t = 0.9): a (8, {3}) and c (1, no keywords) → c = 1, K = 1, levels tie → 8.
    assert fused.keyword_raters[9] == 1 and fused.consensus_level[9] == 8
    # Disagreeing keywords halve the product score.
    d = Segments.build([0.0], [1.0], [8], [[5]])
    halved = fuse_semantic([a, d], n_frames=11, fps=10)
    assert halved.keyword_score[0] == 0.5 and halved.score[0] == np.float32(0.8 * 0.5)
    assert halved.consensus_keyword[0] == 3  # tie between occurrences 3 and 5 → smaller id
    assert fuse_semantic([a, d], n_frames=11, fps=10, mode="keyword").score[0] == 0.5
    assert fuse_semantic([c], n_frames=11, fps=10, mode="keyword").score[9] == 0.0


def test_semantic_fusion_with_many_raters_and_huge_word_ids():
    # More than 16 raters take the vote-table path for the consensus level, and word ids far
    # apart take the sorted-vocabulary path for the votes.
    rng = np.random.default_rng(21)
    raters = []
    for _ in range(18):
        rater = random_rater(rng, 4.0, 15.0, n_words=4)
        huge = np.where(rater.keyword_ids % 2 == 0, rater.keyword_ids, rater.keyword_ids + 2**60)
        raters.append(Segments(rater.starts, rater.ends, rater.values, huge, rater.keyword_offsets))
    fused = fuse_semantic(raters, n_frames=60, fps=15.0)
    expected = loop_semantic(raters, 60, 15.0, "product")
    np.testing.assert_array_equal(fused.consensus_level, expected["level"])
    np.testing.assert_array_equal(fused.consensus_keyword, expected["word"])
    np.testing.assert_allclose(fused.score, expected["score"], atol=1e-6)


def test_semantic_degenerate_inputs():
    empty = fuse_semantic([], n_frames=5, fps=15)
    assert empty.score.tolist() == [0.0] * 5 and empty.consensus_level.tolist() == [-1] * 5
    assert empty.keyword_score.tolist() == [1.0] * 5
    none = fuse_semantic([Segments.build([0.0], [1.0], [4])], n_frames=0)
    assert none.score.size == 0
    with pytest.raises(ValueError):
        fuse_semantic([Segments.build([0.0], [1.0], [11])], n_frames=5)
    with pytest.raises(ValueError):
        fuse_semantic([], n_frames=5, mode="mean")  # type: ignore[arg-type]


# --- emotion fusion -----------------------------------------------------------------------------


def test_emotion_fusion_matches_the_per_frame_loop():
    rng = np.random.default_rng(5)
    fps = 15.0
    all_ties = 0
    for _ in range(8):
        n_raters = int(rng.integers(1, 6))
        duration = rng.uniform(2, 10)
        raters = [
            random_rater(rng, duration, fps, keywords=False, n_values=3) for _ in range(n_raters)
        ]
        n_frames = frame_count(duration, fps)
        fused = fuse_emotion(raters, n_frames=n_frames, fps=fps)
        labels, ties, by_id, uncovered, weights = loop_emotion(raters, n_frames, fps)
        np.testing.assert_array_equal(fused.label, labels)
        assert (fused.tie_frames, fused.tie_frames_by_id) == (ties, by_id)
        assert fused.uncovered_frames == uncovered == int((fused.covering_raters == 0).sum())
        assert fused.tie_frames == int(fused.is_tie.sum())
        np.testing.assert_allclose(np.nan_to_num(fused.rater_weights), weights, atol=1e-12)
        all_ties += ties
    assert all_ties > 0


def test_emotion_tie_goes_to_the_more_agreeing_raters_then_lower_id():
    # Raters 0 and 1 agree on class 2 all along; rater 2 says 5 on the first half. On the second
    # half rater 0 is absent: rater 1 (2) ties with rater 2 (4); rater 1 agrees more overall.
    r0 = Segments.build([0.0], [0.45], [2])
    r1 = Segments.build([0.0], [1.0], [2])
    r2 = Segments.build([0.0, 0.5], [0.45, 1.0], [5, 4])
    fused = fuse_emotion([r0, r1, r2], n_frames=10, fps=10)
    assert fused.label.tolist() == [2] * 10
    assert fused.tie_frames == 5 and fused.tie_frames_by_id == 0
    assert fused.rater_weights[1] > fused.rater_weights[2]
    # Two raters who never agree weigh the same: the lower class id decides.
    fused = fuse_emotion([Segments.build([0], [1], [6]), Segments.build([0], [1], [3])], n_frames=4)
    assert fused.label.tolist() == [3] * 4 and fused.tie_frames_by_id == 4
    # Nobody covers frames 2..3: neutral and counted.
    fused = fuse_emotion([Segments.build([0], [0.1], [6])], n_frames=4, fps=15)
    assert fused.label.tolist() == [6, 6, 0, 0] and fused.uncovered_frames == 2
    runs = fused.runs("label")
    assert runs.values[0].tolist() == [6, 0] and runs.end.tolist() == [0.1, 0.233]


# --- properties ---------------------------------------------------------------------------------


@st.composite
def raters_strategy(draw, max_raters=4):
    n_raters = draw(st.integers(0, max_raters))
    raters = []
    for _ in range(n_raters):
        rows = draw(
            st.lists(
                st.tuples(
                    st.integers(0, 400),  # gap before, in ms
                    st.integers(0, 900),  # length, in ms
                    st.integers(0, MAX_LEVEL),
                    st.lists(st.integers(0, 5), max_size=3),
                ),
                max_size=8,
            )
        )
        t, starts, ends, levels, words = 0, [], [], [], []
        for gap, length, level, keywords in rows:
            t += gap
            starts.append(t / 1000)
            ends.append((t + length) / 1000)
            levels.append(level)
            words.append(keywords)
            t += length
        raters.append(Segments.build(starts, ends, levels, words))
    return raters


@settings(max_examples=60, deadline=None)
@given(raters=raters_strategy(), fps=st.sampled_from([15.0, 30.0, 120.0]))
def test_scores_lie_in_unit_interval_and_product_is_below_both_factors(raters, fps):
    n_frames = frame_count(6.0, fps)
    fused = fuse_semantic(raters, n_frames=n_frames, fps=fps)
    for scores in (fused.score, fused.segment_score, fused.keyword_score):
        assert np.all((scores >= 0) & (scores <= 1))
    assert np.all(fused.score <= np.minimum(fused.segment_score, fused.keyword_score))
    assert np.all(fused.keyword_raters <= len(raters))


@settings(max_examples=60, deadline=None)
@given(raters=raters_strategy(max_raters=1).filter(len), fps=st.sampled_from([15.0, 120.0]))
def test_one_rater_gives_beats_single_rater_score(raters, fps):
    (rater,) = raters
    n_frames = frame_count(6.0, fps)
    fused = fuse_semantic([rater], n_frames=n_frames, fps=fps)
    ordered = rater.sorted_by_start()
    beat = beat_read(
        list(zip(ordered.starts, ordered.ends, ordered.values / 10, strict=True)),
        n_frames,
        fps,
        0.0,
    )
    assert np.all(fused.keyword_score == 1.0)
    np.testing.assert_array_equal(fused.score, np.asarray(beat, dtype=np.float32))


# --- export runs: the read-back contract --------------------------------------------------------


def runs_as_rows(runs, column=0):
    return list(zip(runs.start, runs.end, runs.values[column], strict=True))


@pytest.mark.parametrize("fps", [15.0, 30.0, 120.0, 29.97])
def test_runs_read_back_exactly_at_the_export_rate(fps):
    rng = np.random.default_rng(int(fps))
    raters = [random_rater(rng, 8.0, fps, n_words=5) for _ in range(3)]
    n_frames = frame_count(8.0, fps)
    fused = fuse_semantic(raters, n_frames=n_frames, fps=fps)
    runs = frames_to_runs(fused.score, fused.consensus_level, fused.consensus_keyword, fps=fps)
    for times in (runs.start, runs.end):  # ms resolution: written as %.3f they read back equal
        assert [float(f"{t:.3f}") for t in times] == times.tolist()
    assert runs.start[0] == 0.0 and np.all(runs.end[:-1] == runs.start[1:])
    for column, frames in enumerate((fused.score, fused.consensus_level, fused.consensus_keyword)):
        read = beat_read(runs_as_rows(runs, column), n_frames, fps, fill=-99)
        np.testing.assert_array_equal(read, frames)
    # The fusion gives the same rows straight from its cells, without per-frame arrays.
    direct = fused.runs("score", "consensus_level", "consensus_keyword")
    for name in ("first_frame", "last_frame", "start", "end"):
        np.testing.assert_array_equal(getattr(direct, name), getattr(runs, name))
    for mine, theirs in zip(direct.values, runs.values, strict=True):
        np.testing.assert_array_equal(mine, theirs)
    # Leaving out the score-0 runs (what BEAT's reader fills in anyway) keeps the contract.
    kept = runs.subset(runs.values[0] != 0)
    np.testing.assert_array_equal(beat_read(runs_as_rows(kept), n_frames, fps, 0.0), fused.score)


@pytest.mark.parametrize("read_fps", [7.0, 24.0, 25.0, 30.0, 60.0, 120.0, 1000.0])
def test_runs_read_at_other_rates_give_the_nearest_frame(read_fps):
    fps, n_frames = 15.0, 150
    rng = np.random.default_rng(int(read_fps))
    frames = np.repeat(rng.integers(0, 4, 40), rng.integers(1, 8, 40))[:n_frames]
    runs = frames_to_runs(frames, fps=fps)
    last_time = (frames.size - 1) / fps
    n_read = int(np.floor(last_time * read_fps)) + 1
    read = segments_to_frames(
        runs.start, runs.end, runs.values[0], n_frames=n_read, fps=read_fps, fill=-1
    )
    for j, value in enumerate(read):
        position = j / read_fps * fps
        nearest = int(np.floor(position + 0.5))
        if abs(position - np.floor(position) - 0.5) * 1000 / fps <= 0.5 + 1e-9:
            # within 0.5 ms of a half-frame edge: either neighbour is right
            assert value in (frames[max(nearest - 1, 0)], frames[min(nearest, frames.size - 1)])
        else:
            assert value == frames[min(nearest, frames.size - 1)]


def test_runs_edge_cases():
    runs = frames_to_runs(np.array([0.5, 0.5, np.nan, np.nan, 0.2]), fps=10)
    assert runs.first_frame.tolist() == [0, 2, 4] and runs.last_frame.tolist() == [1, 3, 4]
    assert runs.start.tolist() == [0.0, 0.15, 0.35] and runs.end.tolist() == [0.15, 0.35, 0.45]
    assert runs.duration.tolist() == [0.15, 0.2, 0.1]
    assert len(frames_to_runs(np.zeros(0), fps=15)) == 0
    with pytest.raises(ValueError):
        frames_to_runs(np.zeros(3), fps=1000)
    with pytest.raises(ValueError):
        frames_to_runs(np.zeros(3), np.zeros(4))
