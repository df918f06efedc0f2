"""The permission matrix of docs/SECURITY.md, checked: every URL × role answers as written there.

The table in the document is the source of truth. One test fails when a route of the URLconf has
no row (so a new view cannot ship without a decision about who may call it); the other sends
every row's request as each role, each inside a rolled-back transaction so that one role's write
does not change what the next one sees, and lists every cell whose answer differs.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import pytest
from django.conf import settings
from django.contrib.auth import get_user_model
from django.db import transaction
from django.test import Client
from django.urls import Resolver404, URLPattern, URLResolver, get_resolver, resolve, reverse

from annotator.models import ImportJob
from annotator.services.assignments import assignment_next
from runs.models import ModelRun
from studies.models import StimulusGeneration
from tests.annotator.factories import make_project, make_rater, put_segment
from tests.studies.factories import make_study, start, to_trials, watched

SECURITY_MD = Path(__file__).resolve().parent.parent / "docs" / "SECURITY.md"
ROLES = ("anonymous", "participant", "annotator", "staff")
UNKNOWN_TOKEN = "not-a-participant-token"
NEW_SEGMENT = "6b0c5f0e-8d3c-4d47-9d0e-2b7f3a1c9e55"

# Request bodies: the smallest valid input, so that a 200 means "allowed and done" and a
# refusal is about the role, not about the input.
BODIES = {
    ("PUT", "api:segment_write"): {
        "base_version": 0,
        "start": 1.0,
        "end": 2.0,
        "level": 1,
        "keywords": [],
    },
    ("POST", "api:heartbeat"): {"active_seconds": 5},
}
FORMS = {
    ("POST", "participate:trial_played"): {"play_seconds": "2.0"},  # the clips last 2 s
    ("POST", "annotator:assignment_action"): {"username": "other"},
}


@dataclass(frozen=True)
class Row:
    method: str
    path: str
    expected: dict[str, str]

    @property
    def key(self) -> str:
        return f"{self.method} {self.path}"


def matrix_rows() -> list[Row]:
    """Return the rows of the permission table in docs/SECURITY.md."""
    rows = []
    header = None
    for line in SECURITY_MD.read_text().splitlines():
        if not line.startswith("|"):
            header = None  # a table ends at the first line that is not a row
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if set(cells[0]) <= {"-", ":"}:
            continue
        if cells[0] == "request":
            header = cells
            continue
        if header is None:
            continue
        method, path = cells[0].strip("`").split(" ", 1)
        expected = {role: cells[header.index(role)].strip("`") for role in ROLES}
        rows.append(Row(method=method, path=path, expected=expected))
    return rows


def _routes(patterns, prefix: str = ""):
    for pattern in patterns:
        if isinstance(pattern, URLResolver):
            yield from _routes(pattern.url_patterns, prefix + str(pattern.pattern))
        elif isinstance(pattern, URLPattern):
            yield prefix + str(pattern.pattern), pattern


def _route_of(path: str) -> str:
    return resolve(path.split("?")[0]).route


SAMPLE = {
    "assignment": "1",
    "other_assignment": "2",
    "new_segment": NEW_SEGMENT,
    "segment": NEW_SEGMENT,
    "project": "p",
    "study": "s1",
    "take": "1",
    "stem": "x",
    "job": "1",
    "run": "1",
    "stimulus": "1",
    "generation": "1",
    "token": "t",
    "join": "j",
    "seq": "1",
}


def _documented_routes(rows: list[Row]) -> tuple[set[str], list[str]]:
    """Return the URLconf routes the rows resolve to and the rows that resolve to none."""
    routes, stale = set(), []
    for row in rows:
        try:
            routes.add(_route_of(row.path.format(**SAMPLE)))
        except Resolver404:
            stale.append(row.key)
    return routes, stale


def test_the_security_matrix_names_exactly_the_routes_of_the_urlconf():
    rows = matrix_rows()
    documented, stale = _documented_routes(rows)
    assert not stale, f"rows of docs/SECURITY.md that match no route: {stale}"
    # Django's admin is one URLconf of its own: its rows stand for all of its routes.
    admin_documented = {route for route in documented if route.startswith("admin/")}
    assert admin_documented, "docs/SECURITY.md has no row for the admin"
    routes = {route for route, _ in _routes(get_resolver().url_patterns)}
    public = {route for route in routes if not route.startswith("admin/")}
    documented -= admin_documented
    assert documented == public, f"routes without a row: {sorted(public - documented)}"


def test_every_row_names_an_answer_for_every_role():
    rows = matrix_rows()
    assert rows, "no permission table found in docs/SECURITY.md"
    for row in rows:
        for role, cell in row.expected.items():
            assert re.fullmatch(r"\d{3}( → \S+)?", cell), f"{row.key} / {role}: {cell!r}"


def _finished_run(project, stem: str) -> ModelRun:
    """Return a finished run whose folder holds a checkpoint, a last epoch's one and a test take."""
    run = ModelRun.objects.create(project=project, config="tiny", status=ModelRun.Status.DONE)
    model = Path(settings.VAR_DIR) / "runs" / f"run-{run.pk:05d}" / "model"
    (model / "checkpoints").mkdir(parents=True)
    (model / "test").mkdir()
    (model / "best.pt").write_bytes(b"weights")
    (model / "checkpoints" / "epoch_0002.pt").write_bytes(b"training state")
    (model / "test" / f"{stem}.bvh").write_text("HIERARCHY\n")
    evaluated = {"checkpoint": "best.pt", "epoch": 1, "epochs": 2, "rule": "val_fgd"}
    ModelRun.objects.filter(pk=run.pk).update(
        run_dir=str(model.parent), metrics={"evaluated": evaluated, "takes": {stem: {}}}
    )
    run.refresh_from_db()
    return run


