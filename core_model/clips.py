"""Building study clips from BEAT takes (no Django): windows, baselines, playback data, metrics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from core_model.formats import BEAT_LABEL_FPS, Audio, BvhMotion, audio_to_mono
from core_model.metrics.service import take_metrics

MIN_CLIP_SECONDS = 0.5
MAX_CLIP_SECONDS = 120.0
DEFAULT_NOISE_DEGREES = 5.0


class ClipError(ValueError):
    """A clip that cannot be built from these inputs; the message says why."""


def window_check(start: float, end: float, duration: float) -> None:
    """Raise ClipError unless [start, end) is a usable window of a take lasting `duration` s."""
    if not (math.isfinite(start) and math.isfinite(end)):
        raise ClipError("the window's start and end must be numbers")
    if start < 0 or end > duration + 1e-6:
        raise ClipError(f"the window {start:g}–{end:g} s lies outside the take (0–{duration:g} s)")
    length = end - start
    if not MIN_CLIP_SECONDS <= length <= MAX_CLIP_SECONDS:
        raise ClipError(
            f"a clip lasts {MIN_CLIP_SECONDS:g}–{MAX_CLIP_SECONDS:g} s, this one {length:g} s"
        )


def segment_key(stem: str, start: float, end: float) -> str:
    """Return the key naming a speech segment: take stem and window in milliseconds."""
    return f"{stem}@{round(start * 1000)}-{round(end * 1000)}"


def frame_span(start: float, end: float, rate: float) -> tuple[int, int]:
    """Return the first and one-past-last sample of [start, end) at `rate` (halves round up),
    so a window has the same length wherever it starts."""
    first = math.floor(start * rate + 0.5 + 1e-9)
    return first, first + math.floor((end - start) * rate + 0.5 + 1e-9)


def motion_window(motion: BvhMotion, start: float, end: float) -> BvhMotion:
    """Return the frames of `motion` from `start` (inclusive) to `end` (exclusive), in seconds."""
    first, last = frame_span(start, end, motion.fps)
    last = min(motion.n_frames, last)
    if last - first < 2:
        raise ClipError(f"the window {start:g}–{end:g} s holds fewer than 2 motion frames")
    return dataclasses.replace(motion, frames=motion.frames[first:last].copy())


def motion_fit(motion: BvhMotion, n_frames: int, fps: float) -> BvhMotion:
    """Return `motion` at `fps` and exactly `n_frames` long (nearest frames; last frame held)."""
    index = np.minimum(
        np.rint(np.arange(n_frames) / fps * motion.fps).astype(np.int64), motion.n_frames - 1
    )
    return dataclasses.replace(motion, frames=motion.frames[index], frame_time=1.0 / fps)


def skeletons_match(a: BvhMotion, b: BvhMotion) -> bool:
    """Return whether two motions share joint names, hierarchy and channel layout."""
    return (
        a.joint_names == b.joint_names
        and np.array_equal(a.parents, b.parents)
        and a.channels == b.channels
    )


def _rotation_columns(motion: BvhMotion) -> np.ndarray:
    columns = []
    for start, channels in zip(motion.channel_start, motion.channels, strict=True):
        columns.extend(
            int(start) + k for k, name in enumerate(channels) if name.endswith("rotation")
        )
    return np.asarray(columns, dtype=np.int64)


def noisy_motion(motion: BvhMotion, *, sigma: float, seed: int) -> BvhMotion:
    """Return `motion` with Gaussian noise of `sigma` degrees added to every rotation channel."""
    if not (math.isfinite(sigma) and sigma > 0):
        raise ClipError(f"the noise's sigma must be > 0 degrees, got {sigma!r}")
    frames = motion.frames.copy()
    columns = _rotation_columns(motion)
    rng = np.random.default_rng(seed)
    frames[:, columns] += rng.normal(0.0, sigma, size=(frames.shape[0], columns.size))
    return dataclasses.replace(motion, frames=frames)


def mean_pose_motion(window: BvhMotion, whole: BvhMotion) -> BvhMotion:
    """Return `window` with every frame replaced by the mean pose of the whole take."""
    mean = whole.frames.mean(axis=0)
    return dataclasses.replace(window, frames=np.broadcast_to(mean, window.frames.shape).copy())


def audio_window(audio: Audio, start: float, end: float) -> Audio:
    """Return the samples of `audio` from `start` to `end` seconds (mono-mixed)."""
    mono = audio_to_mono(audio)
    first, last = frame_span(start, end, mono.sample_rate)
    last = min(mono.samples.shape[0], last)
    if last <= first:
        raise ClipError(f"the take's audio holds nothing between {start:g} and {end:g} s")
    return Audio(mono.samples[first:last].copy(), mono.sample_rate)


def semantic_window(scores: np.ndarray, start: float, end: float, fps: float = BEAT_LABEL_FPS):
    """Return the fused per-frame semantic scores (at `fps`) that fall inside the window."""
    first, last = frame_span(start, end, fps)
    window = np.zeros(max(0, last - first), dtype=np.float64)
    available = np.asarray(scores, dtype=np.float64)[first:last]
    window[: available.size] = available
    return window


def clip_metrics(
    clip: BvhMotion, target: BvhMotion, audio: Audio, semantic: np.ndarray
) -> dict[str, float | int | str | None]:
    """Return SRGR, PCK, L1 diversity and BeatAlign of a clip against the ground-truth window.

    A skeleton the metrics cannot read (not BEAT's 47 joints, other Euler orders) gives a dict
    holding only "error", so the clip can still be rated.
    """
    try:
        return take_metrics(clip, target, audio.samples, audio.sample_rate, semantic)
    except (ValueError, KeyError) as error:
        return {"error": str(error)}
