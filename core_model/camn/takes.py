"""CaMN's takes: a BEAT-layout folder's take -> arrays at 15 fps, cached per take.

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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core_model.demo import ARKIT_BLENDSHAPES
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
# Bump when the cached arrays change meaning, so old caches are rebuilt.
CACHE_VERSION = 1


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
