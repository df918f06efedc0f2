"""Finding and validating BEAT takes on disk before anything is written (no database access)."""

from __future__ import annotations

import hashlib
import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.errors import DomainError
from core_model.formats import (
    BEAT_LABEL_FPS,
    FormatError,
    read_bvh,
    read_emo,
    read_facial,
    read_sem,
    read_textgrid,
    read_wav,
)
from core_model.formats.labels import EmoRow, SemRow
from core_model.formats.textgrid import Word
from core_model.naming import TakeName, parse_take_name
from core_model.playback import playback_data
from core_model.skeleton import BEAT_TRAIN_JOINTS, has_joints

# Waveform peaks per second sent to the timeline instead of the audio samples.
PEAKS_PER_SECOND = 100
# Modalities of one take may differ by this much before the importer warns.
DURATION_TOLERANCE_S = 1.0

_MEDIA_SUFFIXES = {
    ".bvh": "bvh",
    ".wav": "wav",
    ".textgrid": "textgrid",
    ".json": "facial",
    ".mp4": "video",
    ".webm": "video",
    ".mov": "video",
    ".m4v": "video",
}
_LABEL_FOLDERS = {"sem": (".txt", "sem"), "emo": (".csv", "emo")}
REQUIRED_KINDS = ("bvh", "wav", "textgrid")
MEDIA_KINDS = ("bvh", "wav", "textgrid", "facial", "video")


class TakeError(DomainError):
    """A take that cannot be imported; the message names the file, line and reason."""

    status = 400

    def __init__(self, message: str = "") -> None:
        super().__init__("take", message)


@dataclass
class TakeSource:
    stem: str
    files: dict[str, Path] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


@dataclass
class PreparedTake:
    """Everything the database write needs, parsed and checked."""

    source: TakeSource
    name: TakeName
    content_hash: str
    file_hashes: dict[str, str]
    duration: float
    fps: float
    frame_count: int
    joint_count: int
    has_beat_skeleton: bool
    audio_sample_rate: int
    words: list[Word]
    sem_rows: list[SemRow] | None
    emo_rows: list[EmoRow] | None
    warnings: list[str]
    playback_motion: bytes
    playback_skeleton: bytes
    peaks: bytes


def _is_hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") or part == "__MACOSX" for part in path.relative_to(root).parts)


def takes_discover(root: Path) -> list[TakeSource]:
    """Return the takes found under root (recursively), each with its files and any problems."""
    root = Path(root)
    if not root.is_dir():
        raise TakeError(f"{root}: not a folder")
    media: dict[str, dict[str, list[Path]]] = defaultdict(lambda: defaultdict(list))
    labels: dict[str, dict[Path, Path]] = {"sem": {}, "emo": {}}
    for path in sorted(root.rglob("*")):
        if not path.is_file() or _is_hidden(path, root):
            continue
        folder = path.parent.name.lower()
        suffix = path.suffix.lower()
        if folder in _LABEL_FOLDERS and suffix == _LABEL_FOLDERS[folder][0]:
            labels[folder][path] = path
            continue
        kind = _MEDIA_SUFFIXES.get(suffix)
        if kind is not None:
            media[path.stem][kind].append(path)

    sources = []
    for stem in sorted(media):
        source = TakeSource(stem=stem)
        for kind, paths in sorted(media[stem].items()):
            if len(paths) > 1:
                listed = ", ".join(str(p.relative_to(root)) for p in paths)
                source.problems.append(f"{stem}: several {kind} files share this stem: {listed}")
            else:
                source.files[kind] = paths[0]
        missing = [kind for kind in REQUIRED_KINDS if kind not in media[stem]]
        if missing:
            present = ", ".join(sorted(media[stem])) or "nothing"
            source.problems.append(
                f"{stem}: missing {' and '.join('.' + k for k in missing)} "
                f"(a take needs BVH + WAV + TextGrid; found {present})"
            )
        if "bvh" in source.files:
            take_dir = source.files["bvh"].parent
            for folder, (suffix, kind) in _LABEL_FOLDERS.items():
                found = _nearest_label_file(take_dir, root, folder, stem + suffix)
                if found is not None:
                    source.files[kind] = found
        sources.append(source)
    return sources


def _nearest_label_file(take_dir: Path, root: Path, folder: str, filename: str) -> Path | None:
    # BEAT keeps sem/ and emo/ beside the takes or higher up (per-speaker folders).
    directory = take_dir
    while True:
        candidate = directory / folder / filename
        if candidate.is_file():
            return candidate
        if directory == root or root not in directory.parents:
            return None
        directory = directory.parent


