"""Input handling: the long table of ratings and the per-stimulus metrics, coded, per question."""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from core_model.stats.study_analysis.base import FloatArray, IntArray, Seed, _native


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
