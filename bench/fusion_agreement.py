"""Benchmark: frame-level fusion and Krippendorff's α against references run in the same call.

  (a) fuse_semantic on a long take (default 76 h at 120 fps = 32.8 M frames, 3 raters with
      realistic segments, shared edges and keywords) vs a plain per-frame Python loop (bisect
      per rater and frame, dict votes). The loop is timed on a slice (--loop-frames) and scaled
      linearly to the whole take, which the output says; it is checked equal on that slice.
  (b) krippendorff_alpha (nominal, 3 raters × 1 M frames, 8 labels, 10 % missing) vs the
      `krippendorff` package (test-only dependency), each in its own subprocess so that peak
      memory is measured separately: tracemalloc peak (NumPy allocations are traced) and the
      peak RSS of the call above the RSS holding the data (Linux clear_refs; else ru_maxrss).
      Values must agree to 1e-9.

    .venv/bin/python bench/fusion_agreement.py [--hours 76] [--fps 120] [--alpha-frames 1000000]
        [--loop-frames 300000] [--repeats 3] [--append docs/BENCHMARKS.md]

Use e.g. --hours 2 --alpha-frames 100000 for a quick run.
"""

from __future__ import annotations

import argparse
import bisect
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core_model.formats import EMOTION_CLASSES  # noqa: E402
from core_model.labels.agreement import krippendorff_alpha  # noqa: E402
from core_model.labels.fusion import Segments, frame_count, fuse_emotion, fuse_semantic  # noqa: E402

FRAME_ARRAYS = (
    "score",
    "segment_score",
    "keyword_score",
    "keyword_raters",
    "consensus_keyword",
    "consensus_level",
)
FUSION_SECONDS_TARGET = 3.0
FUSION_SPEEDUP_TARGET = 500.0
ALPHA_SPEEDUP_TARGET = 10.0
ALPHA_MEMORY_TARGET = 10.0
ALPHA_TOLERANCE = 1e-9


def make_raters(duration: float, n_raters: int, seed: int = 0) -> list[Segments]:
    """Raters who segment one shared gesture stream with jittered edges (ms resolution), skip a
    quarter of it, and name 1–2 nearby word occurrences for levels ≥ 2."""
    rng = np.random.default_rng(seed)
    base = np.cumsum(rng.uniform(0.3, 2.7, int(duration / 1.5) + 10))
    base = base[base < duration]
    raters = []
    for _ in range(n_raters):
        edges = np.sort(np.round(base + rng.normal(0, 0.05, base.size), 3))
        keep = rng.random(edges.size - 1) < 0.75
        starts, ends = edges[:-1][keep], edges[1:][keep]
        levels = rng.integers(0, 11, starts.size)
        counts = np.where(levels >= 2, rng.integers(1, 3, starts.size), 0)
        words_per_second = 2.5
        centre = ((starts + ends) / 2 * words_per_second).astype(np.int64)
        ids = np.repeat(centre, counts) + rng.integers(-1, 2, int(counts.sum()))
        offsets = np.concatenate(([0], np.cumsum(counts)))
        raters.append(Segments(starts, ends, levels, ids, offsets))
    return raters


def loop_fusion(raters: list[Segments], first: int, stop: int, fps: float):
    """The per-frame reference: for each frame and rater, bisect for the covering segment (the
    earlier one on a shared edge), then vote in a dict. Returns the same six per-frame arrays as
    fuse_semantic (score, S, K, c, consensus word, consensus level)."""
    tables = []
    for rater in raters:
        ordered = rater.sorted_by_start()
        tables.append(
            (
                ordered.starts.tolist(),
                ordered.ends.tolist(),
                ordered.values.tolist(),
                [ordered.keywords(k).tolist() for k in range(len(ordered))],
            )
        )
    n = len(raters)
    scores, segment, keyword, naming_raters, words, levels = [], [], [], [], [], []
    for i in range(first, stop):
        t = i / fps
        level_sum, naming, votes, level_votes = 0, 0, {}, {}
        for starts, ends, values, keywords in tables:
            k = bisect.bisect_right(starts, t) - 1
            if k >= 1 and ends[k - 1] >= t:
                k -= 1
            if k < 0 or ends[k] < t:
                continue
            level_sum += values[k]
            level_votes[values[k]] = level_votes.get(values[k], 0) + 1
            if keywords[k]:
                naming += 1
                for word in keywords[k]:
                    votes[word] = votes.get(word, 0) + 1
        top = max(votes.values(), default=0)
        s = level_sum / (10 * n)
        k = top / naming if naming else 1.0
        scores.append(s * k)
        segment.append(s)
        keyword.append(k)
        naming_raters.append(naming)
        words.append(min((w for w, v in votes.items() if v == top), default=-1))
        most = max(level_votes.values(), default=0)
        levels.append(max((lv for lv, v in level_votes.items() if v == most), default=-1))
    return {
        "score": np.array(scores, dtype=np.float32),
        "segment_score": np.array(segment, dtype=np.float32),
        "keyword_score": np.array(keyword, dtype=np.float32),
        "keyword_raters": np.array(naming_raters),
        "consensus_keyword": np.array(words),
        "consensus_level": np.array(levels),
    }


