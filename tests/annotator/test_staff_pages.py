"""Researcher pages: progress grid, staff actions on assignments, gold; refused to raters."""

from __future__ import annotations

import pytest
from django.urls import reverse

from annotator.models import Assignment, ProjectTake
from annotator.services.assignments import assignment_next, assignment_submit
from tests.annotator.factories import make_project, make_rater, put_segment

pytestmark = pytest.mark.django_db


@pytest.fixture
def project_with_work(demo_dir):
    project = make_project(demo_dir, raters_per_take=2)
    rater = make_rater("rater", project)
    assignment = assignment_next(project=project, rater=rater).assignment
    put_segment(assignment, rater, start=1.0, end=2.0, level=1)
    return project, rater, assignment


def test_progress_page_shows_takes_by_raters(client, project_with_work):
    project, rater, assignment = project_with_work
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_progress", args=[project.slug]))
    assert response.status_code == 200
    progress = response.context["progress"]
    assert progress["raters"] == ["rater"]
    row = next(r for r in progress["rows"] if r["take"] == assignment.take)
    assert row["cells"][0].pk == assignment.pk and row["cells"][0].segment_count == 1
    assert progress["totals"]["needed"] == project.takes.count() * 2
    assert project.join_token in response.content.decode()


def test_raters_are_refused_every_staff_page(client, project_with_work):
    project, rater, assignment = project_with_work
    client.force_login(rater)
    urls = [
        reverse("annotator:project_progress", args=[project.slug]),
        reverse("annotator:raters_invite", args=[project.slug]),
        reverse("annotator:take_upload"),
    ]
    assert len(set(urls)) == 3
    for url in urls:
        response = client.get(url)
        assert response.status_code == 302 and "/login/" in response.url, url
    post = client.post(reverse("annotator:assignment_action", args=[assignment.pk, "release"]))
    assert post.status_code == 302 and "/login/" in post.url
    assignment.refresh_from_db()
    assert assignment.status == "active"


def test_staff_release_and_reopen(client, project_with_work):
    project, rater, assignment = project_with_work
    client.force_login(make_rater("boss", staff=True))
    client.post(reverse("annotator:assignment_action", args=[assignment.pk, "release"]))
    assignment.refresh_from_db()
    assert assignment.status == "released"
    assert assignment.segments.count() == 1
    assignment_next(project=project, rater=rater)
    assignment_submit(assignment=assignment, user=rater)
    client.post(reverse("annotator:assignment_action", args=[assignment.pk, "reopen"]))
    assignment.refresh_from_db()
    assert assignment.status == "active"


def test_staff_annotate_a_take_as_gold_and_mark_it(client, project_with_work):
    project, _, _ = project_with_work
    staff = make_rater("boss", staff=True)
    client.force_login(staff)
    take = project.takes.order_by("stem").last()
    response = client.post(reverse("annotator:gold_start", args=[project.slug, take.pk]))
    gold = Assignment.objects.get(rater=staff, take=take)
    assert gold.purpose == "gold"
    assert response.url == reverse("annotator:tool", args=[gold.pk])
    put_segment(gold, staff, start=1.0, end=2.0, level=1)
    assignment_submit(assignment=gold, user=staff)
    client.post(reverse("annotator:assignment_action", args=[gold.pk, "gold"]))
    assert ProjectTake.objects.get(project=project, take=take).gold_assignment == gold


def test_staff_view_any_annotation_read_only_in_the_tool(client, project_with_work):
    _, _, assignment = project_with_work
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:tool", args=[assignment.pk]))
    assert response.status_code == 200
    assert response.context["tool_config"]["read_only"] is True


def test_a_rater_cannot_open_someone_elses_tool_page(client, project_with_work):
    project, _, assignment = project_with_work
    client.force_login(make_rater("other", project))
    assert client.get(reverse("annotator:tool", args=[assignment.pk])).status_code == 404


def test_staff_reassign_a_take_to_another_rater_from_the_progress_page(client, project_with_work):
    project, rater, assignment = project_with_work
    newcomer = make_rater("newcomer")
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:project_progress", args=[project.slug]))
    action = reverse("annotator:assignment_action", args=[assignment.pk, "reassign"])
    assert action in page.content.decode()
    client.post(action, {"username": "newcomer"})
    assignment.refresh_from_db()
    moved = Assignment.objects.get(rater=newcomer, take=assignment.take)
    assert assignment.status == "released" and moved.status == "active"
    assert project.annotators.filter(pk=newcomer.pk).exists()
