"""Readers and writers for the BEAT file formats (docs/design/formats.md); every reader raises FormatError."""

from __future__ import annotations

from .audio import Audio, audio_resample, audio_to_mono, read_wav, write_wav
from .bvh import CHANNEL_NAMES, BvhMotion, canonical_channel, read_bvh, write_bvh
from .errors import FormatError
from .facial import FacialFrames, read_facial, write_facial
from .labels import (
    BEAT_LABEL_FPS,
    EMOTION_CLASS_MAX,
    EMOTION_CLASSES,
    EMOTION_NAMES,
    SEM_FLAG_LABELS,
    SEM_GRADED_TYPES,
    SEM_INTENSITIES,
    SEM_LEVEL_INTENSITIES,
    SEM_LEVEL_LABELS,
    SEM_LEVEL_MAX,
    SEM_LEVEL_TYPES,
    SEM_TYPES,
    EmoRow,
    SemRow,
    label_vocabulary,
    read_emo,
    read_sem,
    write_emo,
    write_sem,
)
from .textgrid import Word, normalize_word, read_textgrid

__all__ = [
    "BEAT_LABEL_FPS",
    "CHANNEL_NAMES",
    "EMOTION_CLASSES",
    "EMOTION_CLASS_MAX",
    "EMOTION_NAMES",
    "SEM_FLAG_LABELS",
    "SEM_GRADED_TYPES",
    "SEM_INTENSITIES",
    "SEM_LEVEL_INTENSITIES",
    "SEM_LEVEL_LABELS",
    "SEM_LEVEL_MAX",
    "SEM_LEVEL_TYPES",
    "SEM_TYPES",
    "Audio",
    "BvhMotion",
    "EmoRow",
    "FacialFrames",
    "FormatError",
    "SemRow",
    "Word",
    "audio_resample",
    "audio_to_mono",
    "canonical_channel",
    "label_vocabulary",
    "normalize_word",
    "read_bvh",
    "read_emo",
    "read_facial",
    "read_sem",
    "read_textgrid",
    "read_wav",
    "write_bvh",
    "write_emo",
    "write_facial",
    "write_sem",
    "write_wav",
]
