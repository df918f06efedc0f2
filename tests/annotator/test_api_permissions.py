"""Every API endpoint × role: anonymous, another rater, the assignment's rater, staff."""

from __future__ import annotations

import json
import uuid

import pytest
from django.test import Client

from annotator.models import Segment
from annotator.services.assignments import assignment_next
from tests.annotator.factories import make_project, make_rater, put_segment

pytestmark = pytest.mark.django_db

SEGMENT = {"base_version": 0, "start": 1.0, "end": 2.0, "level": 1, "keywords": []}


@pytest.fixture
def world(demo_dir):
    project = make_project(demo_dir, raters_per_take=3)
    owner = make_rater("owner", project)
    other = make_rater("other", project)
    outsider = make_rater("outsider")
    staff = make_rater("boss", staff=True)
    assignment = assignment_next(project=project, rater=owner).assignment
    existing = put_segment(assignment, owner, start=3.0, end=4.0, level=1)
    return {
        "project": project,
        "assignment": assignment,
        "segment": existing,
        "users": {"owner": owner, "other": other, "outsider": outsider, "staff": staff},
    }


def _client(world, role: str) -> Client:
    client = Client()
    if role != "anonymous":
        client.force_login(world["users"][role])
    return client


def _call(client: Client, world, endpoint: str):
    a = world["assignment"].pk
    s = world["segment"].pk
    slug = world["project"].slug
    if endpoint == "list":
        return client.get("/api/assignments")
    if endpoint == "detail":
        return client.get(f"/api/assignments/{a}")
    if endpoint == "segments":
        return client.get(f"/api/assignments/{a}/segments")
    if endpoint == "put":
        return client.put(
            f"/api/assignments/{a}/segments/{uuid.uuid4()}",
            data=json.dumps(SEGMENT),
            content_type="application/json",
        )
    if endpoint == "delete":
        return client.delete(f"/api/assignments/{a}/segments/{s}?base_version=1")
    if endpoint == "heartbeat":
        return client.post(
            f"/api/assignments/{a}/heartbeat",
            data=json.dumps({"active_seconds": 5}),
            content_type="application/json",
        )
    if endpoint == "submit":
        return client.post(f"/api/assignments/{a}/submit")
    if endpoint == "next":
        return client.post(f"/api/projects/{slug}/next")
    raise AssertionError(endpoint)


# Expected status per endpoint for: anonymous, another rater, an outsider, the owner, staff.
MATRIX = {
    "list": (401, 200, 200, 200, 200),
    "detail": (401, 404, 404, 200, 200),
    "segments": (401, 404, 404, 200, 200),
    "put": (401, 404, 404, 200, 403),
    "delete": (401, 404, 404, 200, 403),
    "heartbeat": (401, 404, 404, 200, 403),
    "submit": (401, 404, 404, 200, 403),
    "next": (401, 200, 404, 200, 200),
}
ROLES = ("anonymous", "other", "outsider", "owner", "staff")
# The operation each MATRIX row calls, as the OpenAPI schema names it (path below the API's root).
OPERATIONS = {
    "list": ("get", "/assignments"),
    "detail": ("get", "/assignments/{assignment_id}"),
    "segments": ("get", "/assignments/{assignment_id}/segments"),
    "put": ("put", "/assignments/{assignment_id}/segments/{segment_id}"),
    "delete": ("delete", "/assignments/{assignment_id}/segments/{segment_id}"),
    "heartbeat": ("post", "/assignments/{assignment_id}/heartbeat"),
    "submit": ("post", "/assignments/{assignment_id}/submit"),
    "next": ("post", "/projects/{slug}/next"),
}


@pytest.mark.parametrize("endpoint", sorted(MATRIX))
def test_endpoint_answers_each_role_as_the_matrix_says(world, endpoint):
    # Roles run in order, the owner before staff, so staff meet the owner's changes.
    for role, expected in zip(ROLES, MATRIX[endpoint], strict=True):
        before = list(Segment.objects.values_list("pk", "version", "deleted"))
        response = _call(_client(world, role), world, endpoint)
        assert response.request["REQUEST_METHOD"] == OPERATIONS[endpoint][0].upper()
        assert response.status_code == expected, (role, response.content[:200])
        if expected != 200:
            assert "error" in response.json(), role
            assert list(Segment.objects.values_list("pk", "version", "deleted")) == before, role


def test_every_api_route_is_in_the_matrix():
    from config.api import api

    operations = {
        (method, path)
        for path, view in api.get_openapi_schema(path_prefix="")["paths"].items()
        for method in view
    }
    assert set(OPERATIONS) == set(MATRIX)
    assert set(OPERATIONS.values()) == operations, {
        "not in the matrix": sorted(operations - set(OPERATIONS.values())),
        "no such operation": sorted(set(OPERATIONS.values()) - operations),
    }
