"""manage.py make_demo_data OUTDIR [--takes N] [--seconds S] [--seed K]"""

from __future__ import annotations

from pathlib import Path

from django.core.management.base import BaseCommand

from core_model.demo import make_demo_data


class Command(BaseCommand):
    help = "Synthesise BEAT-format demo takes (motion, audio, words, face, raters' labels)."

    def add_arguments(self, parser) -> None:
        parser.add_argument("out_dir", type=Path)
        parser.add_argument("--takes", type=int, default=4)
        parser.add_argument("--seconds", type=float, default=30.0)
        parser.add_argument("--seed", type=int, default=0)

    def handle(self, *args, out_dir: Path, takes: int, seconds: float, seed: int, **options):
        stems = make_demo_data(out_dir, takes=takes, seconds=seconds, seed=seed)
        for stem in stems:
            self.stdout.write(f"wrote {stem}")
        self.stdout.write(self.style.SUCCESS(f"{len(stems)} take(s) in {out_dir}"))
