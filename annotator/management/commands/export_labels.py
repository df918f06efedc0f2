"""manage.py export_labels SLUG [SLUG] OUTDIR [--fps F] [--mode M] [--with-media]"""

from __future__ import annotations

from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from annotator.services import ExportError, labels_export
from core_model.formats import BEAT_LABEL_FPS


class Command(BaseCommand):
    help = (
        "Export fused labels as BEAT sem/emo files, per-frame .npy arrays, one consensus "
        "gesture list per take (gestures/<stem>.csv) and a manifest that describes each file; "
        "give a semantic and an emotion project to export both side by side."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slugs", nargs="+", metavar="SLUG")
        parser.add_argument("out_dir", type=Path, metavar="OUTDIR")
        parser.add_argument("--fps", type=float, default=BEAT_LABEL_FPS)
        parser.add_argument("--mode", choices=["product", "segment", "keyword"], default="product")
        parser.add_argument(
            "--with-media",
            action="store_true",
            help="also copy each take's BVH, WAV, TextGrid and facial JSON (a training set)",
        )

    def handle(self, *args, slugs, out_dir: Path, fps: float, mode: str, **options) -> None:
        projects = []
        for slug in slugs:
            project = AnnotationProject.objects.filter(slug=slug).first()
            if project is None:
                raise CommandError(f"no project {slug!r}")
            projects.append(project)
        try:
            manifest = labels_export(
                projects=projects,
                out_dir=out_dir,
                fps=fps,
                mode=mode,
                with_media=options["with_media"],
            )
        except ExportError as error:
            raise CommandError(str(error)) from error
        for stem, entry in manifest["takes"].items():
            parts = []
            if "sem_rows" in entry:
                parts.append(
                    f"{entry['sem_rows']} sem rows, {entry['consensus_gestures']} consensus "
                    f"gesture(s), from {len(entry['sem_raters'])} rater(s)"
                )
            if "emo_rows" in entry:
                parts.append(
                    f"{entry['emo_rows']} emo rows, {entry['emotion_tie_frames']} tie frame(s)"
                )
            self.stdout.write(f"{stem}: {'; '.join(parts)}")
        self.stdout.write(
            self.style.SUCCESS(
                f"{len(manifest['takes'])} take(s) exported to {out_dir} "
                f"(content hash {manifest['content_hash'][:12]})"
            )
        )
