"""manage.py seed_demo: demo takes, a semantic and an emotion project, demo accounts."""

from __future__ import annotations

import json
import os
from pathlib import Path

from django.conf import settings
from django.contrib.auth import get_user_model
from django.core.management import call_command
from django.core.management.base import BaseCommand, CommandError

from annotator.models import Assignment, ProjectTake
from annotator.services import (
    assignment_next,
    labels_import,
    project_annotators_add,
    project_get_or_create,
    project_take_gold_set,
    takes_import_dir,
    user_create_with_password,
)
from core_model.demo import make_demo_data

DEMO_PROJECTS = (
    ("demo-semantic", "semantic", "Demo: semantic gestures"),
    ("demo-emotion", "emotion", "Demo: emotion"),
)
DEMO_USERS = (("demo-staff", True), ("annotator1", False), ("annotator2", False))
DEMO_RUN_EPOCHS = 3
# Two synthetic raters plus the two demo annotators.
DEMO_RATERS_PER_TAKE = 4
SYNTHETIC_RATERS = ("rater_b", "rater_c")
GOLD_RATER = "rater_a"


class Command(BaseCommand):
    help = (
        "Create the demo: synthesised takes imported into a semantic and an emotion project, "
        "a staff account and two annotators. Safe to run again: it adds only what is missing."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("--takes", type=int, default=4)
        parser.add_argument("--seconds", type=float, default=30.0)
        parser.add_argument("--seed", type=int, default=0)

    def handle(self, *args, takes: int, seconds: float, seed: int, **options) -> None:
        data_dir = Path(settings.VAR_DIR) / "demo-data"
        if not data_dir.is_dir() or not any(data_dir.glob("*.bvh")):
            self.stdout.write(f"Synthesising {takes} demo take(s) of {seconds:g} s in {data_dir} …")
            make_demo_data(data_dir, takes=takes, seconds=seconds, seed=seed)
        projects = []
        for slug, kind, name in DEMO_PROJECTS:
            project, _ = project_get_or_create(
                slug=slug, kind=kind, name=name, raters_per_take=DEMO_RATERS_PER_TAKE
            )
            projects.append(project)
            outcomes = takes_import_dir(root=data_dir, project=project)
            failed = [o for o in outcomes if o.failed]
            if failed:
                raise CommandError("\n".join(o.as_line() for o in failed))
            imported = sum(o.status in ("imported", "added") for o in outcomes)
            self.stdout.write(f"{slug}: {len(outcomes)} take(s), {imported} new.")
        credentials = self._accounts()
        annotators = get_user_model().objects.filter(
            username__in=[u for u, is_staff in DEMO_USERS if not is_staff]
        )
        for project in projects:
            project_annotators_add(project=project, users=annotators)
            self._annotations(project, data_dir, annotators)
        if settings.GESTURELAB_DEMO_MODEL_RUN:
            self._model_run(projects)
        if settings.GESTURELAB_DEMO_STUDY:
            call_command("make_demo_study", "demo-study", stdout=self.stdout)
        self.stdout.write(self.style.SUCCESS("Demo accounts (log in at http://127.0.0.1:8000/):"))
        for username, password in credentials.items():
            self.stdout.write(f"  {username:12s} {password}")

    def _annotations(self, project, data_dir: Path, annotators) -> None:
        # Two synthetic raters' labels make agreement and fusion visible at once; a staff
        # reference annotation of the first take is gold, so new annotators qualify first.
        for rater in SYNTHETIC_RATERS:
            if not Assignment.objects.filter(project=project, rater__username=rater).exists():
                labels_import(
                    project=project, username=rater, directory=data_dir / "raters" / rater
                )
        if not ProjectTake.objects.filter(project=project, gold_assignment__isnull=False).exists():
            first = project.takes.order_by("stem").first()
            labels_import(
                project=project,
                username="demo-staff",
                directory=data_dir / "raters" / GOLD_RATER,
                purpose=Assignment.Purpose.GOLD,
                stems=[first.stem],
            )
            gold = Assignment.objects.get(project=project, take=first, rater__username="demo-staff")
            project_take_gold_set(assignment=gold)
        for annotator in annotators:
            assignment_next(project=project, rater=annotator)

    def _model_run(self, projects) -> None:
        from runs.models import ModelRun
        from runs.services import model_run_create

        semantic, emotion = projects
        if (
            ModelRun.objects.filter(project=semantic)
            .exclude(status=ModelRun.Status.FAILED)
            .exists()
        ):
            return
        run = model_run_create(
            project=semantic, config="tiny", epochs=DEMO_RUN_EPOCHS, emotion_project=emotion
        )
        self.stdout.write(f"Queued demo model run {run.pk} (tiny CaMN); the task worker trains it.")

    def _accounts(self) -> dict[str, str]:
        # Passwords are generated once and kept beside the database, so a second run
        # can print them again without resetting what a user may have changed.
        path = Path(settings.VAR_DIR) / "demo-credentials.json"
        saved = json.loads(path.read_text()) if path.is_file() else {}
        user_model = get_user_model()
        for username, is_staff in DEMO_USERS:
            if username in saved and user_model.objects.filter(username=username).exists():
                continue
            _, saved[username] = user_create_with_password(username=username, is_staff=is_staff)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(saved, indent=2))
        os.chmod(path, 0o600)
        return saved
