"""manage.py make_demo_study SLUG: a Likert study of the demo takes' ground truth and baselines."""

from __future__ import annotations

from django.core.exceptions import ValidationError
from django.core.management.base import BaseCommand, CommandError

from annotator.models import AnnotationProject
from studies.models import Study
from studies.services import question_add, stimuli_add_baselines, study_create, study_open

DEMO_QUESTIONS = (
    (
        "human_likeness",
        "How human-like does the motion of the character look?",
        ("Not at all human-like", "Completely human-like"),
        False,
    ),
    (
        "appropriateness",
        "How well does the motion fit what the character says?",
        ("Not at all", "Perfectly"),
        True,
    ),
)


def demo_windows(duration: float, count: int, seconds: float) -> list[tuple[float, float]]:
    """Return `count` windows of `seconds` (shorter for a short take) spread over a take."""
    length = min(seconds, duration / (count + 1))
    gap = (duration - count * length) / (count + 1)
    return [
        (round(gap + i * (length + gap), 3), round(gap + i * (length + gap) + length, 3))
        for i in range(count)
    ]


class Command(BaseCommand):
    help = (
        "Create an open demo study from the takes of a semantic project (seed_demo's "
        "demo-semantic): per take a few windows, each as ground truth and the baselines "
        "(mismatched, noisy, mean pose), with SRGR against the project's fused labels. "
        "Safe to run again: an existing study is left as it is."
    )

    def add_arguments(self, parser) -> None:
        parser.add_argument("slug")
        parser.add_argument("--project", default="demo-semantic", help="semantic project slug")
        parser.add_argument("--windows", type=int, default=3, help="windows per take (2–3)")
        parser.add_argument("--seconds", type=float, default=4.0, help="length of a window")
        parser.add_argument("--clips", type=int, default=8, help="clips per participant")
        parser.add_argument("--attention-checks", type=int, default=2)

    def handle(self, *args, slug: str, project: str, windows: int, seconds: float, **options):
        if Study.objects.filter(slug=slug).exists():
            self.stdout.write(f"Study {slug} exists; nothing to do.")
            return
        label_project = AnnotationProject.objects.filter(slug=project, kind="semantic").first()
        if label_project is None:
            raise CommandError(f"no semantic project {project!r}: run manage.py seed_demo first")
        takes = list(label_project.takes.order_by("stem"))
        if len(takes) < 2:
            raise CommandError(f"{project} needs two takes or more (mismatched clips)")
        try:
            study = study_create(
                slug=slug,
                title="Demo: gestures of the demo takes",
                instructions="You will watch short clips of a stick figure talking. Some play "
                "without sound. After each clip, rate it on the scales shown.",
                consent_text="This is a demonstration study. Your answers are stored "
                "anonymously and used only to show how the analysis works.",
                clips_per_participant=options["clips"],
                attention_checks=options["attention_checks"],
                label_project=label_project,
            )
            for key, prompt, anchors, audio in DEMO_QUESTIONS:
                question_add(study=study, key=key, prompt=prompt, anchors=anchors, audio=audio)
            count = 0
            for take in takes:
                spans = demo_windows(take.duration, windows, seconds)
                count += len(stimuli_add_baselines(study=study, take=take, windows=spans))
            study_open(study=study)
        except ValidationError as error:
            Study.objects.filter(slug=slug).delete()
            raise CommandError("; ".join(error.messages)) from error
        self.stdout.write(
            self.style.SUCCESS(
                f"Study {slug}: {count} clips of {len(takes)} takes, open at /studies/{slug}/start/"
            )
        )
