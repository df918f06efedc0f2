"""CaMN's data: a BEAT-layout folder -> cached per-take arrays at 15 fps -> training windows.

No torch here (the training module wraps :class:`WindowSet` in a torch Dataset).

A take ``<stem>`` is ``<stem>.bvh`` plus, each optional, ``<stem>.wav``, ``<stem>.TextGrid``,
``<stem>.json`` (facial), ``sem/<stem>.txt``, ``emo/<stem>.csv`` and the frame arrays
``<stem>.sem.npy`` / ``<stem>.emo.npy`` of a GestureLab label export (at 15 fps; they win over
the txt/csv). Per take, at 15 fps:

- pose: the 141 Euler dims of BEAT's 47 training joints (``rotation_channel_indices``), degrees,
  120 fps picked down with ``at_fps`` (nearest frame, as the FGD autoencoder);
- audio: 16 kHz mono float32; window i of 34 frames at stride 10 starts at sample
  floor(i * 10 * 16000 / 15) and has floor(34 * 16000 / 15) = 36266 samples;
- facial: 51 blendshapes, linearly interpolated at t = i / 15 from the file's own times
  (the ARKit order when the file has all 51 names, else the file's order less tongueOut);
- words, emotion, semantic score per frame by BEAT's first-row rule: frame i has time
  t = i / 15 (+ 30 s, or 300 s for conversations, in ``_b`` halves, whose TextGrid and label
  files cover the whole sequence); the first row with start <= t <= end gives the value;
  none -> silence (PAD) / neutral (0) / 0.0;
- speaker: parse_take_name's 1-based id - 1; stems that do not follow BEAT's naming share one id.

A missing file is filled with zeros (or PAD / neutral) and reported in the take's ``notes``.
The frame count is the shortest of pose, audio and facial. Parsed takes are cached as .npy files
(audio memory-mapped) under the cache folder, keyed by the source files' sizes and mtimes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import uuid
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core_model.camn.config import CamnConfig
from core_model.demo import ARKIT_BLENDSHAPES
from core_model.fgd.data import static_window_mask
from core_model.fgd.data import windows as pose_windows
from core_model.formats import (
    audio_resample,
    audio_to_mono,
    normalize_word,
    read_bvh,
    read_emo,
    read_facial,
    read_sem,
    read_textgrid,
    read_wav,
)
from core_model.metrics.motion import at_fps
from core_model.naming import parse_take_name
from core_model.skeleton import BEAT_TRAIN_JOINTS, has_joints, rotation_channel_indices

FPS = 15
SAMPLE_RATE = 16000
FACIAL_DIMS = 51
PAD, SOS, EOS, UNK = 0, 1, 2, 3
SPECIAL_TOKENS: tuple[str, ...] = ("<pad>", "<sos>", "<eos>", "<unk>")
# Bump when the cached arrays change meaning, so old caches are rebuilt.
CACHE_VERSION = 1
SPLITS: tuple[str, ...] = ("train", "val", "test")
_MIN_STD = 1e-6


# --- takes ---------------------------------------------------------------------------------


@dataclass
class TakeArrays:
    """One take at 15 fps: pose (T, 141) degrees, audio (N,) 16 kHz, facial (T, 51), labels."""

    stem: str
    pose: np.ndarray
    audio: np.ndarray
    facial: np.ndarray
    word_index: np.ndarray  # (T,) int32 index into ``words``, -1 for silence
    words: list[str]
    sem: np.ndarray  # (T,) float32
    emo: np.ndarray  # (T,) int64
    rotation_channels: list[list[str]]  # per training joint, its rotation channel names
    notes: list[str] = field(default_factory=list)

    @property
    def n_frames(self) -> int:
        """Return the number of 15 fps frames T."""
        return int(self.pose.shape[0])

    @property
    def speaker_id(self) -> int | None:
        """Return the 0-based BEAT speaker id, or None when the stem does not follow BEAT."""
        sid = parse_take_name(self.stem).speaker_id
        return None if sid is None else sid - 1


def take_files(folder: Path, stem: str) -> dict[str, Path]:
    """Return the existing source files of take ``stem`` in ``folder``, by kind."""
    candidates = {
        "bvh": folder / f"{stem}.bvh",
        "wav": folder / f"{stem}.wav",
        "textgrid": folder / f"{stem}.TextGrid",
        "facial": folder / f"{stem}.json",
        "sem": folder / "sem" / f"{stem}.txt",
        "emo": folder / "emo" / f"{stem}.csv",
        "sem_npy": folder / f"{stem}.sem.npy",
        "emo_npy": folder / f"{stem}.emo.npy",
        "manifest": folder / "manifest.json",
    }
    return {kind: path for kind, path in candidates.items() if path.is_file()}


def discover_stems(folder: str | Path) -> list[str]:
    """Return the stems of the takes (``<stem>.bvh`` files) directly in ``folder``, sorted."""
    root = Path(folder)
    if not root.is_dir():
        raise ValueError(f"{root}: not a folder")
    stems = sorted(p.stem for p in root.glob("*.bvh") if p.is_file())
    if not stems:
        raise ValueError(f"{root}: no .bvh takes found")
    return stems


def first_row_values(
    times: np.ndarray,
    rows: Sequence[tuple[float, float, float]],
    default: float,
    dtype: type | np.dtype,
) -> np.ndarray:
    """Return per-time values by BEAT's rule: the first (start, end, value) with start<=t<=end."""
    out = np.full(times.shape[0], default, dtype=dtype)
    # Filling from the last row to the first lets earlier rows overwrite later ones.
    for start, end, value in reversed(list(rows)):
        lo = np.searchsorted(times, start, side="left")
        hi = np.searchsorted(times, end, side="right")
        out[lo:hi] = value
    return out


