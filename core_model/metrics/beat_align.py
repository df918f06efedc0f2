"""BeatAlign: how close motion beats (joint-speed minima) fall to audio beats (speech onsets).

    BeatAlign = (1 / |B_m|) * sum over motion beats m of exp(-d(m)^2 / (2 sigma^2)),

d(m) the distance in seconds from m to the nearest audio beat, sigma = 0.3 s: AIST++'s Beat
Align Score, the definition the BEAT paper cites (``over="motion"``, the default).
``over="audio"`` averages over the audio beats instead, d(b) to the nearest motion beat: what
the BEAT reference code computes; it rewards jittery motion (many speed minima put one near
every audio beat). Audio beats are onsets backtracked to the preceding RMS minimum
(core_model.metrics.onsets), motion beats the strict local minima (scipy argrelextrema, order 2)
of joint speed. ``compat="beat2022"`` reproduces the BEAT reference code, quirks included
(docs/metrics.md lists them), to compare with published numbers.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import argrelextrema

from core_model.metrics import onsets
from core_model.metrics._checks import check_finite, float_array

SIGMA_S = 0.3
MINIMA_ORDER = 2
# The reference evaluates [10 s, 500 s) of each test take and converts onset frames to seconds
# at librosa's default rate although the audio is 16 kHz.
BEAT2022_WINDOW_S = (10, 500)
BEAT2022_FRAME_SR = 22050
# Frame dims 36:39 of the 141-dim vector (meant as the right forearm of a 228-channel row).
BEAT2022_DIMS = slice(36, 39)


def beat_align(
    audio: ArrayLike,
    sr: int,
    motion: ArrayLike,
    fps: float,
    *,
    sigma: float = SIGMA_S,
    over: Literal["motion", "audio"] | None = None,
    compat: Literal["beat2022"] | None = None,
    t_start: float | None = None,
    t_end: float | None = None,
) -> float:
    """Return the BeatAlign score in [0, 1] (NaN when the audio has no beat in the window).

    ``over`` names the beats averaged: the motion beats by default (the cited definition), the
    audio beats with ``over="audio"`` and under ``compat="beat2022"`` (which allows no other).
    The window [t_start, t_end] (default: the overlap of audio and motion) restricts the
    averaged beats; every beat of the other kind stays a candidate for the nearest one. No audio
    beat in the window gives NaN (nothing to align to); no motion beat gives 0 (a frozen pose).
    """
    if not np.isfinite(sigma) or sigma <= 0:
        raise ValueError(f"sigma must be positive, got {sigma!r}")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    if compat is None:
        over = _check_over("motion" if over is None else over)
        signal = onsets.to_mono(audio)
        beats_audio = _audio_beats(signal, _check_sr(sr))
        frames = _motion_frames(motion)
        beats_motion = motion_beats(frames, fps)
        duration = min(signal.shape[0] / sr, frames.shape[0] / fps)
        start = 0.0 if t_start is None else float(t_start)
        end = duration if t_end is None else min(float(t_end), duration)
        audio_in_window = beats_audio[(beats_audio >= start) & (beats_audio <= end)]
        if audio_in_window.size == 0:
            return float("nan")
        # A beat just outside the window may be the nearest one: candidates are not cut.
        if over == "audio":
            beats_audio = audio_in_window
        else:
            beats_motion = beats_motion[(beats_motion >= start) & (beats_motion <= end)]
    elif compat == "beat2022":
        if over not in (None, "audio"):
            raise ValueError(f"compat='beat2022' averages over audio beats, got over={over!r}")
        over = "audio"
        start_s, end_s = BEAT2022_WINDOW_S
        if t_start is not None or t_end is not None:
            start_s = start_s if t_start is None else int(t_start)
            end_s = end_s if t_end is None else int(t_end)
        beats_audio = _beat2022_audio_beats(audio, sr, start_s, end_s)
        beats_motion = _beat2022_motion_beats(motion, fps, start_s, end_s)
    else:
        raise ValueError(f"compat must be None or 'beat2022', got {compat!r}")
    return alignment_score(beats_audio, beats_motion, sigma=sigma, over=over)


def alignment_score(
    audio_times: ArrayLike,
    motion_times: ArrayLike,
    *,
    sigma: float,
    over: Literal["motion", "audio"] = "motion",
) -> float:
    """Return the mean over the ``over`` beats of exp(-d^2 / 2 sigma^2), d to the nearest other.

    NaN without audio beats (nothing to align to), 0 with audio beats but no motion beat.
    """
    over = _check_over(over)
    audio_times = np.asarray(audio_times, dtype=np.float64).reshape(-1)
    motion_times = np.asarray(motion_times, dtype=np.float64).reshape(-1)
    if audio_times.size == 0:
        return float("nan")
    if motion_times.size == 0:
        return 0.0
    averaged, candidates = (
        (motion_times, audio_times) if over == "motion" else (audio_times, motion_times)
    )
    nearest = _nearest_distance(averaged, np.sort(candidates))
    return float(np.exp(-(nearest**2) / (2.0 * sigma**2)).mean())


def _nearest_distance(points: np.ndarray, sorted_candidates: np.ndarray) -> np.ndarray:
    """Return, per point, the distance to the nearest of the (non-empty, sorted) candidates."""
    after = np.searchsorted(sorted_candidates, points)
    last = sorted_candidates.size - 1
    return np.minimum(
        np.abs(points - sorted_candidates[np.clip(after - 1, 0, last)]),
        np.abs(points - sorted_candidates[np.clip(after, 0, last)]),
    )


def _check_over(over: str) -> str:
    if over not in ("motion", "audio"):
        raise ValueError(f"over must be 'motion' or 'audio', got {over!r}")
    return over


def audio_beats(audio: ArrayLike, sr: int) -> np.ndarray:
    """Return the audio beat times in seconds: onsets backtracked to the preceding RMS minimum."""
    return _audio_beats(onsets.to_mono(audio), _check_sr(sr))


def _audio_beats(signal: np.ndarray, sr: int) -> np.ndarray:
    signal = onsets.resample(signal, sr)
    if signal.size == 0:
        return np.zeros(0)
    analysis = onsets.analyse(signal, onsets.ANALYSIS_SR)
    raw = onsets.pick_peaks(analysis.envelope, onsets.PeakPicking.rounded(onsets.ANALYSIS_SR))
    # Several onsets inside one energy rise backtrack to the same minimum: one beat, not many.
    frames = np.unique(onsets.backtrack(raw, analysis.rms))
    return frames * (analysis.hop / analysis.sr)


def motion_beats(motion: ArrayLike, fps: float) -> np.ndarray:
    """Return the motion beat times in seconds: strict local minima of the mean joint speed."""
    frames = _motion_frames(motion)
    if frames.shape[0] < 2:
        return np.zeros(0)
    # Central differences put the speed sample at the frame's own time, t / fps.
    velocity = np.gradient(frames, axis=0)
    speed = np.linalg.norm(velocity, axis=2).mean(axis=1)
    return argrelextrema(speed, np.less, order=MINIMA_ORDER)[0] / fps


def _motion_frames(motion: ArrayLike) -> np.ndarray:
    """Return motion as (T, J, C): (T, J, C) as is, (T, D) as D/3 joints of 3 (else 1 of D)."""
    frames = float_array(motion, "motion")
    if frames.ndim == 2:
        width = frames.shape[1]
        frames = frames.reshape(frames.shape[0], -1, 3 if width % 3 == 0 else width)
    if frames.ndim != 3 or frames.shape[1] == 0 or frames.shape[2] == 0:
        raise ValueError(f"motion has shape {frames.shape}; expected (T, J, C) or (T, D)")
    check_finite(frames, "motion")
    return frames


def _check_sr(sr: int) -> int:
    if int(sr) != sr or sr <= 0:
        raise ValueError(f"sr must be a positive integer, got {sr!r}")
    return int(sr)


def _beat2022_audio_beats(audio: ArrayLike, sr: int, start_s: int, end_s: int) -> np.ndarray:
    """Audio beats as the reference computes them (window cut first, times at 22050 Hz)."""
    rate = onsets.ANALYSIS_SR
    signal = onsets.resample(onsets.to_mono(audio), _check_sr(sr), rate)
    cut = signal[start_s * rate : end_s * rate]
    if cut.size == 0:
        return np.zeros(0)
    analysis = onsets.analyse(cut, rate)
    # onset_detect was called without sr, so its peak-picking windows are those of 22050 Hz.
    raw = onsets.pick_peaks(analysis.envelope, onsets.PeakPicking.librosa_defaults(22050))
    frames = onsets.backtrack(raw, analysis.rms)
    return frames * (analysis.hop / BEAT2022_FRAME_SR)


def _beat2022_motion_beats(motion: ArrayLike, fps: float, start_s: int, end_s: int) -> np.ndarray:
    """Motion beats as the reference computes them from frame dims 36:39, window-relative."""
    frames = float_array(motion, "motion")
    if frames.ndim == 3:
        frames = frames.reshape(frames.shape[0], -1)
    if frames.ndim != 2 or frames.shape[1] < BEAT2022_DIMS.stop:
        raise ValueError(
            f"motion has shape {frames.shape}; compat='beat2022' needs (T, 141) Euler frames "
            "in BEAT's training order (or (T, 47, 3))"
        )
    check_finite(frames, "motion")
    stream = frames[:, BEAT2022_DIMS]
    speed = np.linalg.norm(stream[1:] - stream[:-1], axis=1)
    window = speed[round(start_s * fps) : round(end_s * fps)]
    return argrelextrema(window, np.less, order=MINIMA_ORDER)[0] / fps
