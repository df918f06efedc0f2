"""A participant on a phone-sized screen: consent, demographics, and one clip whose rating
buttons stay locked until the clip has played to its end (then the code page)."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import expect

from annotator.services.label_import import labels_import
from studies.models import Participant
from tests.annotator.factories import make_project
from tests.studies.factories import make_study

pytestmark = [pytest.mark.browser, pytest.mark.django_db(transaction=True)]

PHONE = {"width": 390, "height": 844}


@pytest.fixture
def phone_study(demo_dir):
    project = make_project(demo_dir, slug="labels")
    labels_import(project=project, username="rater_a", directory=demo_dir / "raters" / "rater_a")
    # One 2 s clip and no attention check: the whole study is a single trial.
    return make_study(
        project,
        slug="phone",
        methods=("ground_truth",),
        windows=((1.0, 3.0),),
        clips=1,
        attention_checks=0,
        completion_code="PHONE7",
    )


def test_a_participant_rates_one_clip_on_a_phone(live_server, page, phone_study):
    page.set_viewport_size(PHONE)
    page.goto(f"{live_server.url}/studies/phone/start/?PROLIFIC_PID=pw-1&STUDY_ID=s&SESSION_ID=x")
    page.wait_for_url(re.compile(r".*/consent/$"))
    page.click("#consent-yes")
    page.wait_for_url(re.compile(r".*/instructions/$"))
    expect(page.locator("#instructions")).to_contain_text("1 clip")
    page.click("#instructions-next")
    page.wait_for_url(re.compile(r".*/about-you/$"))
    page.get_by_label("25–34").check()
    page.get_by_label("Prefer not to say").last.check()
    page.fill("input[name=first_language]", "English")
    page.click("#demographics-next")
    page.wait_for_url(re.compile(r".*/clip/1/$"))

    expect(page.locator("#progress")).to_have_text("Clip 1 of 1")
    trial = page.locator("#trial")
    expect(trial).to_have_attribute("data-state", "ready", timeout=20_000)
    radios = page.locator("input[name=q_quality]")
    expect(radios).to_have_count(5)
    expect(radios.first).to_be_disabled()
    expect(page.locator("#submit")).to_be_disabled()
    assert page.evaluate("window.gesturelabTrial.player.webgl") is True
    # Nothing scrolls sideways on a 390 px screen, and the scale fits in it.
    assert page.evaluate("document.documentElement.scrollWidth") <= PHONE["width"]
    box = page.locator(".scale").bounding_box()
    assert box["x"] >= 0 and box["x"] + box["width"] <= PHONE["width"]

    page.click("#play")
    expect(trial).to_have_attribute("data-state", "playing")
    page.wait_for_timeout(800)  # well inside the 2 s clip: still locked
    expect(radios.first).to_be_disabled()
    expect(trial).to_have_attribute("data-state", "played", timeout=15_000)
    expect(radios.first).to_be_enabled()
    participant = Participant.objects.get(external_id="pw-1")
    played = participant.trials.get()
    assert played.played_at is not None and played.play_seconds >= 1.8
    assert played.play_wall_seconds >= 1.5

    page.get_by_label("4").check()
    page.click("#submit")
    page.wait_for_url(re.compile(r".*/done/$"))
    expect(page.locator("#completion-code")).to_have_text("PHONE7")
    participant.refresh_from_db()
    assert participant.status == "completed"
    assert participant.trials.get().ratings.get().value == 4
