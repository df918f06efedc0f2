"""Frame-level fusion of several raters' segments, pure NumPy.

The rules are docs/design/annotation.md#semantic-fusion and docs/design/annotation.md#emotion-fusion.

Everything works on a frame grid: fps F, N = floor(duration·F) frames, frame i at t_i = i/F.
A segment covers frame i when start ≤ t_i ≤ end (both ends closed, BEAT's loader rule); where
several rows cover a frame the first row wins.

The fusion never loops over frames: all raters' segment edges cut the grid into *cells*, runs of
frames on which every rater's covering segment is the same. Votes, scores and ties are computed
once per cell, in O(S log S) for S segments in all; the per-frame arrays are expanded from the
cells with ``np.repeat`` (O(N)) when first read, and export rows come straight from the cells.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt

from core_model.formats.labels import BEAT_LABEL_FPS, EMOTION_CLASSES, EMOTION_NAMES, SEM_LEVEL_MAX

FusionMode = Literal["product", "segment", "keyword"]
FUSION_MODES: tuple[FusionMode, ...] = ("product", "segment", "keyword")
MAX_LEVEL = SEM_LEVEL_MAX
NEUTRAL = EMOTION_NAMES.index("neutral")
NO_LABEL = -1
# Above this rate half a frame is shorter than the 0.5 ms that rounding times to ms may move a
# row edge, so exported rows could no longer keep every frame inside its own row.
MAX_EXPORT_FPS = 500.0
# Tie-breaking weight sums closer than this are equal (they are sums of a few float means).
_WEIGHT_DECIMALS = 12

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def frame_count(duration: float, fps: float = BEAT_LABEL_FPS) -> int:
    """Return N = floor(duration·fps), the number of grid frames of a take."""
    _check_fps(fps)
    if not math.isfinite(duration) or duration < 0:
        raise ValueError(f"duration must be a finite number ≥ 0, got {duration!r}")
    # A duration stored with ms resolution (e.g. 4.35 s at 100 fps) must not lose its last frame
    # to the float product landing just below an integer.
    return int(math.floor(duration * fps + 1e-9))


def frame_times(n_frames: int, fps: float = BEAT_LABEL_FPS) -> FloatArray:
    """Return t_i = i/fps for i = 0..n_frames-1 (float64, the exact values the BEAT rule compares)."""
    _check_fps(fps)
    return np.arange(n_frames, dtype=np.float64) / fps


@dataclass(frozen=True, eq=False)
class Segments:
    """One rater's segments of one take: times in seconds, an integer value per segment
    (semantic level 0–10 or emotion class 0–7) and, optionally, keywords as word-occurrence ids in
    CSR form (segment k names ``keyword_ids[keyword_offsets[k]:keyword_offsets[k+1]]``).

    Construction converts the arrays, checks them, and sorts and de-duplicates each segment's
    keyword ids (a segment naming a word twice votes for it once). Use :meth:`build` to pass
    keywords as one list per segment.
    """

    starts: FloatArray
    ends: FloatArray
    values: IntArray
    keyword_ids: IntArray | None = None
    keyword_offsets: IntArray | None = None

    def __post_init__(self) -> None:
        starts = np.asarray(self.starts, dtype=np.float64).reshape(-1)
        ends = np.asarray(self.ends, dtype=np.float64).reshape(-1)
        values = _as_int_array(self.values, "values").reshape(-1)
        if not (starts.size == ends.size == values.size):
            raise ValueError(
                f"starts, ends and values differ in length ({starts.size}, {ends.size}, {values.size})"
            )
        if not (np.isfinite(starts).all() and np.isfinite(ends).all()):
            raise ValueError("segment times must be finite")
        if self.keyword_offsets is None:
            if self.keyword_ids is not None and np.size(self.keyword_ids):
                raise ValueError("keyword_ids given without keyword_offsets")
            ids = np.zeros(0, dtype=np.int64)
            offsets = np.zeros(starts.size + 1, dtype=np.int64)
        else:
            ids = _as_int_array(
                self.keyword_ids if self.keyword_ids is not None else [], "keyword_ids"
            ).reshape(-1)
            offsets = _as_int_array(self.keyword_offsets, "keyword_offsets").reshape(-1)
            if (
                offsets.size != starts.size + 1
                or offsets[0] != 0
                or offsets[-1] != ids.size
                or np.any(np.diff(offsets) < 0)
            ):
                raise ValueError(
                    "keyword_offsets must have one entry per segment plus one, start at 0, "
                    "never decrease and end at len(keyword_ids)"
                )
            ids, offsets = _dedupe_csr(ids, offsets)
        for name, array in (
            ("starts", starts),
            ("ends", ends),
            ("values", values),
            ("keyword_ids", ids),
            ("keyword_offsets", offsets),
        ):
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @classmethod
    def build(
        cls,
        starts: npt.ArrayLike,
        ends: npt.ArrayLike,
        values: npt.ArrayLike,
        keywords: Sequence[Iterable[int]] | None = None,
    ) -> Segments:
        """Return Segments from plain sequences, keywords as one id collection per segment."""
        if keywords is None:
            return cls(np.asarray(starts), np.asarray(ends), np.asarray(values))
        lists = [np.fromiter(words, dtype=np.int64) for words in keywords]
        counts = np.array([len(words) for words in lists], dtype=np.int64)
        offsets = np.concatenate(([0], np.cumsum(counts)))
        ids = np.concatenate(lists) if lists else np.zeros(0, dtype=np.int64)
        return cls(np.asarray(starts), np.asarray(ends), np.asarray(values), ids, offsets)

    @classmethod
    def empty(cls) -> Segments:
        """Return a rater with no segments (still counts towards n in the semantic score)."""
        return cls(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))

    def __len__(self) -> int:
        return int(self.starts.size)

    @property
    def keyword_counts(self) -> IntArray:
        """Return the number of distinct keywords of each segment."""
        return np.diff(self.keyword_offsets)

    def keywords(self, index: int) -> IntArray:
        """Return the sorted distinct word-occurrence ids segment ``index`` names."""
        return self.keyword_ids[self.keyword_offsets[index] : self.keyword_offsets[index + 1]]

    def sorted_by_start(self) -> Segments:
        """Return the segments ordered by start (stable), so the first-row rule gives a shared edge
        to the earlier segment."""
        order = np.argsort(self.starts, kind="stable")
        if np.all(order == np.arange(order.size)):
            return self
        counts = self.keyword_counts[order]
        offsets = np.concatenate(([0], np.cumsum(counts)))
        gather = _csr_gather(self.keyword_offsets[order], counts)
        return Segments(
            self.starts[order],
            self.ends[order],
            self.values[order],
            self.keyword_ids[gather],
            offsets,
        )


@dataclass(frozen=True, eq=False)
class _CellResult:
    """Per-frame results stored once per cell (a run of frames on which no rater's covering
    segment changes); the per-frame arrays are expanded on first access and cached."""

    fps: float
    n_raters: int
    cell_edges: IntArray
    cell_values: dict[str, np.ndarray]

    @property
    def n_frames(self) -> int:
        """Return the number of grid frames."""
        return int(self.cell_edges[-1])

    def runs(self, *names: str) -> FrameRuns:
        """Return the runs of frames on which all the named per-frame arrays are constant, with
        BEAT row times (see :func:`frames_to_runs`), without expanding anything to frames."""
        return _runs(self.cell_edges, tuple(self.cell_values[name] for name in names), self.fps)

    def _frames(self, name: str) -> np.ndarray:
        return np.repeat(self.cell_values[name], np.diff(self.cell_edges))


@dataclass(frozen=True, eq=False)
class SemanticFusion(_CellResult):
    """Fused semantic labels of one take; each property is an array with one entry per frame.

    ``score`` is the chosen mode's score: ``product`` S·K, ``segment`` S, ``keyword`` K where
    c > 0 else 0. ``consensus_keyword`` is −1 where no covering segment names a keyword;
    ``consensus_level`` is −1 where no rater has a segment (BEAT's reader gives such frames score
    0 when the exporter writes no row there). ``runs("score", "consensus_level",
    "consensus_keyword")`` gives the export rows directly.
    """

    mode: FusionMode = "product"

    @cached_property
    def score(self) -> npt.NDArray[np.float32]:
        """Return the mode's fused score per frame (float32, in [0, 1])."""
        return self._frames("score")

    @cached_property
    def segment_score(self) -> npt.NDArray[np.float32]:
        """Return S, the mean level/10 over all n raters, per frame (float32)."""
        return self._frames("segment_score")

    @cached_property
    def keyword_score(self) -> npt.NDArray[np.float32]:
        """Return K, the largest keyword vote share (1 where c = 0), per frame (float32)."""
        return self._frames("keyword_score")

    @cached_property
    def keyword_raters(self) -> npt.NDArray[np.int16]:
        """Return c, the number of covering raters whose segment names keywords, per frame."""
        return self._frames("keyword_raters")

    @cached_property
    def consensus_keyword(self) -> npt.NDArray[np.signedinteger]:
        """Return the most-voted word-occurrence id per frame (smallest id on ties; −1 none);
        int32, or int64 when an id does not fit."""
        return self._frames("consensus_keyword")

    @cached_property
    def consensus_level(self) -> npt.NDArray[np.int8]:
        """Return the most common level among covering raters per frame (higher on ties; −1)."""
        return self._frames("consensus_level")


