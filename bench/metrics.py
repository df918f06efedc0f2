"""Benchmark: the gesture metrics against per-frame Python references measured in the same run.

(a) SRGR, beat variant, on --frames x --joints Euler frames (float64, then float32), against
    a per-frame NumPy loop and a per-frame, per-joint pure-Python loop (both timed on a
    subset and scaled linearly to all frames, which the output says), and against the
    memory floor: one chunked pass that only reads pred and target.
(b) SRGR, paper variant, including forward kinematics of two synthetic BEAT-skeleton takes
    (--fk-minutes at 120 fps), against per-frame FK plus the per-frame SRGR loop (subset,
    scaled).
(c) BeatAlign on a --audio-minutes speech-like take (16 kHz) with 15 fps motion: ours over
    motion beats (the default) against ours over audio beats (the earlier default), timed
    alternately in the same run, whole call and scoring step alone (beats extracted once), the
    scoring step against a per-beat pure-Python loop in both directions; compat="beat2022";
    and, when librosa is importable, the reference pipeline on librosa (cold: first call with
    numba compiling; warm), with the onset agreement of our SciPy implementation and librosa
    on speech-like audio and click tracks.

  .venv/bin/python bench/metrics.py [--frames 1000000] [--fk-minutes 10] [--audio-minutes 10]
  .venv/bin/python bench/metrics.py --quick        # small sizes, seconds
  .venv/bin/python bench/metrics.py --sections beat_align   # (c) only
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH.parent))
sys.path.insert(0, str(BENCH))

from bvh_read import beat_motion, python_fk  # noqa: E402

from core_model.metrics import (  # noqa: E402
    alignment_score,
    audio_beats,
    beat_align,
    motion_beats,
    pck,
    srgr,
)
from core_model.metrics import onsets as ours_onsets  # noqa: E402
from core_model.metrics.motion import srgr_inputs  # noqa: E402
from core_model.metrics.srgr import _CHUNK_FRAMES  # noqa: E402
from core_model.skeleton import BEAT_TRAIN_JOINTS, joint_indices  # noqa: E402

SRGR_TARGET = 100.0
SR = 16000


def timed(fn, *args, repeat: int = 1, **kwargs):
    """Return (result, best wall time of ``repeat`` calls)."""
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return result, best


def timed_alternately(calls, *, repeat: int, number: int = 1):
    """Return (results, best time per call) of each (fn, kwargs), timed in turn ``repeat`` times.

    Alternating keeps a shared machine's changing load from favouring one of them.
    """
    best = [math.inf] * len(calls)
    results = [None] * len(calls)
    for _ in range(repeat):
        for i, (fn, kwargs) in enumerate(calls):
            start = time.perf_counter()
            for _ in range(number):
                results[i] = fn(**kwargs)
            best[i] = min(best[i], (time.perf_counter() - start) / number)
    return results, best


# --- references ----------------------------------------------------------------------------


def numpy_loop_srgr(pred, target, semantic, n_frames, threshold=4.0, paper=False):
    """Per-frame loop, NumPy inside each frame: the straightforward port of the formula."""
    total = 0.0
    for t in range(n_frames):
        diff = pred[t] - target[t]
        distance = np.sqrt((diff * diff).sum(axis=1)) if paper else np.abs(diff).sum(axis=1)
        total += np.count_nonzero(distance < threshold) * semantic[t]
    return total / (n_frames * pred.shape[1]) / 0.165


def python_loop_srgr(pred, target, semantic, n_frames, threshold=4.0):
    """Per-frame, per-joint pure-Python loop over lists."""
    p, q = pred[:n_frames].tolist(), target[:n_frames].tolist()
    total = 0.0
    for t in range(n_frames):
        hits = 0
        for a, b in zip(p[t], q[t], strict=True):
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) + abs(a[2] - b[2]) < threshold:
                hits += 1
        total += hits * semantic[t]
    return total / (n_frames * len(p[0])) / 0.165


def read_floor(pred, target):
    """One chunked pass that reads both arrays (subtract into a reused buffer)."""
    buffer = np.empty((_CHUNK_FRAMES, *pred.shape[1:]), dtype=pred.dtype)
    for start in range(0, pred.shape[0], _CHUNK_FRAMES):
        stop = min(start + _CHUNK_FRAMES, pred.shape[0])
        np.subtract(pred[start:stop], target[start:stop], out=buffer[: stop - start])


# --- synthetic data ------------------------------------------------------------------------


def euler_pair(n_frames, n_joints, dtype, seed=0):
    rng = np.random.default_rng(seed)
    target = rng.uniform(-180, 180, (n_frames, n_joints, 3)).astype(dtype)
    pred = (target + rng.normal(0, 2.5, target.shape)).astype(dtype)
    semantic = rng.choice([0.0, 0.1, 0.5, 0.8], n_frames)
    return pred, target, semantic


def speech_like(seconds, rng):
    """Syllable-like harmonic bursts with random pitch, loudness and pauses, plus a noise floor."""
    n = int(seconds * SR)
    y = np.zeros(n)
    t = 0.1
    while t < seconds - 0.4:
        length = int(rng.uniform(0.08, 0.3) * SR)
        start = int(t * SR)
        time_s = np.arange(length) / SR
        pitch = rng.uniform(90, 220)
        tone = sum(np.sin(2 * np.pi * pitch * k * time_s) / k for k in range(1, 10))
        envelope = np.sin(np.pi * np.arange(length) / length) ** 2
        y[start : start + length] += envelope * tone * rng.uniform(0.05, 0.3)
        pause = rng.uniform(0.3, 0.8) if rng.random() < 0.1 else 0.0
        t += length / SR + rng.exponential(0.12) + pause
    return (y + rng.normal(0, 0.002, n)).astype(np.float32)


def click_track(seconds, rng):
    """1 kHz clicks at irregular intervals (0.25-1 s) over faint noise."""
    y = rng.normal(0, 1e-4, int(seconds * SR))
    burst = np.arange(320)
    shape = np.sin(2 * np.pi * 1000 * burst / SR) * np.exp(-burst / 60.0)
    t = 0.3
    while t < seconds - 0.1:
        start = int(t * SR)
        y[start : start + burst.size] += shape * rng.uniform(0.2, 1.0)
        t += rng.uniform(0.25, 1.0)
    return y.astype(np.float32)


# --- sections ------------------------------------------------------------------------------


def bench_srgr(args) -> list[tuple[str, float, float, str]]:
    rows = []
    for dtype in (np.float64, np.float32):
        pred, target, semantic = euler_pair(args.frames, args.joints, dtype)
        gb = 2 * pred.nbytes / 1e9
        ours, t_ours = timed(srgr, pred, target, semantic, repeat=3)
        _, t_floor = timed(read_floor, pred, target, repeat=3)
        n_np = min(args.loop_frames, args.frames)
        n_py = min(args.python_frames, args.frames)
        _, t_np = timed(numpy_loop_srgr, pred, target, semantic, n_np)
        _, t_py = timed(python_loop_srgr, pred, target, semantic, n_py)
        check_np = numpy_loop_srgr(pred, target, semantic, n_np)
        check_ours = srgr(pred[:n_np], target[:n_np], semantic[:n_np])
        if not math.isclose(check_np, check_ours, rel_tol=1e-9):
            raise SystemExit(f"SRGR disagrees with the loop: {check_ours} vs {check_np}")
        scaled_np, scaled_py = t_np * args.frames / n_np, t_py * args.frames / n_py
        name = np.dtype(dtype).name
        print(
            f"SRGR beat {args.frames} x {args.joints} {name} ({gb:.2f} GB of input): "
            f"ours {t_ours:.3f} s (SRGR {ours:.4f}); reading the inputs once takes {t_floor:.3f} s"
        )
        print(
            f"  per-frame NumPy loop {t_np:.2f} s on {n_np} frames -> {scaled_np:.1f} s scaled; "
            f"pure-Python loop {t_py:.2f} s on {n_py} frames -> {scaled_py:.1f} s scaled"
        )
        rows.append((f"SRGR {name} vs NumPy loop", scaled_np, t_ours, f"target {SRGR_TARGET:.0f}x"))
        rows.append(
            (f"SRGR {name} vs Python loop", scaled_py, t_ours, f"target {SRGR_TARGET:.0f}x")
        )
        rows.append((f"SRGR {name} vs read floor", t_floor, t_ours, "floor"))
        del pred, target
    return rows


def bench_paper(args) -> list[tuple[str, float, float, str]]:
    target_motion = beat_motion(args.fk_minutes, seed=1)
    frames = target_motion.frames.copy()
    rng = np.random.default_rng(2)
    frames[:, 3:] += rng.normal(0, 1.0, (frames.shape[0], frames.shape[1] - 3))
    pred_motion = dataclasses.replace(target_motion, frames=frames)
    semantic = rng.choice([0.0, 0.1, 0.5, 0.8], target_motion.n_frames)

    def ours():
        p, t = srgr_inputs(pred_motion, target_motion, variant="paper", fps=None)
        return srgr(p, t, semantic, variant="paper"), pck(p, t, variant="paper")

    (value, pck_value), t_ours = timed(ours)
    n_sub = min(args.fk_loop_frames, target_motion.n_frames)
    index = joint_indices(target_motion.joint_names, BEAT_TRAIN_JOINTS)

    def reference():
        p = python_fk(pred_motion, n_sub)[:, index]
        t = python_fk(target_motion, n_sub)[:, index]
        return numpy_loop_srgr(p, t, semantic, n_sub, threshold=5.0, paper=True)

    check, t_ref = timed(reference)
    p_sub, t_sub = srgr_inputs(
        dataclasses.replace(pred_motion, frames=frames[:n_sub]),
        dataclasses.replace(target_motion, frames=target_motion.frames[:n_sub]),
        variant="paper",
        fps=None,
    )
    if not math.isclose(check, srgr(p_sub, t_sub, semantic[:n_sub], variant="paper"), rel_tol=1e-9):
        raise SystemExit("paper-variant SRGR disagrees with the per-frame reference")
    scaled = t_ref * target_motion.n_frames / n_sub
    print(
        f"SRGR paper incl. FK of 2 takes, {args.fk_minutes:g} min at 120 fps "
        f"({target_motion.n_frames} frames, 75 joints, 47 scored): ours {t_ours:.2f} s "
        f"(SRGR {value:.4f}, PCK {pck_value:.4f}); per-frame FK + loop {t_ref:.2f} s on {n_sub} "
        f"frames -> {scaled:.1f} s scaled"
    )
    return [("SRGR paper + FK vs loops", scaled, t_ours, "")]


def loop_alignment(audio_times, motion_times, sigma=0.3, over="motion"):
    """Per-beat pure-Python BeatAlign: for each averaged beat, a scan of the other beats."""
    averaged, candidates = (
        (motion_times, audio_times) if over == "motion" else (audio_times, motion_times)
    )
    averaged, candidates = averaged.tolist(), candidates.tolist()
    total = 0.0
    for b in averaged:
        nearest = min(abs(b - c) for c in candidates)
        total += math.exp(-(nearest**2) / (2 * sigma**2))
    return total / len(averaged)


def reference_librosa_beat_align(librosa, y, motion141, fps=15, sigma=0.3, start=10, end=500):
    """The BEAT reference code's BeatAlign pipeline on librosa (docs/metrics.md, beat2022)."""
    from scipy.signal import argrelextrema

    short = y[start * SR : end * SR]
    envelope = librosa.onset.onset_strength(y=short, sr=SR)
    raw = librosa.onset.onset_detect(onset_envelope=envelope, backtrack=False)
    rms = librosa.feature.rms(S=np.abs(librosa.stft(y=short)))[0]
    audio_times = librosa.frames_to_time(librosa.onset.onset_backtrack(raw, rms))
    stream = motion141[:, 36:39]
    speed = np.linalg.norm(stream[1:] - stream[:-1], axis=1)[start * fps : end * fps]
    motion_times = argrelextrema(speed, np.less, order=2)[0] / fps
    distance = np.abs(audio_times[:, None] - motion_times[None, :]).min(axis=1)
    return float(np.exp(-(distance**2) / (2 * sigma**2)).mean())


