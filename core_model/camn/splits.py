"""CaMN's train/val/test split of takes: BEAT's English rule, else 10:1:1 per speaker."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from core_model.naming import parse_take_name

SPLITS: tuple[str, ...] = ("train", "val", "test")

_FOUR_HOUR_SPEAKERS = frozenset({1, 2, 3, 4, 6, 7, 8, 9, 11, 21})
_EMOTION_FIRST = (65, 73, 81, 87, 95, 103, 111)
_EMOTION_LAST = (72, 80, 86, 94, 102, 110, 118)


def _four_hour_split(rec: int, seq: int) -> str | None:
    if rec == 0:
        if 1 <= seq <= 8 or seq in _EMOTION_FIRST:
            return "test"
        if 57 <= seq <= 64 or seq in _EMOTION_LAST:
            return "val"
        if 9 <= seq <= 56 or 65 < seq < 118:
            return "train"
        return None
    if rec == 1:
        return {1: "test", 12: "val"}.get(seq, "train" if 2 <= seq <= 11 else None)
    return None


def _one_hour_split(speaker: int, rec: int, seq: int, half: str) -> str | None:
    if rec == 0:
        if half:
            return {"a": "test", "b": "val"}[half] if seq in _EMOTION_FIRST else None
        if 1 <= seq <= 4:
            return "test"
        if 5 <= seq <= 8:
            return "val"
        if 9 <= seq <= 16 or seq in (66, 74, 82, 88, 96, 104, 112, 118):
            return "train"
        return None
    if rec == 1:
        if half:
            return {"a": "test", "b": "val"}[half] if seq == 1 else None
        if seq in (2, 3) or (speaker == 29 and seq in (0, 4)):
            return "train"
    return None


def beat_split(stem: str) -> str | None:
    """Return "train", "val" or "test" by BEAT's English split rule, or None if it has no say."""
    name = parse_take_name(stem)
    if name.speaker_id is None or name.recording_type not in (0, 1):
        return None
    start, end = name.start_sequence, name.end_sequence
    if name.half:
        if name.speaker_id in _FOUR_HOUR_SPEAKERS:
            return None
        return _one_hour_split(name.speaker_id, name.recording_type, start, name.half)
    assert start is not None and end is not None
    if end < start or end - start > 200:
        return None
    # An uncut file spanning several sequences gets a split only if they all agree.
    found = set()
    for seq in range(start, end + 1):
        if name.speaker_id in _FOUR_HOUR_SPEAKERS:
            found.add(_four_hour_split(name.recording_type, seq))
        else:
            found.add(_one_hour_split(name.speaker_id, name.recording_type, seq, ""))
    return found.pop() if len(found) == 1 else None


@dataclass
class Split:
    """Stems per split and how each was assigned."""

    train: list[str]
    val: list[str]
    test: list[str]
    rule: dict[str, str]  # stem -> "beat", "ratio" or "borrowed"

    def stems(self, split: str) -> list[str]:
        """Return the stems of ``split`` ("train", "val" or "test")."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
        return list(getattr(self, split))

    def to_json(self) -> dict[str, object]:
        """Return the split as a JSON-ready dict."""
        return {"train": self.train, "val": self.val, "test": self.test, "rule": self.rule}

    @classmethod
    def from_json(cls, data: dict) -> Split:
        """Return the split written by :meth:`to_json`."""
        return cls(list(data["train"]), list(data["val"]), list(data["test"]), dict(data["rule"]))


def split_takes(stems: Iterable[str]) -> Split:
    """Return a deterministic train/val/test split of ``stems``.

    BEAT's rule (``beat_split``, docs/camn.md) for the stems it covers; the others 10:1:1 per speaker
    in sorted order (at least one val take for a speaker with 2 takes, one test take from 3).
    If that leaves val empty while train has two or more takes, train's last take moves to val
    ("borrowed") so that model selection has held-out data; likewise test from three.
    """
    out: dict[str, list[str]] = {s: [] for s in SPLITS}
    rule: dict[str, str] = {}
    by_speaker: dict[str, list[str]] = {}
    for stem in sorted(set(stems)):
        split = beat_split(stem)
        if split is not None:
            out[split].append(stem)
            rule[stem] = "beat"
        else:
            sid = parse_take_name(stem).speaker_id
            by_speaker.setdefault("" if sid is None else str(sid), []).append(stem)
    for _, group in sorted(by_speaker.items()):
        n = len(group)
        n_val = max(1 if n >= 2 else 0, round(n / 12))
        n_test = max(1 if n >= 3 else 0, round(n / 12))
        n_train = n - n_val - n_test
        for k, stem in enumerate(group):
            split = "train" if k < n_train else "val" if k < n_train + n_val else "test"
            out[split].append(stem)
            rule[stem] = "ratio"
    # Held-out data for model selection and for the test metrics, even in a small lab folder.
    for held_out, keep in (("val", 2), ("test", 3)):
        if not out[held_out] and len(out["train"]) >= keep:
            moved = out["train"].pop()
            out[held_out].append(moved)
            rule[moved] = "borrowed"
    return Split(sorted(out["train"]), sorted(out["val"]), sorted(out["test"]), rule)