@dataclass(frozen=True, eq=False)
class EmotionFusion(_CellResult):
    """Fused emotion labels of one take; each property is an array with one entry per frame.

    ``label`` is the plurality class of the raters covering the frame (the class most of them
    chose, not necessarily more than half; ties broken as in ``fuse_emotion``); frames no rater
    covers get neutral (0, BEAT's loader default) and are counted in ``uncovered_frames``. ``is_tie`` marks
    frames where two or more classes had the most votes; ``tie_frames`` counts them and
    ``tie_frames_by_id`` those where the rater weights tied too and the lower class id decided.
    ``rater_weights[r]`` is rater r's mean pairwise frame agreement with the others (NaN when r
    shares no frame with anyone; it then weighs 0 in tie-breaks).
    """

    rater_weights: FloatArray = field(default_factory=lambda: np.zeros(0))
    tie_frames: int = 0
    tie_frames_by_id: int = 0
    uncovered_frames: int = 0

    @cached_property
    def label(self) -> npt.NDArray[np.int8]:
        """Return the fused class per frame (int8, 0..7)."""
        return self._frames("label")

    @cached_property
    def votes(self) -> npt.NDArray[np.int16]:
        """Return how many raters chose the winning class, per frame."""
        return self._frames("votes")

    @cached_property
    def covering_raters(self) -> npt.NDArray[np.int16]:
        """Return how many raters have a segment at each frame."""
        return self._frames("covering_raters")

    @cached_property
    def is_tie(self) -> npt.NDArray[np.bool_]:
        """Return whether two or more classes had the most votes, per frame."""
        return self._frames("is_tie")


