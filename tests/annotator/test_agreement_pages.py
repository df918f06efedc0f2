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

    from annotator.models import Assignment
    from annotator.selectors import agreement as project_agreement
    from annotator.services.assignments import assignment_reopen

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


@pytest.fixture
def like_the_demo(demo_dir):
    """Two raters (rater_b, rater_c) and rater_a's labels of the first take as staff gold."""
    from annotator.models import Assignment
    from annotator.services.assignments import project_take_gold_set
    from annotator.services.label_import import labels_import

    project = make_project(demo_dir, slug="demo", kind="semantic")
    import_rater_labels(project, demo_dir, ("rater_b", "rater_c"))
    first = project.takes.order_by("stem").first()
    labels_import(
        project=project,
        username="gold-staff",
        directory=demo_dir / "raters" / "rater_a",
        purpose=Assignment.Purpose.GOLD,
        stems=[first.stem],
    )
    gold = Assignment.objects.get(project=project, take=first, rater__username="gold-staff")
    project_take_gold_set(assignment=gold)
    return project, first


def test_measures_are_named_with_n_and_the_page_resamples_like_the_command(client, rated):
    import io
    import json

    from django.core.management import call_command

    from annotator.selectors.agreement import DEFAULT_RESAMPLES, DEFAULT_SEED

    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_agreement", args=["sem"]))
    html = response.content.decode()
    assert "Cohen&#x27;s κ, gesture presence, mean over rater pairs" in html
    assert "3 rater pairs · 180 frames · 2 takes" in html
    assert f"{DEFAULT_RESAMPLES} resamples, seed {DEFAULT_SEED}" in html
    out = io.StringIO()
    call_command("agreement", "sem", "--json", stdout=out)
    command = json.loads(out.getvalue())
    page = response.context["report"]
    assert page["bootstrap"] == command["bootstrap"]
    assert page["ci"] == command["ci"]
    assert [row["kappa_ci"] for row in page["per_rater"]] == [
        row["kappa_ci"] for row in command["per_rater"]
    ]
    # Three raters: no two-rater note; each bar has its interval as a whisker.
    assert 'id="two-raters"' not in html
    assert response.context["rater_svg"].count("<path") == 3
    assert "(2 takes)" in response.context["rater_svg"]


def test_two_raters_say_what_the_bars_mean_and_gold_agreement_is_shown(client, like_the_demo):
    from sklearn.metrics import cohen_kappa_score

    from annotator.selectors.annotations import segments_as_arrays
    from core_model.formats import BEAT_LABEL_FPS
    from core_model.labels import fusion

    project, first = like_the_demo
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_agreement", args=["demo"]))
    html = response.content.decode()
    assert 'id="two-raters"' in html and "are equal" in html
    bars = response.context["report"]["per_rater"]
    assert bars[0]["kappa"] == bars[1]["kappa"]
    gold = response.context["report"]["gold"]
    assert gold["takes"] == [first.stem] and gold["threshold"] == project.qualification_threshold
    assert [row["rater"] for row in gold["raters"]] == ["rater_b", "rater_c"]
    n_frames = fusion.frame_count(first.duration, BEAT_LABEL_FPS)

    def presence(username):
        assignment = first.assignments.get(rater__username=username)
        rows = list(assignment.segments.filter(deleted=False).order_by("start", "end"))
        segments = segments_as_arrays(rows, semantic=True)
        levels = fusion.label_matrix([segments], n_frames=n_frames, fps=BEAT_LABEL_FPS, fill=0)
        return (levels[0] >= 1).astype(int)

    truth = presence("gold-staff")
    for row in gold["raters"]:
        expected = cohen_kappa_score(truth, presence(row["rater"]))
        (item,) = row["per_take"]
        assert item["value"] == pytest.approx(expected) and item["frames"] == n_frames
        assert row["score"] == pytest.approx(expected)
        assert row["passes"] is (expected >= project.qualification_threshold)
        assert f"{expected:.3f}" in html
    assert 'id="gold"' in html and f"Threshold {project.qualification_threshold:.2f}" in html


def test_a_project_without_gold_says_so(client, rated):
    client.force_login(make_rater("boss", staff=True))
    response = client.get(reverse("annotator:project_agreement", args=["sem"]))
    assert b"This project has no gold take." in response.content


def test_plots_have_axes_and_legends(client, rated):
    client.force_login(make_rater("boss", staff=True))
    page = client.get(reverse("annotator:project_agreement", args=["sem"])).context
    assert "label of one rater (rows)" in page["confusion_svg"]
    assert "label of the other rater (columns)" in page["confusion_svg"]
    assert "share of the row" in page["confusion_svg"]
    assert "Cohen&#x27;s κ against the others" in page["rater_svg"] or (
        "Cohen's κ against the others" in page["rater_svg"]
    )
    assert ">0.0</text>" in page["rater_svg"] and ">1.0</text>" in page["rater_svg"]
    take = rated.takes.order_by("stem").first()
    response = client.get(reverse("annotator:take_agreement", args=["sem", take.stem]))
    timeline = response.context["timeline_svg"]
    assert 'class="legend"' in timeline and "iconic (5–7)" in timeline
    assert "fused score (line, 0–1)" in timeline and "time (s)" in timeline
    assert "Cohen&#x27;s κ, gesture presence" in response.content.decode()


def test_rater_bars_draw_negative_kappas_left_of_zero():
    from core_model.plots.svg import rater_bars

    rows = [
        {"rater": "a", "kappa": -0.3, "kappa_ci": {"low": -0.5, "high": 0.1}, "flagged": True},
        {"rater": "b", "kappa": 0.7, "kappa_ci": {"low": None, "high": None}, "takes": 1},
    ]
    svg = rater_bars(rows, threshold=0.4)
    assert ">-0.6</text>" in svg and ">1.0</text>" in svg  # the axis reaches the lowest end
    assert "b (1 take)" in svg and svg.count("<path") == 1
