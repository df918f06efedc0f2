"""manage.py agreement: the pooled, per-take and per-rater numbers from submitted annotations."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from django.core.management import CommandError, call_command

from annotator import agreement, fusion
from annotator.models import Qualification
from annotator.ratings import project_ratings
from tests.annotator.factories import import_rater_labels, make_project

pytestmark = pytest.mark.django_db

EMOTION_KEYS = {"percent_agreement", "cohen_kappa_mean", "fleiss_kappa", "alpha_nominal"}
SEMANTIC_KEYS = {
    "alpha_nominal_presence",
    "alpha_interval_level",
    "segment_f1_iou50",
    "keyword_jaccard",
}


def _rated(demo_dir, slug, kind, raters=("rater_a", "rater_b", "rater_c")):
    project = make_project(demo_dir, slug=slug, kind=kind)
    import_rater_labels(project, demo_dir, raters)
    return project


def _json(slug, *extra) -> dict:
    out = io.StringIO()
    call_command("agreement", slug, "--json", "--resamples", "50", *extra, stdout=out)
    return json.loads(out.getvalue())


def test_emotion_json_has_the_pooled_and_per_take_keys(demo_dir):
    project = _rated(demo_dir, "emo", "emotion")
    report = _json("emo")
    assert set(report["pooled"]) >= EMOTION_KEYS
    stems = set(project.takes.values_list("stem", flat=True))
    assert set(report["takes"]) == stems
    for stem in stems:
        assert set(report["takes"][stem]) >= EMOTION_KEYS
    assert 0 <= report["pooled"]["percent_agreement"] <= 1


def test_pooled_emotion_numbers_equal_the_core_functions_on_the_label_matrices(demo_dir):
    project = _rated(demo_dir, "emo", "emotion")
    report = _json("emo")
    matrices = [
        fusion.label_matrix(r.segments, n_frames=r.n_frames, fps=15.0)
        for r in project_ratings(project)
    ]
    stats = agreement.pool(
        agreement.nominal_stats(m, n_classes=8, raters=["rater_a", "rater_b", "rater_c"])
        for m in matrices
    )
    assert report["pooled"]["fleiss_kappa"] == pytest.approx(agreement.fleiss_kappa(stats).value)
    # Percent agreement pooled over takes is the share of agreeing frames over all frame pairs.
    agree = total = 0
    for m in matrices:
        for a in range(3):
            for b in range(a + 1, 3):
                both = (m[a] >= 0) & (m[b] >= 0)
                agree += int(np.sum(m[a][both] == m[b][both]))
                total += int(both.sum())
    per_pair = agreement.percent_agreement(stats).mean.value
    assert report["pooled"]["percent_agreement"] == pytest.approx(per_pair)
    assert abs(per_pair - agree / total) < 0.05


def test_semantic_json_has_the_pooled_keys_and_cis(demo_dir):
    _rated(demo_dir, "sem", "semantic")
    report = _json("sem")
    assert set(report["pooled"]) >= SEMANTIC_KEYS
    assert 0 <= report["pooled"]["segment_f1_iou50"] <= 1
    ci = report["ci"]["alpha_nominal_presence"]
    assert (
        ci["low"] is not None
        and ci["low"] <= report["pooled"]["alpha_nominal_presence"] <= ci["high"]
    )
    assert {row["rater"] for row in report["per_rater"]} == {"rater_a", "rater_b", "rater_c"}
    assert len(report["confusion"]["matrix"]) == 11


def test_fps_changes_the_grid(demo_dir):
    _rated(demo_dir, "emo", "emotion")
    coarse, fine = _json("emo", "--fps", "5"), _json("emo", "--fps", "60")
    assert coarse["fps"] == 5 and fine["fps"] == 60
    assert coarse["pooled"] != fine["pooled"]


def test_raters_who_did_not_pass_qualification_are_left_out(demo_dir):
    project = _rated(demo_dir, "emo", "emotion")
    from django.contrib.auth import get_user_model

    Qualification.objects.create(
        project=project, rater=get_user_model().objects.get(username="rater_c"), status="failed"
    )
    assert _json("emo")["raters"] == ["rater_a", "rater_b"]


def test_one_rater_gives_undefined_values_with_reasons(demo_dir):
    _rated(demo_dir, "emo", "emotion", raters=("rater_a",))
    report = _json("emo")
    assert report["pooled"]["cohen_kappa_mean"] is None
    assert report["reasons"]["cohen_kappa_mean"]


def test_text_output_and_unknown_project(demo_dir):
    _rated(demo_dir, "sem", "semantic")
    out = io.StringIO()
    call_command("agreement", "sem", "--resamples", "20", stdout=out)
    assert "segment_f1_iou50" in out.getvalue() and "rater rater_a" in out.getvalue()
    with pytest.raises(CommandError, match="no project"):
        call_command("agreement", "nope", stdout=io.StringIO())
