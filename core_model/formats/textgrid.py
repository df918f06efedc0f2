"""Praat TextGrid word alignments (long or short text format, UTF-8 or UTF-16), via praatio."""

from __future__ import annotations

import math
import os
import re
import unicodedata
from dataclasses import dataclass

from praatio import textgrid as praat_textgrid

from .errors import FormatError, decode_utf8

_WORD_TIER_NAMES = ("words", "word")


@dataclass(frozen=True)
class Word:
    """One aligned word: start and end in seconds, the label as written (trimmed)."""

    start: float
    end: float
    text: str


def _decode(data: bytes, path: str) -> str:
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            raise FormatError(path, "broken UTF-16 text") from None
    return decode_utf8(data, path)


_TOKEN = re.compile(
    r'(?P<string>"(?:[^"]|"")*")'
    r"|(?P<flag><(?:exists|absent)>)"
    r"|(?P<number>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<index>\[\s*\d*\s*\])"
    # Anything else where a value belongs ("xmax = soon", a short TextGrid's "nan" line) is a
    # token too, so that the error names its own line and quotes it.
    r"|(?<==)[ \t]*(?P<other>(?![+-]?\.?\d|[\"<])[^\s]+)"
    r"|(?m:^[ \t]*(?P<bare>(?![+-]?\.?\d|[\"<\[])[^\s\[\]:=]+)[ \t]*$)",
    re.DOTALL | re.ASCII,
)


def _shown(value: str) -> str:
    """Return a token as an error quotes it: its first line, at most 40 characters, quoted."""
    first = value.split("\n", 1)[0]
    cut = first[:40] + ("…" if len(first) > 40 or "\n" in value else "")
    return cut if cut.startswith('"') else f"'{cut}'"


class _Tokens:
    """Praat text-file values in order. Long and short TextGrids hold the same values; labels
    such as ``xmin =`` and indices such as ``[3]`` are comments."""

    def __init__(self, text: str, path: str):
        self.path = path
        self.items: list[tuple[str, str, int]] = []
        line, last = 1, 0
        for m in _TOKEN.finditer(text):
            if m.lastgroup == "index":
                continue
            line += text.count("\n", last, m.start())
            last = m.start()
            kind = "other" if m.lastgroup in ("other", "bare") else m.lastgroup
            self.items.append((kind, m.group(m.lastgroup), line))
        self.last_line = line + text.count("\n", last)
        self.pos = 0

    def take(self, kind: str, what: str) -> str:
        if self.pos >= len(self.items):
            raise FormatError(self.path, f"truncated TextGrid: {what} missing", line=self.last_line)
        got_kind, value, line = self.items[self.pos]
        if got_kind != kind and self.pos and self._runs_over_lines(self.pos - 1):
            # A label missing its closing quote swallowed the lines up to the next quote.
            start_line = self.items[self.pos - 1][2]
            raise FormatError(
                self.path,
                f"malformed TextGrid: the text {_shown(self.items[self.pos - 1][1])} runs from "
                f"line {start_line} to line {line}: is its closing quote missing?",
                line=start_line,
            )
        if got_kind != kind:
            raise FormatError(
                self.path, f"malformed TextGrid: expected {what}, found {_shown(value)}", line=line
            )
        self.pos += 1
        if kind == "number" and not math.isfinite(float(value)):
            # "1e999" (or 400 nines) is a number token that overflows to inf.
            raise FormatError(self.path, f"malformed TextGrid: {what} is out of range", line=line)
        return value[1:-1].replace('""', '"') if kind == "string" else value

    def _runs_over_lines(self, index: int) -> bool:
        """Return True when the token at index is a text spanning lines (a label has none)."""
        kind, value, _ = self.items[index]
        return kind == "string" and "\n" in value

    def time(self, what: str) -> float:
        """Take a time in seconds; FormatError naming it when it is negative."""
        value = float(self.take("number", what))
        if value < 0:
            raise FormatError(
                self.path,
                f"malformed TextGrid: {what} is {value:g} s; times cannot be negative",
                line=self.items[self.pos - 1][2],
            )
        return value

    def count(self, what: str) -> int:
        value = self.take("number", what)
        if not value.isascii() or not value.isdigit() or len(value) > 9:
            raise FormatError(
                self.path,
                f"malformed TextGrid: {what} is {value}",
                line=self.items[self.pos - 1][2],
            )
        return int(value)


_Tier = tuple[str, list[tuple[float, float, str]]]  # (class, [(start, end, label)])


def _check_no_overlap(intervals: list[tuple[float, float, int, int]], tier: str, path: str) -> None:
    """Raise FormatError at the later of two intervals of a tier that overlap in time.

    Intervals may come in any order (they are read back sorted), but never overlap.
    """
    ordered = sorted(intervals)
    for (_, end, before, _), (start, _, number, line) in zip(ordered, ordered[1:], strict=False):
        if start < end:
            raise FormatError(
                path,
                f"malformed TextGrid: interval {number} of tier {tier!r} starts at {start:g} s, "
                f"before interval {before} ends ({end:g} s): intervals of a tier may not overlap",
                line=line,
            )


