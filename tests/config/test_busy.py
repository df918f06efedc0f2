"""A database locked past its timeout: the API answers 503 + Retry-After (never a 500), writes
nothing, and the same request succeeds once after the lock is gone."""

from __future__ import annotations

import json
import logging
import uuid

import pytest
from django.db import OperationalError
from django.test import RequestFactory

from annotator.models import Segment
from annotator.services.assignments import assignment_next
from common.busy import server_error
from tests.annotator.factories import make_project, make_rater
from tests.busy import assert_busy, backend_write_lock, short_timeout, sqlite_write_lock

# Requests must commit for real: a test transaction would itself hold SQLite's write lock.
pytestmark = pytest.mark.django_db(transaction=True)

__all__ = ["short_timeout"]  # a fixture, used by name

LOCKS = {"sqlite-lock": sqlite_write_lock, "backend-flock": backend_write_lock}


@pytest.mark.parametrize("lock", LOCKS.values(), ids=LOCKS.keys())
def test_a_segment_put_on_a_locked_database_is_503_then_saved_once(
    demo_dir, client, short_timeout, lock, caplog
):
    project = make_project(demo_dir)
    rater = make_rater("rater", project)
    client.force_login(rater)
    assignment = assignment_next(project=project, rater=rater).assignment
    url = f"/api/assignments/{assignment.pk}/segments/{uuid.uuid4()}"
    body = json.dumps({"base_version": 0, "start": 1.0, "end": 2.0, "level": 3})

    def put():
        return client.put(url, data=body, content_type="application/json")

    with lock(), caplog.at_level(logging.WARNING):
        refused = put()
        assert_busy(refused)
        assert set(refused.json()["error"]) == {"code", "message", "details"}
        assert_busy(client.delete(url + "?base_version=0"))
        assert not Segment.objects.exists()
    # A busy database is not a crash: one warning per refusal, no error and no traceback.
    assert [(r.name, r.levelname) for r in caplog.records] == [("gesturelab.busy", "WARNING")] * 2
    saved = put()
    assert saved.status_code == 200 and saved.json()["version"] == 1
    again = put()  # the autosave's repeat after a lost answer
    assert again.status_code == 200 and again.json()["version"] == 1
    assert Segment.objects.get().version == 1


def test_the_500_handler_answers_busy_for_errors_outside_views_and_500_otherwise():
    request = RequestFactory().get("/s/some-token/")
    try:
        raise OperationalError("database is locked")
    except OperationalError:
        response = server_error(request)
    assert_busy(response, json_body=False)
    try:
        raise OperationalError("no such table: annotator_segment")
    except OperationalError:
        assert server_error(request).status_code == 500