@dataclass(frozen=True, eq=False)
class FrameRuns:
    """Runs of frames with equal values, as rows for a BEAT label file.

    Run k holds frames ``first_frame[k]..last_frame[k]`` (inclusive) and is written as
    ``start[k]``..``end[k]`` seconds, rounded to ms; ``values`` holds each input column's value on
    the run. Reading the rows back with the BEAT rule at the same fps gives the frame values back.
    """

    fps: float
    first_frame: IntArray
    last_frame: IntArray
    start: FloatArray
    end: FloatArray
    values: tuple[np.ndarray, ...]

    def __len__(self) -> int:
        return int(self.first_frame.size)

    @property
    def duration(self) -> FloatArray:
        """Return end − start of each row in seconds, rounded to ms."""
        return np.round((self.end - self.start) * 1000.0) / 1000.0

    def subset(self, keep: npt.ArrayLike) -> FrameRuns:
        """Return only the runs selected by a boolean mask or index array.

        Dropping runs whose values equal the reader's fill (e.g. score 0 with no gesture) keeps the
        read-back contract, since the other rows' edges do not move."""
        keep = np.asarray(keep)
        return FrameRuns(
            self.fps,
            self.first_frame[keep],
            self.last_frame[keep],
            self.start[keep],
            self.end[keep],
            tuple(column[keep] for column in self.values),
        )


def segments_to_frames(
    starts: npt.ArrayLike,
    ends: npt.ArrayLike,
    values: npt.ArrayLike,
    *,
    n_frames: int,
    fps: float = BEAT_LABEL_FPS,
    fill: float | int = 0,
) -> np.ndarray:
    """Return per-frame values by BEAT's rule: the first row (in the given order) with
    start ≤ i/fps ≤ end gives frame i its value, no row gives ``fill``.

    The result has ``values``' dtype. Sort rows by start first (``Segments.sorted_by_start``) to
    give an edge shared by two segments to the earlier one.
    """
    values = np.asarray(values)
    first, stop = frame_ranges(starts, ends, n_frames=n_frames, fps=fps)
    if values.shape != first.shape:
        raise ValueError(f"values has shape {values.shape}, the segments {first.shape}")
    edges = _cell_edges([(first, stop)], n_frames)
    cover = _covering_rows(first, stop, edges)
    cell_values = np.full(cover.size, fill, dtype=values.dtype)
    covered = cover >= 0
    cell_values[covered] = values[cover[covered]]
    return np.repeat(cell_values, np.diff(edges))


def frame_ranges(
    starts: npt.ArrayLike, ends: npt.ArrayLike, *, n_frames: int, fps: float = BEAT_LABEL_FPS
) -> tuple[IntArray, IntArray]:
    """Return (first, stop): segment k covers frames first[k] ≤ i < stop[k] of the grid
    (first == stop when it covers none), by start ≤ i/fps ≤ end in float64."""
    _check_fps(fps)
    if n_frames < 0:
        raise ValueError(f"n_frames must be ≥ 0, got {n_frames}")
    starts = np.asarray(starts, dtype=np.float64).reshape(-1)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1)
    if starts.shape != ends.shape:
        raise ValueError(f"starts has {starts.size} rows, ends {ends.size}")
    if not (np.isfinite(starts).all() and np.isfinite(ends).all()):
        raise ValueError("segment times must be finite")
    # ceil/floor of t·fps can be one off from the rule "i/fps compared with t" in floating point;
    # one correction step each way makes the result exact for that comparison.
    limit = float(n_frames) + 2.0
    first = np.ceil(np.clip(starts * fps, -2.0, limit)).astype(np.int64)
    first -= (first - 1) / fps >= starts
    first += first / fps < starts
    last = np.floor(np.clip(ends * fps, -2.0, limit)).astype(np.int64)
    last += (last + 1) / fps <= ends
    last -= last / fps > ends
    first = np.clip(first, 0, n_frames)
    stop = np.clip(last + 1, 0, n_frames)
    return first, np.maximum(stop, first)


def label_matrix(
    raters: Sequence[Segments],
    *,
    n_frames: int,
    fps: float = BEAT_LABEL_FPS,
    fill: int = NO_LABEL,
    dtype: npt.DTypeLike = np.int16,
) -> np.ndarray:
    """Return the raters × frames matrix of each rater's segment value (segments sorted by start,
    first-row rule), ``fill`` where a rater has no segment: the input of ``core_model.labels.agreement``.

    Use fill = −1 (missing) for emotion; for semantic presence or level, uncovered frames mean
    "no gesture", so pass fill = 0.
    """
    matrix = np.full((len(raters), n_frames), fill, dtype=dtype)
    for row, segments in enumerate(raters):
        ordered = segments.sorted_by_start()
        matrix[row] = segments_to_frames(
            ordered.starts,
            ordered.ends,
            ordered.values.astype(dtype),
            n_frames=n_frames,
            fps=fps,
            fill=fill,
        )
    return matrix


