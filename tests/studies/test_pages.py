"""Staff pages (set-up forms, detail, analysis, export) and who may see what (docs/design/README.md#trust)."""

from __future__ import annotations

import pytest
from django.core.files.uploadedfile import SimpleUploadedFile
from django.test import Client
from django.urls import reverse

from annotator.models import TakeFile
from studies.models import Stimulus, Study
from tests.annotator.factories import make_rater
from tests.studies.factories import play_and_rate, start, to_trials

pytestmark = pytest.mark.django_db


def staff_urls(study: Study) -> list[str]:
    stimulus = study.stimuli.first()
    return [
        reverse("studies:list"),
        reverse("studies:new"),
        reverse("studies:detail", args=[study.slug]),
        reverse("studies:question_add", args=[study.slug]),
        reverse("studies:stimulus_add", args=[study.slug]),
        reverse("studies:stimulus_preview", args=[study.slug, stimulus.pk]),
        reverse("studies:stimulus_media", args=[study.slug, stimulus.pk, "audio"]),
        reverse("studies:analysis", args=[study.slug]),
        reverse("studies:export", args=[study.slug]),
    ]


@pytest.fixture
def staff_client(client):
    client.force_login(make_rater("boss", staff=True))
    return client


def test_staff_pages_refuse_anonymous_visitors_and_annotators(study, label_project):
    annotator = Client()
    annotator.force_login(make_rater("rater", label_project))
    assert len(set(staff_urls(study))) == 9
    for visitor in (Client(), annotator):
        for url in staff_urls(study):
            response = visitor.get(url)
            assert response.status_code == 302 and "/login/" in response["Location"], url
        posted = visitor.post(reverse("studies:status", args=[study.slug, "close"]))
        assert posted.status_code == 302 and "/login/" in posted["Location"]
        new = visitor.post(reverse("studies:new"), {"slug": "x", "title": "x"})
        assert new.status_code == 302
    study.refresh_from_db()
    assert study.status == "open" and Study.objects.count() == 1


def test_staff_see_every_page(staff_client, study):
    urls = staff_urls(study)
    assert len(set(urls)) == 9
    for url in urls:
        response = staff_client.get(url)
        assert response.status_code == 200, url
    detail = staff_client.get(reverse("studies:detail", args=[study.slug]))
    assert len(detail.context["stimuli"]) == 12
    assert "PROLIFIC_PID={{%PROLIFIC_PID%}}" in detail.context["prolific_url"]
    assert b"ground_truth" in detail.content


def test_participants_see_only_their_own_trials(study):
    alice, bob = Client(), Client()
    a = start(alice, study, pid="alice")
    b = start(bob, study, pid="bob")
    to_trials(alice, a)
    seq = a.trials.order_by("seq").first().seq
    own = alice.get(reverse("participate:trial_media", args=[a.token, seq, "audio"]))
    assert own.status_code == 200 and own["Content-Type"] == "audio/x-wav"
    # Bob has no trials yet: his token gives nothing of Alice's; an unknown token is a 404.
    assert (
        bob.get(reverse("participate:trial_media", args=[b.token, seq, "audio"])).status_code == 404
    )
    for name, args in (
        ("resume", []),
        ("consent", []),
        ("trial", [seq]),
        ("trial_media", [seq, "motion"]),
        ("done", []),
    ):
        response = bob.get(reverse(f"participate:{name}", args=["not-a-token", *args]))
        assert response.status_code == 404, name
    played = bob.post(reverse("participate:trial_played", args=[b.token, seq]), {"play_seconds": 2})
    assert played.status_code == 404 and played.json()["error"]["code"] == "not_found"
    secret = reverse("participate:trial_media", args=[a.token, seq, "secret"])
    assert alice.get(secret).status_code == 404
    # A participant's pages never carry the stimulus' method.
    page = alice.get(reverse("participate:trial", args=[a.token, seq]))
    assert page.status_code == 200
    for method in ("ground_truth", "mean_pose", "noisy"):
        assert method.encode() not in page.content


