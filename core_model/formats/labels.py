"""BEAT annotation files: semantic segments (sem/<stem>.txt) and emotions (emo/<stem>.csv).

sem rows: ``label start end duration score [keywords]``, no header. Fields are separated by tabs
or by runs of spaces; the first five separators split the fields and everything after the fifth
field is the keyword text, so keywords may hold spaces either way. A label is a level label
(``00_nogesture`` ... ``10_metaphoric_h``, or any label whose two-digit prefix 00-10 is followed
by ``_`` such as ``01_beat``; the text is kept) or a flag (``habit``, ``need_cut``). The duration
column must be a number but is not trusted: ``SemRow.duration`` is end - start.

emo rows: ``name,start,end,duration,class``. The name is ``NN_<emotion>`` or a bare emotion
(the release spells "netural"); when it names an emotion it must agree with the class.

Times are seconds, 0 <= start <= end. Blank lines are ignored. Writers put times in
milliseconds (3 decimals) and the duration as end - start of the rounded times.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass

from .errors import FormatError, decode_utf8

# The one definition of BEAT's label vocabulary (docs/design/formats.md#the-11-levels): Python
# imports it from here and the browser reads label_vocabulary() from the assignment API.

# BEAT's loader reads sem/emo labels on a 15 fps frame grid (frame i at t = i / 15).
BEAT_LABEL_FPS = 15.0
SEM_LEVEL_LABELS: tuple[str, ...] = (
    "00_nogesture",
    "01_beat_align",
    "02_deictic_l",
    "03_deictic_m",
    "04_deictic_h",
    "05_iconic_l",
    "06_iconic_m",
    "07_iconic_h",
    "08_metaphoric_l",
    "09_metaphoric_m",
    "10_metaphoric_h",
)
# Level n is SEM_LEVEL_TYPES[n] at SEM_LEVEL_INTENSITIES[n]: none, beat, then each graded type
# at low, mid and high.
SEM_TYPES: tuple[str, ...] = ("none", "beat", "deictic", "iconic", "metaphoric")
SEM_GRADED_TYPES: tuple[str, ...] = ("deictic", "iconic", "metaphoric")
SEM_INTENSITIES: tuple[str, ...] = ("low", "mid", "high")
SEM_LEVEL_TYPES: tuple[str, ...] = ("none", "beat") + tuple(
    kind for kind in SEM_GRADED_TYPES for _ in SEM_INTENSITIES
)
SEM_LEVEL_INTENSITIES: tuple[str | None, ...] = (None, None) + SEM_INTENSITIES * len(
    SEM_GRADED_TYPES
)
SEM_LEVEL_MAX = len(SEM_LEVEL_LABELS) - 1
SEM_FLAG_LABELS: tuple[str, ...] = ("habit", "need_cut")
EMOTION_NAMES: tuple[str, ...] = (
    "neutral",
    "happiness",
    "anger",
    "sadness",
    "contempt",
    "surprise",
    "fear",
    "disgust",
)
EMOTION_CLASSES = len(EMOTION_NAMES)
EMOTION_CLASS_MAX = EMOTION_CLASSES - 1
_EMOTION_SPELLINGS = {name: i for i, name in enumerate(EMOTION_NAMES)} | {"netural": 0}
_LEVEL_PREFIX = re.compile(r"([0-9]{2})(?:_|$)")
_SEP = re.compile(r"[ \t]+")
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)


def label_vocabulary() -> dict:
    """Return the levels, types, intensities, flags and emotions as the browser reads them."""
    return {
        "levels": [
            {"level": level, "label": label, "type": kind, "intensity": intensity}
            for level, (label, kind, intensity) in enumerate(
                zip(SEM_LEVEL_LABELS, SEM_LEVEL_TYPES, SEM_LEVEL_INTENSITIES, strict=True)
            )
        ],
        "types": list(SEM_TYPES),
        "graded_types": list(SEM_GRADED_TYPES),
        "intensities": list(SEM_INTENSITIES),
        "flags": list(SEM_FLAG_LABELS),
        "emotions": [{"id": i, "name": name} for i, name in enumerate(EMOTION_NAMES)],
    }


def _level_of(label: str) -> int | None:
    found = _LEVEL_PREFIX.match(label)
    if found and 0 <= int(found.group(1)) <= SEM_LEVEL_MAX:
        return int(found.group(1))
    return None


@dataclass(frozen=True)
class SemRow:
    """One semantic gesture segment of a BEAT sem file."""

    label: str
    start: float
    end: float
    score: float
    keywords: str = ""

    @property
    def duration(self) -> float:
        """end - start, seconds."""
        return self.end - self.start

    @property
    def level(self) -> int | None:
        """The 0-10 level of the label's two-digit prefix; None for habit/need_cut."""
        return _level_of(self.label)