def label_time_offset(stem: str) -> float:
    """Return the seconds added to frame times for labels of a ``_b`` half (30 or 300), else 0."""
    name = parse_take_name(stem)
    if name.half != "b" or name.recording_type is None:
        return 0.0
    return 300.0 if name.is_conversation else 30.0


def _source_key(files: dict[str, Path]) -> str:
    digest = hashlib.sha256(f"camn-cache/{CACHE_VERSION}/{FPS}/{SAMPLE_RATE}".encode())
    for kind in sorted(files):
        stat = files[kind].stat()
        digest.update(f"{kind}:{files[kind].name}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()[:20]


def load_take(folder: str | Path, stem: str, cache_dir: str | Path | None = None) -> TakeArrays:
    """Return take ``stem`` of ``folder`` as 15 fps arrays, from the cache when it is current."""
    folder = Path(folder)
    files = take_files(folder, stem)
    if "bvh" not in files:
        raise ValueError(f"{folder / (stem + '.bvh')}: no such take")
    if cache_dir is None:
        return _parse_take(folder, stem, files)
    entry = Path(cache_dir) / f"{stem}-{_source_key(files)}"
    if (entry / "meta.json").is_file():
        return _read_cached(entry, stem)
    take = _parse_take(folder, stem, files)
    _write_cached(entry, take)
    return take


def _parse_take(folder: Path, stem: str, files: dict[str, Path]) -> TakeArrays:
    notes: list[str] = []
    motion = read_bvh(files["bvh"])
    if not has_joints(motion.joint_names, BEAT_TRAIN_JOINTS):
        raise ValueError(
            f"{files['bvh']}: the skeleton lacks BEAT's 47 training joints (CaMN needs them)"
        )
    columns = rotation_channel_indices(motion, BEAT_TRAIN_JOINTS)
    pose = at_fps(motion, FPS).frames[:, columns].astype(np.float32)
    rotation_channels = [
        [c for c in motion.channels[motion.joint_index(j)] if c.endswith("rotation")]
        for j in BEAT_TRAIN_JOINTS
    ]
    n_frames = pose.shape[0]

    if "wav" in files:
        audio = audio_resample(audio_to_mono(read_wav(files["wav"])), SAMPLE_RATE).samples
        n_frames = min(n_frames, audio.shape[0] * FPS // SAMPLE_RATE)
    else:
        audio = np.zeros(0, dtype=np.float32)
        notes.append("no .wav file: audio zero-filled")

    if "facial" in files:
        facial = _facial_at_fps(files["facial"])
        n_frames = min(n_frames, facial.shape[0])
    else:
        facial = None
        notes.append("no facial .json file: face zero-filled")

    times = np.arange(n_frames, dtype=np.float64) / FPS
    label_times = times + label_time_offset(stem)
    if "textgrid" in files:
        words, word_index = _words_per_frame(files["textgrid"], label_times)
    else:
        words, word_index = [], np.full(n_frames, -1, dtype=np.int32)
        notes.append("no .TextGrid file: every frame is silence")

    export_fps = _export_fps(files)
    sem = _frame_array(files, "sem_npy", n_frames, np.float32, export_fps, notes)
    if sem is None:
        if "sem" in files:
            rows = [(r.start, r.end, r.score) for r in read_sem(files["sem"])]
            sem = first_row_values(label_times, rows, 0.0, np.float32)
        else:
            sem = np.zeros(n_frames, dtype=np.float32)
            notes.append("no sem/ file: semantic scores are 0")
    emo = _frame_array(files, "emo_npy", n_frames, np.int64, export_fps, notes)
    if emo is None:
        if "emo" in files:
            rows = [(r.start, r.end, r.class_id) for r in read_emo(files["emo"])]
            emo = first_row_values(label_times, rows, 0, np.int64)
        else:
            emo = np.zeros(n_frames, dtype=np.int64)
            notes.append("no emo/ file: emotion is neutral")

    need = _samples_for(n_frames)
    if audio.shape[0] < need:
        audio = np.concatenate([audio, np.zeros(need - audio.shape[0], dtype=np.float32)])
    return TakeArrays(
        stem=stem,
        pose=np.ascontiguousarray(pose[:n_frames]),
        audio=np.ascontiguousarray(audio[:need], dtype=np.float32),
        facial=(
            np.zeros((n_frames, FACIAL_DIMS), dtype=np.float32)
            if facial is None
            else np.ascontiguousarray(facial[:n_frames])
        ),
        word_index=word_index,
        words=words,
        sem=sem,
        emo=emo,
        rotation_channels=rotation_channels,
        notes=notes,
    )


def _samples_for(n_frames: int) -> int:
    return n_frames * SAMPLE_RATE // FPS


def _facial_at_fps(path: Path) -> np.ndarray:
    facial = read_facial(path)
    names = facial.names
    if set(ARKIT_BLENDSHAPES) <= set(names):
        columns = [names.index(n) for n in ARKIT_BLENDSHAPES]
    else:
        columns = [i for i, n in enumerate(names) if n.lower() != "tongueout"][:FACIAL_DIMS]
    weights = facial.weights[:, columns]
    if weights.shape[1] < FACIAL_DIMS:
        pad = np.zeros((weights.shape[0], FACIAL_DIMS - weights.shape[1]), dtype=np.float32)
        weights = np.concatenate([weights, pad], axis=1)
    if facial.n_frames == 0:
        return np.zeros((0, FACIAL_DIMS), dtype=np.float32)
    relative = facial.times - facial.times[0]
    n_out = int(math.floor(facial.duration * FPS + 1e-6))
    t = np.arange(n_out, dtype=np.float64) / FPS
    out = np.empty((n_out, FACIAL_DIMS), dtype=np.float32)
    for k in range(FACIAL_DIMS):
        out[:, k] = np.interp(t, relative, weights[:, k])
    return out


def _words_per_frame(path: Path, times: np.ndarray) -> tuple[list[str], np.ndarray]:
    entries = read_textgrid(path)
    words: list[str] = []
    index: dict[str, int] = {}
    rows = []
    for w in entries:
        text = normalize_word(w.text)
        if not text:
            continue
        if text not in index:
            index[text] = len(words)
            words.append(text)
        rows.append((w.start, w.end, index[text]))
    return words, first_row_values(times, rows, -1, np.int32)


def _export_fps(files: dict[str, Path]) -> float | None:
    if "manifest" not in files:
        return None
    try:
        return float(json.loads(files["manifest"].read_text(encoding="utf-8"))["fps"])
    except (ValueError, KeyError, TypeError):
        return None


def _frame_array(
    files: dict[str, Path],
    kind: str,
    n_frames: int,
    dtype: type,
    export_fps: float | None,
    notes: list[str],
) -> np.ndarray | None:
    if kind not in files:
        return None
    if export_fps is not None and abs(export_fps - FPS) > 1e-6:
        notes.append(f"{files[kind].name} is at {export_fps:g} fps, not {FPS}: using the txt/csv")
        return None
    values = np.load(files[kind]).reshape(-1)
    if values.shape[0] != n_frames:
        notes.append(f"{files[kind].name} has {values.shape[0]} frames, the take {n_frames}")
    out = np.zeros(n_frames, dtype=dtype)
    n = min(n_frames, values.shape[0])
    out[:n] = values[:n]
    return out


_ARRAYS = ("pose", "audio", "facial", "word_index", "sem", "emo")


def _write_cached(entry: Path, take: TakeArrays) -> None:
    # Written to a private folder and renamed, so concurrent builders (DDP ranks) never see
    # half an entry; the loser of a rename race just drops its copy.
    entry.parent.mkdir(parents=True, exist_ok=True)
    work = entry.parent / f".{entry.name}.{uuid.uuid4().hex[:8]}"
    work.mkdir()
    try:
        for name in _ARRAYS:
            np.save(work / f"{name}.npy", getattr(take, name))
        meta = {
            "stem": take.stem,
            "words": take.words,
            "rotation_channels": take.rotation_channels,
            "notes": take.notes,
        }
        (work / "meta.json").write_text(json.dumps(meta), encoding="utf-8")
        os.replace(work, entry)
    except OSError:
        if not (entry / "meta.json").is_file():
            raise
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _read_cached(entry: Path, stem: str) -> TakeArrays:
    meta = json.loads((entry / "meta.json").read_text(encoding="utf-8"))
    arrays = {
        name: np.load(entry / f"{name}.npy", mmap_mode="r" if name == "audio" else None)
        for name in _ARRAYS
    }
    return TakeArrays(
        stem=stem,
        words=list(meta["words"]),
        rotation_channels=[list(c) for c in meta["rotation_channels"]],
        notes=list(meta["notes"]),
        **arrays,
    )


# --- splits --------------------------------------------------------------------------------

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


# --- vocabulary, speakers, statistics -------------------------------------------------------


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


@dataclass
class Normalisation:
    """Per-dim pose mean and std of the training frames (constant dims get std 1)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, takes: Sequence[TakeArrays]) -> Normalisation:
        """Return the statistics of every frame of ``takes``."""
        if not takes:
            raise ValueError("no training takes to compute normalisation statistics from")
        frames = np.concatenate([t.pose for t in takes]).astype(np.float64)
        std = frames.std(axis=0)
        return cls(frames.mean(axis=0), np.where(std < _MIN_STD, 1.0, std))

    def apply(self, pose: np.ndarray) -> np.ndarray:
        """Return (..., 141) degrees normalised, float32."""
        return ((pose - self.mean) / self.std).astype(np.float32)

    def invert(self, pose: np.ndarray) -> np.ndarray:
        """Return (..., 141) normalised poses in degrees, float64."""
        return np.asarray(pose, dtype=np.float64) * self.std + self.mean


# --- windows -------------------------------------------------------------------------------


def window_starts(n_frames: int, window: int, stride: int) -> list[int]:
    """Return the first frames of the floor((T - window) / stride) + 1 windows of a take."""
    if n_frames < window:
        return []
    return list(range(0, n_frames - window + 1, stride))


class WindowSet:
    """34-frame windows of some takes, as NumPy arrays ready for the model.

    With ``drop_static`` the config's static filter drops windows (mean |raw pose - centre|
    below ``static_window_deg``; the ``reference`` rule's centre is ``normalisation.mean``,
    the training split's mean pose).
    """

    def __init__(
        self,
        takes: Sequence[TakeArrays],
        config: CamnConfig,
        vocabulary: Vocabulary,
        speakers: SpeakerMap,
        normalisation: Normalisation,
        *,
        drop_static: bool,
    ) -> None:
        self.config = config
        self.takes = list(takes)
        self.normalisation = normalisation
        self.pose = [normalisation.apply(t.pose) for t in self.takes]
        self.words = [vocabulary.frame_ids(t) for t in self.takes]
        self.speaker = [speakers.id(t.stem) for t in self.takes]
        self.static_filter = config.static_filter if drop_static else "none"
        self.index: list[tuple[int, int]] = []
        self.dropped = 0
        for k, take in enumerate(self.takes):
            starts = np.array(window_starts(take.n_frames, config.window, config.stride))
            static = static_window_mask(
                pose_windows(take.pose, config.window, config.stride),
                rule=self.static_filter,
                mean_pose=normalisation.mean,
                threshold=config.static_window_deg,
            )
            self.dropped += int(static.sum())
            self.index += [(k, int(start)) for start in starts[~static]]

    def __len__(self) -> int:
        return len(self.index)

    def audio_start(self, start_frame: int) -> int:
        """Return the first audio sample of the window starting at ``start_frame``."""
        return start_frame * self.config.sample_rate // self.config.fps

    def __getitem__(self, i: int) -> dict[str, np.ndarray]:
        k, start = self.index[i]
        take, w = self.takes[k], self.config.window
        frames = slice(start, start + w)
        a = self.audio_start(start)
        # A copy: the cached audio is a read-only memory map.
        audio = np.array(take.audio[a : a + self.config.audio_samples], dtype=np.float32)
        if audio.shape[0] < self.config.audio_samples:
            audio = np.pad(audio, (0, self.config.audio_samples - audio.shape[0]))
        return {
            "pose": self.pose[k][frames],
            "audio": audio,
            "facial": np.asarray(take.facial[frames], dtype=np.float32),
            "words": self.words[k][frames],
            "speaker": np.int64(self.speaker[k]),
            "emotion": np.asarray(take.emo[frames], dtype=np.int64),
            "sem": np.asarray(take.sem[frames], dtype=np.float32),
        }


@dataclass
class CamnData:
    """The takes of a folder with their split, vocabulary, speakers and training statistics."""

    folder: Path
    takes: dict[str, TakeArrays]
    split: Split
    vocabulary: Vocabulary
    speakers: SpeakerMap
    normalisation: Normalisation

    @classmethod
    def build(
        cls,
        folder: str | Path,
        *,
        cache_dir: str | Path | None = None,
        split: Split | None = None,
        vocabulary: Vocabulary | None = None,
        base_vocabulary: Vocabulary | None = None,
        normalisation: Normalisation | None = None,
        speakers: SpeakerMap | None = None,
        log: Callable[[str], None] | None = None,
    ) -> CamnData:
        """Return the folder's data; vocabulary and statistics from the training split only.

        Pass ``vocabulary``/``normalisation``/``split`` to reuse a run's (resume, generation);
        ``base_vocabulary`` extends an earlier run's vocabulary with new training words.
        """
        folder = Path(folder)
        stems = discover_stems(folder)
        takes = {stem: load_take(folder, stem, cache_dir) for stem in stems}
        if log is not None:
            for take in takes.values():
                for note in take.notes:
                    log(f"{take.stem}: {note}")
        if split is None:
            split = split_takes(stems)
        else:
            missing = [s for s in (*split.train, *split.val, *split.test) if s not in takes]
            if missing:
                raise ValueError(f"{folder}: takes of the saved split are missing: {missing[:5]}")
        train = [takes[s] for s in split.train]
        if vocabulary is None:
            vocabulary = Vocabulary.from_takes(train, base=base_vocabulary)
        if normalisation is None:
            normalisation = Normalisation.fit(train)
        if speakers is None:
            speakers = SpeakerMap.for_stems(stems)
        return cls(folder, takes, split, vocabulary, speakers, normalisation)

    def windows(self, split: str, config: CamnConfig, *, drop_static: bool = True) -> WindowSet:
        """Return the windows of ``split``, less the static ones unless ``drop_static`` is False."""
        takes = [self.takes[s] for s in self.split.stems(split)]
        return WindowSet(
            takes,
            config,
            self.vocabulary,
            self.speakers,
            self.normalisation,
            drop_static=drop_static,
        )
