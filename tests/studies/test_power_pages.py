"""The study planner's page (/studies/<slug>/plan/) and `manage.py study_power`: staff only,
the same numbers for the same options, pilot estimates, and the page's budget."""

from __future__ import annotations

import io
import json
import re

import pytest
from django.core.management import CommandError, call_command
from django.test import Client
from django.urls import reverse

from studies import views
from tests.annotator.factories import make_rater
from tests.studies.factories import play_and_rate, start, to_trials

pytestmark = pytest.mark.django_db

OPTIONS = {"participants": "4, 8", "simulations": "40", "seed": "3"}


@pytest.fixture
def staff_client(client):
    client.force_login(make_rater("boss", staff=True))
    return client


def _plan(client, study, **params):
    response = client.get(reverse("studies:plan", args=[study.slug]), params)
    assert response.status_code == 200
    return response


def _command(study, *args) -> dict:
    out = io.StringIO()
    call_command("study_power", study.slug, "--json", *args, stdout=out)
    return json.loads(out.getvalue())


def test_only_staff_may_plan(study, label_project):
    url = reverse("studies:plan", args=[study.slug])
    annotator = Client()
    annotator.force_login(make_rater("rater", label_project))
    for visitor in (Client(), annotator):
        response = visitor.get(url)
        assert response.status_code == 302 and "/login/" in response["Location"]


def test_the_page_plots_and_tabulates_the_default_plan(staff_client, study):
    response = _plan(staff_client, study)
    result = response.context["result"]
    assert result["settings"]["participants"] == [10, 20, 40, 80, 160]
    assert result["settings"]["simulations"] == 500
    assert result["design"]["methods"] == ["ground_truth", "mean_pose", "noisy"]
    assert result["design"]["clips"] == 12 and result["design"]["playlist_length"] == 3
    html = response.content.decode()
    svg = re.search(r"<svg.*?</svg>", html, re.S).group(0)
    assert "participants analysed (log scale)" in svg and "power (share of" in svg
    assert 'class="legend"' in svg and "target power 80%" in svg
    assert 'class="target"' in svg and "Williams: SRGR vs L1 div." in svg
    assert svg.count("<polyline") == 3 + 1  # three pairs and Williams' test
    assert 'data-test="ground_truth|mean_pose"' in html and 'data-test="williams"' in html
    assert "Clopper–Pearson" in html and "seed 0" in html
    detail = staff_client.get(reverse("studies:detail", args=[study.slug])).content.decode()
    assert reverse("studies:plan", args=[study.slug]) in detail


def test_page_and_command_give_the_same_numbers_for_the_same_options(staff_client, study):
    params = {
        **OPTIONS,
        "mean_0": "4.2",
        "mean_1": "2.0",
        "mean_2": "3.5",
        "clip_sd": "0.3",
        "excluded_share": "0.2",
    }
    page = json.loads(json.dumps(_plan(staff_client, study, **params).context["result"]))
    command = _command(
        study,
        "--participants",
        "4,8",
        "--simulations",
        "40",
        "--seed",
        "3",
        "--mean",
        "ground_truth=4.2",
        "--mean",
        "mean_pose=2.0",
        "--mean",
        "noisy=3.5",
        "--clip-sd",
        "0.3",
        "--excluded-share",
        "0.2",
    )
    assert page == command
    assert command["assumptions"]["method_means"] == [4.2, 2.0, 3.5]
    assert [p["recruit"] for p in command["points"]] == [5, 10]
    other = _command(study, "--participants", "4,8", "--simulations", "40", "--seed", "4")
    assert other["points"] != command["points"]


def test_the_command_prints_a_table_and_refuses_bad_options(study):
    out = io.StringIO()
    call_command("study_power", study.slug, "--simulations", "20", stdout=out)
    text = out.getvalue()
    assert "ground_truth vs mean_pose" in text and "Williams' test" in text
    assert "first n on the grid with power ≥ 80%" in text
    with pytest.raises(CommandError, match="no method 'camn'"):
        call_command("study_power", study.slug, "--mean", "camn=3", stdout=io.StringIO())
    with pytest.raises(CommandError, match="every method, or none"):
        call_command("study_power", study.slug, "--mean", "noisy=3", stdout=io.StringIO())
    with pytest.raises(CommandError, match="no study"):
        call_command("study_power", "nope", stdout=io.StringIO())


def test_the_page_refuses_more_than_its_budget(staff_client, study):
    response = _plan(staff_client, study, simulations="100000")
    assert response.context["result"] is None
    assert "more than this page simulates per request" in response.content.decode()
    assert views.PLAN_PAGE_BUDGET < 100000 * 310


def test_a_pilot_gives_the_plan_its_estimates_and_says_where_each_came_from(staff_client, study):
    level = {"ground_truth": 4, "noisy": 3, "mean_pose": 1}
    for i in range(6):
        client = Client()
        participant = start(client, study, pid=f"PILOT{i}")
        to_trials(client, participant)
        for _ in range(participant.trials.count()):
            trial = participant.trials.filter(rated_at__isnull=True).order_by("seq").first()
            value = None if trial.is_attention else level[trial.stimulus.method] + i % 2
            play_and_rate(client, participant, value=value)
        participant.refresh_from_db()
        assert participant.status == "completed"
    result = _plan(staff_client, study, source="pilot", **OPTIONS).context["result"]
    pilot = result["study"]["pilot"]
    assert pilot["participants"] == 6 and pilot["ratings"] == 18
    assert pilot["sources"]["method_means"] == "pilot"
    assert result["study"]["source"] == "pilot"
    assert result == _command(
        study, "--pilot", "--participants", "4,8", "--simulations", "40", "--seed", "3"
    )
    html = _plan(staff_client, study, source="pilot", **OPTIONS).content.decode()
    assert "estimated from the pilot: 6 participants" in html


def test_a_pilot_with_a_method_nobody_rated_is_explained(staff_client, study):
    response = _plan(staff_client, study, source="pilot", **OPTIONS)
    assert response.context["result"] is None
    assert "the pilot has no ratings of this question" in response.content.decode()