def frames_to_runs(*columns: npt.ArrayLike, fps: float = BEAT_LABEL_FPS) -> FrameRuns:
    """Return the runs of frames on which every column is constant, with BEAT row times:
    start = (a − ½)/fps (0 for frame 0), end = (b + ½)/fps, rounded to ms.

    NaN equals NaN here. Readers at the same fps get the frame values back exactly; readers at
    another rate get the value of the nearest frame (either neighbour within 0.5 ms of a half-frame
    edge).
    """
    if not columns:
        raise ValueError("frames_to_runs needs at least one column")
    arrays = tuple(np.asarray(column).reshape(-1) for column in columns)
    n_frames = arrays[0].size
    if any(array.size != n_frames for array in arrays):
        raise ValueError(f"columns differ in length: {[array.size for array in arrays]}")
    return _runs(np.arange(n_frames + 1, dtype=np.int64), arrays, fps)


def _runs(edges: IntArray, columns: tuple[np.ndarray, ...], fps: float) -> FrameRuns:
    """Return the runs of cells (frames edges[j]..edges[j+1]−1) with equal values in all columns."""
    _check_fps(fps)
    if fps > MAX_EXPORT_FPS:
        raise ValueError(
            f"export fps must be ≤ {MAX_EXPORT_FPS:g} so ms rounding keeps frames apart"
        )
    if not columns:
        raise ValueError("name at least one column")
    n_cells = edges.size - 1
    if n_cells <= 0:
        empty_int = np.zeros(0, dtype=np.int64)
        empty_float = np.zeros(0, dtype=np.float64)
        return FrameRuns(fps, empty_int, empty_int, empty_float, empty_float, columns)
    changes = np.zeros(n_cells - 1, dtype=bool)
    for column in columns:
        differs = column[1:] != column[:-1]
        if column.dtype.kind in "fc":
            differs &= ~(np.isnan(column[1:]) & np.isnan(column[:-1]))
        changes |= differs
    run_cells = np.concatenate(([0], np.flatnonzero(changes) + 1))
    first = edges[run_cells]
    last = np.append(first[1:], edges[-1]) - 1
    start, end = _row_times(first, last, fps)
    return FrameRuns(fps, first, last, start, end, tuple(column[run_cells] for column in columns))


def _row_times(first: IntArray, last: IntArray, fps: float) -> tuple[FloatArray, FloatArray]:
    """Return the ms-rounded BEAT row times of frames first..last: (a − ½)/fps (0 for frame 0)
    and (b + ½)/fps, so that BEAT's rule at fps gives exactly those frames to the row."""
    start = np.where(first == 0, 0.0, (first - 0.5) / fps)
    end = (last + 0.5) / fps
    return np.round(start * 1000.0) / 1000.0, np.round(end * 1000.0) / 1000.0


def fuse_semantic(
    raters: Sequence[Segments],
    *,
    n_frames: int,
    fps: float = BEAT_LABEL_FPS,
    mode: FusionMode = "product",
) -> SemanticFusion:
    """Return the fused semantic scores of one take (docs/design/annotation.md#semantic-fusion) from each rater's segments
    (values = levels 0–10, keywords = word-occurrence ids).

    S(i) = (1/n) Σ_r level_r(i)/10 (0 where r has no segment); K(i) = max_w votes_w(i)/c(i) over
    the c(i) raters whose segment at i names keywords, 1 where c(i) = 0. The consensus keyword is
    the most-voted word occurrence (tie → the smallest id, the earliest occurrence when ids follow
    the transcript); the consensus level is the most common level among covering raters (tie →
    the higher level). No raters gives all-zero scores.
    """
    if mode not in FUSION_MODES:
        raise ValueError(f"mode must be one of {FUSION_MODES}, got {mode!r}")
    ordered = [segments.sorted_by_start() for segments in raters]
    for segments in ordered:
        if segments.values.size and (
            segments.values.min() < 0 or segments.values.max() > MAX_LEVEL
        ):
            raise ValueError(f"semantic levels must lie in 0..{MAX_LEVEL}")
    grid = _Grid.build(ordered, n_frames=n_frames, fps=fps)
    n_cells = grid.n_cells
    n_raters = len(ordered)

    level_sum = np.zeros(n_cells, dtype=np.int64)
    rater_levels = np.full((n_raters, n_cells), NO_LABEL, dtype=np.int8)
    keyword_raters = np.zeros(n_cells, dtype=np.int64)
    vote_cells: list[IntArray] = []
    vote_words: list[IntArray] = []
    for row, (segments, cover) in enumerate(zip(ordered, grid.covers, strict=True)):
        # Index −1 (no segment) picks the appended entry: no level, 0 words.
        levels = np.append(segments.values, NO_LABEL).astype(np.int8)[cover]
        rater_levels[row] = levels
        level_sum += np.maximum(levels, 0)
        counts = np.append(segments.keyword_counts, 0)[cover]
        naming = np.flatnonzero(counts)
        keyword_raters[naming] += 1
        vote_cells.append(np.repeat(naming, counts[naming]))
        vote_words.append(
            segments.keyword_ids[
                _csr_gather(segments.keyword_offsets[cover[naming]], counts[naming])
            ]
        )

    segment_score64 = level_sum / (MAX_LEVEL * max(n_raters, 1))
    top_votes, top_word = _top_votes(
        np.concatenate(vote_cells) if vote_cells else np.zeros(0, dtype=np.int64),
        np.concatenate(vote_words) if vote_words else np.zeros(0, dtype=np.int64),
        n_cells,
    )
    named = keyword_raters > 0
    keyword_score64 = np.ones(n_cells)
    keyword_score64[named] = top_votes[named] / keyword_raters[named]
    if mode == "product":
        score64 = segment_score64 * keyword_score64
    elif mode == "segment":
        score64 = segment_score64
    else:
        score64 = np.where(named, keyword_score64, 0.0)

    consensus_level = _most_common_level(rater_levels)

    return SemanticFusion(
        fps=float(fps),
        n_raters=n_raters,
        cell_edges=grid.edges,
        cell_values={
            "score": score64.astype(np.float32),
            "segment_score": segment_score64.astype(np.float32),
            "keyword_score": keyword_score64.astype(np.float32),
            "keyword_raters": keyword_raters.astype(np.int16),
            "consensus_keyword": _narrow(top_word),
            "consensus_level": consensus_level.astype(np.int8),
        },
        mode=mode,
    )


