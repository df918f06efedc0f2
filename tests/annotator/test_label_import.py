"""import_labels: BEAT sem/emo files become one rater's submitted annotations."""

from __future__ import annotations

import io

import pytest
from django.contrib.auth import get_user_model
from django.core.management import CommandError, call_command

from annotator.models import Assignment, Segment
from annotator.services.label_import import keyword_occurrence
from core_model.formats import read_emo, read_sem
from tests.annotator.factories import make_project

pytestmark = pytest.mark.django_db


def test_keyword_resolves_to_the_nearest_occurrence_overlap_first_ties_earliest():
    words = ["i", "love", "my", "family", "love"]
    starts = [0.0, 1.0, 2.0, 3.0, 6.0]
    ends = [0.5, 1.5, 2.5, 3.5, 6.5]
    common = {"normalized_words": words, "word_starts": starts, "word_ends": ends}
    assert keyword_occurrence("Love", start=5.0, end=5.5, **common) == 4
    assert keyword_occurrence("love,", start=1.2, end=6.2, **common) == 1  # both overlap → earliest
    assert keyword_occurrence("love", start=3.75, end=3.75, **common) == 1  # 2.25 s vs 2.25 s
    assert keyword_occurrence("hate", start=0, end=1, **common) is None


def test_semantic_files_become_a_submitted_annotation_with_word_keywords(demo_dir):
    project = make_project(demo_dir, kind="semantic")
    out = io.StringIO()
    call_command(
        "import_labels", "p", str(demo_dir / "raters" / "rater_a"), rater="rater_a", stdout=out
    )
    rater = get_user_model().objects.get(username="rater_a")
    assert not rater.has_usable_password()
    assignments = Assignment.objects.filter(rater=rater)
    assert assignments.count() == project.takes.count()
    assert set(assignments.values_list("status", flat=True)) == {"submitted"}
    for assignment in assignments:
        rows = read_sem(demo_dir / "raters" / "rater_a" / "sem" / f"{assignment.take.stem}.txt")
        segments = list(assignment.segments.order_by("start").prefetch_related("keywords"))
        assert [(s.start, s.end, s.level) for s in segments] == [
            (round(r.start, 3), round(r.end, 3), r.level)
            for r in sorted(rows, key=lambda r: r.start)
        ]
        for segment, row in zip(segments, sorted(rows, key=lambda r: r.start), strict=True):
            texts = {w.text.lower().strip(".,?!") for w in segment.keywords.all()}
            expected = (
                {k.lower().strip(".,?!") for k in row.keywords.split()} if row.keywords else set()
            )
            assert texts == expected


def test_emotion_files_become_emotion_segments(demo_dir):
    make_project(demo_dir, slug="e", kind="emotion")
    call_command(
        "import_labels",
        "e",
        str(demo_dir / "raters" / "rater_b"),
        rater="rater_b",
        stdout=io.StringIO(),
    )
    assignment = Assignment.objects.filter(rater__username="rater_b").first()
    rows = read_emo(demo_dir / "raters" / "rater_b" / "emo" / f"{assignment.take.stem}.csv")
    assert sorted(assignment.segments.values_list("emotion", flat=True)) == sorted(
        r.class_id for r in rows
    )


def test_a_bad_file_is_a_clear_error_and_nothing_is_written(demo_dir):
    make_project(demo_dir)
    stems = sorted(p.stem for p in (demo_dir / "sem").glob("*.txt"))
    bad = demo_dir / "sem" / f"{stems[-1]}.txt"
    bad.write_text(bad.read_text() + "03_deictic_m\tsoon\t2.0\t1.0\t0.3\n")
    with pytest.raises(CommandError, match=rf"{bad.name}:\d+:.*nothing was imported"):
        call_command("import_labels", "p", str(demo_dir), rater="x", stdout=io.StringIO())
    assert not Segment.objects.exists() and not Assignment.objects.exists()
    assert not get_user_model().objects.filter(username="x").exists()


def test_unknown_keywords_are_errors_unless_skipped(demo_dir):
    make_project(demo_dir)
    stem = sorted(p.stem for p in (demo_dir / "sem").glob("*.txt"))[0]
    path = demo_dir / "sem" / f"{stem}.txt"
    path.write_text(path.read_text() + "05_iconic_l\t0.1\t0.2\t0.1\t0.5\tzebra\n")
    with pytest.raises(CommandError, match="'zebra' does not occur"):
        call_command("import_labels", "p", str(demo_dir), rater="x", stdout=io.StringIO())
    out = io.StringIO()
    call_command(
        "import_labels", "p", str(demo_dir), rater="x", skip_unknown_keywords=True, stdout=out
    )
    assert "warning" in out.getvalue()


def test_importing_twice_for_the_same_rater_is_refused(demo_dir):
    make_project(demo_dir)
    call_command("import_labels", "p", str(demo_dir), rater="x", stdout=io.StringIO())
    count = Segment.objects.count()
    with pytest.raises(CommandError, match="already has annotations"):
        call_command("import_labels", "p", str(demo_dir), rater="x", stdout=io.StringIO())
    assert Segment.objects.count() == count
