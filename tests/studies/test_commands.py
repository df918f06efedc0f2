"""Commands: make_demo_study, simulate_participants (bots over HTTP), study_report, export_study."""

from __future__ import annotations

import csv
import io
import json

import pytest
from django.core.management import CommandError, call_command

from studies.models import Participant, Rating, Study
from tests.studies.factories import make_study

pytestmark = pytest.mark.django_db

REQUIRED_COLUMNS = {"participant", "stimulus", "method", "question", "value"}


@pytest.fixture
def piloted(label_project):
    """A study of 4 methods piloted by 16 bots, 2 of them failing every attention clip."""
    study = make_study(
        label_project,
        slug="pilot",
        methods=("ground_truth", "mismatched", "noisy", "mean_pose"),
        clips=4,
        questions=(("quality", True),),
    )
    out = io.StringIO()
    call_command("simulate_participants", "pilot", n=14, seed=3, stdout=out)
    call_command("simulate_participants", "pilot", n=2, seed=4, attention_fail_rate=1.0, stdout=out)
    return study, out.getvalue()


@pytest.mark.slow
def test_bots_walk_the_flow_and_the_report_ranks_ground_truth_above_the_mean_pose(
    piloted, tmp_path
):
    study, output = piloted
    assert "14 completed" in output and "2 excluded" in output
    assert Participant.objects.filter(study=study, status="completed").count() == 14
    excluded = Participant.objects.filter(study=study, status="excluded")
    assert excluded.count() == 2 and all(p.attention_failures == 2 for p in excluded)
    completed = Participant.objects.filter(study=study, status="completed").first()
    assert completed.external_id.startswith("bot-pilot-") and completed.age_range
    assert completed.trials.filter(played_at__isnull=True).count() == 0

    out = io.StringIO()
    call_command("study_report", "pilot", "--json", n_boot=200, stdout=out)
    report = json.loads(out.getvalue())
    for question in ("quality",):
        truth = report["methods"]["ground_truth"][question]
        still = report["methods"]["mean_pose"][question]
        assert truth["n"] == still["n"] == 14  # one clip of each method per participant
        assert truth["mean"] > still["mean"] + 1.5
        assert truth["ci"] and truth["median"] is not None
        srgr = report["correlations"][question]["srgr"]["spearman"]
        assert set(srgr) >= {"r", "p", "ci"} and srgr["r"] is not None
        assert "spearman" in report["correlations"][question]["l1div"]
        assert "p" in report["comparison"][question]["williams"]
        assert "alpha_ordinal" in report["reliability"][question]
        assert len(report["pairwise"][question]) == 6
    assert report["counts"]["excluded_participants"] == 2
    assert {e["participant"] for e in report["excluded"]} == {f"P{p.pk}" for p in excluded}
    assert report["study"]["participants"]["completed"] == 14

    assert report["settings"]["n_boot"] == 200 and report["settings"]["seed"] == 0

    text = io.StringIO()
    call_command("study_report", "pilot", n_boot=50, stdout=text)
    printed = text.getvalue()
    assert "ground_truth" in printed and "excluded P" in printed
    assert "resampling: 50 bootstrap resamples, seed 0" in printed
    assert "SRGR per clip" in printed and "SRGR ÷ 0.165" in printed
    assert "Wilcoxon W " in printed and " 14 pairs, p " in printed
    assert "completion time: median" in printed and "Age range:" in printed
    assert "0.0000" not in printed

    # export_study: one row per rating, attention clips and exclusions flagged.
    out = tmp_path / "ratings.csv"
    call_command("export_study", "pilot", str(out), stdout=io.StringIO())
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert set(rows[0]) >= REQUIRED_COLUMNS
    assert {"rated_at", "trial_seconds", "excluded", "participant_status"} <= set(rows[0])
    assert {"srgr_per_clip", "srgr_beat"} <= set(rows[0]) and "srgr" not in rows[0]
    assert len(rows) == Rating.objects.filter(trial__participant__study=study).count()
    attention = [r for r in rows if r["attention_check"] == "1"]
    assert attention and all(r["expected_value"] for r in attention)
    excluded = {r["participant"] for r in rows if r["excluded"] == "1"}
    assert len(excluded) == 2
    assert {r["method"] for r in rows} == {"ground_truth", "mismatched", "noisy", "mean_pose"}
    assert all(1 <= int(r["value"]) <= 5 for r in rows)


@pytest.mark.slow
def test_the_command_and_the_page_give_the_same_numbers(piloted, client):
    from tests.annotator.factories import make_rater

    out = io.StringIO()
    call_command("study_report", "pilot", "--json", stdout=out)
    client.force_login(make_rater("boss", staff=True))
    page = client.get("/studies/pilot/analysis/")
    assert page.status_code == 200
    # Same resamples, same seed: the same report, number for number.
    assert json.loads(out.getvalue()) == json.loads(json.dumps(page.context["report"]))


def test_simulating_needs_an_open_study(label_project):
    make_study(label_project, slug="shut", open_it=False)
    with pytest.raises(CommandError, match="open it first"):
        call_command("simulate_participants", "shut", n=1, stdout=io.StringIO())
    with pytest.raises(CommandError, match="no study"):
        call_command("study_report", "nope", stdout=io.StringIO())


def test_make_demo_study_builds_an_open_study_once(label_project):
    out = io.StringIO()
    call_command(
        "make_demo_study", "demo", project=label_project.slug, windows=2, seconds=2, stdout=out
    )
    study = Study.objects.get(slug="demo")
    assert study.status == "open" and study.label_project == label_project
    assert study.questions.count() == 2
    assert study.stimuli.count() == 2 * 2 * 4
    assert set(study.stimuli.values_list("kind", flat=True)) == {
        "ground_truth",
        "mismatched",
        "noisy",
        "mean_pose",
    }
    truth = study.stimuli.filter(kind="ground_truth").first()
    assert truth.metrics["pck"] == 1.0
    call_command("make_demo_study", "demo", project=label_project.slug, stdout=out)
    assert "exists" in out.getvalue() and Study.objects.count() == 1
    with pytest.raises(CommandError, match="seed_demo"):
        call_command("make_demo_study", "other", project="missing", stdout=out)