@dataclass(frozen=True, eq=False)
class ConsensusGestures:
    """The consensus gestures of one take (see :func:`consensus_gestures`), one entry per gesture.

    Gesture k holds frames ``first_frame[k]..last_frame[k]`` (inclusive), written as
    ``start[k]``..``end[k]`` seconds (BEAT row times, ms, as :func:`frames_to_runs`); ``level`` is
    its consensus level (1–10), ``mean_score`` the mean of the fused score over its frames,
    ``raters`` how many of the take's ``n_raters`` raters have a gesture segment on at least one of
    its frames, and :meth:`keywords` its consensus keyword ids (sorted, distinct)."""

    fps: float
    n_raters: int
    first_frame: IntArray
    last_frame: IntArray
    start: FloatArray
    end: FloatArray
    level: IntArray
    mean_score: FloatArray
    raters: IntArray
    keyword_ids: IntArray
    keyword_offsets: IntArray

    def __len__(self) -> int:
        return int(self.first_frame.size)

    def keywords(self, index: int) -> IntArray:
        """Return the sorted distinct consensus keyword ids of gesture ``index``."""
        return self.keyword_ids[self.keyword_offsets[index] : self.keyword_offsets[index + 1]]


def consensus_gestures(raters: Sequence[Segments], fused: SemanticFusion) -> ConsensusGestures:
    """Return the take's consensus gestures: maximal runs of frames on which more than half of
    the n raters stay inside one and the same gesture segment (level ≥ 1).

    Frame i is *supported* when more than half of the raters have a gesture segment at i (the
    first-row rule on start-sorted segments, as everywhere); frames i − 1 and i belong to one
    gesture when more than half of the raters have the same segment at both. So a gap in the
    majority ends a gesture, and so do back-to-back gestures that most raters mark as separate
    segments; one rater cutting where the others do not cuts nothing. A gesture's level is the
    level with the most rater-frames among its frames (tie → the higher level). ``fused`` is
    ``fuse_semantic`` of the same raters: its score is averaged and its consensus keywords
    collected over each gesture's frames.
    """
    ordered = [segments.sorted_by_start() for segments in raters]
    n_raters = len(ordered)
    grid = _Grid.build(ordered, n_frames=fused.n_frames, fps=fused.fps)
    if n_raters != fused.n_raters or not np.array_equal(grid.edges, fused.cell_edges):
        raise ValueError("fused is not the fusion of these raters' segments")
    n_cells = grid.n_cells
    gesture_row = np.full((n_raters, n_cells), NO_LABEL, dtype=np.int64)
    levels = np.full((n_raters, n_cells), NO_LABEL, dtype=np.int64)
    for row, (segments, cover) in enumerate(zip(ordered, grid.covers, strict=True)):
        # Index −1 (no segment) picks the appended level −1.
        level = np.append(segments.values, NO_LABEL)[cover]
        marked = level >= 1
        gesture_row[row] = np.where(marked, cover, NO_LABEL)
        levels[row] = np.where(marked, level, NO_LABEL)
    marked = gesture_row >= 0
    supported = 2 * marked.sum(axis=0) > n_raters
    continues = np.zeros(n_cells, dtype=bool)
    same = marked[:, 1:] & (gesture_row[:, 1:] == gesture_row[:, :-1])
    continues[1:] = 2 * same.sum(axis=0) > n_raters
    begins = supported & ~continues
    n_gestures = int(begins.sum())

    inside = np.flatnonzero(supported)
    gesture_of = (np.cumsum(begins) - 1)[inside]
    lengths = grid.lengths[inside]
    # A gesture's cells are consecutive, so each one is a block of `inside`.
    last_of_block = np.append(np.flatnonzero(np.diff(gesture_of)), inside.size - 1)
    first_frame = grid.edges[np.flatnonzero(begins)]
    last_frame = grid.edges[inside[last_of_block] + 1] - 1 if n_gestures else first_frame
    frames = np.bincount(gesture_of, weights=lengths, minlength=n_gestures)
    score = fused.cell_values["score"][inside].astype(np.float64)
    mean_score = np.bincount(gesture_of, weights=score * lengths, minlength=n_gestures) / (
        np.maximum(frames, 1)
    )
    votes = np.zeros(n_gestures * (MAX_LEVEL + 1))
    raters_on = np.zeros(n_gestures, dtype=np.int64)
    for row in range(n_raters):
        on = levels[row, inside] >= 0
        keys = gesture_of[on] * (MAX_LEVEL + 1) + levels[row, inside][on]
        votes += np.bincount(keys, weights=lengths[on], minlength=votes.size)
        raters_on += np.bincount(gesture_of[on], minlength=n_gestures) > 0
    # Reversed so that argmax's first maximum is the highest level.
    votes = votes.reshape(n_gestures, MAX_LEVEL + 1)
    level = MAX_LEVEL - np.argmax(votes[:, ::-1], axis=1) if n_gestures else np.zeros(0)

    keyword = fused.cell_values["consensus_keyword"][inside].astype(np.int64)
    named = keyword >= 0
    pairs = np.unique(np.stack((gesture_of[named], keyword[named]), axis=1), axis=0)
    counts = (
        np.bincount(pairs[:, 0], minlength=n_gestures)
        if pairs.size
        else np.zeros(n_gestures, dtype=np.int64)
    )
    start, end = _row_times(first_frame, last_frame, fused.fps)
    return ConsensusGestures(
        fps=fused.fps,
        n_raters=n_raters,
        first_frame=first_frame.astype(np.int64),
        last_frame=last_frame.astype(np.int64),
        start=start,
        end=end,
        level=level.astype(np.int64),
        mean_score=mean_score,
        raters=raters_on,
        keyword_ids=pairs[:, 1].astype(np.int64) if pairs.size else np.zeros(0, dtype=np.int64),
        keyword_offsets=np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
    )


