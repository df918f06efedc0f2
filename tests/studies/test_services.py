"""Study set-up: stimuli from takes with their metrics, questions, opening and closing."""

from __future__ import annotations

import json

import numpy as np
import pytest
from django.core.exceptions import ValidationError
from django.core.files.uploadedfile import SimpleUploadedFile

from annotator.models import Take, TakeFile
from core_model import clips
from core_model.formats import read_bvh, read_wav, write_bvh
from studies.models import Stimulus, Study
from studies.services import (
    question_add,
    stimulus_add_generated,
    stimulus_add_ground_truth,
    stimulus_add_mean_pose,
    stimulus_add_mismatched,
    stimulus_add_noisy,
    stimulus_add_uploaded_bvh,
    stimulus_add_video,
    study_close,
    study_create,
    study_open,
    take_semantic_scores,
)

pytestmark = pytest.mark.django_db


@pytest.fixture
def draft(label_project):
    return study_create(slug="draft", title="Draft", label_project=label_project)


@pytest.fixture
def take(label_project):
    return label_project.takes.order_by("stem").first()


def _positions(stimulus: Stimulus) -> tuple[dict, np.ndarray]:
    skeleton = json.loads(stimulus.playback_skeleton.read())
    data = np.frombuffer(stimulus.playback_motion.read(), dtype="<f4")
    return skeleton, data.reshape(skeleton["frame_count"], len(skeleton["joint_names"]), 3)


def test_ground_truth_scores_one_against_itself_and_stores_its_playback(draft, take):
    stimulus = stimulus_add_ground_truth(study=draft, take=take, start=1.0, end=3.0)
    metrics = stimulus.metrics
    assert metrics["pck"] == 1.0
    assert metrics["srgr_mean"] == pytest.approx(1.0)
    assert metrics["srgr"] > 0 and metrics["frames"] == 30
    assert metrics["l1_diversity"] == pytest.approx(metrics["l1_diversity_target"])
    assert stimulus.source_segment == f"{take.stem}@1000-3000"
    skeleton, positions = _positions(stimulus)
    assert skeleton["fps"] == 30 and positions.shape == (60, 75, 3)
    # The playback of the window is the take's own playback from 1 s on.
    whole = np.frombuffer(take.files.get(kind=TakeFile.Kind.PLAYBACK_MOTION).file.read(), "<f4")
    whole = whole.reshape(-1, 75, 3)
    np.testing.assert_allclose(positions, whole[30:90], atol=1e-4)
    audio = read_wav(stimulus.audio.path)
    assert audio.sample_rate == 16000 and audio.samples.shape == (32000,)


def test_baselines_score_below_the_ground_truth(draft, take):
    truth = stimulus_add_ground_truth(study=draft, take=take, start=1.0, end=4.0)
    noisy = stimulus_add_noisy(study=draft, take=take, start=1.0, end=4.0, sigma=5.0)
    still = stimulus_add_mean_pose(study=draft, take=take, start=1.0, end=4.0)
    other = stimulus_add_mismatched(study=draft, take=take, start=1.0, end=4.0)
    for baseline in (noisy, still, other):
        assert baseline.source_segment == truth.source_segment
        assert baseline.metrics["pck"] < 1.0
        assert baseline.metrics["srgr"] < truth.metrics["srgr"]
    assert noisy.metrics["pck"] < 0.2 and noisy.params == {"sigma_degrees": 5.0, "seed": 0}
    assert still.metrics["l1_diversity"] == pytest.approx(0.0, abs=1e-9)
    assert other.motion_take is not None and other.motion_take != take
    assert other.metrics["l1_diversity"] != truth.metrics["l1_diversity"]
    # The mean pose is held still: every playback frame is the same.
    _, positions = _positions(still)
    np.testing.assert_allclose(positions, np.broadcast_to(positions[0], positions.shape))


def test_srgr_uses_the_label_projects_fused_labels(draft, take, label_project):
    scores = take_semantic_scores(take, label_project)
    assert scores.shape == (90,) and scores.max() > 0
    unlabelled = study_create(slug="nolabels", title="No labels")
    plain = stimulus_add_ground_truth(study=unlabelled, take=take, start=1.0, end=3.0)
    assert plain.metrics["srgr"] == 0.0 and plain.metrics["srgr_mean"] is None
    assert plain.metrics["pck"] == 1.0


