"""The takes to synthesise: BEAT stems (speaker, speech or conversation, sequence) and emotion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Speaker id, name, body scale, base f0 (Hz), speech-rate factor, gesture energy.
_SPEAKERS: tuple[tuple[int, str, float, float, float, float], ...] = (
    (2, "scott", 1.00, 118.0, 1.00, 1.00),
    (4, "lawrence", 1.03, 104.0, 1.08, 0.85),
    (6, "carla", 0.93, 205.0, 0.95, 1.15),
    (8, "catherine", 0.95, 192.0, 1.03, 0.95),
)
# Speech sequence ids per emotion class (docs/design/formats.md#emotion-from-the-sequence-id);
# conversation is 1-12 and neutral.
_EMOTION_SEQUENCES = {
    0: (1, 64),
    1: (65, 72),
    2: (73, 80),
    3: (81, 86),
    4: (87, 94),
    5: (95, 102),
    6: (103, 110),
    7: (111, 118),
}
_SPEECH_EMOTION_ORDER = (1, 0, 3, 2, 5, 4, 6, 7)
_CONVERSATION_SEQUENCES = (1, 12)
_PLAN_KEY = 2**32 - 1


@dataclass(frozen=True)
class _Take:
    stem: str
    speaker: tuple[int, str, float, float, float, float]
    rec_type: int
    emotion: int


def _rng(seed: int, take_index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(take_index, stream)))


def _plan_takes(count: int, seed: int) -> list[_Take]:
    rng = _rng(seed, _PLAN_KEY, 0)
    used: set[tuple[int, int, int]] = set()
    plan = []
    speech_count = 0
    for index in range(count):
        speaker = _SPEAKERS[index % len(_SPEAKERS)]
        speaker_id = speaker[0]
        first, last = _CONVERSATION_SEQUENCES
        free = [s for s in range(first, last + 1) if (speaker_id, 1, s) not in used]
        # Takes 3, 8, 13, ... are conversations (always neutral), rotating over the speakers.
        if index % 5 == 3 and free:
            rec_type, emotion = 1, 0
        else:
            rec_type, free = 0, []
            wanted = speech_count % len(_SPEECH_EMOTION_ORDER)
            speech_count += 1
            for emotion in _SPEECH_EMOTION_ORDER[wanted:] + _SPEECH_EMOTION_ORDER[:wanted]:
                first, last = _EMOTION_SEQUENCES[emotion]
                free = [s for s in range(first, last + 1) if (speaker_id, 0, s) not in used]
                if free:
                    break
            if not free:
                raise ValueError(f"takes={count} is more than BEAT's sequences for the speakers")
        sequence = int(rng.choice(free))
        used.add((speaker_id, rec_type, sequence))
        stem = f"{speaker_id}_{speaker[1]}_{rec_type}_{sequence}_{sequence}"
        plan.append(_Take(stem=stem, speaker=speaker, rec_type=rec_type, emotion=emotion))
    return plan
