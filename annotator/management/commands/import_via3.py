"""manage.py import_via3 SLUG --rater USERNAME IN.json"""

from __future__ import annotations

import json
from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.services import LabelImportError, via3_import


class Command(BaseCommand):
    help = "Import a VIA3 project's temporal segments as one rater's submitted annotations."

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("source", type=Path)
        parser.add_argument("--rater", required=True, help="username (created when missing)")

    def handle(self, *args, slug: str, source: Path, rater: str, **options) -> None:
        project = AnnotationProject.objects.filter(slug=slug).first()
        if project is None:
            raise CommandError(f"no project {slug!r}")
        try:
            document = json.loads(source.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as error:
            raise CommandError(f"{source}: {error}") from error
        except json.JSONDecodeError as error:
            raise CommandError(f"{source}:{error.lineno}: invalid JSON: {error.msg}") from error
        try:
            imported = via3_import(project=project, username=rater, document=document)
        except LabelImportError as error:
            raise CommandError(f"{source}: {error} (nothing was imported)") from error
        rows = sum(len(labels.rows) for labels in imported)
        self.stdout.write(
            self.style.SUCCESS(f"{rows} segment(s) of {len(imported)} take(s) imported")
        )
