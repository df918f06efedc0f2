"""The participant flow through the test client: stages in order, play before rating, resume,
duplicates, attention exclusion, completion code or redirect, page times, throttling."""

from __future__ import annotations

import json
from datetime import timedelta

import pytest
from django.contrib.auth import get_user_model
from django.test import Client
from django.urls import reverse
from django.utils import timezone

from studies.models import Participant, Rating, Study, Trial
from studies.selectors import stimulus_load
from studies.services import participation
from studies.services.participation import DuplicateParticipant, participant_start
from tests.studies.factories import make_study, play_and_rate, start, to_trials, watched

pytestmark = pytest.mark.django_db


def current(participant) -> Trial:
    return participant.trials.filter(rated_at__isnull=True).order_by("seq").first()


def test_start_stores_prolific_ids_and_consent_comes_first(client, study):
    participant = start(client, study, pid="P-1", STUDY_ID="study9", SESSION_ID="sess7")
    assert (participant.external_id, participant.external_study_id) == ("P-1", "study9")
    assert participant.external_session_id == "sess7" and participant.stage == "consent"
    token = participant.token
    assert len(token) >= 32
    consent = reverse("participate:consent", args=[token])
    assert client.get(reverse("participate:resume", args=[token]))["Location"] == consent
    # Later pages send a participant who has not consented back to the consent page.
    for name in ("instructions", "demographics", "done"):
        response = client.get(reverse(f"participate:{name}", args=[token]))
        assert response.status_code == 302 and response["Location"] == consent
    assert client.get(reverse("participate:trial", args=[token, 1]))["Location"] == consent
    assert not participant.trials.exists()
    page = client.get(consent)
    assert page.status_code == 200 and b"I agree" in page.content


def test_declining_consent_ends_without_a_code(client, study):
    participant = start(client, study)
    client.post(reverse("participate:consent", args=[participant.token]), {"consent": "no"})
    participant.refresh_from_db()
    assert participant.status == "declined" and participant.stage == "done"
    page = client.get(reverse("participate:done", args=[participant.token]))
    assert page.status_code == 200 and study.completion_code.encode() not in page.content
    assert not participant.trials.exists()


