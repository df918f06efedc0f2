"""manage.py agreement: the pooled, per-take and per-rater numbers from submitted annotations."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from django.core.management import CommandError, call_command

from annotator.models import Qualification
from annotator.selectors.annotations import project_annotations
from core_model.labels import agreement, fusion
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
        for r in project_annotations(project)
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


def test_every_measure_is_named_with_its_direction_and_n(demo_dir):
    project = _rated(demo_dir, "sem", "semantic")
    report = _json("sem")
    frames = sum(r.n_frames for r in project_annotations(project))
    measures = report["measures"]
    assert set(measures) == set(report["pooled"])
    for key, measure in measures.items():
        assert measure["name"] and measure["short"], key
        assert measure["n"]["takes"] == 2, key
        assert set(measure["n"]) <= set(report["count_units"]), key
    assert measures["cohen_kappa_presence_mean"]["name"] == (
        "Cohen's κ, gesture presence, mean over rater pairs"
    )
    assert measures["cohen_kappa_presence_mean"]["n"] == {
        "rater_pairs": 3,
        "frames": frames,
        "takes": 2,
    }
    # Semantic frames are all rated (no gesture = 0): Fleiss uses every frame, α every rating.
    assert measures["fleiss_kappa_presence"]["n"]["frames"] == frames
    assert measures["alpha_nominal_presence"]["n"]["pairable_ratings"] == 3 * frames
    assert measures["onset_error_ms"]["higher_is_better"] is False
    # F1 = 2·matched / (segments of both raters), summed over rater pairs.
    for key in ("segment_f1_iou30", "segment_f1_iou50", "segment_f1_iou70"):
        n = measures[key]["n"]
        assert report["pooled"][key] == pytest.approx(
            2 * n["matched_segment_pairs"] / n["segments"]
        )
    segments = sum(
        len(s) for r in project_annotations(project) for s in r.segments
    )  # each rater's segments meet the two other raters
    assert measures["segment_f1_iou50"]["n"]["segments"] == 2 * segments
    assert (
        measures["onset_error_ms"]["n"]["matched_segment_pairs"]
        == measures["segment_f1_iou50"]["n"]["matched_segment_pairs"]
    )
    for stem, numbers in report["takes"].items():
        assert numbers["n"]["cohen_kappa_presence_mean"]["takes"] == 1, stem


def test_the_report_says_how_it_resampled(demo_dir):
    _rated(demo_dir, "emo", "emotion")
    report = _json("emo", "--seed", "3")
    assert report["bootstrap"]["resamples"] == 50 and report["bootstrap"]["seed"] == 3
    assert report["bootstrap"]["confidence"] == 0.95
    assert "takes" in report["bootstrap"]["method"]
    assert _json("emo", "--seed", "3")["ci"] == report["ci"]


def _plurality_confusions(matrix: np.ndarray, n_classes: int) -> list[np.ndarray]:
    """Each rater's confusion against the others' unique most common label, frame by frame."""
    out = []
    for r in range(matrix.shape[0]):
        confusion = np.zeros((n_classes, n_classes), dtype=int)
        for i in range(matrix.shape[1]):
            if matrix[r, i] < 0:
                continue
            others = [int(matrix[s, i]) for s in range(matrix.shape[0]) if s != r]
            others = [label for label in others if label >= 0]
            if not others:
                continue
            counts = {label: others.count(label) for label in set(others)}
            top = max(counts.values())
            winners = [label for label, c in counts.items() if c == top]
            if len(winners) == 1:
                confusion[int(matrix[r, i]), winners[0]] += 1
        out.append(confusion)
    return out


def _kappa(confusion: np.ndarray) -> float | None:
    total = confusion.sum()
    if total == 0:
        return None
    observed = np.trace(confusion) / total
    expected = sum(confusion[k].sum() * confusion[:, k].sum() for k in range(len(confusion)))
    expected /= total**2
    return None if expected >= 1 else (observed - expected) / (1 - expected)


def test_per_rater_intervals_resample_takes_like_a_plain_bootstrap(demo_dir):
    project = _rated(demo_dir, "sem", "semantic")
    raters = ["rater_a", "rater_b", "rater_c"]
    report = _json("sem", "--seed", "5")
    per_take = []
    for r in project_annotations(project):
        levels = fusion.label_matrix(r.segments, n_frames=r.n_frames, fps=15.0, fill=0)
        per_take.append(_plurality_confusions((levels >= 1).astype(int), 2))
    rng = np.random.default_rng(5)
    kappas = {name: [] for name in raters}
    for _ in range(50):
        picks = rng.integers(0, len(per_take), size=len(per_take))
        for index, name in enumerate(raters):
            value = _kappa(sum(per_take[t][index] for t in picks))
            if value is not None:
                kappas[name].append(value)
    for row in report["per_rater"]:
        assert row["takes"] == 2
        whole = _kappa(sum(take[raters.index(row["rater"])] for take in per_take))
        assert row["kappa"] == pytest.approx(whole)
        low, high = np.quantile(kappas[row["rater"]], [0.025, 0.975])
        assert row["kappa_ci"]["low"] == pytest.approx(low)
        assert row["kappa_ci"]["high"] == pytest.approx(high)
        assert row["percent_ci"]["low"] <= row["percent"] <= row["percent_ci"]["high"]
    assert "plurality" in report["per_rater_measures"]["kappa"]


def test_text_output_names_measures_with_n_and_intervals(demo_dir):
    _rated(demo_dir, "sem", "semantic")
    out = io.StringIO()
    call_command("agreement", "sem", "--resamples", "20", stdout=out)
    text = out.getvalue()
    assert "Cohen's κ, gesture presence, mean over rater pairs [cohen_kappa_presence_mean]" in text
    assert "n: 3 rater pairs" in text and "· 2 takes" in text
    assert "20 resamples, seed 0" in text
    assert "↓ Onset error" in text


def test_stacked_and_take_by_take_resampling_give_the_same_intervals(demo_dir, monkeypatch):
    from annotator.selectors import agreement as project_agreement

    project = _rated(demo_dir, "sem", "semantic")
    stacked = project_agreement.project_agreement_report(project, resamples=40, seed=2)
    monkeypatch.setattr(project_agreement, "_STACK_LIMIT", 0)
    by_take = project_agreement.project_agreement_report(project, resamples=40, seed=2)
    for key, ci in stacked["ci"].items():
        assert ci["low"] == pytest.approx(by_take["ci"][key]["low"], abs=1e-12), key
        assert ci["high"] == pytest.approx(by_take["ci"][key]["high"], abs=1e-12), key
    for a, b in zip(stacked["per_rater"], by_take["per_rater"], strict=True):
        assert a["kappa_ci"]["low"] == pytest.approx(b["kappa_ci"]["low"], abs=1e-12)
        assert a["kappa_ci"]["high"] == pytest.approx(b["kappa_ci"]["high"], abs=1e-12)