def bench_fusion(args: argparse.Namespace) -> dict:
    duration = args.hours * 3600.0
    n_frames = frame_count(duration, args.fps)
    raters = make_raters(duration, 3)
    times, expand_times = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        fused = fuse_semantic(raters, n_frames=n_frames, fps=args.fps)
        times.append(time.perf_counter() - start)
        start = time.perf_counter()
        for name in FRAME_ARRAYS:
            getattr(fused, name)
        expand_times.append(time.perf_counter() - start)
        frame_bytes = sum(getattr(fused, name).nbytes for name in FRAME_ARRAYS)
        if len(times) < args.repeats:
            del fused
    emotion = [Segments(r.starts, r.ends, r.values % EMOTION_CLASSES) for r in raters]
    start = time.perf_counter()
    fuse_emotion(emotion, n_frames=n_frames, fps=args.fps)
    emotion_seconds = time.perf_counter() - start

    slice_frames = min(args.loop_frames, n_frames)
    first = (n_frames - slice_frames) // 2
    start = time.perf_counter()
    looped = loop_fusion(raters, first, first + slice_frames, args.fps)
    loop_seconds = time.perf_counter() - start
    window = slice(first, first + slice_frames)
    equal = all(np.array_equal(looped[name], getattr(fused, name)[window]) for name in FRAME_ARRAYS)
    loop_scaled = loop_seconds * n_frames / slice_frames
    return {
        "frames": n_frames,
        "segments": [len(r) for r in raters],
        "first_seconds": times[0],
        "median_seconds": statistics.median(times),
        "frame_bytes": frame_bytes,
        "first_with_frames": times[0] + expand_times[0],
        "median_with_frames": statistics.median(
            [a + b for a, b in zip(times, expand_times, strict=True)]
        ),
        "emotion_seconds": emotion_seconds,
        "loop_frames": slice_frames,
        "loop_seconds": loop_seconds,
        "loop_scaled_seconds": loop_scaled,
        "speedup_first": loop_scaled / times[0],
        "speedup_median": loop_scaled / statistics.median(times),
        "speedup_with_frames": loop_scaled / (times[0] + expand_times[0]),
        "equal_on_slice": equal,
    }


