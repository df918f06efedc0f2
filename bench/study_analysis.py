"""Benchmark: the Likert study report (core_model.stats.study_analysis.study_report) on a BEAT-sized study
against a naive reference run in the same call, and against the analysis before issue 14.

Default study: 100 participants × 15 clips, 6 methods × 40 clips, 2 questions (3,000 ratings),
n_boot 2000. The reference computes the same bootstrap replicates from the same draws the way
one would write it first: per replicate, a Python loop over the drawn participants that builds
the clip means in dicts, then scipy's pearsonr/spearmanr/kendalltau on the repeated clip lists
(clip level, both metrics, the SRGR − L1div difference), plus the method-mean replicates. Its
non-bootstrap part (point estimates, p-values, α, pairwise tests) is the report with n_boot=0,
timed separately and added. Every replicate CI of the reference must equal ours to 1e-9, and
every bootstrap p computed from the reference's replicates must equal ours.

The baseline is the analysis as it was before issue 14 (studies/analysis.py at git revision
--baseline-rev, loaded from git): one SRGR column, method-level bootstrap intervals, independent-clip p-values.
It is timed in the same run, interleaved with today's report in the page's configuration (both
SRGR normalisations, the second compared with L1 diversity too, within-method correlations,
bootstrap p-values) and with today's report on the baseline's inputs; the ratios are printed.

    .venv/bin/python bench/study_analysis.py [--participants 100] [--per-participant 15]
        [--methods 6] [--clips-per-method 40] [--questions 2] [--n-boot 2000] [--repeats 3]
        [--baseline-rev 0dcffbb]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections import defaultdict
from pathlib import Path

import numpy as np
import scipy
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core_model.stats import study_analysis as sa  # noqa: E402
from core_model.stats.study_analysis import descriptives, inputs  # noqa: E402

TOLERANCE = 1e-9
REPO = Path(__file__).resolve().parents[1]
# The last commit before issue 14 changed the study analysis, and where the analysis was then.
BASELINE_REV = "0dcffbb"
BASELINE_PATH = "studies/analysis.py"
# The baseline's imports of modules that have moved since, and where they are now.
BASELINE_MOVED = {"from annotator.agreement import": "from core_model.labels.agreement import"}


def baseline_module(rev: str):
    """Return the study analysis at git revision `rev` (BASELINE_PATH), imported as its own module."""
    source = subprocess.run(
        ["git", "-C", str(REPO), "show", f"{rev}:{BASELINE_PATH}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    for old, new in BASELINE_MOVED.items():
        source = source.replace(old, new)
    path = Path(tempfile.mkdtemp(prefix="baseline-analysis-")) / "analysis_baseline.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("analysis_baseline", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def naive_bootstrap(ratings, metrics, questions, n_boot, seed):
    """Return {question: {name: replicate list}} computed with per-replicate Python loops."""
    table = inputs._parse_ratings(ratings)
    index, columns = inputs._parse_metrics(metrics)
    out = {}
    for q in questions:
        question = inputs._question(table, table.questions.index(q))
        pidx, sidx = sa.draw_resamples(
            question.n_participants,
            question.stimulus_method,
            n_boot,
            inputs._question_seed(seed, q),
        )
        metric = {
            name: [columns[name][index[sid]] for sid in question.stimuli]
            for name in ("srgr", "l1div")
        }
        method_of = question.stimulus_method.tolist()
        rated_by = defaultdict(list)
        for p, s, v in zip(
            question.participant.tolist(),
            question.stimulus.tolist(),
            question.value.tolist(),
            strict=True,
        ):
            rated_by[p].append((s, v))
        reps = defaultdict(list)
        for b in range(n_boot):
            sums: dict[int, float] = {}
            counts: dict[int, int] = {}
            for p in pidx[b].tolist():
                for s, v in rated_by[p]:
                    sums[s] = sums.get(s, 0.0) + v
                    counts[s] = counts.get(s, 0) + 1
            clips = [s for s in sidx[b].tolist() if s in counts]
            ys = [sums[s] / counts[s] for s in clips]
            for name in ("srgr", "l1div"):
                xs = [metric[name][s] for s in clips]
                reps[(name, "pearson")].append(stats.pearsonr(xs, ys).statistic)
                reps[(name, "spearman")].append(stats.spearmanr(xs, ys).statistic)
                reps[(name, "kendall")].append(stats.kendalltau(xs, ys).statistic)
            for kind in sa.KINDS:
                reps[("diff", kind)].append(reps[("srgr", kind)][-1] - reps[("l1div", kind)][-1])
            m_num: dict[int, float] = defaultdict(float)
            m_den: dict[int, float] = defaultdict(float)
            for s in sidx[b].tolist():
                if s in counts:
                    m = method_of[s]
                    m_num[m] += sums[s]
                    m_den[m] += counts[s]
            first = min(m_num)
            reps[("method_mean", 0)].append(m_num[first] / m_den[first])
        out[q] = reps
    return out


def naive_p(replicates, estimate):
    """The two-sided bootstrap p of the bias-shifted replicates, counted by hand."""
    centred = [r - (statistics.fmean(replicates) - estimate) for r in replicates]
    far = min(sum(r <= 0 for r in centred), sum(r >= 0 for r in centred))
    return min(1.0, 2 * (1 + far) / (1 + len(centred)))


def compare(ours, naive, questions, confidence):
    """Largest |difference| between our bootstrap CIs and p-values and the reference's."""
    worst = 0.0
    for q in questions:
        reps = naive[q]
        entries = [
            (ours["correlations"][q][name][kind], reps[(name, kind)])
            for name in ("srgr", "l1div")
            for kind in sa.KINDS
        ]
        entries += [
            (ours["comparison"][q]["paired_bootstrap"][kind], reps[("diff", kind)])
            for kind in sa.KINDS
        ]
        for entry, replicates in entries:
            ref, _, _ = descriptives._percentile_ci(np.array(replicates), confidence)
            worst = max(worst, *np.abs(np.subtract(entry["ci_percentile"], ref)))
            estimate = entry.get("r", entry.get("diff"))
            worst = max(worst, abs(entry["p"] - naive_p(replicates, estimate)))
        first = ours["method_labels"][0]
        ref, _, _ = descriptives._percentile_ci(np.array(reps[("method_mean", 0)]), confidence)
        worst = max(worst, *np.abs(np.subtract(ours["methods"][first][q]["ci_two_way"], ref)))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--participants", type=int, default=100)
    parser.add_argument("--per-participant", type=int, default=15)
    parser.add_argument("--methods", type=int, default=6)
    parser.add_argument("--clips-per-method", type=int, default=40)
    parser.add_argument("--questions", type=int, default=2)
    parser.add_argument("--n-boot", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline-rev", default=BASELINE_REV)
    args = parser.parse_args()

    questions = [f"q{i}" for i in range(args.questions)]
    ratings, metrics, attention = sa.synthetic_study(
        n_methods=args.methods,
        clips_per_method=args.clips_per_method,
        n_participants=args.participants,
        clips_per_participant=args.per_participant,
        questions=questions,
        seed=0,
    )
    # The page's inputs: a second SRGR column (÷ 0.165: the per-clip value times the window's
    # mean semantic score / 0.165, which varies from window to window).
    weight = np.random.default_rng(1).uniform(0.02, 0.3, len(metrics["srgr"]))
    page_metrics = {**metrics, "srgr_beat": (np.array(metrics["srgr"]) * weight / 0.165).tolist()}
    print(
        f"study: {args.participants} participants × {args.per_participant} clips, "
        f"{args.methods} methods × {args.clips_per_method} clips, {args.questions} questions, "
        f"{len(ratings['value'])} ratings, n_boot {args.n_boot}"
    )
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}"
    )
    old = baseline_module(args.baseline_rev)

    def report(n_boot):
        return sa.study_report(ratings, metrics, n_boot=n_boot, seed=0, attention=attention)

    def page_report():
        return sa.study_report(
            ratings,
            page_metrics,
            extra_compare=[("srgr_beat", "l1div")],
            n_boot=args.n_boot,
            seed=0,
            attention=attention,
        )

    def baseline_report():
        return old.study_report(ratings, metrics, n_boot=args.n_boot, seed=0, attention=attention)

    runs: dict[str, list[float]] = {"baseline": [], "same inputs": [], "page": []}
    ours = None
    for _ in range(args.repeats):
        for name, run in (
            ("baseline", baseline_report),
            ("same inputs", lambda: report(args.n_boot)),
            ("page", page_report),
        ):
            t = time.perf_counter()
            result = run()
            runs[name].append(time.perf_counter() - t)
            if name == "same inputs":
                ours = result
    ours_s = statistics.median(runs["same inputs"])
    rest = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        report(0)
        rest.append(time.perf_counter() - t)
    rest_s = statistics.median(rest)
    tracemalloc.start()
    page_report()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()

    # The reference bootstraps what the report bootstraps, from the attention-filtered table.
    excluded = {e["participant"] for e in ours["excluded"]}
    keep = [p not in excluded for p in ratings["participant"]]
    filtered = {k: [v for v, ok in zip(col, keep, strict=True) if ok] for k, col in ratings.items()}
    t = time.perf_counter()
    naive = naive_bootstrap(filtered, metrics, questions, args.n_boot, 0)
    naive_boot_s = time.perf_counter() - t
    worst = compare(ours, naive, questions, sa.CONFIDENCE)

    def listing(name):
        return ", ".join(f"{x:.3f}" for x in runs[name])

    boot_s = ours_s - rest_s
    base_s, page_s = statistics.median(runs["baseline"]), statistics.median(runs["page"])
    print(f"before issue 14 ({args.baseline_rev}): {base_s:.3f} s (runs {listing('baseline')})")
    print(f"ours, same inputs: {ours_s:.3f} s (runs {listing('same inputs')})")
    print(f"ours, the page's inputs: {page_s:.3f} s (runs {listing('page')})")
    # Medians follow the load of a shared box; the fastest runs are the least disturbed.
    fastest = {name: min(times) for name, times in runs.items()}
    print(
        f"ratio ours / before, same inputs: {ours_s / base_s:.2f} (medians), "
        f"{fastest['same inputs'] / fastest['baseline']:.2f} (fastest runs)"
    )
    print(
        f"ratio ours / before, the page's inputs: {page_s / base_s:.2f} (medians), "
        f"{fastest['page'] / fastest['baseline']:.2f} (fastest runs)"
    )
    print(f"      without the bootstrap (n_boot=0) {rest_s:.3f} s; tracemalloc peak {peak:.0f} MiB")
    print(f"reference: bootstrap loops {naive_boot_s:.1f} s + the same non-bootstrap part")
    print(f"ratio reference / ours, full report: {(naive_boot_s + rest_s) / ours_s:.1f}×")
    print(f"ratio reference / ours, bootstrap part only: {naive_boot_s / boot_s:.1f}×")
    print(f"largest CI or p difference vs the reference: {worst:.2e} (tolerance {TOLERANCE:g})")
    if worst > TOLERANCE:
        raise SystemExit("bootstrap replicates differ from the reference")


if __name__ == "__main__":
    main()