def test_generated_and_uploaded_bvh_stimuli(draft, take, tmp_path):
    motion = read_bvh(take.files.get(kind=TakeFile.Kind.BVH).file.path)
    generated = tmp_path / "generated.bvh"
    write_bvh(motion, generated)
    clip = stimulus_add_generated(
        study=draft, take=take, start=2.0, end=4.0, bvh=generated, method="CaMN"
    )
    assert clip.kind == "generated" and clip.metrics["pck"] == 1.0
    window = clips.motion_window(motion, 2.0, 4.0)
    path = tmp_path / "window.bvh"
    write_bvh(window, path)
    upload = SimpleUploadedFile("window.bvh", path.read_bytes())
    uploaded = stimulus_add_uploaded_bvh(
        study=draft, take=take, start=2.0, end=4.0, bvh=upload, method="upload"
    )
    assert uploaded.metrics["pck"] == 1.0 and uploaded.motion_bvh
    bad = SimpleUploadedFile("bad.bvh", b"HIERARCHY\nnonsense")
    with pytest.raises(ValidationError, match="cannot be read"):
        stimulus_add_uploaded_bvh(study=draft, take=take, start=0, end=2, bvh=bad, method="x")


def test_video_stimulus_stores_the_video_and_no_playback(draft, take):
    video = SimpleUploadedFile("clip.mp4", b"\x00\x00\x00\x18ftypmp42", content_type="video/mp4")
    stimulus = stimulus_add_video(
        study=draft, take=take, start=0.0, end=2.0, video=video, method="v"
    )
    assert stimulus.video.name.endswith("video.mp4") and not stimulus.playback_motion
    assert stimulus.metrics == {} and stimulus.audio
    with pytest.raises(ValidationError, match="video must be"):
        stimulus_add_video(
            study=draft,
            take=take,
            start=0,
            end=2,
            video=SimpleUploadedFile("x.txt", b"x"),
            method="w",
        )


@pytest.mark.parametrize(
    ("start", "end", "message"),
    [
        (-1.0, 1.0, "outside"),
        (5.0, 7.5, "outside"),
        (2.0, 2.2, "clip lasts"),
        (3.0, 2.0, "clip lasts"),
    ],
)
def test_windows_outside_the_take_or_too_short_are_refused(draft, take, start, end, message):
    with pytest.raises(ValidationError, match=message):
        stimulus_add_ground_truth(study=draft, take=take, start=start, end=end)
    assert not Stimulus.objects.exists()


def test_one_clip_per_method_and_segment(draft, take, settings):
    stimulus_add_ground_truth(study=draft, take=take, start=0.0, end=2.0)
    with pytest.raises(ValidationError, match="already has"):
        stimulus_add_ground_truth(study=draft, take=take, start=0.0, end=2.0)
    assert Stimulus.objects.count() == 1
    stored = list((settings.MEDIA_ROOT / "studies" / "draft").iterdir())
    assert len(stored) == 1  # nothing left behind by the refused attempt


def test_question_anchors_and_opening_rules(draft, take):
    with pytest.raises(ValidationError, match="cannot open"):
        study_open(study=draft)
    question = question_add(
        study=draft, key="human", prompt="Human-like?", points=7, anchors=("no", "yes")
    )
    assert question.anchors == ["no", "", "", "", "", "", "yes"]
    with pytest.raises(ValidationError, match="one anchor label per point"):
        question_add(study=draft, key="bad", prompt="?", points=5, anchors=("a", "b", "c"))
    with pytest.raises(ValidationError):
        question_add(study=draft, key="odd", prompt="?", points=6)
    with pytest.raises(ValidationError, match="cannot open"):
        study_open(study=draft)
    stimulus_add_ground_truth(study=draft, take=take, start=0.0, end=2.0)
    assert study_open(study=draft).status == Study.Status.OPEN
    assert study_close(study=draft).status == Study.Status.CLOSED


def test_study_fields_are_validated(label_project):
    with pytest.raises(ValidationError):
        study_create(slug="bad slug", title="x")
    with pytest.raises(ValidationError, match="http"):
        study_create(slug="r", title="x", redirect_url="javascript:alert(1)")
    emotion = type(label_project).objects.create(slug="emo", name="emo", kind="emotion")
    with pytest.raises(ValidationError, match="semantic"):
        study_create(slug="e", title="x", label_project=emotion)
    assert Take.objects.count() == 2