def onset_agreement(librosa, signals) -> str:
    """How many onset frames ours and librosa share, raw and after backtracking."""
    n_librosa = n_ours = n_same = n_equal = 0
    envelope_error = 0.0
    for y in signals:
        envelope = librosa.onset.onset_strength(y=y, sr=SR)
        raw = librosa.onset.onset_detect(onset_envelope=envelope, backtrack=False)
        rms = librosa.feature.rms(S=np.abs(librosa.stft(y=y)))[0]
        backtracked = librosa.onset.onset_backtrack(raw, rms)
        analysis = ours_onsets.analyse(y, SR)
        params = ours_onsets.PeakPicking.librosa_defaults(22050)
        mine = ours_onsets.pick_peaks(analysis.envelope, params)
        envelope_error = max(envelope_error, float(np.abs(envelope - analysis.envelope).max()))
        n_librosa, n_ours = n_librosa + raw.size, n_ours + mine.size
        n_same += np.intersect1d(raw, mine).size
        n_equal += int(np.array_equal(backtracked, ours_onsets.backtrack(mine, analysis.rms)))
    return (
        f"raw onsets {n_same} identical of {n_librosa} (librosa) / {n_ours} (ours), "
        f"backtracked lists identical in {n_equal}/{len(signals)}, "
        f"envelope max |diff| {envelope_error:.1e}"
    )


