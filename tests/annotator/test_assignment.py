"""Next take: slots, leases, quota, qualification on gold takes; staff actions."""

from __future__ import annotations

import threading
from datetime import timedelta

import pytest
from django.db import close_old_connections, connection
from django.utils import timezone

from annotator.models import Assignment, Qualification
from annotator.services.assignments import (
    assignment_gold_start,
    assignment_next,
    assignment_reassign,
    assignment_release,
    assignment_submit,
    project_take_gold_set,
)
from annotator.services.leases import LeaseLost
from tests.annotator.factories import make_project, make_rater, put_segment

pytestmark = pytest.mark.django_db


def _expire(assignment: Assignment) -> None:
    Assignment.objects.filter(pk=assignment.pk).update(
        leased_until=timezone.now() - timedelta(seconds=1)
    )


def _annotate_and_submit(assignment, user, segments=((1.0, 2.0, 1),)):
    for start, end, level in segments:
        put_segment(assignment, user, start=start, end=end, level=level)
    return assignment_submit(assignment=assignment, user=user)


def test_next_hands_each_rater_a_take_they_have_not_done(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    first, second = make_rater("a", project), make_rater("b", project)
    take_a = assignment_next(project=project, rater=first).assignment
    take_b = assignment_next(project=project, rater=second).assignment
    assert take_a.take_id != take_b.take_id
    assert take_a.status == "active" and take_a.leased_until > timezone.now()


def test_an_active_assignment_is_resumed_not_duplicated(demo_dir):
    project = make_project(demo_dir)
    rater = make_rater("a", project)
    first = assignment_next(project=project, rater=rater).assignment
    again = assignment_next(project=project, rater=rater).assignment
    assert first.pk == again.pk
    assert Assignment.objects.count() == 1


def test_a_rater_never_gets_a_take_twice(demo_dir):
    project = make_project(demo_dir, raters_per_take=3)
    rater = make_rater("a", project)
    seen = []
    while True:
        result = assignment_next(project=project, rater=rater)
        if result.assignment is None:
            break
        seen.append(result.assignment.take_id)
        _annotate_and_submit(result.assignment, rater)
    assert len(seen) == len(set(seen)) == project.takes.count()
    assert result.state == "quota_done"
    assert result.completion_code == project.completion_code


def test_full_takes_are_not_handed_out(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    raters = [make_rater(name, project) for name in ("a", "b", "c")]
    results = [assignment_next(project=project, rater=r) for r in raters]
    assert [r.state for r in results] == ["assigned", "assigned", "no_work"]


def test_expired_lease_returns_the_take_to_the_pool_but_keeps_segments(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    project.takes.remove(*list(project.takes.all())[1:])
    first, second = make_rater("a", project), make_rater("b", project)
    mine = assignment_next(project=project, rater=first).assignment
    put_segment(mine, first, start=1.0, end=2.0, level=1)
    assert assignment_next(project=project, rater=second).state == "no_work"
    _expire(mine)
    theirs = assignment_next(project=project, rater=second).assignment
    assert theirs is not None and theirs.take_id == mine.take_id
    with pytest.raises(LeaseLost):
        put_segment(mine, first, start=3.0, end=4.0, level=1)
    assert mine.segments.count() == 1


def test_expired_lease_is_renewed_when_nobody_took_the_slot(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    rater = make_rater("a", project)
    mine = assignment_next(project=project, rater=rater).assignment
    _expire(mine)
    segment = put_segment(mine, rater, start=1.0, end=2.0, level=1)
    mine.refresh_from_db()
    assert segment.version == 1 and mine.leased_until > timezone.now()


def test_quota_limits_how_many_takes_a_rater_holds(demo_dir):
    project = make_project(demo_dir, raters_per_take=3, quota=1)
    rater = make_rater("a", project)
    first = assignment_next(project=project, rater=rater).assignment
    _annotate_and_submit(first, rater)
    result = assignment_next(project=project, rater=rater)
    assert result.assignment is None and result.state == "quota_done"


@pytest.mark.django_db(transaction=True)
def test_the_last_slot_goes_to_exactly_one_of_two_concurrent_raters(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    project.takes.remove(*list(project.takes.all())[1:])
    raters = [make_rater(name, project) for name in ("a", "b")]
    barrier = threading.Barrier(2)
    results = {}

    def claim(rater):
        try:
            barrier.wait()
            results[rater.username] = assignment_next(project=project, rater=rater).state
        finally:
            close_old_connections()

    threads = [threading.Thread(target=claim, args=(r,)) for r in raters]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(results.values()) == ["assigned", "no_work"], connection.vendor
    assert Assignment.objects.filter(purpose="work").count() == 1


def _gold_project(demo_dir, *, threshold=0.5):
    project = make_project(demo_dir, raters_per_take=2, qualification_threshold=threshold)
    staff = make_rater("boss", staff=True)
    gold_take = project.takes.order_by("stem").first()
    gold = assignment_gold_start(project=project, take=gold_take, user=staff)
    segments = ((0.5, 1.5, 3), (2.0, 3.0, 1), (4.0, 5.0, 8))
    for start, end, level in segments:
        put_segment(gold, staff, start=start, end=end, level=level, keywords=(0,))
    assignment_submit(assignment=gold, user=staff)
    project_take_gold_set(assignment=gold)
    return project, gold_take, segments


def test_new_raters_first_annotate_gold_then_real_takes_when_they_pass(demo_dir):
    project, gold_take, segments = _gold_project(demo_dir)
    rater = make_rater("a", project)
    first = assignment_next(project=project, rater=rater).assignment
    assert first.take_id == gold_take.pk and first.purpose == "qualification"
    for start, end, level in segments:
        put_segment(first, rater, start=start + 0.05, end=end, level=level, keywords=(0,))
    assignment_submit(assignment=first, user=rater)
    qualification = Qualification.objects.get(rater=rater)
    assert qualification.status == "passed" and qualification.score > 0.8
    real = assignment_next(project=project, rater=rater).assignment
    assert real.purpose == "work" and real.take_id != gold_take.pk


def test_a_rater_who_disagrees_with_gold_fails_qualification(demo_dir):
    project, _, _ = _gold_project(demo_dir, threshold=0.5)
    rater = make_rater("a", project)
    first = assignment_next(project=project, rater=rater).assignment
    put_segment(first, rater, start=3.0, end=3.9, level=1)
    assignment_submit(assignment=first, user=rater)
    assert Qualification.objects.get(rater=rater).status == "failed"
    result = assignment_next(project=project, rater=rater)
    assert result.assignment is None and result.state == "failed_qualification"


def test_release_and_reassign_move_the_slot(demo_dir):
    project = make_project(demo_dir, raters_per_take=1)
    project.takes.remove(*list(project.takes.all())[1:])
    first, second = make_rater("a", project), make_rater("b", project)
    mine = assignment_next(project=project, rater=first).assignment
    moved = assignment_reassign(assignment=mine, rater=second)
    mine.refresh_from_db()
    assert mine.status == "released" and moved.rater == second and moved.status == "active"
    assignment_release(assignment=moved)
    assert assignment_next(project=project, rater=first).state == "assigned"
