"""manage.py import_labels SLUG --rater USERNAME DIR"""

from __future__ import annotations

from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.services import LabelImportError, labels_import


class Command(BaseCommand):
    help = (
        "Import BEAT label files (DIR/sem/*.txt for a semantic project, DIR/emo/*.csv for an "
        "emotion project) as one rater's submitted annotations; all files or none."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("directory", type=Path)
        parser.add_argument("--rater", required=True, help="username (created when missing)")
        parser.add_argument(
            "--skip-unknown-keywords",
            action="store_true",
            help="import rows whose keyword is not in the transcript, without that keyword",
        )

    def handle(self, *args, slug: str, directory: Path, rater: str, **options) -> None:
        project = AnnotationProject.objects.filter(slug=slug).first()
        if project is None:
            raise CommandError(f"no project {slug!r}")
        try:
            imported = labels_import(
                project=project,
                username=rater,
                directory=directory,
                skip_unknown_keywords=options["skip_unknown_keywords"],
            )
        except LabelImportError as error:
            raise CommandError(f"{error} (nothing was imported)") from error
        for labels in imported:
            self.stdout.write(f"{labels.take.stem}: {len(labels.rows)} segment(s)")
            for warning in labels.warnings:
                self.stdout.write(self.style.WARNING(f"    warning: {warning}"))
        self.stdout.write(
            self.style.SUCCESS(f"{len(imported)} take(s) imported for {rater} into {slug}.")
        )