def _check_structure(text: str, path: str) -> list[_Tier]:
    """Return the tiers of ``text``; FormatError unless it is a complete TextGrid.

    praatio accepts truncated files, and its line-based short-format parser silently misreads
    some damaged ones, so the values read here are the reference its result is checked against.
    """
    tokens = _Tokens(text, path)
    first = tokens.items[0] if tokens.items else ("", "", 1)
    if first[0] != "string" or not first[1].startswith('"ooTextFile'):
        raise FormatError(
            path, "not a Praat TextGrid (no 'File type = \"ooTextFile\"' header)", line=1
        )
    tokens.take("string", "the file type")
    if tokens.take("string", "the object class") != "TextGrid":
        raise FormatError(path, "not a Praat TextGrid (its object class is not 'TextGrid')", line=2)
    tokens.time("the start time of the TextGrid")
    tokens.time("the end time of the TextGrid")
    tiers: list[_Tier] = []
    if tokens.take("flag", "the tiers flag") == "<absent>":
        return tiers
    for t in range(1, tokens.count("the number of tiers") + 1):
        kind = tokens.take("string", f"the class of tier {t}")
        if kind not in ("IntervalTier", "TextTier"):
            raise FormatError(
                path,
                f"malformed TextGrid: tier {t} has class {kind!r}",
                line=tokens.items[tokens.pos - 1][2],
            )
        name = tokens.take("string", f"the name of tier {t}")
        tokens.time(f"the start time of tier {name!r}")
        tokens.time(f"the end time of tier {name!r}")
        size = tokens.count(f"the size of tier {name!r}")
        entries = []
        starts: list[tuple[float, float, int, int]] = []  # (start, end, number, line)
        for i in range(1, size + 1):
            where = f"of {'interval' if kind == 'IntervalTier' else 'point'} {i} of tier {name!r}"
            interval = kind == "IntervalTier"
            start = end = tokens.time(f"the {'start ' if interval else ''}time {where}")
            start_line = tokens.items[tokens.pos - 1][2]
            if interval:
                end = tokens.time(f"the end time {where}")
                if end < start:
                    raise FormatError(
                        path,
                        f"malformed TextGrid: interval {i} of tier {name!r} ends at {end:g} s, "
                        f"before it starts ({start:g} s)",
                        line=tokens.items[tokens.pos - 1][2],
                    )
            entries.append((start, end, tokens.take("string", f"the label {where}")))
            starts.append((start, end, i, start_line))
        if kind == "IntervalTier":
            _check_no_overlap(starts, name, path)
        tiers.append((kind, entries))
    if tokens.pos < len(tokens.items):
        raise FormatError(
            path, "malformed TextGrid: data after the last tier", line=tokens.items[tokens.pos][2]
        )
    return tiers


def _pick_tier(tiers: list, path: str):
    interval_tiers = [t for t in tiers if isinstance(t, praat_textgrid.IntervalTier)]
    if not interval_tiers:
        raise FormatError(path, "the TextGrid has no interval tier to read words from")
    for tier in interval_tiers:
        if tier.name.strip().lower() in _WORD_TIER_NAMES:
            return tier
    for tier in interval_tiers:
        # MFA names per-speaker tiers "<speaker> - words".
        if tier.name.strip().lower().endswith(("- words", "- word")):
            return tier
    return interval_tiers[0]


def read_textgrid(path: str | os.PathLike[str]) -> list[Word]:
    """Return the non-empty intervals of the word tier, in time order.

    The word tier is the interval tier named "words" or "word" (any case), else one named
    "<speaker> - words", else the first interval tier. Empty or whitespace marks are silence.
    """
    path = os.fspath(path)
    with open(path, "rb") as fh:
        data = fh.read()
    text = _decode(data, path)
    if not text.strip():
        raise FormatError(path, "empty file")
    tiers = _check_structure(text, path)
    try:
        grid = praat_textgrid.openTextgrid(
            path, includeEmptyIntervals=False, reportingMode="silence", duplicateNamesMode="rename"
        )
    except Exception as err:  # praatio raises assorted errors on malformed files
        raise FormatError(path, f"malformed TextGrid: {err or type(err).__name__}") from None
    praat_tiers = [grid.getTier(name) for name in grid.tierNames]
    tier = _pick_tier(praat_tiers, path)
    words = [
        Word(float(start), float(end), label.strip())
        for start, end, label in tier.entries
        if label.strip()
    ]
    _, reference = tiers[praat_tiers.index(tier)] if len(tiers) == len(praat_tiers) else ("", [])
    expected = [Word(a, b, label.strip()) for a, b, label in reference if label.strip()]

    def order(w: Word) -> tuple:
        return (w.start, w.end, w.text)

    if sorted(words, key=order) != sorted(expected, key=order):
        # praatio's line-based reader misread a damaged file (e.g. a stray "nan" line).
        raise FormatError(path, f"malformed TextGrid: tier {tier.name!r} cannot be read reliably")
    words.sort(key=lambda w: (w.start, w.end))
    return words


def normalize_word(text: str) -> str:
    """Return ``text`` lower-cased with punctuation removed (inner apostrophes and hyphens kept)."""
    text = unicodedata.normalize("NFKC", text).lower().replace("\u2019", "'")
    kept = []
    for i, ch in enumerate(text):
        if unicodedata.category(ch).startswith("P"):
            inner = 0 < i < len(text) - 1 and text[i - 1].isalnum() and text[i + 1].isalnum()
            if not (inner and ch in "'-"):
                kept.append(" ")
                continue
        kept.append(ch)
    return " ".join("".join(kept).split())