def bench_beat_align(args) -> list[tuple[str, float, float, str]]:
    rng = np.random.default_rng(3)
    seconds = args.audio_minutes * 60
    y = speech_like(seconds, rng)
    n_frames = int(seconds * 15)
    motion = np.cumsum(rng.normal(size=(n_frames, 141)), axis=0) * 0.5
    wrists = motion.reshape(n_frames, 47, 3)[:, [6, 28]]
    take = {"audio": y, "sr": SR, "motion": wrists, "fps": 15}
    (over_motion, over_audio), (t_motion, t_audio) = timed_alternately(
        [(beat_align, {**take, "over": "motion"}), (beat_align, {**take, "over": "audio"})],
        repeat=args.repeat,
    )
    compat, t_compat = timed(beat_align, y, SR, motion, 15, compat="beat2022", repeat=3)
    print(
        f"BeatAlign on {args.audio_minutes:g} min (16 kHz speech-like audio, 15 fps motion), "
        f"best of {args.repeat} alternating calls: over motion beats (default) {t_motion:.3f} s "
        f"(score {over_motion:.4f}), over audio beats {t_audio:.3f} s (score {over_audio:.4f}), "
        f"ratio {t_audio / t_motion:.2f}; compat='beat2022' {t_compat:.2f} s (score {compat:.4f})"
    )
    # The direction only changes the scoring step: time it alone on beats extracted once.
    beats_audio, beats_motion = audio_beats(y, SR), motion_beats(wrists, 15)
    beats = {"audio_times": beats_audio, "motion_times": beats_motion, "sigma": 0.3}
    (score_motion, score_audio), (s_motion, s_audio) = timed_alternately(
        [
            (alignment_score, {**beats, "over": "motion"}),
            (alignment_score, {**beats, "over": "audio"}),
        ],
        repeat=args.repeat,
        number=200,
    )
    loops = {}
    for over, score in (("motion", score_motion), ("audio", score_audio)):
        check, loops[over] = timed(loop_alignment, beats_audio, beats_motion, over=over)
        if not math.isclose(check, score, rel_tol=1e-12):
            raise SystemExit(f"BeatAlign over {over} disagrees with the loop: {score} vs {check}")
    print(
        f"  scoring step alone ({beats_audio.size} audio beats, {beats_motion.size} motion "
        f"beats): over motion {s_motion * 1e6:.0f} us, over audio {s_audio * 1e6:.0f} us "
        f"(ratio {s_audio / s_motion:.2f}); per-beat Python loop {loops['motion']:.2f} s / "
        f"{loops['audio']:.2f} s (both agree with ours to 1e-12)"
    )
    rows: list[tuple[str, float, float, str]] = [
        ("BeatAlign over motion vs over audio", t_audio, t_motion, "(whole call; 1.0 = same)"),
        ("BeatAlign scoring, motion vs audio", s_audio, s_motion, "(scoring step; 1.0 = same)"),
        ("BeatAlign scoring vs loop, motion", loops["motion"], s_motion, ""),
        ("BeatAlign scoring vs loop, audio", loops["audio"], s_audio, ""),
    ]
    if args.no_librosa:
        return rows
    try:
        import librosa
    except ImportError:
        print("  librosa is not installed: its timings and the onset agreement are skipped")
        return rows
    ref, t_cold = timed(reference_librosa_beat_align, librosa, y, motion)
    ref, t_warm = timed(reference_librosa_beat_align, librosa, y, motion, repeat=2)
    print(
        f"  librosa {librosa.__version__}: reference pipeline cold {t_cold:.2f} s (first call: "
        f"lazy imports, numba compiling or loading its cache), warm {t_warm:.2f} s (score {ref:.4f}; ours in "
        f"compat mode differs by {abs(ref - compat):.1e})"
    )
    speech = [speech_like(60, np.random.default_rng(10 + k)) for k in range(5)]
    clicks = [click_track(60, np.random.default_rng(20 + k)) for k in range(5)]
    print(f"  onsets, 5 x 60 s speech-like: {onset_agreement(librosa, speech)}")
    print(f"  onsets, 5 x 60 s click tracks: {onset_agreement(librosa, clicks)}")
    rows.append(("BeatAlign compat vs librosa warm", t_warm, t_compat, ""))
    rows.append(("BeatAlign compat vs librosa cold", t_cold, t_compat, ""))
    return rows


