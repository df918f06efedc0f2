"""CaMN's ids: the word vocabulary of the training split (with fastText vectors) and speakers."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from core_model.formats import normalize_word
from core_model.naming import parse_take_name

if TYPE_CHECKING:
    from core_model.camn.takes import TakeArrays

PAD, SOS, EOS, UNK = 0, 1, 2, 3
SPECIAL_TOKENS: tuple[str, ...] = ("<pad>", "<sos>", "<eos>", "<unk>")


@dataclass
class Vocabulary:
    """Word ids: PAD, SOS, EOS, UNK = 0..3, then the words (normalised) of the training split."""

    words: list[str]

    def __post_init__(self) -> None:
        self._index = {w: i for i, w in enumerate(self.words)}

    def __len__(self) -> int:
        return len(self.words)

    @classmethod
    def from_takes(cls, takes: Iterable[TakeArrays], base: Vocabulary | None = None) -> Vocabulary:
        """Return the vocabulary of the takes' words by frequency (then alphabet), after ``base``."""
        counts: Counter[str] = Counter()
        for take in takes:
            present = take.word_index[take.word_index >= 0]
            for i, n in zip(*np.unique(present, return_counts=True), strict=True):
                counts[take.words[int(i)]] += int(n)
        words = list(base.words) if base is not None else list(SPECIAL_TOKENS)
        known = set(words)
        words += [
            w for w, _ in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])) if w not in known
        ]
        return cls(words)

    def index(self, word: str) -> int:
        """Return the id of a normalised word (UNK if unknown)."""
        return self._index.get(word, UNK)

    def frame_ids(self, take: TakeArrays) -> np.ndarray:
        """Return (T,) int64 word ids per frame of ``take`` (PAD in silence)."""
        lookup = np.array([self.index(w) for w in take.words] + [PAD], dtype=np.int64)
        return lookup[take.word_index]  # -1 picks the trailing PAD


def load_word_vectors(
    path: str | Path, vocabulary: Vocabulary, dims: int, *, seed: int = 0
) -> tuple[np.ndarray, int]:
    """Return ((V, dims) float32 vectors, words found) from a fastText .vec text file.

    Words not in the file (and the special tokens) get N(0, 1/sqrt(dims)) as the reference.
    """
    rng = np.random.default_rng(seed)
    table = rng.normal(0.0, 1.0 / math.sqrt(dims), size=(len(vocabulary), dims)).astype(np.float32)
    found = 0
    with open(path, encoding="utf-8", errors="replace") as handle:
        first = handle.readline().split()
        if len(first) == 2 and all(t.isdigit() for t in first):
            if int(first[1]) != dims:
                raise ValueError(f"{path}: vectors have {first[1]} dims, the model {dims}")
        else:
            handle.seek(0)
        for number, line in enumerate(handle, start=2):
            parts = line.rstrip("\n").rstrip().split(" ")
            if len(parts) != dims + 1:
                if len(parts) > 1:
                    raise ValueError(f"{path}:{number}: expected a word and {dims} numbers")
                continue
            i = vocabulary.index(normalize_word(parts[0]))
            if i > UNK:
                table[i] = np.asarray(parts[1:], dtype=np.float32)
                found += 1
    return table, found


@dataclass
class SpeakerMap:
    """Speaker ids: BEAT's 1-based id - 1 below ``known``; ``unknown`` (if any) for other stems."""

    known: int = 30
    unknown: int | None = None

    @property
    def size(self) -> int:
        """Return the number of embedding rows needed."""
        return self.known + (1 if self.unknown is not None else 0)

    @classmethod
    def for_stems(cls, stems: Iterable[str], known: int = 30) -> SpeakerMap:
        """Return the map covering every stem (a shared extra id for non-BEAT stems)."""
        unknown = False
        for stem in stems:
            sid = parse_take_name(stem).speaker_id
            if sid is None:
                unknown = True
            else:
                known = max(known, sid)
        return cls(known=known, unknown=known if unknown else None)

    def id(self, stem: str) -> int:
        """Return the speaker id of ``stem``; a stem outside the map gets the unknown id or 0."""
        sid = parse_take_name(stem).speaker_id
        if sid is not None and sid <= self.known:
            return sid - 1
        return self.unknown if self.unknown is not None else 0

    def to_json(self) -> dict[str, int | None]:
        """Return the map as a JSON-ready dict."""
        return {"known": self.known, "unknown": self.unknown}
