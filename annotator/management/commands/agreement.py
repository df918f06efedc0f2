"""manage.py agreement SLUG [--fps F] [--json] [--resamples N] [--seed S]"""

from __future__ import annotations

import json

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.selectors.agreement import (
    DEFAULT_RESAMPLES,
    DEFAULT_SEED,
    counts_text,
    interval_text,
    project_agreement_report,
)
from core_model.formats import BEAT_LABEL_FPS


def _format(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


class Command(BaseCommand):
    help = (
        "Print a project's inter-rater agreement: every measure named with its n, pooled with "
        "bootstrap CIs over takes, per take, per rater (with CIs) and against the gold takes."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument(
            "--fps",
            type=float,
            default=BEAT_LABEL_FPS,
            help=f"frame grid (default {BEAT_LABEL_FPS:g})",
        )
        parser.add_argument("--json", action="store_true", help="print the report as JSON")
        parser.add_argument(
            "--resamples",
            type=int,
            default=DEFAULT_RESAMPLES,
            help=f"bootstrap resamples of takes (default {DEFAULT_RESAMPLES}, as the page; 0: none)",
        )
        parser.add_argument(
            "--seed", type=int, default=DEFAULT_SEED, help=f"default {DEFAULT_SEED}, as the page"
        )

    def handle(self, *args, slug: str, fps: float, resamples: int, seed: int, **options) -> None:
        project = AnnotationProject.objects.filter(slug=slug).first()
        if project is None:
            raise CommandError(f"no project {slug!r}")
        if fps <= 0:
            raise CommandError("--fps must be positive")
        if resamples < 0:
            raise CommandError("--resamples must be ≥ 0")
        report = project_agreement_report(project, fps=fps, resamples=resamples, seed=seed)
        if options["json"]:
            self.stdout.write(json.dumps(report, indent=2))
            return
        write = self.stdout.write
        write(
            f"{project.slug} ({project.kind}), {report['takes_rated']} take(s) rated, "
            f"raters: {', '.join(report['raters']) or 'none'}, grid {fps:g} fps"
        )
        boot = report["bootstrap"]
        if resamples:
            write(
                f"Intervals: {boot['confidence']:.0%} {boot['method']}; {boot['resamples']} "
                f"resamples, seed {boot['seed']}"
                + (
                    " (as the agreement page)"
                    if (resamples, seed) == (DEFAULT_RESAMPLES, DEFAULT_SEED)
                    else ""
                )
            )
        for key, value in report["pooled"].items():
            measure = report["measures"][key]
            arrow = "↑" if measure["higher_is_better"] else "↓"
            write(f"  {arrow} {measure['name']} [{key}]")
            interval = interval_text(report["ci"].get(key))
            reason = report["reasons"].get(key, "")
            line = f"      {_format(value)} {interval}  n: {counts_text(measure['n'])}  {reason}"
            write(line.rstrip())
        if report["per_rater"]:
            write(f"Each rater against the others: {report['per_rater_measures']['kappa']}")
        for row in report["per_rater"]:
            flag = f"  ← below {report['flag_below']:.2f}" if row["flagged"] else ""
            write(
                f"  rater {row['rater']:20s} agreement {_format(row['percent'])} "
                f"{interval_text(row.get('percent_ci'))} κ {_format(row['kappa'])} "
                f"{interval_text(row.get('kappa_ci'))} on {row['takes']} take(s), "
                f"{row['frames']:,} frames{flag}"
            )
        gold = report["gold"]
        if gold["takes"]:
            write(
                f"Against the gold takes ({', '.join(gold['takes'])}): {gold['measure']}, "
                f"{gold['fps']:g} fps; qualification threshold {gold['threshold']:.2f}"
            )
        for row in gold["raters"]:
            takes = ", ".join(
                f"{item['take']} {_format(item['value'])}"
                + (f" ({item['reason']})" if item["reason"] else "")
                for item in row["per_take"]
            )
            verdict = (
                "incomplete"
                if row["score"] is None
                else f"score {row['score']:.3f}, {'passes' if row['passes'] else 'fails'}"
            )
            write(
                f"  rater {row['rater']:20s} {takes}; {verdict}; "
                f"recorded: {row['qualification'] or 'no qualification record'}"
            )
