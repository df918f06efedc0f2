"""manage.py study_power SLUG [--json]: the study planner (core_model.stats.power), as its page computes it."""

from __future__ import annotations

import json

from django.core.management.base import BaseCommand, CommandError

from studies.forms import PowerForm
from studies.models import Study
from studies.planning import study_power

# Command options that are form fields of the same name (dashes for underscores).
_FIELDS = (
    "question",
    "participants",
    "simulations",
    "seed",
    "alpha",
    "effect_size",
    "rater_sd",
    "clip_sd",
    "residual_sd",
    "rho_srgr",
    "rho_l1div",
    "rho_srgr_l1div",
    "excluded_share",
)


def _mean(text: str) -> tuple[str, str]:
    name, sep, value = text.rpartition("=")
    if not sep or not name:
        raise CommandError(f"--mean takes METHOD=VALUE, not {text!r}")
    return name, value


def _cell(entry: dict) -> str:
    return f"{entry['power']:.2f} [{entry['ci'][0]:.2f}, {entry['ci'][1]:.2f}]"


class Command(BaseCommand):
    help = (
        "Plan a study: simulate participants under assumed effects (or the study's ratings so "
        "far, --pilot) and print the power of each method pair's test (Holm) and of Williams' "
        "test of SRGR against L1 diversity per number of participants. The defaults and the "
        "numbers are the planner page's (/studies/SLUG/plan/) for the same options and seed."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("--json", action="store_true", help="print the whole plan as JSON")
        parser.add_argument("--question", help="question key (default: the study's first)")
        parser.add_argument(
            "--pilot",
            action="store_true",
            help="estimate the effects from the study's ratings so far instead of assuming them",
        )
        parser.add_argument(
            "--participants", help="numbers of participants, e.g. 10,20,40 (default 10,…,160)"
        )
        parser.add_argument("--simulations", type=int, help="simulated studies per number")
        parser.add_argument("--seed", type=int)
        parser.add_argument("--alpha", type=float)
        parser.add_argument(
            "--mean",
            action="append",
            default=[],
            type=_mean,
            metavar="METHOD=VALUE",
            help="assumed mean rating of a method (give every method, or none); repeatable",
        )
        parser.add_argument("--effect-size", type=float, help="used when no --mean is given")
        parser.add_argument("--rater-sd", type=float)
        parser.add_argument("--clip-sd", type=float)
        parser.add_argument("--residual-sd", type=float)
        parser.add_argument("--rho-srgr", type=float)
        parser.add_argument("--rho-l1div", type=float)
        parser.add_argument("--rho-srgr-l1div", type=float)
        parser.add_argument("--excluded-share", type=float)

    def handle(self, *args, slug: str, **options) -> None:
        study = Study.objects.filter(slug=slug).first()
        if study is None:
            raise CommandError(f"no study {slug!r}")
        data = PowerForm.defaults(study)
        data.update({k: str(options[k]) for k in _FIELDS if options.get(k) is not None})
        data["source"] = "pilot" if options["pilot"] else "assumed"
        fields = PowerForm(study=study)
        index = dict(zip(fields.methods, fields.mean_fields, strict=True))
        for method, value in options["mean"]:
            if method not in index:
                raise CommandError(f"no method {method!r} (the study has {', '.join(index)})")
            data[index[method]] = value
        form = PowerForm(data, study=study)
        if not form.is_valid():
            errors = "; ".join(f"{k}: {' '.join(v)}" for k, v in form.errors.items())
            raise CommandError(errors)
        try:
            result = study_power(study, **form.plan_options())
        except ValueError as error:
            raise CommandError(str(error)) from error
        if options["json"]:
            self.stdout.write(json.dumps(result, indent=2, allow_nan=False))
            return
        settings = result["settings"]
        question = result["study"]["question"]
        self.stdout.write(
            f"{study.slug}, question {question['key']} ({question['points']} points): "
            f"{settings['simulations']} simulated studies per point, seed {settings['seed']}, "
            f"α {settings['alpha']}, power [{settings['confidence']:.0%} Clopper–Pearson]"
        )
        for point in result["points"]:
            self.stdout.write(
                f"\n{point['participants']} participants (recruit {point['recruit']}, "
                f"{point['ratings_per_clip']:.1f} ratings per clip)"
            )
            for row in point["pairs"]:
                self.stdout.write(f"  {row['a']} vs {row['b']:20s} {row['test']:12s} {_cell(row)}")
            self.stdout.write(
                f"  Williams' test, SRGR vs L1 diversity ({point['clips_rated']} clips): "
                f"{_cell(point['williams'])}"
            )
        target = result["participants_for_target"]
        self.stdout.write(f"\nfirst n on the grid with power ≥ {settings['target_power']:.0%}:")
        for row in target["pairs"]:
            self.stdout.write(f"  {row['a']} vs {row['b']}: {row['participants'] or 'not reached'}")
        self.stdout.write(f"  Williams' test: {target['williams'] or 'not reached'}")
