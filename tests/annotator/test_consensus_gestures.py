"""Consensus gestures of a take against a plain per-frame loop that spells out the definition."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core_model.labels.fusion import Segments, consensus_gestures, fuse_semantic

FPS = 15.0


def _covering(segments: Segments, n_frames: int, fps: float) -> list[int]:
    """Per frame, the index (in start order) of the rater's first segment with start ≤ t ≤ end."""
    order = sorted(range(len(segments)), key=lambda k: segments.starts[k])
    out = []
    for i in range(n_frames):
        t = i / fps
        out.append(next((k for k in order if segments.starts[k] <= t <= segments.ends[k]), -1))
    return out


def loop_gestures(raters: list[Segments], n_frames: int, fps: float, score, keyword) -> list[dict]:
    """Return the consensus gestures by the definition, frame by frame (score and keyword are the
    fused per-frame arrays the gestures summarise)."""
    n = len(raters)
    # Per rater and frame: the covering segment when it is a gesture (level ≥ 1), else None.
    marks = []
    for segments in raters:
        row = []
        for k in _covering(segments, n_frames, fps):
            row.append(k if k >= 0 and segments.values[k] >= 1 else None)
        marks.append(row)
    gestures: list[list[int]] = []
    for i in range(n_frames):
        supported = sum(marks[r][i] is not None for r in range(n)) * 2 > n
        if not supported:
            continue
        stays = (
            i > 0
            and 2
            * sum(marks[r][i] is not None and marks[r][i] == marks[r][i - 1] for r in range(n))
            > n
        )
        if stays:
            gestures[-1].append(i)
        else:
            gestures.append([i])
    result = []
    for frames in gestures:
        votes = [0] * 11
        raters_on = 0
        for r, segments in enumerate(raters):
            touched = False
            for i in frames:
                if marks[r][i] is not None:
                    votes[int(segments.values[marks[r][i]])] += 1
                    touched = True
            raters_on += touched
        best = max(votes)
        result.append(
            {
                "first": frames[0],
                "last": frames[-1],
                "level": max(level for level in range(11) if votes[level] == best),
                "mean_score": sum(float(score[i]) for i in frames) / len(frames),
                "raters": raters_on,
                "keywords": sorted({int(keyword[i]) for i in frames if keyword[i] >= 0}),
            }
        )
    return result


def _check(raters: list[Segments], n_frames: int, mode: str = "product") -> None:
    fused = fuse_semantic(raters, n_frames=n_frames, fps=FPS, mode=mode)
    got = consensus_gestures(raters, fused)
    want = loop_gestures(raters, n_frames, FPS, fused.score, fused.consensus_keyword)
    assert len(got) == len(want)
    for k, expected in enumerate(want):
        assert got.first_frame[k] == expected["first"]
        assert got.last_frame[k] == expected["last"]
        assert got.level[k] == expected["level"]
        assert got.mean_score[k] == pytest.approx(expected["mean_score"], abs=1e-9)
        assert got.raters[k] == expected["raters"]
        assert got.keywords(k).tolist() == expected["keywords"]
        # The row times give exactly the gesture's frames by BEAT's rule at FPS.
        covered = [i for i in range(n_frames) if got.start[k] <= i / FPS <= got.end[k]]
        assert covered == list(range(expected["first"], expected["last"] + 1))


def test_back_to_back_gestures_a_gap_and_a_minority_by_hand():
    # Three raters over 6 s (90 frames). A and B mark two gestures back to back at 2 s, C one long
    # segment; all three stop at 3 s. Only A marks 4–5 s (a minority). A, B and C mark 5–5.5 s.
    a = Segments.build([0.0, 2.0, 4.0, 5.0], [2.0, 3.0, 5.0, 5.5], [5, 2, 8, 1], [[1], [], [], []])
    b = Segments.build([0.2, 2.0, 5.0], [2.0, 3.0, 5.5], [5, 3, 1], [[1], [2], []])
    c = Segments.build([0.0, 5.0], [3.0, 5.5], [6, 1])
    raters = [a, b, c]
    fused = fuse_semantic(raters, n_frames=90, fps=FPS)
    got = consensus_gestures(raters, fused)
    # Frame 30 (2.0 s) belongs to the earlier segments; frame 31 starts the second gesture, since
    # A and B (two of three) switch segments there. 4–5 s has one rater: no consensus gesture.
    assert got.first_frame.tolist() == [0, 31, 75]
    assert got.last_frame.tolist() == [30, 45, 82]
    # Rater-frames: 5 (A, B) beats 6 (C); in the second gesture 2, 3 and 6 tie (15 frames each)
    # and the higher level wins.
    assert got.level.tolist() == [5, 6, 1]
    assert got.raters.tolist() == [3, 3, 3]
    assert got.keywords(0).tolist() == [1] and got.keywords(1).tolist() == [2]
    assert got.start.tolist()[0] == 0.0 and got.end.tolist()[0] == pytest.approx(30.5 / FPS, 1e-3)
    _check(raters, 90)


def test_two_raters_need_both_and_one_rater_alone_makes_every_segment_a_gesture():
    a = Segments.build([0.0, 1.0], [1.0, 2.0], [4, 4])
    b = Segments.build([0.0], [2.0], [4])
    # Two raters: "more than half" is both; A cuts at 1 s, so B alone continues: two gestures.
    assert len(consensus_gestures([a, b], fuse_semantic([a, b], n_frames=45))) == 2
    one = consensus_gestures([a], fuse_semantic([a], n_frames=45))
    assert one.first_frame.tolist() == [0, 16] and one.raters.tolist() == [1, 1]


def test_no_raters_no_frames_and_level_zero_segments_give_no_gestures():
    assert len(consensus_gestures([], fuse_semantic([], n_frames=30))) == 0
    a = Segments.build([0.0], [1.0], [3])
    assert len(consensus_gestures([a], fuse_semantic([a], n_frames=0))) == 0
    nogesture = Segments.build([0.0], [1.0], [0])
    assert len(consensus_gestures([nogesture], fuse_semantic([nogesture], n_frames=30))) == 0


def test_a_fusion_of_other_segments_is_refused():
    a = Segments.build([0.0], [1.0], [3])
    b = Segments.build([0.5], [1.5], [3])
    with pytest.raises(ValueError, match="not the fusion"):
        consensus_gestures([a], fuse_semantic([b], n_frames=30))


@st.composite
def _raters(draw):
    n_raters = draw(st.integers(1, 4))
    raters = []
    for _ in range(n_raters):
        n = draw(st.integers(0, 6))
        starts = [draw(st.integers(0, 40)) / 10 for _ in range(n)]
        lengths = [draw(st.integers(0, 15)) / 10 for _ in range(n)]
        levels = [draw(st.integers(0, 10)) for _ in range(n)]
        words = [draw(st.lists(st.integers(0, 5), max_size=2)) for _ in range(n)]
        ends = [s + d for s, d in zip(starts, lengths, strict=True)]
        raters.append(Segments.build(starts, ends, levels, words))
    return raters


@given(_raters(), st.sampled_from(["product", "segment", "keyword"]))
def test_random_takes_match_the_per_frame_loop(raters, mode):
    _check(raters, 60, mode)
