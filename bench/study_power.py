"""Benchmark: the study planner (core_model.stats.power.power_simulate) against a naive reference run in the
same call: participants simulated per second and studies per second.

Default design: BEAT-sized, 6 methods × 40 clips (40 segments with a clip of every method), 15
clips per participant, one 5-point question, adjacent methods 0.3 rating SDs apart; the grid
10, 20, 40, 80, 160 participants. A simulated study at n participants counts n participants, so
one plan simulates simulations × Σ grid participants (simulations × 310 by default) and
simulations × len(grid) studies; ours reuses the first n participants of each study for the
smaller n (common random numbers) and draws the playlists once per plan, and its time includes
that draw.

The reference does what one would write first: per number of participants and simulated study,
draw the clip effects and metrics, then a Python loop over participants and their playlist slots
drawing each rating, then core_model.stats.study_analysis's compare_methods (Wilcoxon or Mann–Whitney per
pair, Holm) and correlations + williams_test on the clip means. It uses the same playlists (drawn
once, not timed) and the same model, so the two estimate the same powers; the script prints both
for the strongest pair and Williams' test. It also checks that our per-study p-values equal the
analysis' on our own simulated studies (the tests do the same on small designs).

    .venv/bin/python bench/study_power.py [--methods 6] [--clips-per-method 40]
        [--per-participant 15] [--participants 10,20,40,80,160] [--simulations 1000]
        [--reference-simulations 10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core_model.stats import power as pw  # noqa: E402
from core_model.stats import study_analysis as sa  # noqa: E402

TOLERANCE = 1e-9


def naive_plan(design, assumptions, grid, simulations, playlists, seed):
    """Return {n: (rejections per pair after Holm, Williams rejections)} by per-study loops."""
    rng = np.random.default_rng(seed)
    mu = np.asarray(assumptions.method_means)[np.asarray(design.clip_method)]
    sd = math.sqrt(float(np.var(mu)) + assumptions.clip_sd**2)
    a, b, c = assumptions.rho_srgr, assumptions.rho_l1div, assumptions.rho_srgr_l1div
    chol = np.linalg.cholesky(np.array([[1, a, b], [a, 1, c], [b, c, 1]]))
    out = {}
    for n in grid:
        pair_hits: list[int] | None = None
        williams_hits = 0
        for _ in range(simulations):
            quality = mu + assumptions.clip_sd * rng.standard_normal(design.n_clips)
            u = (quality - mu.mean()) / sd
            z = rng.standard_normal((2, design.n_clips))
            srgr = chol[1, 0] * u + chol[1, 1] * z[0]
            l1div = chol[2, 0] * u + chol[2, 1] * z[0] + chol[2, 2] * z[1]
            participant, method, value = [], [], []
            sums, counts = {}, {}
            for p in range(n):
                bias = assumptions.rater_sd * rng.standard_normal()
                for clip in playlists[p].tolist():
                    latent = quality[clip] + bias + assumptions.residual_sd * rng.standard_normal()
                    rating = float(min(max(round(latent), 1), assumptions.points))
                    participant.append(p)
                    method.append(design.methods[design.clip_method[clip]])
                    value.append(rating)
                    sums[clip] = sums.get(clip, 0.0) + rating
                    counts[clip] = counts.get(clip, 0) + 1
            pairs = sa.compare_methods(participant, method, value)
            hits = [pair["significant"] for pair in pairs]
            if pair_hits is None:
                pair_hits = [0] * len(hits)
            pair_hits = [h + x for h, x in zip(pair_hits, hits, strict=True)]
            clips = sorted(sums)
            means = [sums[k] / counts[k] for k in clips]
            r12 = sa.correlations(srgr[clips], means)["pearson"]["r"]
            r13 = sa.correlations(l1div[clips], means)["pearson"]["r"]
            r23 = sa.correlations(srgr[clips], l1div[clips])["pearson"]["r"]
            if None not in (r12, r13, r23):
                p = sa.williams_test(r12, r13, r23, len(clips))["p"]
                williams_hits += p is not None and p < pw.ALPHA
        out[n] = (pair_hits, williams_hits)
    return out


def check_against_analysis(design, assumptions, n, studies):
    """Largest |p ours − p analysis| over the pairs and Williams' test of a few of our studies."""
    batch = next(pw.studies_simulate(design, assumptions, participants=n, simulations=studies))
    found = pw.batch_pvalues(batch, design, n)
    worst = 0.0
    for s in range(studies):
        participant, method, value, stimulus = [], [], [], []
        for p in range(n):
            for slot, clip in enumerate(batch.playlists[p].tolist()):
                participant.append(p)
                stimulus.append(clip)
                method.append(design.methods[design.clip_method[clip]])
                value.append(float(batch.ratings[s, p, slot]))
        for k, pair in enumerate(sa.compare_methods(participant, method, value)):
            worst = max(worst, abs(found["pairs"][s, k] - pair["p"]))
        clip_ids = np.array(stimulus)
        clips = np.unique(clip_ids)
        means = np.array([np.mean(np.array(value)[clip_ids == c]) for c in clips])
        r = [
            sa.correlations(x, y)["pearson"]["r"]
            for x, y in (
                (batch.srgr[s, clips], means),
                (batch.l1div[s, clips], means),
                (batch.srgr[s, clips], batch.l1div[s, clips]),
            )
        ]
        expected = sa.williams_test(*r, clips.size)["p"]
        worst = max(worst, abs(found["williams"][s] - expected))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", type=int, default=6)
    parser.add_argument("--clips-per-method", type=int, default=40)
    parser.add_argument("--per-participant", type=int, default=15)
    parser.add_argument("--participants", default="10,20,40,80,160")
    parser.add_argument("--simulations", type=int, default=1000)
    parser.add_argument("--reference-simulations", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    grid = sorted({int(n) for n in args.participants.split(",")})
    methods = [f"method{i}" for i in range(args.methods)]
    design = pw.Design.grid(methods, args.clips_per_method, args.per_participant)
    base = pw.Assumptions(points=5, method_means=(3.0,) * args.methods)
    assumptions = pw.Assumptions(
        points=5,
        method_means=pw.means_from_effect_size(
            args.methods, pw.DEFAULT_EFFECT_SIZE, points=5, rating_sd=base.rating_sd
        ),
    )
    print(
        f"design: {args.methods} methods × {args.clips_per_method} clips, "
        f"{args.per_participant} clips per participant, grid {grid}, "
        f"{math.comb(args.methods, 2)} pairs"
    )
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"
    )

    def ours_timed(points):
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            result = pw.power_simulate(
                design, assumptions, participants=points, simulations=args.simulations, seed=0
            )
            times.append(time.perf_counter() - start)
        return result, times

    ours, times = ours_timed(grid)
    ours_s = statistics.median(times)
    start = time.perf_counter()
    playlists = pw.playlists_draw(design, grid[-1], seed=0)
    playlist_s = time.perf_counter() - start

    naive, naive_times = {}, {}
    for n in grid:
        start = time.perf_counter()
        naive.update(
            naive_plan(design, assumptions, [n], args.reference_simulations, playlists, seed=n)
        )
        naive_times[n] = time.perf_counter() - start
    naive_s = sum(naive_times.values())

    def rates(simulations, seconds, points):
        return simulations * sum(points) / seconds, simulations * len(points) / seconds

    ours_p, ours_st = rates(args.simulations, ours_s, grid)
    naive_p, naive_st = rates(args.reference_simulations, naive_s, grid)
    print(
        f"ours: {args.simulations} simulations per point in {ours_s:.3f} s "
        f"(runs {', '.join(f'{t:.3f}' for t in times)}; drawing the playlists {playlist_s:.3f} s)"
    )
    print(f"      {ours_p:,.0f} participants/s, {ours_st:,.0f} studies/s")
    print(
        f"reference: {args.reference_simulations} simulations per point in {naive_s:.1f} s: "
        f"{naive_p:,.0f} participants/s, {naive_st:,.2f} studies/s"
    )
    for n in grid:
        per_study = naive_times[n] / args.reference_simulations
        print(f"      n {n:4d}: {per_study:.3f} s per study, {n / per_study:,.0f} participants/s")
    print(f"ratio (participants/s; studies/s alike): {ours_p / naive_p:,.0f}×")
    # scipy's sign-flip permutations (n ≤ 13, ties) dominate the reference: the ratio without them.
    rest = [n for n in grid if n > pw.WILCOXON_PERMUTATION_MAX_N]
    if rest and len(rest) < len(grid):
        _, rest_times = ours_timed(rest)
        rest_p, _ = rates(args.simulations, statistics.median(rest_times), rest)
        rest_naive_p, _ = rates(args.reference_simulations, sum(naive_times[n] for n in rest), rest)
        print(
            f"without n ≤ {pw.WILCOXON_PERMUTATION_MAX_N} (grid {rest}): ours "
            f"{rest_p:,.0f} participants/s, reference {rest_naive_p:,.0f}: "
            f"{rest_p / rest_naive_p:,.0f}×"
        )
    strongest = int(np.argmax([abs(p["assumed_difference"]) for p in ours["pairs"]]))
    pair = ours["pairs"][strongest]
    for point in ours["points"]:
        n = point["participants"]
        pair_hits, williams_hits = naive[n]
        print(
            f"  n {n:4d}: {pair['a']} vs {pair['b']} power ours "
            f"{point['pairs'][strongest]['power']:.3f}, reference "
            f"{pair_hits[strongest] / args.reference_simulations:.2f}; Williams ours "
            f"{point['williams']['power']:.3f}, reference "
            f"{williams_hits / args.reference_simulations:.2f}"
        )
    worst = check_against_analysis(design, assumptions, grid[-1], studies=5)
    print(
        f"largest p-value difference vs core_model.stats.study_analysis on 5 of our studies at n "
        f"{grid[-1]}: {worst:.2e} (tolerance {TOLERANCE:g})"
    )
    if worst > TOLERANCE:
        raise SystemExit("our p-values differ from the analysis'")


if __name__ == "__main__":
    main()
