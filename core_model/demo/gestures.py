"""Gestures: the hidden truth behind the motion and the labels, placed on the transcript's words."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core_model.demo.plan import _Take
from core_model.demo.transcript import _Timeline

_SELF_WORDS = frozenset({"i", "me", "my", "myself", "we"})
_POINT_WORDS = frozenset(
    {"you", "here", "there", "this", "that", "he", "him", "they", "those", "everyone", "people"}
)
_ICONIC_TEXT = (
    "big small huge tiny little tall long high round deep heavy tight mountain mountains house "
    "window pot throw climbed rockets planets walls draw build run running shaking hold jumped "
    "carry buckets buildings streets swim river pulled canvas line lines snake moving table chair "
    "door opened dropped ring guitar cook cooked sunrise sun clouds lake garden leaves walk plane "
    "fell screamed fast"
)
# Words that invite an iconic gesture (size, shape, action).
_ICONIC_WORDS = frozenset(_ICONIC_TEXT.split())


@dataclass(frozen=True)
class _Gesture:
    level: int  # 1 beat, 2-4 deictic, 5-7 iconic, 8-10 metaphoric
    start: float
    stroke: float  # when the stroke hits, on the keyword
    hold_end: float
    end: float
    word: int  # index of the word the stroke sits on
    right: bool
    left: bool
    variant: str  # "beat", "point", "self", "iconic", "metaphoric"
    gain: float


def _make_gestures(rng: np.random.Generator, timeline: _Timeline, take: _Take) -> list[_Gesture]:
    energy = take.speaker[5]
    gestures: list[_Gesture] = []
    busy_until = 0.15
    last = timeline.duration - 0.15
    for w, (start, end, text) in enumerate(timeline.words):
        variant = ""
        if text in _SELF_WORDS and rng.random() < 0.18 * energy:
            variant = "self"
        elif text in _POINT_WORDS and rng.random() < 0.4 * energy:
            variant = "point"
        elif text in _ICONIC_WORDS and rng.random() < 0.65 * energy:
            variant = "iconic"
        elif timeline.content[w] and len(text) >= 5 and rng.random() < 0.3 * energy:
            variant = "metaphoric"
        if variant:
            stroke = start + rng.uniform(0.03, 0.12)
            g_start = stroke - rng.uniform(0.35, 0.6)
            hold_end = max(end, stroke + 0.25) + rng.uniform(0.1, 0.6)
            g_end = hold_end + rng.uniform(0.45, 0.8)
            if g_start >= busy_until and g_end <= last:
                base = {"self": 2, "point": 2, "iconic": 5, "metaphoric": 8}[variant]
                intensity = int(rng.choice(3, p=[0.45, 0.35, 0.2]))
                if variant == "iconic":
                    right, left = True, bool(rng.random() < 0.75)
                elif variant == "metaphoric":
                    # Right hand alone, both hands, or left hand alone.
                    side = rng.random()
                    right, left = side < 0.85, side >= 0.45
                else:
                    right = bool(rng.random() < 0.8)
                    left = not right
                gestures.append(
                    _Gesture(
                        level=base + intensity,
                        start=g_start,
                        stroke=stroke,
                        hold_end=hold_end,
                        end=g_end,
                        word=w,
                        right=right,
                        left=left,
                        variant=variant,
                        gain=(0.75 + 0.15 * intensity) * rng.uniform(0.85, 1.15) * energy**0.5,
                    )
                )
                busy_until = g_end + 0.05
                continue
        if timeline.stressed[w] and rng.random() < 0.6 * energy:
            stroke = start + min(0.12, 0.4 * (end - start))
            g_start = stroke - rng.uniform(0.15, 0.22)
            g_end = stroke + rng.uniform(0.22, 0.32)
            if g_start >= busy_until and g_end <= last:
                side = rng.random()
                gestures.append(
                    _Gesture(
                        level=1,
                        start=g_start,
                        stroke=stroke,
                        hold_end=stroke,
                        end=g_end,
                        word=w,
                        right=side < 0.85,
                        left=side >= 0.6,
                        variant="beat",
                        gain=rng.uniform(0.8, 1.2) * energy**0.5,
                    )
                )
                busy_until = g_end + 0.05
    return gestures
