"""manage.py import_takes DIR --project SLUG --kind semantic|emotion"""

from __future__ import annotations

from pathlib import Path

from django.core.exceptions import ValidationError
from django.core.management.base import BaseCommand, CommandError

from annotator.services import ImportOutcome, project_get_or_create, takes_import_dir
from annotator.take_sources import TakeError


class Command(BaseCommand):
    help = (
        "Import every BEAT take found under DIR (recursively) into a project, each take "
        "validated completely and written atomically; takes already imported are skipped."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("directory", type=Path)
        parser.add_argument("--project", required=True, help="project slug (created if missing)")
        parser.add_argument("--kind", choices=["semantic", "emotion"], required=True)
        parser.add_argument("--raters-per-take", type=int, default=None)

    def handle(self, *args, directory: Path, project: str, kind: str, **options) -> None:
        try:
            annotation_project, created = project_get_or_create(
                slug=project, kind=kind, raters_per_take=options["raters_per_take"]
            )
        except ValidationError as error:
            raise CommandError("; ".join(error.messages)) from error
        if created:
            self.stdout.write(f"Created {kind} project {project}.")

        def progress(number: int, total: int, outcome: ImportOutcome | None, stem: str) -> None:
            if outcome is None:
                # A terminal shows the take being read until its outcome overwrites the line; a
                # log or pipe gets the outcome lines only (no carriage-return residue).
                if self.stdout.isatty():
                    self.stdout.write(f"[{number}/{total}] {stem} …", ending="\r")
                    self.stdout.flush()
            else:
                style = self.style.ERROR if outcome.failed else self.style.SUCCESS
                self.stdout.write(f"[{number}/{total}] " + style(outcome.as_line()))

        try:
            outcomes = takes_import_dir(
                root=directory, project=annotation_project, on_progress=progress
            )
        except TakeError as error:
            raise CommandError(str(error)) from error
        counts: dict[str, int] = {}
        for outcome in outcomes:
            counts[outcome.status] = counts.get(outcome.status, 0) + 1
        summary = ", ".join(f"{n} {status}" for status, n in sorted(counts.items())) or "no takes"
        self.stdout.write(f"{len(outcomes)} take(s) found under {directory}: {summary}.")
        if counts.get("failed"):
            raise CommandError(f"{counts['failed']} take(s) failed to import (see above).")