@dataclass(frozen=True)
class EmoRow:
    """One emotion segment of a BEAT emo file; ``name`` as written, e.g. "00_netural"."""

    start: float
    end: float
    class_id: int
    name: str = ""

    @property
    def duration(self) -> float:
        """end - start, seconds."""
        return self.end - self.start


def _lines(path: str) -> list[str]:
    with open(path, "rb") as fh:
        data = fh.read()
    return decode_utf8(data, path).split("\n")


def _number(text: str, what: str, path: str, line: int) -> float:
    if not _NUMBER.fullmatch(text):
        raise FormatError(path, f"{what} is not a number: {text!r}", line=line)
    value = float(text)
    if not math.isfinite(value):
        raise FormatError(path, f"{what} is out of range: {text!r}", line=line)
    return value


def _times(start: str, end: str, duration: str, path: str, line: int) -> tuple[float, float]:
    a = _number(start, "start", path, line)
    b = _number(end, "end", path, line)
    _number(duration, "duration", path, line)
    if a < 0:
        raise FormatError(path, f"start {start} is negative", line=line)
    if a > b:
        raise FormatError(path, f"start {start} is after end {end}", line=line)
    return a, b


def read_sem(path: str | os.PathLike[str]) -> list[SemRow]:
    """Return the rows of a BEAT semantic annotation file, in file order."""
    path = os.fspath(path)
    rows = []
    for number, line in enumerate(_lines(path), start=1):
        if not line.strip():
            continue
        fields = _SEP.split(line.strip(), maxsplit=5)
        if len(fields) < 5:
            raise FormatError(
                path,
                f"expected 5 or 6 fields (type start end duration score [keywords]), "
                f"got {len(fields)}",
                line=number,
            )
        label, start, end, duration, score_text = fields[:5]
        if label.lower() in SEM_FLAG_LABELS:
            label = label.lower()
        elif _level_of(label) is None:
            raise FormatError(
                path,
                f"unknown gesture type {label!r} (expected a 00-10 level label, habit or need_cut)",
                line=number,
            )
        a, b = _times(start, end, duration, path, number)
        score = _number(score_text, "score", path, number)
        if not 0.0 <= score <= 1.0:
            raise FormatError(path, f"score {score_text} is outside [0, 1]", line=number)
        keywords = fields[5].strip() if len(fields) > 5 else ""
        rows.append(SemRow(label, a, b, score, keywords))
    return rows


def read_emo(path: str | os.PathLike[str]) -> list[EmoRow]:
    """Return the rows of a BEAT emotion annotation file, in file order."""
    path = os.fspath(path)
    rows = []
    for number, line in enumerate(_lines(path), start=1):
        if not line.strip():
            continue
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 5:
            raise FormatError(
                path,
                f"expected 5 comma-separated fields (name,start,end,duration,class), "
                f"got {len(fields)}",
                line=number,
            )
        name, start, end, duration, class_text = fields
        a, b = _times(start, end, duration, path, number)
        value = _number(class_text, "class", path, number)
        if value != int(value) or not 0 <= value <= EMOTION_CLASS_MAX:
            raise FormatError(
                path, f"class {class_text!r} is not an id 0-{EMOTION_CLASS_MAX}", line=number
            )
        class_id = int(value)
        word = re.sub(r"^\d+_", "", name).lower()
        if name and word not in _EMOTION_SPELLINGS:
            raise FormatError(path, f"unknown emotion name {name!r}", line=number)
        if name and _EMOTION_SPELLINGS[word] != class_id:
            raise FormatError(path, f"name {name!r} disagrees with class {class_id}", line=number)
        rows.append(EmoRow(a, b, class_id, name))
    return rows


def _ms(seconds: float) -> float:
    return round(seconds, 3) + 0.0  # + 0.0 turns -0.0 into 0.0


def write_sem(path: str | os.PathLike[str], rows: Iterable[SemRow]) -> None:
    """Write BEAT sem rows, tab-separated: label, start, end, duration, score[, keywords]."""
    out = []
    for row in rows:
        a, b = _ms(row.start), _ms(row.end)
        fields = [row.label, f"{a:.3f}", f"{b:.3f}", f"{_ms(b - a):.3f}", f"{row.score:g}"]
        if row.keywords:
            fields.append(row.keywords)
        out.append("\t".join(fields) + "\n")
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.writelines(out)


def write_emo(path: str | os.PathLike[str], rows: Iterable[EmoRow]) -> None:
    """Write BEAT emo rows, comma-separated: name, start, end, duration, class."""
    out = []
    for row in rows:
        a, b = _ms(row.start), _ms(row.end)
        name = row.name or f"{row.class_id:02d}_{EMOTION_NAMES[row.class_id]}"
        out.append(f"{name},{a:.3f},{b:.3f},{_ms(b - a):.3f},{row.class_id}\n")
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.writelines(out)
