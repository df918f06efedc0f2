"""An autosave stays within its query budget, and renews the lease at most once a minute.

Under load the server's CPU goes mostly to building and running ORM queries (bench/load.py;
sessions 3 and 4 in docs/benchmarks-log.md), so a query more on the autosave is a cost on every rater's every write.
"""

from __future__ import annotations

import json
import uuid
from datetime import timedelta

import pytest
from django.utils import timezone

from common.leases import LEASE_RENEWAL_STEP, lease_renewal_due

pytestmark = pytest.mark.django_db


@pytest.fixture
def autosave(working_rater):
    _, _, assignment, client = working_rater
    url = f"/api/assignments/{assignment.pk}/segments/{uuid.uuid4()}"

    def put(base_version: int, **body):
        body = {"base_version": base_version, "start": 1.0, "end": 2.0, "level": 3, **body}
        return client.put(url, data=json.dumps(body), content_type="application/json")

    return assignment, put


def test_a_new_segment_takes_seven_queries_and_an_edit_eight(
    autosave, django_assert_max_num_queries
):
    # session, user, BEGIN, the assignment found and locked with its project and take, the
    # segment and any overlap, the write, (an edit: its old keywords removed), COMMIT.
    _, put = autosave
    with django_assert_max_num_queries(7):
        created = put(0)
    assert created.status_code == 200, created.content
    with django_assert_max_num_queries(8):
        edited = put(1, end=2.5)
    assert edited.status_code == 200 and edited.json()["version"] == 2


def test_the_lease_is_written_again_only_after_a_minute(autosave):
    assignment, put = autosave
    lease = timedelta(minutes=assignment.project.lease_minutes)
    recent = timezone.now() + lease - LEASE_RENEWAL_STEP / 2
    type(assignment).objects.filter(pk=assignment.pk).update(leased_until=recent)
    assert put(0).status_code == 200
    assignment.refresh_from_db()
    assert assignment.leased_until == recent  # extended half a minute ago: left alone

    stale = timezone.now() + lease - 2 * LEASE_RENEWAL_STEP
    type(assignment).objects.filter(pk=assignment.pk).update(leased_until=stale)
    before = timezone.now()
    assert put(1, end=2.5).status_code == 200
    assignment.refresh_from_db()
    assert assignment.leased_until >= before + lease  # extended from now


def test_renewal_is_due_for_no_lease_and_for_one_extended_over_a_minute_ago():
    now = timezone.now()
    assert lease_renewal_due(leased_until=None, minutes=30, now=now)
    assert lease_renewal_due(leased_until=now + timedelta(minutes=28), minutes=30, now=now)
    assert not lease_renewal_due(leased_until=now + timedelta(minutes=29.5), minutes=30, now=now)