def _reset_peak_rss() -> int:
    """Reset the kernel's peak-RSS mark (Linux clear_refs 5) and return the current RSS in bytes,
    so that the next peak reading is this call's own high-water mark, not the data generation's."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return _status_bytes("VmRSS")
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _peak_rss() -> int:
    try:
        return _status_bytes("VmHWM")
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _status_bytes(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise OSError(f"{field} not in /proc/self/status")


def alpha_child(which: str, frames: int, repeats: int) -> None:
    """Run one α implementation in this (fresh) process and print its timings and memory."""
    rng = np.random.default_rng(1)
    labels = rng.integers(0, 8, (3, frames)).astype(np.float64)
    labels[rng.random(labels.shape) < 0.1] = np.nan
    if which == "ours":

        def run() -> float:
            return float(krippendorff_alpha(labels, level="nominal").value)
    else:
        import krippendorff

        def run() -> float:
            return float(krippendorff.alpha(labels, level_of_measurement="nominal"))

    rss_before = _reset_peak_rss()
    start = time.perf_counter()
    value = run()
    first = time.perf_counter() - start
    rss_growth = _peak_rss() - rss_before
    tracemalloc.start()
    run()
    traced_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    times = [first]
    for _ in range(repeats - 1):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    print(
        json.dumps(
            {
                "value": value,
                "first_seconds": first,
                "median_seconds": statistics.median(times),
                "traced_peak_bytes": traced_peak,
                "rss_growth_bytes": rss_growth,
            }
        )
    )


def bench_alpha(args: argparse.Namespace) -> dict:
    results = {}
    for which in ("ours", "krippendorff"):
        command = [
            sys.executable,
            __file__,
            "--alpha-child",
            which,
            "--alpha-frames",
            str(args.alpha_frames),
            "--repeats",
            str(args.repeats),
        ]
        output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        results[which] = json.loads(output.strip().splitlines()[-1])
    ours, theirs = results["ours"], results["krippendorff"]
    return {
        "frames": args.alpha_frames,
        "ours": ours,
        "krippendorff": theirs,
        "difference": abs(ours["value"] - theirs["value"]),
        "speedup": theirs["median_seconds"] / ours["median_seconds"],
        "memory_ratio_traced": theirs["traced_peak_bytes"] / ours["traced_peak_bytes"],
        "memory_ratio_rss": theirs["rss_growth_bytes"] / max(ours["rss_growth_bytes"], 1),
    }


def report(args: argparse.Namespace, fusion: dict, alpha: dict) -> tuple[str, bool]:
    mb = 1024 * 1024
    ours, theirs = alpha["ours"], alpha["krippendorff"]
    checks = {
        f"fusion ≤ {FUSION_SECONDS_TARGET:g} s, first call, with all six per-frame arrays": fusion[
            "first_with_frames"
        ]
        <= FUSION_SECONDS_TARGET,
        f"fusion ≥ {FUSION_SPEEDUP_TARGET:g}× the loop (first call, run-length result)": fusion[
            "speedup_first"
        ]
        >= FUSION_SPEEDUP_TARGET,
        "fusion equal to the loop on its slice": fusion["equal_on_slice"],
        f"α ≥ {ALPHA_SPEEDUP_TARGET:g}× faster": alpha["speedup"] >= ALPHA_SPEEDUP_TARGET,
        f"α ≤ 1/{ALPHA_MEMORY_TARGET:g} of the package's peak memory (traced and RSS)": min(
            alpha["memory_ratio_traced"], alpha["memory_ratio_rss"]
        )
        >= ALPHA_MEMORY_TARGET,
        f"α equal to {ALPHA_TOLERANCE:g}": alpha["difference"] <= ALPHA_TOLERANCE,
    }
    lines = [
        f"fuse_semantic, {args.hours:g} h at {args.fps:g} fps = {fusion['frames']:,} frames, "
        f"3 raters ({', '.join(f'{n:,}' for n in fusion['segments'])} segments):",
        f"  vectorised (result per cell, i.e. run-length): first call "
        f"{fusion['first_seconds']:.2f} s, median of {args.repeats} {fusion['median_seconds']:.2f} s",
        f"  + expanding all six per-frame arrays ({fusion['frame_bytes'] / 2**20:,.0f} MiB): first call "
        f"{fusion['first_with_frames']:.2f} s, median {fusion['median_with_frames']:.2f} s "
        "(first touch of fresh memory dominates)",
        f"  fuse_emotion on the same take: {fusion['emotion_seconds']:.2f} s",
        f"  per-frame loop: {fusion['loop_seconds']:.2f} s on {fusion['loop_frames']:,} frames, "
        f"scaled linearly to the take: {fusion['loop_scaled_seconds']:,.0f} s",
        f"  speedup: {fusion['speedup_first']:,.0f}× (first call), "
        f"{fusion['speedup_median']:,.0f}× (median); with the per-frame arrays expanded "
        f"{fusion['speedup_with_frames']:,.0f}× (first call, not a target); all six arrays equal "
        f"on the slice: {fusion['equal_on_slice']}",
        f"krippendorff_alpha nominal, 3 raters × {alpha['frames']:,} frames, 8 labels, "
        "10 % missing (each in its own process):",
        f"  ours: {ours['median_seconds']:.3f} s (median of {args.repeats}), traced peak "
        f"{ours['traced_peak_bytes'] / mb:.0f} MiB, RSS growth {ours['rss_growth_bytes'] / mb:.0f} MiB",
        f"  krippendorff package: {theirs['median_seconds']:.3f} s, traced peak "
        f"{theirs['traced_peak_bytes'] / mb:.0f} MiB, RSS growth "
        f"{theirs['rss_growth_bytes'] / mb:.0f} MiB",
        f"  speedup {alpha['speedup']:.1f}×, memory {alpha['memory_ratio_traced']:.1f}× less "
        f"(traced), {alpha['memory_ratio_rss']:.1f}× less (RSS); |Δα| = {alpha['difference']:.1e}",
    ]
    lines += [f"{'PASS' if ok else 'FAIL'}  {name}" for name, ok in checks.items()]
    return "\n".join(lines), all(checks.values())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=76.0)
    parser.add_argument("--fps", type=float, default=120.0)
    parser.add_argument("--loop-frames", type=int, default=300_000)
    parser.add_argument("--alpha-frames", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--append", type=Path, help="append the results to this Markdown file")
    parser.add_argument("--alpha-child", choices=["ours", "krippendorff"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.alpha_child:
        alpha_child(args.alpha_child, args.alpha_frames, args.repeats)
        return 0
    fusion = bench_fusion(args)
    alpha = bench_alpha(args)
    text, passed = report(args, fusion, alpha)
    print(text)
    if args.append:
        command = "bench/fusion_agreement.py " + " ".join(sys.argv[1:])
        header = (
            f"\n## Fusion and agreement ({datetime.date.today().isoformat()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}, NumPy {np.__version__})"
            f"\n\n`.venv/bin/python {command.strip()}`\n\n```\n"
        )
        with args.append.open("a", encoding="utf-8") as handle:
            handle.write(header + text + "\n```\n")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
