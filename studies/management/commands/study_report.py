"""manage.py study_report SLUG [--json]: the study's analysis (core_model.stats.study_analysis)."""

from __future__ import annotations

import json

from django.core.management.base import BaseCommand, CommandError

from studies.models import Study
from studies.report import ANALYSIS_BOOT, ANALYSIS_SEED, missing_clips, study_analysis_report


def _number(value, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _interval(ci, digits: int = 3) -> str:
    return "—" if not ci else f"[{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


class Command(BaseCommand):
    help = (
        "Analyse a study: per method and question n, mean, median and CIs; correlations of "
        "clip and method means with SRGR (per clip and ÷ 0.165), L1 diversity, PCK and "
        "BeatAlign; Williams' test and the paired bootstrap; α; method tests; the sample."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("--json", action="store_true", help="print the whole report as JSON")
        parser.add_argument(
            "--n-boot",
            type=int,
            default=ANALYSIS_BOOT,
            help=f"bootstrap resamples (default {ANALYSIS_BOOT}, as the analysis page)",
        )
        parser.add_argument(
            "--seed",
            type=int,
            default=ANALYSIS_SEED,
            help=f"resampling seed (default {ANALYSIS_SEED}, as the analysis page)",
        )
        parser.add_argument(
            "--include-incomplete", action="store_true", help="also unfinished participants"
        )

    def handle(self, *args, slug: str, **options) -> None:
        study = Study.objects.filter(slug=slug).first()
        if study is None:
            raise CommandError(f"no study {slug!r}")
        report = study_analysis_report(
            study,
            n_boot=options["n_boot"],
            seed=options["seed"],
            include_incomplete=options["include_incomplete"],
        )
        if options["json"]:
            self.stdout.write(json.dumps(report, indent=2, allow_nan=False))
            return
        self._text(study, report)

    def _text(self, study: Study, report: dict) -> None:
        write = self.stdout.write
        counts, settings = report["counts"], report["settings"]
        labels = report["study"]["metric_labels"]
        write(
            f"{study.slug}: {counts['ratings']} ratings, {counts['participants']} participants, "
            f"{counts['stimuli']} clips, {counts['excluded_participants']} excluded"
        )
        write(
            f"resampling: {settings['n_boot']} bootstrap resamples, seed {settings['seed']}, "
            f"{settings['confidence']:.0%} intervals (the analysis page's defaults)"
        )
        for text in settings["models"].values():
            write(f"  model: {text}")
        sample = report["sample"]
        minutes = sample["completion_minutes"]
        write(f"\nsample: {sample['n']} participants analysed")
        if minutes["n"]:
            write(
                f"  completion time: median {minutes['median']:.1f} min, IQR "
                f"{minutes['iqr'][0]:.1f}–{minutes['iqr'][1]:.1f} min, n {minutes['n']}"
            )
        for question in sample["demographics"].values():
            answers = ", ".join(f"{a['label']} {a['count']}" for a in question["answers"])
            write(f"  {question['label']}: {answers or '—'}")
        for question in report["questions"]:
            write(f"\n{question}")
            for method, by_question in report["methods"].items():
                s = by_question.get(question)
                if not s or not s["n"]:
                    continue
                write(
                    f"  {method:20s} n {s['n']:5d}  mean {_number(s['mean'], 2)} "
                    f"{_interval(s['ci'], 2)}  median {_number(s['median'], 1)}"
                )
            for metric, kinds in report["correlations"].get(question, {}).items():
                c = kinds["spearman"]
                w = report["correlations_within_method"][question][metric]
                m = report["correlations_method_level"][question][metric]["kendall"]
                write(
                    f"  {labels.get(metric, metric)}:\n"
                    f"    clip-level Spearman ρ {_number(c['r'])} {_interval(c['ci'])} "
                    f"p {c['p_text']} n {c['n']}\n"
                    f"    within-method Pearson r {_number(w['r'])} {_interval(w['ci'])} "
                    f"p {w['p_text']} n {w['n']}\n"
                    f"    method-level Kendall τ {_number(m['r'])} p {m['p_text']} n {m['n']}"
                )
            for missing in missing_clips(report, question):
                write(
                    f"  {len(missing['stimuli'])} clip(s) without {missing['label']} "
                    f"({', '.join(map(str, missing['stimuli']))}): {missing['reason']}"
                )
            comparisons = [report["comparison"].get(question, {})]
            comparisons += report["comparison_extra"].get(question, [])
            for cmp in comparisons:
                if not cmp.get("metrics"):
                    continue
                a, b = (labels.get(m, m) for m in cmp["metrics"])
                williams = cmp["williams"]
                paired = cmp["paired_bootstrap"]["spearman"]
                write(
                    f"  {a} vs {b}: Williams t {_number(williams['t'])} p {williams['p_text']} "
                    f"(clips independent); paired bootstrap Δspearman {_number(paired['diff'])} "
                    f"{_interval(paired['ci'])} p {paired['p_text']} {williams['reason']}"
                )
            for pair in report["pairwise"].get(question, []):
                if pair["test"] == "wilcoxon":
                    test = f"Wilcoxon W {_number(pair['statistic'], 1)}, {pair['n_pairs']} pairs"
                else:
                    test = (
                        f"Mann–Whitney U {_number(pair['statistic'], 1)}, "
                        f"n {pair['n_a']} + {pair['n_b']}"
                    )
                write(
                    f"  {pair['a']} vs {pair['b']}: {test}, p {pair['p_text']}, "
                    f"Holm {pair['p_holm_text']}{' *' if pair['significant'] else ''}"
                )
        for excluded in report["excluded"]:
            write(f"excluded {excluded['participant']}: {excluded['reason']}")
