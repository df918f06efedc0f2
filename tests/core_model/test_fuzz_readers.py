"""Property-based fuzzing of every BEAT file reader: a result that holds together, or FormatError.

Each reader gets (a) small valid files mutated the way real files go wrong (byte flips,
truncation, inserted or dropped lines, swapped tokens, absurd numbers, wrong counts, non-UTF-8
bytes, an empty file) and (b) arbitrary bytes, bare or behind the format's magic words. The
property: the reader returns a well-formed value or raises FormatError naming the file; any other
exception, or a hang, fails. Profiles (tests/conftest.py): "ci" by default, HYPOTHESIS_PROFILE=
thorough for a long run.
"""

from __future__ import annotations

import math
import os
import signal
import struct
import tempfile
from collections.abc import Callable
from contextlib import contextmanager

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from core_model import formats
from core_model.formats import (
    EMOTION_NAMES,
    SEM_FLAG_LABELS,
    Audio,
    BvhMotion,
    EmoRow,
    FacialFrames,
    FormatError,
    SemRow,
    Word,
    read_bvh,
    read_emo,
    read_facial,
    read_sem,
    read_textgrid,
    read_wav,
    write_bvh,
    write_emo,
    write_facial,
    write_sem,
    write_wav,
)
from tests.core_model.test_bvh import SIMPLE

# A hang shows up as a failure instead of a stuck run; far above any honest read of these files.
HANG_SECONDS = 20

# --- small valid fixtures ------------------------------------------------------------------

# The hand-made file of test_bvh: mixed channel orders, an End Site, decimals of every style.
BVH_MIXED = SIMPLE.encode()


def _bvh_written() -> bytes:
    """A write_bvh file: fixed 6-decimal values, the layout the fast SWAR decoder takes."""
    rng = np.random.default_rng(3)
    motion = BvhMotion(
        joint_names=["Hips", "Spine", "Head"],
        parents=[-1, 0, 1],
        offsets=[[0, 0, 0], [0, 10, 0], [0, 5, 0]],
        channels=[
            ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
            ("Zrotation", "Xrotation", "Yrotation"),
        ],
        end_sites=[(2, [0, 3, 0])],
        frames=rng.uniform(-180, 180, size=(4, 12)),
        frame_time=1 / 120,
    )
    return _written(lambda path: write_bvh(motion, path))


TEXTGRID_LONG = b"""\
File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 2.5
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 2.5
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.75
            text = "hello"
        intervals [2]:
            xmin = 0.75
            xmax = 1.2
            text = ""
        intervals [3]:
            xmin = 1.2
            xmax = 2.5
            text = "say ""hi"" now"
    item [2]:
        class = "TextTier"
        name = "beats"
        xmin = 0
        xmax = 2.5
        points: size = 1
        points [1]:
            number = 1.0
            mark = "b"
"""

TEXTGRID_SHORT = b"""\
File type = "ooTextFile"
Object class = "TextGrid"

0
2.5
<exists>
1
"IntervalTier"
"words"
0
2.5
2
0
1.25
"one"
1.25
2.5
"two"
"""


def _facial() -> bytes:
    facial = FacialFrames(
        names=["jawOpen", "mouthClose", "eyeBlinkLeft"],
        weights=np.array([[0.0, 0.5, 1.0], [0.25, 0.125, 0.0], [1.0, 0.0, 0.5]]),
        times=[0.0, 1 / 60, 2 / 60],
    )
    return _written(lambda path: write_facial(facial, path))


def _wav(subtype: str, channels: int) -> bytes:
    samples = np.sin(np.linspace(0, 6, 24 * channels)).reshape(24, channels) * 0.5
    audio = Audio(samples[:, 0] if channels == 1 else samples, 16000)
    return _written(lambda path: write_wav(audio, path, subtype=subtype))


def _sem() -> bytes:
    rows = [
        SemRow("01_beat_align", 0.5, 1.25, 0.1),
        SemRow("07_iconic_h", 1.25, 2.0, 0.7, "big ball"),
        SemRow("habit", 2.0, 2.5, 0.0),
    ]
    # One row separated by spaces, as some released files are.
    return _written(lambda path: write_sem(path, rows)) + b"00_nogesture  2.5  3.0  0.5  0\n"


def _emo() -> bytes:
    rows = [EmoRow(0.0, 1.5, 0, "00_netural"), EmoRow(1.5, 3.0, 2), EmoRow(3.0, 4.0, 5, "surprise")]
    return _written(lambda path: write_emo(path, rows))


def _written(write: Callable[[str], None]) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "fixture")
        write(path)
        with open(path, "rb") as fh:
            return fh.read()


# --- what a well-formed result looks like --------------------------------------------------


