"""manage.py export_eaf SLUG OUTDIR: one ELAN .eaf per take (a tier per rater + fused tracks)."""

from __future__ import annotations

from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.services import eaf_export
from core_model.atomic import atomic_files_in
from core_model.formats import BEAT_LABEL_FPS


class Command(BaseCommand):
    help = "Write an ELAN .eaf per take: the words, every rater's segments and the fused labels."

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("out_dir", type=Path)
        parser.add_argument("--fps", type=float, default=BEAT_LABEL_FPS)

    def handle(self, *args, slug: str, out_dir: Path, fps: float, **options) -> None:
        project = AnnotationProject.objects.filter(slug=slug).first()
        if project is None:
            raise CommandError(f"no project {slug!r}")
        takes = list(project.takes.order_by("stem"))
        # All the takes' files appear together, or none of them does.
        with atomic_files_in(out_dir) as work:
            for take in takes:
                (work / f"{take.stem}.eaf").write_text(
                    eaf_export(project=project, take=take, fps=fps), encoding="utf-8"
                )
        self.stdout.write(self.style.SUCCESS(f"{len(takes)} .eaf file(s) in {out_dir}"))