def test_media_answer_byte_ranges(client, study):
    participant = start(client, study)
    to_trials(client, participant)
    url = reverse("participate:trial_media", args=[participant.token, 1, "motion"])
    partial = client.get(url, HTTP_RANGE="bytes=0-11")
    assert partial.status_code == 206 and b"".join(partial.streaming_content).__len__() == 12


def test_create_a_study_add_questions_and_stimuli_through_the_forms(staff_client, label_project):
    take = label_project.takes.order_by("stem").first()
    response = staff_client.post(
        reverse("studies:new"),
        {
            "slug": "formed",
            "title": "Formed",
            "clips_per_participant": 4,
            "attention_checks": 1,
            "max_attention_failures": 2,
            "completion_code": "ABC",
            "lease_minutes": 60,
            "label_project": label_project.pk,
        },
    )
    assert response.status_code == 302, response.context["form"].errors
    study = Study.objects.get(slug="formed")
    assert study.status == "draft" and study.label_project == label_project
    response = staff_client.post(
        reverse("studies:question_add", args=["formed"]),
        {"key": "human", "prompt": "Human-like?", "points": 7, "anchors": "no | yes"},
    )
    assert response.status_code == 302
    assert study.questions.get().anchors == ["no", "", "", "", "", "", "yes"]
    assert study.questions.get().audio is False  # the box was not ticked
    add = reverse("studies:stimulus_add", args=["formed"])
    base = {"take": take.stem, "start": 0.5, "end": 2.5}
    assert staff_client.post(add, {**base, "kind": "ground_truth"}).status_code == 302
    assert staff_client.post(add, {**base, "kind": "noisy", "sigma": 3}).status_code == 302
    bvh = take.files.get(kind=TakeFile.Kind.BVH).file.read()
    upload = SimpleUploadedFile("camn.bvh", bvh)
    generated = staff_client.post(
        add, {**base, "kind": "generated", "method": "CaMN", "bvh": upload}
    )
    assert generated.status_code == 302
    missing = staff_client.post(add, {**base, "kind": "generated"})
    assert missing.status_code == 200 and "needs a BVH" in str(missing.context["form"].errors)
    outside = staff_client.post(add, {**base, "end": 99, "kind": "ground_truth"})
    assert "outside the take" in str(outside.context["form"].errors)
    methods = set(Stimulus.objects.filter(study=study).values_list("method", flat=True))
    assert methods == {"ground_truth", "noisy", "CaMN"}
    assert Stimulus.objects.get(method="noisy").params["sigma_degrees"] == 3.0
    assert Stimulus.objects.get(method="CaMN").metrics["pck"] == 1.0
    staff_client.post(reverse("studies:status", args=["formed", "open"]))
    study.refresh_from_db()
    assert study.status == "open"


def _rated_by_three(study):
    for i in range(3):
        browser = Client()
        participant = start(browser, study, pid=f"p{i}")
        to_trials(browser, participant)
        while participant.stage != "done":
            play_and_rate(browser, participant, value=None)
            participant.refresh_from_db()


def test_analysis_page_and_csv_download(staff_client, study):
    import csv
    import io

    _rated_by_three(study)
    page = staff_client.get(reverse("studies:analysis", args=[study.slug]))
    assert page.status_code == 200
    section = page.context["sections"][0]
    assert {m for m, _ in section["summaries"]} == {"ground_truth", "noisy", "mean_pose"}
    for plot in ("bars_svg", "means_svg"):
        assert section[plot].startswith("<svg")
    labels = [label for label, _ in section["scatters"]]
    assert labels == [
        "SRGR per clip (÷ the clip's mean semantic score)",
        "SRGR ÷ 0.165 (BEAT's constant)",
        "L1 diversity",
    ]
    for _, svg in section["scatters"]:
        # A legend of the method colours and the fit line, and both axes labelled.
        assert svg.startswith("<svg") and 'class="legend"' in svg and "least-squares fit" in svg
        assert "ground_truth" in svg and "clip mean rating: quality" in svg
    assert b'class="fit"' in page.content  # the fitted line of a scatter
    html = page.content.decode()
    assert "0.0000" not in html and "0.000<" not in html
    # Demographics and completion time of the three analysed participants.
    sample = page.context["report"]["sample"]
    assert sample["n"] == 3 and sample["completion_minutes"]["n"] == 3
    ages = {a["answer"]: a["count"] for a in sample["demographics"]["age_range"]["answers"]}
    assert ages["25-34"] == 3 and ages["18-24"] == 0
    assert 'id="demographics"' in html and "25–34" in html and 'id="completion"' in html
    csv_response = staff_client.get(reverse("studies:export", args=[study.slug]))
    assert csv_response["Content-Type"].startswith("text/csv")
    lines = csv_response.content.decode().splitlines()
    assert lines[0].startswith("participant,stimulus,method,question,value")
    assert len(lines) == 1 + 3 * 5
    # Both SRGR normalisations, as stored with the stimulus.
    for row in csv.DictReader(io.StringIO(csv_response.content.decode())):
        metrics = Stimulus.objects.get(pk=row["stimulus"]).metrics
        for column, key in (("srgr_per_clip", "srgr_mean"), ("srgr_beat", "srgr")):
            stored = metrics.get(key)
            assert row[column] == ("" if stored is None else str(stored))