def _check_bvh(motion: BvhMotion) -> None:
    n = motion.n_joints
    assert n >= 1 and len(set(motion.joint_names)) == n
    assert motion.parents.shape == (n,)
    assert all(-1 <= p < j for j, p in enumerate(motion.parents.tolist()))
    assert motion.offsets.shape == (n, 3) and np.isfinite(motion.offsets).all()
    n_channels = sum(len(c) for c in motion.channels)
    assert motion.frames.shape == (motion.n_frames, n_channels)
    assert np.isfinite(motion.frames).all()
    assert math.isfinite(motion.frame_time) and motion.frame_time > 0
    for owner, offset in motion.end_sites:
        assert 0 <= owner < n and np.isfinite(offset).all()


def _check_words(words: list[Word]) -> None:
    assert all(isinstance(w, Word) for w in words)
    for word in words:
        assert math.isfinite(word.start) and math.isfinite(word.end)
        assert word.start <= word.end
        assert word.text and word.text == word.text.strip()
    assert words == sorted(words, key=lambda w: (w.start, w.end))


def _check_facial(facial: FacialFrames) -> None:
    k = len(facial.names)
    assert len(set(facial.names)) == k
    assert facial.weights.dtype == np.float32
    assert facial.weights.shape == (facial.n_frames, k)
    assert facial.times.shape == (facial.n_frames,)
    # float32 may round a huge finite weight to inf; the times are float64 and must stay finite.
    assert np.isfinite(facial.times).all()
    assert (np.diff(facial.times) > 0).all()


def _check_audio(audio: Audio) -> None:
    assert audio.sample_rate > 0
    assert audio.samples.dtype == np.float32 and audio.samples.ndim in (1, 2)
    assert np.isfinite(audio.samples).all()
    if audio.samples.size:
        assert audio.samples.min() >= -1.0 and audio.samples.max() <= 1.0


def _check_times(row) -> None:
    assert math.isfinite(row.start) and math.isfinite(row.end)
    assert 0 <= row.start <= row.end


def _check_sem(rows: list[SemRow]) -> None:
    for row in rows:
        _check_times(row)
        assert 0.0 <= row.score <= 1.0
        assert row.label in SEM_FLAG_LABELS or row.level is not None


def _check_emo(rows: list[EmoRow]) -> None:
    for row in rows:
        _check_times(row)
        assert 0 <= row.class_id < len(EMOTION_NAMES)


READERS: dict[str, tuple[Callable, Callable, list[bytes]]] = {
    "bvh": (read_bvh, _check_bvh, [BVH_MIXED, _bvh_written()]),
    "textgrid": (read_textgrid, _check_words, [TEXTGRID_LONG, TEXTGRID_SHORT]),
    "facial": (read_facial, _check_facial, [_facial()]),
    "wav": (read_wav, _check_audio, [_wav("pcm16", 2), _wav("float32", 1), _wav("pcm16", 1)]),
    "sem": (read_sem, _check_sem, [_sem()]),
    "emo": (read_emo, _check_emo, [_emo()]),
}
MAGIC = {
    "bvh": [b"HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\n"],
    "textgrid": [b'File type = "ooTextFile"\nObject class = "TextGrid"\n', b"\xff\xfe"],
    "facial": [b'{"names": ["a"], "frames": [', b"{"],
    "wav": [b"RIFF\x24\x00\x00\x00WAVEfmt ", b"RIFF\xff\xff\xff\xffWAVEfmt \x10\x00\x00\x00"],
    "sem": [b"01_beat\t", b"habit "],
    "emo": [b"00_neutral,", b"0,1,"],
}


def test_every_reader_of_the_package_is_fuzzed():
    """A reader added to core_model.formats without a fuzz entry here fails this test."""
    public_readers = {name for name in formats.__all__ if name.startswith("read_")}
    fuzzed = {reader.__name__ for reader, _, _ in READERS.values()}
    assert fuzzed == public_readers


# --- mutations -----------------------------------------------------------------------------