def test_playlist_is_assigned_after_the_demographics(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    participant.refresh_from_db()
    assert (participant.age_range, participant.gender, participant.first_language) == (
        "25-34",
        "woman",
        "English",
    )
    trials = list(participant.trials.order_by("seq"))
    assert len(trials) == 3 + 2
    assert sum(t.is_attention for t in trials) == 2 and not trials[0].is_attention
    rated = [t for t in trials if not t.is_attention]
    assert len({t.stimulus.method for t in rated}) == 3  # one clip of each method
    assert len({t.stimulus.source_segment for t in rated}) == 3
    for trial in trials:
        if trial.is_attention:
            assert 1 <= trial.expected_value <= 5
    page = client.get(reverse("participate:resume", args=[participant.token]))
    assert page["Location"] == reverse("participate:trial", args=[participant.token, 1])


def test_bad_demographics_are_asked_again(client, study):
    participant = start(client, study)
    client.post(reverse("participate:consent", args=[participant.token]), {"consent": "yes"})
    client.post(reverse("participate:instructions", args=[participant.token]))
    response = client.post(
        reverse("participate:demographics", args=[participant.token]),
        {"age_range": "12-17", "gender": "man", "first_language": ""},
    )
    assert response.status_code == 400
    participant.refresh_from_db()
    assert participant.stage == "demographics" and not participant.trials.exists()


def test_ratings_are_refused_before_the_clip_was_played(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    trial = current(participant)
    url = reverse("participate:trial", args=[participant.token, trial.seq])
    page = client.get(url)
    assert page.status_code == 200 and b'class="ratings" disabled' in page.content
    progress = page.context["progress"]
    assert (progress["clips"], progress["rated_clips"]) == (5, 0)
    assert progress["parts"] == {position: 1 for position in range(1, 6)}  # no sound-off parts
    assert b"Clip 1 of 5" in page.content
    refused = client.post(url, {"q_quality": 3})
    assert refused.status_code == 409 and b"play the clip" in refused.content
    assert not Rating.objects.exists()
    played = reverse("participate:trial_played", args=[participant.token, trial.seq])
    short = client.post(played, {"play_seconds": 0.5})
    assert short.status_code == 409 and short.json()["error"]["code"] == "not_played"
    assert client.post(played, {"play_seconds": "x"}).json()["error"]["code"] == "invalid"
    for forged in ("nan", "inf", "-inf", "-1"):
        answer = client.post(played, {"play_seconds": forged})
        assert answer.status_code == 400 and answer.json()["error"]["code"] == "invalid"
    # Non-finite numbers never reach a reply: every answer is strict JSON.
    too_long = client.post(played, {"play_seconds": trial.stimulus.duration * 3})
    assert too_long.status_code == 409
    body = json.loads(too_long.content, parse_constant=_refuse_constant)
    assert body["error"]["code"] == "implausible_play"
    assert not Trial.objects.get(pk=trial.pk).played_at
    # The browser's word is checked against the server's clock: the page was served just now.
    too_soon = client.post(played, {"play_seconds": 2.0})
    assert too_soon.status_code == 409 and too_soon.json()["error"]["code"] == "too_soon"
    assert too_soon.json()["error"]["details"]["seconds_since_shown"] < 2.0
    watched(trial)
    ok = client.post(played, {"play_seconds": 2.0})
    assert ok.status_code == 200 and ok.json()["played"] is True
    # Once played, the page unlocks the answers (also after a reload) and the rating counts.
    assert b'class="ratings" disabled' not in client.get(url).content
    missing = client.post(url, {})
    assert missing.status_code == 400 and not Rating.objects.exists()
    out_of_range = client.post(url, {"q_quality": 9})
    assert out_of_range.status_code == 400
    assert client.post(url, {"q_quality": 4}).status_code == 302
    rating = Rating.objects.get()
    assert rating.value == 4 and rating.trial == trial
    trial.refresh_from_db()
    assert trial.shown_at <= trial.played_at <= trial.rated_at
    assert trial.play_seconds == 2.0 and trial.play_wall_seconds >= 0
    # A double submit changes nothing.
    assert client.post(url, {"q_quality": 1}).status_code == 302
    assert Rating.objects.get().value == 4


def _refuse_constant(name: str):
    raise AssertionError(f"{name} is not JSON")


def test_a_reload_resumes_at_the_current_clip(study):
    browser = Client()
    participant = start(browser, study)
    to_trials(browser, participant)
    play_and_rate(browser, participant)
    second = current(participant)
    assert second.seq == 2
    # A fresh browser with the same link lands on the same clip; the first is not offered again.
    again = Client()
    resume = again.get(reverse("participate:resume", args=[participant.token]))
    assert resume["Location"] == reverse("participate:trial", args=[participant.token, 2])
    back = again.get(reverse("participate:trial", args=[participant.token, 1]))
    assert back["Location"] == resume["Location"]
    page = again.get(resume["Location"])
    assert page.context["trial"].pk == second.pk and b"Clip 2 of 5" in page.content


def test_a_later_or_unknown_clip_takes_no_rating_and_leads_back_to_the_current_one(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    first, later = participant.trials.order_by("seq")[:2]
    token = participant.token
    here = reverse("participate:trial", args=[token, first.seq])
    ahead = reverse("participate:trial", args=[token, later.seq])
    # Even with the later clip played, its rating waits until the current one is rated.
    client.get(ahead)
    watched(later)
    played = client.post(
        reverse("participate:trial_played", args=[token, later.seq]),
        {"play_seconds": later.stimulus.duration},
    )
    assert played.status_code == 200
    answers = {f"q_{q.key}": 3 for q in study.questions.all()}
    assert client.post(ahead, answers)["Location"] == here
    assert client.post(reverse("participate:trial", args=[token, 99]), answers)["Location"] == here
    assert not Rating.objects.exists()
    unknown = client.post(
        reverse("participate:trial_played", args=[token, 99]), {"play_seconds": 4.0}
    )
    assert unknown.status_code == 404 and unknown.json()["error"]["code"] == "not_found"


def test_duplicate_prolific_ids_are_refused(study):
    first = Client()
    participant = start(first, study, pid="SAME")
    other = Client()
    refused = other.get(reverse("studies:start", args=[study.slug]), {"PROLIFIC_PID": "SAME"})
    assert refused.status_code == 409 and b"already taken part" in refused.content
    # The same browser clicking the link again resumes instead.
    again = first.get(reverse("studies:start", args=[study.slug]), {"PROLIFIC_PID": "SAME"})
    assert again["Location"] == reverse("participate:resume", args=[participant.token])
    assert Participant.objects.filter(study=study).count() == 1
    # Without an external id every browser is a new participant, and the same browser resumes.
    anonymous = Client()
    link = reverse("studies:start", args=[study.slug])
    assert anonymous.get(link)["Location"] == anonymous.get(link)["Location"]
    Client().get(reverse("studies:start", args=[study.slug]))
    assert Participant.objects.filter(study=study, external_id="").count() == 2


def test_the_same_person_in_a_second_browser_resumes_and_a_finished_one_sees_the_end(study):
    first = Client()
    participant = start(first, study, pid="P2", SESSION_ID="sess-77")
    to_trials(first, participant)
    play_and_rate(first, participant)
    link = reverse("studies:start", args=[study.slug])
    # The platform sends the participant id with the same session id: a resume link, not a wall.
    phone = Client()
    page = phone.get(link, {"PROLIFIC_PID": "P2", "STUDY_ID": "ST", "SESSION_ID": "sess-77"})
    assert page.status_code == 409
    resume = reverse("participate:resume", args=[participant.token])
    assert f'href="{resume}"' in page.content.decode()
    assert b"You have rated 1 of" in page.content
    assert phone.get(resume)["Location"].startswith(f"/s/{participant.token}/clip/")
    # The id alone (or a wrong session id) is not enough to take over someone's session.
    for query in ({"PROLIFIC_PID": "P2"}, {"PROLIFIC_PID": "P2", "SESSION_ID": "guess"}):
        refused = Client().get(link, query)
        assert refused.status_code == 409 and b"already taken part" in refused.content
        assert participant.token.encode() not in refused.content
    # Once finished, the second browser lands on the end page with the code.
    _finish(first, participant)
    again = Client().get(link, {"PROLIFIC_PID": "P2", "SESSION_ID": "sess-77"}, follow=True)
    assert again.status_code == 200
    assert study.completion_code.encode() in again.content


def test_an_excluded_prolific_participant_is_told_to_return_the_study(client, study):
    participant = start(client, study, pid="P3")
    to_trials(client, participant)
    _finish(client, participant, fail_attention=2)
    page = client.get(reverse("participate:done", args=[participant.token]))
    assert page.status_code == 200
    assert b'id="return-advice"' in page.content and b"Return submission" in page.content


def test_a_start_that_slips_past_the_duplicate_check_is_still_refused(study, monkeypatch):
    first = participant_start(study=study, external_id="RACE")
    # As if the other start committed just after this one looked: the unique constraint
    # refuses the second row, and the answer is the same as the check's.
    looked = []

    def not_seen_the_first_time(study, external_id):
        looked.append(external_id)
        if len(looked) == 1:
            return None
        return Participant.objects.get(study=study, external_id=external_id)

    monkeypatch.setattr(participation, "_participant_with", not_seen_the_first_time)
    with pytest.raises(DuplicateParticipant) as refused:
        participant_start(study=study, external_id="RACE")
    assert refused.value.participant == first and looked == ["RACE", "RACE"]
    assert Participant.objects.filter(study=study).count() == 1


def test_a_closed_or_draft_study_takes_no_one(client, study, label_project):
    study.status = Study.Status.CLOSED
    study.save()
    response = client.get(reverse("studies:start", args=[study.slug]), {"PROLIFIC_PID": "x"})
    assert response.status_code == 403 and not Participant.objects.exists()


def _finish(client, participant, *, fail_attention: int = 0):
    failed = 0
    while True:
        participant.refresh_from_db()
        if participant.stage == "done":
            return participant
        trial = current(participant)
        value = None
        if trial.is_attention and failed < fail_attention:
            value = trial.expected_value % 5 + 1  # any other answer
            failed += 1
        play_and_rate(client, participant, value)


def test_completion_shows_the_code(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    participant = _finish(client, participant)
    assert participant.status == "completed" and participant.finished_at
    assert Rating.objects.filter(trial__participant=participant).count() == 5
    page = client.get(reverse("participate:resume", args=[participant.token]), follow=True)
    assert page.context["code"] == study.completion_code
    assert study.completion_code.encode() in page.content
    # Nothing can be rated any more.
    assert client.get(reverse("participate:trial", args=[participant.token, 1])).status_code == 302


def test_completion_redirects_with_the_code(client, label_project):
    study = make_study(
        label_project,
        slug="redirect",
        redirect_url="https://app.prolific.com/submissions/complete?cc={code}",
        completion_code="C0DE42",
    )
    participant = start(client, study)
    to_trials(client, participant)
    _finish(client, participant)
    response = client.get(reverse("participate:done", args=[participant.token]))
    # The end page offers the redirect (and forwards by itself), with the code in view.
    assert response.status_code == 200
    url = "https://app.prolific.com/submissions/complete?cc=C0DE42"
    page = response.content.decode()
    assert f'href="{url}" id="finish-link"' in page
    assert "Return to Prolific to confirm your completion" in page
    assert f'<meta http-equiv="refresh" content="3; url={url}">' in page
    assert "C0DE42" in page


def test_two_failed_attention_checks_exclude_politely(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    participant = _finish(client, participant, fail_attention=2)
    assert participant.status == "excluded" and participant.attention_failures == 2
    assert "2 attention checks" in participant.exclusion_reason
    failed = participant.trials.filter(is_attention=True, attention_passed=False)
    assert failed.count() == 2
    page = client.get(reverse("participate:done", args=[participant.token]))
    assert page.status_code == 200 and b"attention checks" in page.content
    assert study.completion_code.encode() not in page.content
    # Its unrated clips are free again for others.
    unrated = participant.trials.filter(rated_at__isnull=True, is_attention=False)
    load = stimulus_load(study)
    assert all(load[t.stimulus_id] == 0 for t in unrated)


def test_one_failure_is_tolerated_and_the_limit_is_per_study(client, label_project):
    study = make_study(label_project, slug="strict", max_attention_failures=1)
    lenient = make_study(label_project, slug="lenient", attention_checks=2)
    excluded = start(client, study)
    to_trials(client, excluded)
    assert _finish(client, excluded, fail_attention=1).status == "excluded"
    other = Client()
    participant = start(other, lenient)
    to_trials(other, participant)
    assert _finish(other, participant, fail_attention=1).status == "completed"


def test_excluded_participants_get_the_screen_out_code_when_the_study_has_one(
    client, label_project
):
    study = make_study(
        label_project,
        slug="screen",
        screened_out_code="NOPAY1",
        redirect_url="https://example.org/done?cc={code}",
    )
    participant = start(client, study)
    to_trials(client, participant)
    _finish(client, participant, fail_attention=2)
    page = client.get(reverse("participate:done", args=[participant.token]))
    assert page.status_code == 200  # told first, not redirected away
    assert b"NOPAY1" in page.content and b"https://example.org/done?cc=NOPAY1" in page.content


def test_muted_and_sound_questions_split_a_clip_in_two_parts(client, label_project):
    study = make_study(
        label_project, slug="parts", questions=(("human", False), ("fit", True)), attention_checks=1
    )
    participant = start(client, study)
    to_trials(client, participant)
    trials = list(participant.trials.order_by("seq"))
    assert len(trials) == (3 + 1) * 2
    assert [t.muted for t in trials[:2]] == [True, False]
    assert trials[0].stimulus == trials[1].stimulus and trials[1].position == 1
    page = client.get(reverse("participate:trial", args=[participant.token, 1]))
    assert b"part 1 of 2" in page.content and b"without sound" in page.content
    assert [q["key"] for q in page.context["questions"]] == ["human"]
    assert page.context["config"]["muted"] is True
    _finish(client, participant)
    ratings = Rating.objects.filter(trial__participant=participant)
    assert ratings.filter(question__key="human", trial__muted=True).count() == 4
    assert ratings.filter(question__key="fit", trial__muted=False).count() == 4


def test_page_times_are_recorded_on_the_server(client, study):
    from studies.selectors import participant_page_times

    participant = start(client, study)
    to_trials(client, participant)
    participant = _finish(client, participant)
    times = participant_page_times(participant)
    assert all(v is not None and v >= 0 for v in times.values())
    for trial in participant.trials.all():
        assert trial.shown_at and trial.played_at and trial.rated_at


def test_lease_expiry_frees_the_playlist_for_others(study):
    first = Client()
    abandoned = start(first, study, pid="A")
    to_trials(first, abandoned)
    held = {t.stimulus_id for t in abandoned.trials.filter(is_attention=False)}
    load = stimulus_load(study)
    assert all(load[s] == 1 for s in held)
    assert sum(load.values()) == 3
    # The next participant is given other clips while the lease runs.
    second = Client()
    other = start(second, study, pid="B")
    to_trials(second, other)
    assert not held & {t.stimulus_id for t in other.trials.filter(is_attention=False)}
    # Once the lease expires, nothing is held by the abandoned playlist any more.
    Participant.objects.filter(pk=abandoned.pk).update(
        leased_until=timezone.now() - timedelta(minutes=1)
    )
    load = stimulus_load(study)
    assert all(load[s] == 0 for s in held) and sum(load.values()) == 3
    # A rated clip keeps counting after the lease ends.
    play_and_rate(second, other)
    Participant.objects.filter(pk=other.pk).update(
        leased_until=timezone.now() - timedelta(minutes=1)
    )
    assert sum(stimulus_load(study).values()) == 1


def test_playlists_stay_balanced_across_participants(study):
    for i in range(8):
        browser = Client()
        participant = start(browser, study, pid=f"bal{i}")
        to_trials(browser, participant)
    load = stimulus_load(study)
    # 8 playlists × 3 clips over 12 stimuli: 2 each, one clip ahead or behind at most.
    assert sum(load.values()) == 24 and max(load.values()) - min(load.values()) <= 2
    methods = {}
    for stimulus in study.stimuli.all():
        methods[stimulus.method] = methods.get(stimulus.method, 0) + load[stimulus.pk]
    assert set(methods.values()) == {8}


def test_participant_requests_are_throttled(client, study, settings):
    settings.GESTURELAB_STUDY_THROTTLE = {"start": 2, "participant": 3}
    start(client, study, pid="t1")
    start(client, study, pid="t2")
    response = client.get(reverse("studies:start", args=[study.slug]), {"PROLIFIC_PID": "t3"})
    assert response.status_code == 429
    participant = Participant.objects.get(external_id="t1")
    url = reverse("participate:resume", args=[participant.token])
    statuses = [client.get(url).status_code for _ in range(4)]
    assert statuses == [302, 302, 302, 429]


def test_a_fast_play_rule_excludes_from_the_analysis_and_the_csv(client, label_project):
    import csv
    import io

    from studies.export import study_export_csv
    from studies.report import participant_label, study_analysis_report

    study = make_study(label_project, slug="timing", max_fast_plays=1)
    hasty, careful = Client(), Client()
    fast_one = start(hasty, study, pid="HASTY")
    slow_one = start(careful, study, pid="CAREFUL")
    for browser, participant in ((hasty, fast_one), (careful, slow_one)):
        to_trials(browser, participant)
        _finish(browser, participant)
    # Two of the hasty one's clips came back sooner than they last (seeking, a sped-up player):
    # accepted by the server's check (≥ 90 % of the clip), flagged, and over the study's rule.
    fast_trials = list(fast_one.trials.order_by("seq")[:2])
    for trial in fast_trials:
        Trial.objects.filter(pk=trial.pk).update(play_wall_seconds=trial.stimulus.duration * 0.95)
    report = study_analysis_report(study, n_boot=0)
    excluded = {e["participant"]: e["reason"] for e in report["excluded"]}
    assert list(excluded) == [participant_label(fast_one)]
    assert "2 fast plays" in excluded[participant_label(fast_one)]
    assert report["counts"]["participants"] == 1
    out = io.StringIO()
    study_export_csv(study, out)
    rows = list(csv.DictReader(io.StringIO(out.getvalue())))
    by_participant = {r["participant"]: r for r in rows}
    hasty_row = by_participant[participant_label(fast_one)]
    assert hasty_row["excluded"] == "1" and "fast plays" in hasty_row["exclusion_reason"]
    assert by_participant[participant_label(slow_one)]["excluded"] == "0"
    assert (
        sum(int(r["fast_play"]) for r in rows if r["participant"] == hasty_row["participant"]) >= 2
    )
    staff = Client()
    staff.force_login(get_user_model().objects.create_user("boss", is_staff=True))
    page = staff.get(reverse("studies:analysis", args=[study.slug])).content.decode()
    assert "more than 1 fast play" in page and "2 fast plays" in page
    # Without the rule, nobody is left out.
    Study.objects.filter(pk=study.pk).update(max_fast_plays=None)
    study.refresh_from_db()
    assert study_analysis_report(study, n_boot=0)["excluded"] == []


def test_participant_typed_fields_cannot_run_as_formulas_in_the_csv(label_project):
    import csv
    import io

    from studies.export import study_export_csv

    study = make_study(label_project, slug="inject")
    browser = Client()
    pid = '=HYPERLINK("https://evil.example","x")'
    participant = start(browser, study, pid=pid, SESSION_ID="@SUM(1)")
    t = participant.token
    browser.post(reverse("participate:consent", args=[t]), {"consent": "yes"})
    browser.post(reverse("participate:instructions", args=[t]))
    browser.post(
        reverse("participate:demographics", args=[t]),
        {"age_range": "25-34", "gender": "woman", "first_language": "+cmd|' /C calc'!A0"},
    )
    _finish(browser, participant)
    out = io.StringIO()
    study_export_csv(study, out)
    rows = list(csv.DictReader(io.StringIO(out.getvalue())))
    assert rows
    for row in rows:
        assert row["external_id"] == "'" + pid
        assert row["external_session_id"] == "'@SUM(1)"
        assert row["first_language"] == "'+cmd|' /C calc'!A0"
        assert not any(cell.startswith(("=", "+", "@", "\t", "\r")) for cell in row.values())