def file_sha256(path: Path) -> str:
    """Return the SHA-256 hex digest of a file, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def take_source_hashes(source: TakeSource) -> tuple[str, dict[str, str]]:
    """Return the take's content hash (over its media) and the SHA-256 of each of its files."""
    file_hashes = {kind: file_sha256(path) for kind, path in sorted(source.files.items())}
    combined = hashlib.sha256()
    # Label files are not part of the take's identity: the same recording with or without
    # sem/emo files beside it is the same take.
    for kind, digest in sorted(file_hashes.items()):
        if kind in MEDIA_KINDS:
            combined.update(f"{kind}:{digest}\n".encode())
    return combined.hexdigest(), file_hashes


def take_prepare(
    source: TakeSource, *, hashes: tuple[str, dict[str, str]] | None = None
) -> PreparedTake:
    """Return the take parsed and checked completely; raise TakeError naming file, line and reason."""
    if source.problems:
        raise TakeError("; ".join(source.problems))
    content_hash, file_hashes = hashes or take_source_hashes(source)
    try:
        motion = read_bvh(source.files["bvh"])
        audio = read_wav(source.files["wav"])
        words = read_textgrid(source.files["textgrid"])
        facial = read_facial(source.files["facial"]) if "facial" in source.files else None
        sem_rows = read_sem(source.files["sem"]) if "sem" in source.files else None
        emo_rows = read_emo(source.files["emo"]) if "emo" in source.files else None
    except FormatError as error:
        raise TakeError(str(error)) from error

    if motion.n_frames < 2:
        raise TakeError(f"{source.files['bvh']}: the motion has {motion.n_frames} frame(s)")
    durations = {"motion": motion.n_frames * motion.frame_time, "audio": audio.duration}
    if facial is not None:
        durations["facial"] = facial.duration
    duration = min(durations.values())
    warnings = []
    if max(durations.values()) - duration > DURATION_TOLERANCE_S:
        listed = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in durations.items())
        warnings.append(
            f"modality durations differ by more than 1 s ({listed}); using {duration:.2f} s"
        )
    if duration < 1 / BEAT_LABEL_FPS:
        listed = ", ".join(f"{name} {seconds:.3g} s" for name, seconds in durations.items())
        raise TakeError(
            f"{source.stem}: the take lasts {duration:.3g} s ({listed}), shorter than one "
            f"label frame (1/{BEAT_LABEL_FPS:g} s)"
        )

    kept_words = [w for w in words if w.start < duration]
    if len(kept_words) < len(words):
        warnings.append(f"{len(words) - len(kept_words)} word(s) after the end of the take dropped")
    kept_words = [
        w if w.end <= duration else Word(start=w.start, end=duration, text=w.text)
        for w in kept_words
    ]
    if not kept_words:
        warnings.append("the transcript has no words")

    playback_motion, playback_skeleton = playback_data(motion, duration)
    peaks = waveform_peaks(audio.samples, audio.sample_rate, duration=duration)
    return PreparedTake(
        source=source,
        name=parse_take_name(source.stem),
        content_hash=content_hash,
        file_hashes=file_hashes,
        duration=round(duration, 6),
        fps=motion.fps,
        frame_count=motion.n_frames,
        joint_count=len(motion.joint_names),
        has_beat_skeleton=has_joints(motion.joint_names, BEAT_TRAIN_JOINTS),
        audio_sample_rate=audio.sample_rate,
        words=kept_words,
        sem_rows=sem_rows,
        emo_rows=emo_rows,
        warnings=warnings,
        playback_motion=playback_motion,
        playback_skeleton=playback_skeleton,
        peaks=peaks,
    )


def waveform_peaks(samples: np.ndarray, sample_rate: int, *, duration: float) -> bytes:
    """Return JSON of (min, max) pairs per 1/100 s of the (mono-mixed) audio, for the timeline."""
    mono = samples.mean(axis=1) if samples.ndim == 2 else samples
    mono = mono[: int(round(duration * sample_rate))]
    count = max(1, math.ceil(len(mono) * PEAKS_PER_SECOND / sample_rate))
    edges = np.minimum((np.arange(count) * sample_rate) // PEAKS_PER_SECOND, max(len(mono) - 1, 0))
    if len(mono) == 0:
        mono = np.zeros(1, dtype=np.float32)
    lows = np.minimum.reduceat(mono, edges)
    highs = np.maximum.reduceat(mono, edges)
    pairs = np.round(np.stack([lows, highs], axis=1).astype(np.float64), 3).tolist()
    document = {"sample_rate": PEAKS_PER_SECOND, "duration": duration, "peaks": pairs}
    return json.dumps(document, separators=(",", ":")).encode()
