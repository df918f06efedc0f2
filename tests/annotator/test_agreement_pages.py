"""Staff agreement pages: pooled numbers with CIs, rater bars, confusion map, take timeline."""

from __future__ import annotations

import pytest
from django.urls import reverse

from tests.annotator.factories import import_rater_labels, make_project, make_rater

pytestmark = pytest.mark.django_db


@pytest.fixture
def rated(demo_dir):
    project = make_project(demo_dir, slug="sem", kind="semantic")
    import_rater_labels(project, demo_dir, ("rater_a", "rater_b", "rater_c"))
    return project


def test_project_page_shows_pooled_numbers_and_plots(client, rated):
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_agreement", args=["sem"]))
    html = response.content.decode()
    assert response.status_code == 200
    assert 'data-key="alpha_nominal_presence"' in html
    assert html.count("<svg") == 2
    for rater in ("rater_a", "rater_b", "rater_c"):
        assert rater in response.context["rater_svg"]
    assert "05_iconic_l" in response.context["confusion_svg"]
    stem = rated.takes.order_by("stem").first().stem
    assert reverse("annotator:take_agreement", args=["sem", stem]) in html


def test_take_page_draws_every_raters_segments_and_the_fused_score(client, rated):
    client.force_login(make_rater("boss", staff=True))
    take = rated.takes.order_by("stem").first()
    response = client.get(reverse("annotator:take_agreement", args=["sem", take.stem]))
    svg = response.context["timeline_svg"]
    assert svg.count("<polyline") == 1
    for rater in ("rater_a", "rater_b", "rater_c"):
        assert f">{rater}</text>" in svg
    segments = sum(1 for line in svg.split("<title>")[1:] if " s: " in line)
    stored = sum(a.segments.count() for a in take.assignments.all())
    assert segments == stored


def test_raters_cannot_open_agreement_pages(client, rated):
    client.force_login(make_rater("r", rated))
    response = client.get(reverse("annotator:project_agreement", args=["sem"]))
    assert response.status_code == 302 and "/login/" in response.url


def test_a_project_without_annotations_says_so(client, demo_dir):
    make_project(demo_dir, slug="empty")
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_agreement", args=["empty"]))
    assert b"no submitted annotations yet" in response.content


def test_the_report_is_computed_once_per_state_of_the_labels(client, rated, monkeypatch):
    from django.core.cache import cache

    from annotator import project_agreement
    from annotator.assignment import assignment_reopen
    from annotator.models import Assignment

    cache.clear()
    computed = []
    real = project_agreement.project_agreement_report

    def counting(*args, **kwargs):
        computed.append(kwargs.get("resamples"))
        return real(*args, **kwargs)

    monkeypatch.setattr(project_agreement, "project_agreement_report", counting)
    client.force_login(make_rater("boss", staff=True))
    url = reverse("annotator:project_agreement", args=["sem"])

    def raters_shown() -> int:
        return len(client.get(url).context["report"]["per_rater"])

    assert raters_shown() == 3
    assert raters_shown() == 3
    assert len(computed) == 1  # the reload came from the cache

    # Reopening one rater's take changes what counts: the next view recomputes.
    assignment = Assignment.objects.filter(project=rated, rater__username="rater_c").first()
    assignment_reopen(assignment=assignment)
    raters_shown()
    assert len(computed) == 2

    raters_shown()
    assert len(computed) == 2  # ... once