def test_the_analysis_uses_the_per_clip_srgr_with_beats_constant_beside_it(staff_client, study):
    from studies.report import ANALYSIS_BOOT, ANALYSIS_SEED, study_analysis_inputs

    _, metrics, _ = study_analysis_inputs(study)
    by_id = {s.pk: s for s in study.stimuli.all()}
    for pk, per_clip, beat in zip(
        metrics["stimulus"], metrics["srgr"], metrics["srgr_beat"], strict=True
    ):
        stored = by_id[pk].metrics
        assert beat == pytest.approx(stored["srgr"])
        if stored.get("srgr_mean") is None:
            assert per_clip != per_clip  # NaN: no per-clip SRGR without semantic weight
        else:
            assert per_clip == pytest.approx(stored["srgr_mean"])
        if by_id[pk].kind == "ground_truth" and per_clip == per_clip:
            assert per_clip == pytest.approx(1.0)
    _rated_by_three(study)
    # A window without semantic weight: listed, not dropped silently.
    from studies.models import Rating

    rated_ids = Rating.objects.filter(
        trial__participant__study=study, trial__is_attention=False
    ).values_list("trial__stimulus", flat=True)
    blank = next(
        s
        for s in study.stimuli.filter(pk__in=rated_ids, kind="noisy").order_by("pk")
        if s.metrics.get("srgr_mean") is not None
    )
    blank.metrics = {**blank.metrics, "srgr_mean": None}
    blank.save(update_fields=["metrics"])
    page = staff_client.get(reverse("studies:analysis", args=[study.slug]))
    report = page.context["report"]
    assert (
        report["settings"]["n_boot"] == ANALYSIS_BOOT
        and report["settings"]["seed"] == ANALYSIS_SEED
    )
    assert report["settings"]["compare"] == ["srgr", "l1div"]
    assert report["settings"]["extra_compare"] == [["srgr_beat", "l1div"]]
    rated = set(report["clips"]["quality"]["stimulus"])
    lacking = [s.pk for s in study.stimuli.order_by("pk") if s.metrics.get("srgr_mean") is None]
    assert blank.pk in report["metric_missing"]["quality"]["srgr"]
    assert report["metric_missing"]["quality"]["srgr"] == [pk for pk in lacking if pk in rated]
    html = page.content.decode()
    assert f"{blank.pk}" in html and "carries no semantic label" in html
    assert (
        f"<strong>{ANALYSIS_BOOT}</strong> bootstrap resamples, seed <strong>{ANALYSIS_SEED}</strong>"
        in html
    )
    assert 'id="srgr-ranges"' in html and 'data-model="within_method"' in html
    section = page.context["sections"][0]
    assert [c["metrics"] for c in section["comparisons"]] == [
        ["srgr", "l1div"],
        ["srgr_beat", "l1div"],
    ]
    ranges = {row["method"]: row for row in report["srgr_ranges"]["methods"]}
    assert ranges["ground_truth"]["srgr"] == pytest.approx([1.0, 1.0])
    assert ranges["noisy"]["srgr_missing"] == sum(
        1 for s in study.stimuli.filter(method="noisy") if s.metrics.get("srgr_mean") is None
    )
