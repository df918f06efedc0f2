"""VIA3 JSON export/import of one rater, ELAN .eaf export read back by pympi-ling."""

from __future__ import annotations

import io
import json

import pytest
from django.core.management import CommandError, call_command

from annotator.models import AnnotationProject, Assignment
from annotator.services.interchange import via3_export
from tests.annotator.factories import make_project

pytestmark = pytest.mark.django_db


def _import(demo_dir, slug, rater):
    call_command(
        "import_labels", slug, str(demo_dir / "raters" / rater), rater=rater, stdout=io.StringIO()
    )


def _segments(slug, rater):
    rows = []
    for assignment in Assignment.objects.filter(project__slug=slug, rater__username=rater):
        for s in assignment.segments.order_by("start").prefetch_related("keywords"):
            words = sorted(w.index for w in s.keywords.all())
            rows.append(
                (assignment.take.stem, s.start, s.end, s.level, s.flag, s.related, s.emotion, words)
            )
    return sorted(rows)


@pytest.mark.parametrize("kind", ["semantic", "emotion"])
def test_via3_round_trip_keeps_every_segment(demo_dir, tmp_path, kind):
    make_project(demo_dir, slug="a", kind=kind)
    _import(demo_dir, "a", "rater_b")
    out = tmp_path / "rater_b.json"
    call_command("export_via3", "a", str(out), rater="rater_b", stdout=io.StringIO())
    document = json.loads(out.read_text())
    assert document["project"]["data_format_version"] == "3.1.1"
    assert all(m["xy"] == [] and len(m["z"]) == 2 for m in document["metadata"].values())
    make_project(demo_dir, slug="b", kind=kind)
    call_command("import_via3", "b", str(out), rater="copy", stdout=io.StringIO())
    assert _segments("b", "copy") == _segments("a", "rater_b")


def test_via3_bare_keywords_resolve_to_the_nearest_occurrence(demo_dir, tmp_path):
    make_project(demo_dir, slug="a")
    _import(demo_dir, "a", "rater_a")
    document = via3_export(project=AnnotationProject.objects.get(slug="a"), username="rater_a")
    for item in document["metadata"].values():
        if "3" in item["av"]:
            item["av"]["3"] = " ".join(t.split("#")[0] for t in item["av"]["3"].split())
    path = tmp_path / "bare.json"
    path.write_text(json.dumps(document))
    make_project(demo_dir, slug="b")
    call_command("import_via3", "b", str(path), rater="copy", stdout=io.StringIO())
    assert _segments("b", "copy") == _segments("a", "rater_a")


def test_via3_with_an_unknown_file_is_refused_and_writes_nothing(demo_dir, tmp_path):
    make_project(demo_dir, slug="a")
    _import(demo_dir, "a", "rater_a")
    out = tmp_path / "x.json"
    call_command("export_via3", "a", str(out), rater="rater_a", stdout=io.StringIO())
    document = json.loads(out.read_text())
    next(iter(document["file"].values()))["fname"] = "nobody.wav"
    out.write_text(json.dumps(document))
    with pytest.raises(CommandError, match="no take 'nobody'"):
        call_command("import_via3", "a", str(out), rater="other", stdout=io.StringIO())
    assert not Assignment.objects.filter(rater__username="other").exists()
    out.write_text("{ not json")
    with pytest.raises(CommandError, match=r"x.json:1: invalid JSON"):
        call_command("import_via3", "a", str(out), rater="other", stdout=io.StringIO())


