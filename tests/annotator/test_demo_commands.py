"""make_demo_data and seed_demo (what make run calls)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from django.contrib.auth import authenticate, get_user_model
from django.core.management import call_command

from annotator.models import AnnotationProject, Assignment, ProjectTake, Segment, Take

pytestmark = pytest.mark.django_db


def test_make_demo_data_writes_beat_layout(tmp_path):
    out = io.StringIO()
    call_command("make_demo_data", str(tmp_path), takes=1, seconds=3, seed=1, stdout=out)
    stem = next(tmp_path.glob("*.bvh")).stem
    for suffix in (".bvh", ".wav", ".TextGrid", ".json"):
        assert (tmp_path / f"{stem}{suffix}").is_file()
    assert (tmp_path / "sem" / f"{stem}.txt").is_file()
    assert (tmp_path / "emo" / f"{stem}.csv").is_file()
    assert "1 take(s)" in out.getvalue()


def test_seed_demo_creates_projects_accounts_and_is_idempotent(settings):
    out = io.StringIO()
    call_command("seed_demo", takes=2, seconds=4, stdout=out)
    semantic = AnnotationProject.objects.get(slug="demo-semantic")
    emotion = AnnotationProject.objects.get(slug="demo-emotion")
    assert semantic.kind == "semantic" and emotion.kind == "emotion"
    assert semantic.takes.count() == emotion.takes.count() == 2
    credentials = json.loads((Path(settings.VAR_DIR) / "demo-credentials.json").read_text())
    assert set(credentials) == {"demo-staff", "annotator1", "annotator2"}
    for username, password in credentials.items():
        assert username in out.getvalue() and password in out.getvalue()
        assert authenticate(username=username, password=password) is not None
    assert get_user_model().objects.get(username="demo-staff").is_staff
    assert {"annotator1", "annotator2"} <= set(
        semantic.annotators.values_list("username", flat=True)
    )

    for project in (semantic, emotion):
        gold = ProjectTake.objects.get(project=project, gold_assignment__isnull=False)
        assert gold.take == project.takes.order_by("stem").first()
        assert gold.gold_assignment.rater.username == "demo-staff"
        assert gold.gold_assignment.segments.exists()
        for rater in ("rater_b", "rater_c"):
            submitted = Assignment.objects.filter(project=project, rater__username=rater)
            assert submitted.filter(status="submitted").count() == 2
        for annotator in ("annotator1", "annotator2"):
            handed = Assignment.objects.get(project=project, rater__username=annotator)
            assert handed.purpose == "qualification" and handed.take == gold.take
    segments = Segment.objects.count()

    again = io.StringIO()
    call_command("seed_demo", takes=2, seconds=4, stdout=again)
    assert Take.objects.count() == 2
    assert get_user_model().objects.count() == 5
    assert Segment.objects.count() == segments
    for username, password in credentials.items():
        assert password in again.getvalue()
        assert authenticate(username=username, password=password) is not None


def test_seed_demo_can_add_the_demo_study_and_queue_a_model_run(settings):
    from runs.models import ModelRun
    from studies.models import Study

    settings.GESTURELAB_DEMO_STUDY = True
    settings.GESTURELAB_DEMO_MODEL_RUN = True
    settings.TASKS = {"default": {"BACKEND": "django_tasks.backends.dummy.DummyBackend"}}
    call_command("seed_demo", takes=2, seconds=6, stdout=io.StringIO())
    study = Study.objects.get(slug="demo-study")
    assert study.stimuli.exists()
    run = ModelRun.objects.get()
    assert run.project.slug == "demo-semantic" and run.config == "tiny"
    assert run.status == "queued"
    call_command("seed_demo", takes=2, seconds=6, stdout=io.StringIO())
    assert ModelRun.objects.count() == 1 and Study.objects.count() == 1