def fuse_emotion(
    raters: Sequence[Segments],
    *,
    n_frames: int,
    fps: float = BEAT_LABEL_FPS,
    n_classes: int = EMOTION_CLASSES,
) -> EmotionFusion:
    """Return the fused emotion labels of one take (docs/design/annotation.md#emotion-fusion) from each rater's segments
    (values = classes 0..n_classes−1).

    Per frame the class most covering raters chose wins; a tie goes to the tied class whose raters
    have the larger summed weight (equal vote counts, so the same order as their mean weight),
    where a rater's weight is its mean pairwise frame agreement with the others over the take,
    then to the lower class id. Uncovered frames are neutral (0).
    """
    if not 1 <= n_classes <= 127:
        raise ValueError(f"n_classes must be in 1..127 (labels are int8), got {n_classes}")
    ordered = [segments.sorted_by_start() for segments in raters]
    for segments in ordered:
        if segments.values.size and (
            segments.values.min() < 0 or segments.values.max() >= n_classes
        ):
            raise ValueError(f"emotion classes must lie in 0..{n_classes - 1}")
    grid = _Grid.build(ordered, n_frames=n_frames, fps=fps)
    n_raters = len(ordered)
    classes = np.full((n_raters, grid.n_cells), NO_LABEL, dtype=np.int64)
    for row, (segments, cover) in enumerate(zip(ordered, grid.covers, strict=True)):
        covered = cover >= 0
        classes[row, covered] = segments.values[cover[covered]]

    lengths = grid.lengths
    weights = _mean_pair_agreement(classes, lengths)
    tie_weights = np.nan_to_num(weights, nan=0.0)
    votes = np.zeros((n_classes, grid.n_cells), dtype=np.int64)
    weight_sums = np.zeros((n_classes, grid.n_cells), dtype=np.float64)
    for row in range(n_raters):
        chose = classes[row]
        covered = np.flatnonzero(chose >= 0)
        votes[chose[covered], covered] += 1
        weight_sums[chose[covered], covered] += tie_weights[row]
    top = votes.max(axis=0, initial=0)
    is_top = (votes == top) & (top > 0)
    tied = is_top.sum(axis=0) >= 2
    weight_key = np.where(is_top, np.round(weight_sums, _WEIGHT_DECIMALS), -np.inf)
    # argmax takes the first maximum, i.e. the lower class id among equal weights.
    label = np.argmax(weight_key, axis=0)
    best_key = weight_key.max(axis=0, initial=-np.inf)
    by_id = tied & ((weight_key == best_key).sum(axis=0) >= 2)
    uncovered = top == 0
    label[uncovered] = NEUTRAL

    return EmotionFusion(
        fps=float(fps),
        n_raters=n_raters,
        cell_edges=grid.edges,
        cell_values={
            "label": label.astype(np.int8),
            "votes": top.astype(np.int16),
            "covering_raters": (classes >= 0).sum(axis=0).astype(np.int16),
            "is_tie": tied,
        },
        rater_weights=weights,
        tie_frames=int(lengths[tied].sum()),
        tie_frames_by_id=int(lengths[by_id].sum()),
        uncovered_frames=int(lengths[uncovered].sum()),
    )


