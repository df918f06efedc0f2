"""manage.py export_study SLUG OUT.csv: the study's ratings in long format."""

from __future__ import annotations

from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from core_model.atomic import atomic_file
from studies.export import study_export_csv
from studies.models import Study


class Command(BaseCommand):
    help = "Write a study's ratings as CSV, one row per rating (attention clips flagged)."

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("out", type=Path)

    def handle(self, *args, slug: str, out: Path, **options) -> None:
        study = Study.objects.filter(slug=slug).first()
        if study is None:
            raise CommandError(f"no study {slug!r}")
        with (
            atomic_file(out) as partial,
            open(partial, "w", newline="", encoding="utf-8") as handle,
        ):
            rows = study_export_csv(study, handle)
        self.stdout.write(f"{rows} rating(s) written to {out}")