def test_eaf_has_a_tier_per_rater_and_the_fused_track(demo_dir, tmp_path):
    pympi = pytest.importorskip("pympi")
    project = make_project(demo_dir, slug="a")
    for rater in ("rater_a", "rater_b"):
        _import(demo_dir, "a", rater)
    call_command("export_eaf", "a", str(tmp_path), stdout=io.StringIO())
    take = project.takes.order_by("stem").first()
    eaf = pympi.Elan.Eaf(str(tmp_path / f"{take.stem}.eaf"))
    tiers = set(eaf.get_tier_names())
    assert {"words", "gesture@rater_a", "gesture@rater_b", "fused-score"} <= tiers
    stored = Assignment.objects.get(project=project, take=take, rater__username="rater_a")
    got = sorted(eaf.get_annotation_data_for_tier("gesture@rater_a"))
    want = sorted((round(s.start * 1000), round(s.end * 1000)) for s in stored.segments.all())
    assert [(a, b) for a, b, _ in got] == want
    words = eaf.get_annotation_data_for_tier("words")
    assert [w[2] for w in sorted(words)] == list(
        take.words.order_by("index").values_list("text", flat=True)
    )
    if "keywords@rater_a" in tiers:
        assert eaf.get_parameters_for_tier("keywords@rater_a")["PARENT_REF"] == "gesture@rater_a"
        refs = eaf.get_ref_annotation_data_for_tier("keywords@rater_a")
        with_keywords = sorted(
            (round(s.start * 1000), round(s.end * 1000))
            for s in stored.segments.all()
            if s.keywords.exists()
        )
        assert sorted((start, end) for start, end, *_ in refs) == with_keywords


def _exported(demo_dir, tmp_path, rater="rater_a"):
    make_project(demo_dir, slug="a")
    _import(demo_dir, "a", rater)
    return via3_export(project=AnnotationProject.objects.get(slug="a"), username=rater)


def _import_document(tmp_path, document, *, slug="b", rater="copy"):
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(document))
    call_command("import_via3", slug, str(path), rater=rater, stdout=io.StringIO())


def test_via3_related_answer_is_kept_as_the_rater_gave_it(demo_dir, tmp_path):
    document = _exported(demo_dir, tmp_path)
    ids = {a["aname"]: aid for aid, a in document["attribute"].items()}
    level, related = ids["level"], ids["related"]
    graded = [m for m in document["metadata"].values() if int(m["av"].get(level, 0) or 0) >= 2]
    assert graded, "the demo rater has no segment of level 2 or more"
    graded[0]["av"][related] = "0"  # "no", by option id
    if len(graded) > 1:
        graded[1]["av"][related] = "no"  # the same, as the option's text
    make_project(demo_dir, slug="b")
    _import_document(tmp_path, document)
    not_related = {
        (s.start, s.end)
        for s in Assignment.objects.get(
            project__slug="b", take__stem=_stem_of(document, graded[0])
        ).segments.filter(related=False)
    }
    assert (round(graded[0]["z"][0], 3), round(graded[0]["z"][1], 3)) in not_related


def _stem_of(document, item):
    fid = document["view"][item["vid"]]["fid_list"][0]
    return document["file"][fid]["fname"].rsplit(".", 1)[0]


def test_via3_level_given_as_its_label_text_is_read(demo_dir, tmp_path):
    document = _exported(demo_dir, tmp_path)
    level = next(aid for aid, a in document["attribute"].items() if a["aname"] == "level")
    options = document["attribute"][level]["options"]
    for item in document["metadata"].values():
        if item["av"].get(level) in options:
            item["av"][level] = options[item["av"][level]]  # '10_metaphoric_h', not '10'
    make_project(demo_dir, slug="b")
    _import_document(tmp_path, document)
    assert _segments("b", "copy") == _segments("a", "rater_a")


def test_via3_overlapping_segments_are_refused_naming_them_and_nothing_is_written(
    demo_dir, tmp_path
):
    document = _exported(demo_dir, tmp_path)
    first_view = next(iter(document["view"]))
    mine = sorted(
        (m["z"][0], mid) for mid, m in document["metadata"].items() if m["vid"] == first_view
    )
    (_, earlier), (_, later) = mine[0], mine[1]
    document["metadata"][later]["z"][0] = document["metadata"][earlier]["z"][1] - 0.2
    make_project(demo_dir, slug="b")
    with pytest.raises(CommandError, match=rf"metadata {later}: .* overlaps metadata {earlier}"):
        _import_document(tmp_path, document)
    assert not Assignment.objects.filter(rater__username="copy").exists()