@dataclass(frozen=True, eq=False)
class _Grid:
    """The cells of a take: frames edges[j]..edges[j+1]−1, and each rater's covering row per cell."""

    edges: IntArray
    covers: list[IntArray]

    @classmethod
    def build(cls, raters: Sequence[Segments], *, n_frames: int, fps: float) -> _Grid:
        ranges = [
            frame_ranges(segments.starts, segments.ends, n_frames=n_frames, fps=fps)
            for segments in raters
        ]
        edges = _cell_edges(ranges, n_frames)
        return cls(edges, [_covering_rows(first, stop, edges) for first, stop in ranges])

    @property
    def n_cells(self) -> int:
        return int(self.edges.size - 1)

    @property
    def lengths(self) -> IntArray:
        return np.diff(self.edges)


def _cell_edges(ranges: Sequence[tuple[IntArray, IntArray]], n_frames: int) -> IntArray:
    """Return the sorted frame indices where some rater's coverage may change, with 0 and N."""
    parts = [np.array([0, n_frames], dtype=np.int64)]
    for first, stop in ranges:
        nonempty = stop > first
        parts.extend((first[nonempty], stop[nonempty]))
    if n_frames == 0:
        return np.zeros(1, dtype=np.int64)
    # Each rater's ranges come sorted by start, so a stable (merge) sort of the runs is near
    # linear; np.unique's hashing is several times slower here.
    edges = np.sort(np.concatenate(parts), kind="stable")
    return edges[np.concatenate(([True], edges[1:] != edges[:-1]))]


def _covering_rows(first: IntArray, stop: IntArray, edges: IntArray) -> IntArray:
    """Return, per cell, the smallest row k with first[k] ≤ cell frames < stop[k], or −1.

    Offline "range minimum update, point query" on a segment tree over cells: each row updates
    the O(log cells) tree nodes tiling its cell range, then minima are pushed down to the leaves.
    O(S log S + cells), vectorised per tree level.
    """
    n_cells = edges.size - 1
    if n_cells <= 0:
        return np.zeros(0, dtype=np.int64)
    if first.size == 0 or np.all(first[1:] >= first[:-1]):
        return _covering_rows_sorted(first, stop, edges)
    size = 1 << max(0, (n_cells - 1).bit_length())
    sentinel = first.size
    tree = np.full(2 * size, sentinel, dtype=np.int64)
    left = np.searchsorted(edges, first) + size
    right = np.searchsorted(edges, stop) + size
    rows = np.arange(first.size, dtype=np.int64)
    active = left < right
    left, right, rows = left[active], right[active], rows[active]
    while left.size:
        odd = (left & 1).astype(bool)
        np.minimum.at(tree, left[odd], rows[odd])
        left += odd
        odd = (right & 1).astype(bool)
        right -= odd
        np.minimum.at(tree, right[odd], rows[odd])
        left >>= 1
        right >>= 1
        active = left < right
        left, right, rows = left[active], right[active], rows[active]
    level = 1
    while level < size:
        children = tree[2 * level : 4 * level].reshape(level, 2)
        np.minimum(children, tree[level : 2 * level, None], out=children)
        level *= 2
    cover = tree[size : size + n_cells]
    return np.where(cover == sentinel, -1, cover)


def _most_common_level(levels: npt.NDArray[np.int8]) -> npt.NDArray[np.int8]:
    """Return per column the most common non-negative value of a raters × cells matrix, the
    higher one on ties, −1 where all are negative."""
    n_raters, n_cells = levels.shape
    if n_raters <= 16:
        # Few raters: count each rater's level among all raters (n² cheap passes) and keep the
        # best (count, level), packed as count·16 + level.
        best = np.full(n_cells, -1, dtype=np.int16)
        for row in levels:
            count = np.zeros(n_cells, dtype=np.int16)
            for other in levels:
                count += row == other
            key = np.where(row >= 0, count * 16 + row, -1)
            np.maximum(best, key, out=best)
        return np.where(best >= 0, best % 16, NO_LABEL).astype(np.int8)
    votes = np.zeros((MAX_LEVEL + 1, n_cells), dtype=np.int32)
    for row in levels:
        rated = np.flatnonzero(row >= 0)
        votes[row[rated], rated] += 1
    # Reversed so that argmax's first maximum is the highest level.
    level = MAX_LEVEL - np.argmax(votes[::-1], axis=0)
    return np.where(votes.sum(axis=0) > 0, level, NO_LABEL).astype(np.int8)


