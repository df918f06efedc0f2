"""manage.py export_via3 SLUG --rater USERNAME OUT.json"""

from __future__ import annotations

import json
from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.services import LabelImportError, via3_export
from core_model.atomic import atomic_file


class Command(BaseCommand):
    help = "Write one rater's segments of a project as a VIA3 project JSON."

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("out", type=Path)
        parser.add_argument("--rater", required=True)

    def handle(self, *args, slug: str, out: Path, rater: str, **options) -> None:
        project = AnnotationProject.objects.filter(slug=slug).first()
        if project is None:
            raise CommandError(f"no project {slug!r}")
        try:
            document = via3_export(project=project, username=rater)
        except LabelImportError as error:
            raise CommandError(str(error)) from error
        with atomic_file(out) as partial:
            partial.write_text(json.dumps(document, indent=1))
        self.stdout.write(
            f"{len(document['metadata'])} segment(s) of {len(document['view'])} take(s) → {out}"
        )