WEIRD_NUMBERS = [
    b"nan",
    b"NaN",
    b"inf",
    b"-inf",
    b"Infinity",
    b"1e999",
    b"-1e999",
    b"1e-400",
    b"9" * 400,
    b"9" * 5000,
    b"-0",
    b"0x1f",
    b"1_000",
    b"+",
    b"-",
    b".",
    b"-.",
    b"1.2.3",
    b"1e",
    b"--1",
    b"18446744073709551617",
    b"-1",
    b"0",
    b"",
    b"\xd9\xa3",  # ARABIC-INDIC DIGIT THREE: a digit to str.isdigit, not to the formats
]
WEIRD_BYTES = [b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x00", b"\r", b"\x1c", b"\xef\xbb\xbf", b'"']
EXTREME_INTS = [0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF]


def _token_spans(data: bytes) -> list[tuple[int, int]]:
    spans, start = [], None
    for i, byte in enumerate(data + b" "):
        blank = byte in b" \t\r\n,"
        if start is None and not blank:
            start = i
        elif start is not None and blank:
            spans.append((start, i))
            start = None
    return spans


@st.composite
def mutation(draw, data: bytes) -> bytes:
    """One change of ``data`` that a damaged or hand-edited file might show."""
    kind = draw(
        st.sampled_from(
            [
                "flip",
                "truncate",
                "insert",
                "delete",
                "line_dup",
                "line_drop",
                "line_insert",
                "swap_tokens",
                "weird_number",
                "int_field",
                "empty",
            ]
        )
    )
    n = len(data)
    if kind == "empty" or n == 0:
        return b""
    if kind == "flip":
        i = draw(st.integers(0, n - 1))
        value = draw(st.integers(0, 255))
        return data[:i] + bytes([value]) + data[i + 1 :]
    if kind == "truncate":
        return data[: draw(st.integers(0, n - 1))]
    if kind == "insert":
        i = draw(st.integers(0, n))
        extra = draw(st.sampled_from(WEIRD_BYTES) | st.binary(min_size=1, max_size=8))
        return data[:i] + extra + data[i:]
    if kind == "delete":
        i = draw(st.integers(0, n - 1))
        j = draw(st.integers(i + 1, min(n, i + 64)))
        return data[:i] + data[j:]
    if kind == "int_field":
        # Binary headers: an absurd 16- or 32-bit count, size or rate at any offset.
        width = draw(st.sampled_from([2, 4]))
        if n < width:
            return data
        i = draw(st.integers(0, n - width))
        value = draw(st.sampled_from(EXTREME_INTS)) & (0xFFFF if width == 2 else 0xFFFFFFFF)
        return data[:i] + struct.pack("<H" if width == 2 else "<I", value) + data[i + width :]
    lines = data.split(b"\n")
    if kind in ("line_dup", "line_drop", "line_insert"):
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "line_dup":
            lines.insert(i, lines[i])
        elif kind == "line_drop":
            del lines[i]
        else:
            lines.insert(i, draw(st.sampled_from(WEIRD_NUMBERS + WEIRD_BYTES)))
        return b"\n".join(lines)
    spans = _token_spans(data)
    if not spans:
        return data
    if kind == "swap_tokens":
        if len(spans) < 2:
            return data
        a, b = sorted(draw(st.lists(st.sampled_from(spans), min_size=2, max_size=2, unique=True)))
        return (
            data[: a[0]] + data[b[0] : b[1]] + data[a[1] : b[0]] + data[a[0] : a[1]] + data[b[1] :]
        )
    # weird_number: a token (often a number, count or time) becomes an absurd one.
    a, b = draw(st.sampled_from(spans))
    return data[:a] + draw(st.sampled_from(WEIRD_NUMBERS)) + data[b:]


@st.composite
def mutated(draw, fixtures: list[bytes]) -> bytes:
    """A fixture with one to four mutations applied."""
    data = draw(st.sampled_from(fixtures))
    for _ in range(draw(st.integers(1, 4))):
        data = draw(mutation(data))
    return data


# --- the property --------------------------------------------------------------------------


@contextmanager
def _no_hang(seconds: int):
    def on_alarm(signum, frame):
        raise TimeoutError(f"the reader ran for more than {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """Return a folder for the fuzzed files (module-scoped: hypothesis reruns the test body)."""
    return tmp_path_factory.mktemp("fuzz")


def assert_reads_or_refuses(fmt: str, data: bytes, folder) -> None:
    """The reader of ``fmt`` returns a well-formed value for ``data`` or raises FormatError."""
    reader, check, _ = READERS[fmt]
    path = os.path.join(folder, f"fuzzed.{fmt}")
    with open(path, "wb") as fh:
        fh.write(data)
    try:
        with _no_hang(HANG_SECONDS):
            result = reader(path)
    except FormatError as err:
        assert err.path == path and path in str(err)
        assert err.reason and (err.line is None or err.line >= 1)
        return
    check(result)


FUZZ = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])


each_format = pytest.mark.parametrize("fmt", sorted(READERS))


def test_the_fixtures_read_cleanly(scratch):
    """The valid starting points read without error (so mutations start from real files)."""
    for fmt, (reader, check, fixtures) in READERS.items():
        for data in fixtures:
            path = scratch / f"clean.{fmt}"
            path.write_bytes(data)
            check(reader(path))


@each_format
@FUZZ
@given(data=st.data())
def test_mutated_files_read_or_raise_format_error(fmt, data, scratch):
    assert_reads_or_refuses(fmt, data.draw(mutated(READERS[fmt][2]), label="file"), scratch)


@each_format
@FUZZ
@given(blob=st.binary(max_size=1024), prefix=st.integers(0, 2))
def test_arbitrary_bytes_read_or_raise_format_error(fmt, blob, prefix, scratch):
    magic = [b""] + MAGIC[fmt]
    assert_reads_or_refuses(fmt, magic[min(prefix, len(magic) - 1)] + blob, scratch)


@each_format
@FUZZ
@given(text=st.text(max_size=300))
@example(text="")
@example(text="\n\n \t\n")
def test_arbitrary_text_reads_or_raises_format_error(fmt, text, scratch):
    assert_reads_or_refuses(fmt, text.encode("utf-8", "surrogatepass"), scratch)