def _covering_rows_sorted(first: IntArray, stop: IntArray, edges: IntArray) -> IntArray:
    """_covering_rows for rows whose first frames never decrease (rows sorted by start).

    Then an earlier row covers a frame i ≥ first[k] exactly when i < max(stop[:k]), so row k
    owns [max(first[k], max(stop[:k])), stop[k]). These ranges are disjoint, so painting k + 1
    at each owned range's first cell and −(k + 1) at its end, then summing, gives the owner."""
    if first.size == 0:
        return np.full(edges.size - 1, -1, dtype=np.int64)
    reach = np.concatenate(([0], np.maximum.accumulate(stop)[:-1]))
    own_first = np.maximum(first, reach)
    owns = np.flatnonzero(own_first < stop)
    paint = np.zeros(edges.size, dtype=np.int64)
    # Disjoint ranges have distinct starts and distinct ends: no index repeats in either line.
    paint[np.searchsorted(edges, own_first[owns])] += owns + 1
    paint[np.searchsorted(edges, stop[owns])] -= owns + 1
    return np.cumsum(paint[:-1]) - 1


def _top_votes(cells: IntArray, words: IntArray, n_cells: int) -> tuple[IntArray, IntArray]:
    """Return per cell the most votes any word got and that word (smallest id on ties; −1 and 0
    votes where no word was named), from one (cell, word) pair per rater vote."""
    top_votes = np.zeros(n_cells, dtype=np.int64)
    top_word = np.full(n_cells, NO_LABEL, dtype=np.int64)
    if cells.size == 0:
        return top_votes, top_word
    low = int(words.min())
    span = int(words.max()) - low + 1
    # The keys below reach n_cells·span and the packed votes cells.size·span.
    if span * max(n_cells, cells.size + 1) < 2**62:
        vocabulary = None
        keys = cells * span + (words - low)
    else:
        vocabulary, rank = np.unique(words, return_inverse=True)
        span = vocabulary.size
        keys = cells * span + rank
    # Each rater's pairs arrive sorted by (cell, word), so a stable (merge) sort is near linear.
    keys = np.sort(keys, kind="stable")
    key_starts = np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))
    votes = np.diff(np.append(key_starts, keys.size))
    keys = keys[key_starts]
    key_cells = keys // span
    # Pack (votes, −word) into one number: one maximum per cell then gives the most votes and,
    # among equal votes, the smallest word.
    packed = votes * span + (span - 1 - (keys - key_cells * span))
    group_starts = np.flatnonzero(np.concatenate(([True], key_cells[1:] != key_cells[:-1])))
    best = np.maximum.reduceat(packed, group_starts)
    group_cells = key_cells[group_starts]
    top_votes[group_cells] = best // span
    winner = span - 1 - best % span
    top_word[group_cells] = winner + low if vocabulary is None else vocabulary[winner]
    return top_votes, top_word


def _mean_pair_agreement(classes: IntArray, lengths: IntArray) -> FloatArray:
    """Return each rater's mean, over the other raters it shares frames with, of the share of
    shared frames where both give the same class (NaN where it shares none)."""
    n_raters = classes.shape[0]
    sums = np.zeros(n_raters)
    pairs = np.zeros(n_raters, dtype=np.int64)
    for a in range(n_raters):
        for b in range(a + 1, n_raters):
            both = (classes[a] >= 0) & (classes[b] >= 0)
            shared = int(lengths[both].sum())
            if shared == 0:
                continue
            same = int(lengths[both & (classes[a] == classes[b])].sum())
            sums[[a, b]] += same / shared
            pairs[[a, b]] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(pairs > 0, sums / np.maximum(pairs, 1), np.nan)


def _narrow(ids: IntArray) -> npt.NDArray[np.signedinteger]:
    """Return the ids as int32 when they all fit (half the memory per frame), else unchanged."""
    limits = np.iinfo(np.int32)
    if ids.size == 0 or (ids.min() >= limits.min and ids.max() <= limits.max):
        return ids.astype(np.int32)
    return ids


def _csr_gather(starts: IntArray, counts: IntArray) -> IntArray:
    """Return the concatenated index ranges starts[k]..starts[k]+counts[k]−1."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    run_offsets = np.cumsum(counts) - counts
    return np.repeat(starts - run_offsets, counts) + np.arange(total, dtype=np.int64)


def _dedupe_csr(ids: IntArray, offsets: IntArray) -> tuple[IntArray, IntArray]:
    """Return the CSR lists with each segment's ids sorted and distinct."""
    if ids.size == 0:
        return ids, offsets
    owner = np.repeat(np.arange(offsets.size - 1, dtype=np.int64), np.diff(offsets))
    order = np.lexsort((ids, owner))
    ids, owner = ids[order], owner[order]
    keep = np.ones(ids.size, dtype=bool)
    keep[1:] = (ids[1:] != ids[:-1]) | (owner[1:] != owner[:-1])
    ids, owner = ids[keep], owner[keep]
    counts = np.bincount(owner, minlength=offsets.size - 1)
    return ids, np.concatenate(([0], np.cumsum(counts))).astype(np.int64)


def _as_int_array(values: npt.ArrayLike, name: str) -> IntArray:
    array = np.asarray(values)
    if array.size == 0:
        return np.zeros(array.shape, dtype=np.int64)
    if array.dtype.kind == "f":
        if not np.all(np.isfinite(array)) or np.any(array != np.round(array)):
            raise ValueError(f"{name} must be integers")
    elif array.dtype.kind not in "iub":
        raise ValueError(f"{name} must be integers, got dtype {array.dtype}")
    return array.astype(np.int64)


def _check_fps(fps: float) -> None:
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