@pytest.fixture
def world(demo_dir, django_capture_on_commit_callbacks):
    project = make_project(demo_dir, slug="p", raters_per_take=3)
    owner = make_rater("owner", project)
    other = make_rater("other", project)
    staff = make_rater("boss", staff=True)
    assignment = assignment_next(project=project, rater=owner).assignment
    segment = put_segment(assignment, owner, start=3.0, end=4.0, level=1)
    others = assignment_next(project=project, rater=other).assignment
    take = assignment.take
    study = make_study(project, slug="s1")
    participant_client = Client()
    participant = start(participant_client, study)
    to_trials(participant_client, participant)
    participant.refresh_from_db()
    trial = participant.trials.order_by("seq").first()
    participant_client.get(reverse("participate:trial", args=[participant.token, trial.seq]))
    watched(trial)
    job = ImportJob.objects.create(project=project, created_by=staff, upload_dir="/nonexistent")
    run = _finished_run(project, take.stem)
    generation = StimulusGeneration.objects.create(
        study=study,
        model_run=run,
        take=take,
        start=0.5,
        end=2.5,
        method="camn",
        source_segment=f"{take.stem}@500-2500",
        status=StimulusGeneration.Status.FAILED,
    )
    project.join_token = project.join_token or "join-token-for-tests"
    project.save()
    values = {
        "assignment": assignment.pk,
        "other_assignment": others.pk,
        "new_segment": NEW_SEGMENT,
        "segment": segment.pk,
        "project": project.slug,
        "study": study.slug,
        "take": take.pk,
        "stem": take.stem,
        "job": job.pk,
        "run": run.pk,
        "stimulus": study.stimuli.order_by("pk").first().pk,
        "generation": generation.pk,
        "token": participant.token,
        "join": project.join_token,
        "seq": trial.seq,
    }
    assert get_user_model().objects.filter(is_superuser=True).count() == 0
    credentials = {"annotator": owner, "staff": staff, "participant": participant_client.cookies}
    return values, credentials


def _client(role: str, credentials: dict) -> Client:
    """Return a fresh client holding the role's credentials (a login or the participant's cookie)."""
    client = Client()
    if role == "participant":
        client.cookies = credentials["participant"]
    elif role != "anonymous":
        client.force_login(credentials[role])
    return client


def _send(client: Client, row: Row, values: dict, role: str):
    if role != "participant":
        values = {**values, "token": UNKNOWN_TOKEN}
    path = row.path.format(**values)
    name = (row.method, resolve(path.split("?")[0]).view_name)
    if name in BODIES:
        return client.generic(
            row.method, path, json.dumps(BODIES[name]), content_type="application/json"
        )
    if row.method == "POST":
        return client.post(path, FORMS.get(name, {}))
    return client.generic(row.method, path)


def _answer(response, expected: str) -> str:
    """Return the response as a matrix cell, in the form of the expected one."""
    status = str(response.status_code)
    if " → " in expected and response.status_code in (301, 302, 303, 307):
        prefix = expected.split(" → ", 1)[1]
        location = response["Location"]
        return f"{status} → {prefix}" if location.startswith(prefix) else f"{status} → {location}"
    return status


@pytest.mark.django_db
def test_every_url_answers_each_role_as_the_security_matrix_says(world):
    values, credentials = world
    rows = matrix_rows()
    # Every route is sent (the loop below cannot pass by finding no table).
    assert _documented_routes(rows)[0] >= {
        route for route, _ in _routes(get_resolver().url_patterns) if not route.startswith("admin/")
    }
    wrong = []
    for row in rows:
        for role in ROLES:
            with transaction.atomic():
                response = _send(_client(role, credentials), row, values, role)
                transaction.set_rollback(True)
            got = _answer(response, row.expected[role])
            if got != row.expected[role]:
                wrong.append(f"{row.key} as {role}: expected {row.expected[role]}, got {got}")
    assert not wrong, "\n".join(wrong)