def _ratio(value: float) -> str:
    return f"{value:.2f}" if value < 10 else f"{value:.1f}"


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks and print the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=1_000_000, help="SRGR frames (1 M)")
    parser.add_argument("--joints", type=int, default=47)
    parser.add_argument("--loop-frames", type=int, default=50_000, help="NumPy-loop subset")
    parser.add_argument("--python-frames", type=int, default=5_000, help="Python-loop subset")
    parser.add_argument("--fk-minutes", type=float, default=10.0, help="paper-variant take length")
    parser.add_argument("--fk-loop-frames", type=int, default=600, help="per-frame FK subset")
    parser.add_argument("--audio-minutes", type=float, default=10.0, help="BeatAlign take length")
    parser.add_argument("--repeat", type=int, default=5, help="BeatAlign timing repeats")
    parser.add_argument("--no-librosa", action="store_true", help="skip librosa even if present")
    parser.add_argument("--quick", action="store_true", help="small sizes for a smoke run")
    parser.add_argument(
        "--sections",
        nargs="+",
        choices=("srgr", "paper", "beat_align"),
        default=["srgr", "paper", "beat_align"],
        help="which of (a), (b), (c) to run (all by default)",
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.frames, args.loop_frames, args.python_frames = 50_000, 5_000, 1_000
        args.fk_minutes, args.fk_loop_frames, args.audio_minutes = 0.5, 200, 1.0

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"numpy {np.__version__}"
    )
    sections = {"srgr": bench_srgr, "paper": bench_paper, "beat_align": bench_beat_align}
    rows = [row for name in args.sections for row in sections[name](args)]
    print(f"\n{'task':<34} {'reference s':>12} {'ours s':>8} {'ratio':>8}")
    for task, ref_s, ours_s, note in rows:
        if note == "floor":
            note = f"(ours takes {ours_s / ref_s:.1f}x one read of the inputs)"
        print(f"{task:<34} {ref_s:>12.4g} {ours_s:>8.4g} {_ratio(ref_s / ours_s):>7}x  {note}")
    if {"srgr", "paper"} & set(args.sections):
        print("\nSRGR loop references are timed on a subset of frames and scaled linearly.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
