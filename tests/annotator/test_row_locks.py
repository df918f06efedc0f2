"""A rater's writes lock their own assignment and segment, never the shared project or take rows.

On PostgreSQL `SELECT … FOR UPDATE` locks every row of every joined table: a lock taken through
`select_related("project")` or through a default ordering that joins the project made every
autosave of a project wait for the one before it (bench/load.py: p95 from 1.5 s to 0.2 s).
"""

from __future__ import annotations

import uuid

import pytest
from django.db import transaction

from annotator.services.assignments import assignment_next, assignment_reopen, assignment_submit
from annotator.services.segments import SegmentData, segment_delete, segment_put
from tests.annotator.factories import make_project, make_rater, put_segment
from tests.locks import postgres_only, rows_locked

pytestmark = pytest.mark.django_db(transaction=True)


@pytest.fixture
def two_raters(demo_dir):
    postgres_only()
    project = make_project(demo_dir, raters_per_take=2, allow_overlaps=False)
    raters = [make_rater(name, project) for name in ("a", "b")]
    mine, theirs = (assignment_next(project=project, rater=r).assignment for r in raters)
    return project, raters[0], mine, theirs


def test_a_new_segment_locks_only_the_assignment(two_raters):
    project, rater, mine, theirs = two_raters
    segment_id = uuid.uuid4()
    with transaction.atomic():
        segment = segment_put(
            assignment_id=mine.pk,
            user=rater,
            segment_id=segment_id,
            base_version=0,
            data=SegmentData(start=1.0, end=2.0, level=3),
        )
        locked = rows_locked(mine, segment, project, mine.take, theirs)
    # The new row is not visible to the other connection before the commit.
    assert locked == {mine}


def test_an_edit_and_a_delete_lock_only_the_assignment_and_the_segment(two_raters):
    project, rater, mine, theirs = two_raters
    segment = put_segment(mine, rater, start=1.0, end=2.0, level=3)
    with transaction.atomic():
        edited = segment_put(
            assignment_id=mine.pk,
            user=rater,
            segment_id=segment.pk,
            base_version=segment.version,
            data=SegmentData(start=1.0, end=2.5, level=4),
        )
        assert rows_locked(mine, edited, project, mine.take, theirs) == {mine, edited}
    with transaction.atomic():
        segment_delete(assignment_id=mine.pk, user=rater, segment_id=segment.pk, base_version=2)
        assert rows_locked(mine, segment, project, mine.take, theirs) == {mine, segment}


def test_submitting_and_reopening_leave_the_project_unlocked(two_raters):
    project, rater, mine, theirs = two_raters
    put_segment(mine, rater, start=1.0, end=2.0, level=3, keywords=(0,))
    with transaction.atomic():
        assignment_submit(assignment=mine, user=rater)
        assert rows_locked(mine, project, mine.take, theirs) == {mine}
    with transaction.atomic():
        assignment_reopen(assignment=mine)
        assert rows_locked(mine, project, mine.take, theirs) == {mine}
