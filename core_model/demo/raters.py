"""The raters' labels: each synthetic rater's semantic gesture segments and emotion segments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core_model.demo.gestures import _Gesture
from core_model.demo.transcript import _Timeline
from core_model.formats import (
    SEM_LEVEL_LABELS,
    EmoRow,
    SemRow,
)

# The classes a rater plausibly confuses with each class.
_EMOTION_NEIGHBOURS = {
    0: (1, 4, 3),
    1: (5, 0),
    2: (4, 7),
    3: (0, 6),
    4: (2, 7),
    5: (1, 6),
    6: (5, 3),
    7: (4, 2),
}


@dataclass(frozen=True)
class _RaterProfile:
    name: str
    detect: float  # chance of marking a true gesture (beats are missed more often)
    jitter: float  # s.d. of edge jitter, seconds
    bias: float  # systematic shift of both edges, seconds
    p_shift: float  # chance of moving the intensity one step within the type
    p_confuse: float  # chance of picking a neighbouring gesture type
    p_neighbour: float  # chance of naming the neighbouring word as keyword
    p_false: float  # chance of marking a beat on a stressed word where there was none
    p_emotion_stretch: float  # chance of labelling a stretch of the take differently


_RATERS: tuple[_RaterProfile, ...] = (
    _RaterProfile("rater_a", 0.93, 0.06, 0.00, 0.12, 0.05, 0.05, 0.01, 0.3),
    _RaterProfile("rater_b", 0.86, 0.11, 0.05, 0.25, 0.12, 0.12, 0.03, 0.6),
    _RaterProfile("rater_c", 0.80, 0.16, -0.04, 0.30, 0.18, 0.18, 0.04, 0.5),
    _RaterProfile("rater_d", 0.75, 0.20, 0.08, 0.35, 0.20, 0.20, 0.05, 0.7),
)


def _rate_gestures(
    rng: np.random.Generator, profile: _RaterProfile, timeline: _Timeline, gestures: list[_Gesture]
) -> list[SemRow]:
    n_words = len(timeline.words)
    duration_ms = int(round(timeline.duration * 1000))
    marks: list[tuple[int, int, int, int]] = []  # (start ms, end ms, level, keyword word index)
    for g in gestures:
        if rng.random() >= profile.detect * (0.85 if g.level == 1 else 1.0):
            continue
        start, end = (
            edge + profile.bias + np.clip(rng.normal(0.0, profile.jitter), -0.3, 0.3)
            for edge in (g.start, g.end)
        )
        level = g.level
        if level >= 2:
            kind, intensity = divmod(level - 2, 3)
            if rng.random() < profile.p_confuse:
                kind = {0: 1, 1: int(rng.choice([0, 2])), 2: 1}[kind]
            if rng.random() < profile.p_shift:
                intensity = int(np.clip(intensity + rng.choice([-1, 1]), 0, 2))
            level = 2 + 3 * kind + intensity
        elif rng.random() < profile.p_confuse / 2:
            level = int(rng.choice([2, 8]))
        word = g.word
        if level >= 2 and rng.random() < profile.p_neighbour:
            word = int(np.clip(word + rng.choice([-1, 1]), 0, n_words - 1))
        marks.append((_ms(start), _ms(end), level, word))
    covered = {g.word for g in gestures}
    for w in np.flatnonzero(timeline.stressed):
        if w not in covered and rng.random() < profile.p_false:
            onset = timeline.words[w][0]
            marks.append((_ms(onset - 0.15), _ms(onset + 0.3), 1, int(w)))

    marks.sort()
    resolved: list[list[int]] = []
    for start, end, level, word in marks:
        start, end = max(start, 0), min(end, duration_ms)
        if resolved and start < resolved[-1][1]:
            # Overlapping marks of one rater meet halfway.
            middle = (start + resolved[-1][1]) // 2
            resolved[-1][1] = middle
            start = middle
        if resolved and resolved[-1][1] - resolved[-1][0] < 80:
            resolved.pop()
        if end - start >= 80:
            resolved.append([start, end, level, word])
    rows = []
    for start, end, level, word in resolved:
        keyword = timeline.words[word][2] if level >= 2 else ""
        rows.append(SemRow(SEM_LEVEL_LABELS[level], start / 1000, end / 1000, level / 10, keyword))
    return rows


def _ms(seconds: float) -> int:
    return int(round(seconds * 1000))


def _rate_emotion(
    rng: np.random.Generator, profile: _RaterProfile, timeline: _Timeline, dominant: int
) -> list[EmoRow]:
    duration_ms = int(round(timeline.duration * 1000))
    segments = [(0, duration_ms, dominant)]
    if rng.random() < profile.p_emotion_stretch:
        # A stretch of 10-35 % of the take, snapped to pauses between sentences where possible.
        length = rng.uniform(0.1, 0.35) * timeline.duration
        start = rng.uniform(0.0, timeline.duration - length)
        edges = [start, start + length]
        if len(timeline.pauses):
            nearest = [timeline.pauses[np.argmin(np.abs(timeline.pauses - e))] for e in edges]
            snapped = [p if abs(p - e) < 2.0 else e for e, p in zip(edges, nearest, strict=True)]
            if 0 < snapped[1] - snapped[0] <= 0.4 * timeline.duration:
                edges = snapped
        a, b = sorted(_ms(e) for e in edges)
        if dominant != 0 and rng.random() < 0.6:
            other = 0
        else:
            other = int(rng.choice(_EMOTION_NEIGHBOURS[dominant]))
        if b - a >= 500:
            segments = [(0, a, dominant), (a, b, other), (b, duration_ms, dominant)]
    elif dominant != 0 and rng.random() < 0.4:
        # The speaker "warms up": the first seconds look neutral to this rater.
        lead = _ms(min(rng.uniform(1.0, 4.0), 0.25 * timeline.duration))
        segments = [(0, lead, 0), (lead, duration_ms, dominant)]
    merged: list[list[int]] = []
    for start, end, class_id in segments:
        if end <= start:
            continue
        if merged and merged[-1][2] == class_id:
            merged[-1][1] = end
        else:
            merged.append([start, end, class_id])
    return [EmoRow(start / 1000, end / 1000, class_id) for start, end, class_id in merged]
