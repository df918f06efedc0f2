"""VIA3 project JSON (one rater's temporal segments) and ELAN .eaf (a tier per rater + fused)."""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

from annotator.models import AnnotationProject, Assignment, Take
from annotator.selectors.annotations import project_annotations
from annotator.services.label_import import (
    LabelImportError,
    TakeLabels,
    keyword_occurrence,
    labels_write,
)
from annotator.services.segments import TOUCH_TOLERANCE_S
from core_model.formats import (
    BEAT_LABEL_FPS,
    EMOTION_NAMES,
    SEM_FLAG_LABELS,
    SEM_LEVEL_LABELS,
    EmoRow,
    SemRow,
)
from core_model.formats.textgrid import normalize_word
from core_model.labels import fusion

VIA_FORMAT_VERSION = "3.1.1"
VIA_TEMPORAL_SEGMENT = "FILE1_Z2_XY0"
VIA_SELECT, VIA_TEXT, VIA_RADIO = 4, 1, 3
VIA_AUDIO, VIA_VIDEO = 8, 4
VIA_URIFILE = 3
# Attribute ids of our VIA projects.
ATTR_LABEL, ATTR_RELATED, ATTR_KEYWORDS = "1", "2", "3"
_FLAG_OPTION = {flag: str(len(SEM_LEVEL_LABELS) + i) for i, flag in enumerate(SEM_FLAG_LABELS)}


def _label_options(kind: str) -> dict[str, str]:
    if kind == AnnotationProject.Kind.SEMANTIC:
        options = {str(level): label for level, label in enumerate(SEM_LEVEL_LABELS)}
        options.update({option: flag for flag, option in _FLAG_OPTION.items()})
        return options
    return {str(i): name for i, name in enumerate(EMOTION_NAMES)}


def via3_export(*, project: AnnotationProject, username: str) -> dict:
    """Return a VIA3 project holding one rater's segments of every take they annotated."""
    assignments = (
        Assignment.objects.filter(project=project, rater__username=username)
        .select_related("take")
        .order_by("take__stem")
    )
    if not assignments:
        raise LabelImportError(f"{username} has no annotations in {project.slug}")
    semantic = project.kind == AnnotationProject.Kind.SEMANTIC
    attributes = {
        ATTR_LABEL: {
            "aname": "level" if semantic else "emotion",
            "anchor_id": VIA_TEMPORAL_SEGMENT,
            "type": VIA_SELECT,
            "desc": "BEAT level label" if semantic else "BEAT emotion class",
            "options": _label_options(project.kind),
            "default_option_id": "",
        }
    }
    if semantic:
        attributes[ATTR_RELATED] = {
            "aname": "related",
            "anchor_id": VIA_TEMPORAL_SEGMENT,
            "type": VIA_RADIO,
            "desc": "semantically related to the speech",
            "options": {"0": "no", "1": "yes"},
            "default_option_id": "",
        }
        attributes[ATTR_KEYWORDS] = {
            "aname": "keywords",
            "anchor_id": VIA_TEMPORAL_SEGMENT,
            "type": VIA_TEXT,
            "desc": "keyword occurrences as word#index, space-separated",
            "options": {},
            "default_option_id": "",
        }
    files, views, metadata = {}, {}, {}
    for number, assignment in enumerate(assignments, start=1):
        take = assignment.take
        fid = vid = str(number)
        has_video = take.files.filter(kind="video").exists()
        files[fid] = {
            "fid": fid,
            "fname": f"{take.stem}.{'mp4' if has_video else 'wav'}",
            "type": VIA_VIDEO if has_video else VIA_AUDIO,
            "loc": VIA_URIFILE,
            "src": f"{take.stem}.{'mp4' if has_video else 'wav'}",
        }
        views[vid] = {"fid_list": [fid]}
        segments = assignment.segments.filter(deleted=False).order_by("start", "end")
        for index, segment in enumerate(segments.prefetch_related("keywords")):
            values = {}
            if semantic:
                if segment.flag:
                    values[ATTR_LABEL] = _FLAG_OPTION[segment.flag]
                elif segment.level is not None:
                    values[ATTR_LABEL] = str(segment.level)
                if segment.related is not None:
                    values[ATTR_RELATED] = "1" if segment.related else "0"
                words = sorted(segment.keywords.all(), key=lambda w: w.index)
                if words:
                    values[ATTR_KEYWORDS] = " ".join(f"{w.text}#{w.index}" for w in words)
            elif segment.emotion is not None:
                values[ATTR_LABEL] = str(segment.emotion)
            metadata[f"{vid}_{index:08d}"] = {
                "vid": vid,
                "flg": 0,
                "z": [round(segment.start, 3), round(segment.end, 3)],
                "xy": [],
                "av": values,
            }
    return {
        "project": {
            "pid": "__VIA_PROJECT_ID__",
            "rev": "__VIA_PROJECT_REV_ID__",
            "rev_timestamp": "__VIA_PROJECT_REV_TIMESTAMP__",
            "pname": f"{project.slug} — {username}",
            "creator": "GestureLab",
            "created": int(time.time() * 1000),
            "data_format_version": VIA_FORMAT_VERSION,
            "vid_list": list(views),
        },
        "config": {
            "file": {"loc_prefix": {"1": "", "2": "", "3": "", "4": ""}},
            "ui": {
                "file_content_align": "center",
                "file_metadata_editor_visible": True,
                "spatial_metadata_editor_visible": True,
                "spatial_region_label_attribute_id": "",
                "gtimeline_visible_row_count": "4",
            },
        },
        "attribute": attributes,
        "file": files,
        "view": views,
        "metadata": metadata,
    }


def _via_error(where: str, reason: str) -> LabelImportError:
    return LabelImportError(f"VIA3 project, {where}: {reason}")


def via3_import(*, project: AnnotationProject, username: str, document: dict) -> list[TakeLabels]:
    """Return the takes imported from a VIA3 project as one rater's submitted annotations.

    Files are matched to takes by file name stem; the level/emotion attribute is found by name.
    Keywords are `word#index` occurrences or bare words (resolved to the nearest occurrence).
    """
    for key in ("attribute", "file", "view", "metadata"):
        if not isinstance(document.get(key), dict):
            raise _via_error("top level", f"missing the '{key}' object")
    semantic = project.kind == AnnotationProject.Kind.SEMANTIC
    wanted = "level" if semantic else "emotion"
    by_name = {a.get("aname"): aid for aid, a in document["attribute"].items()}
    if wanted not in by_name:
        raise _via_error("attributes", f"no attribute named '{wanted}'")
    label_attr = document["attribute"][by_name[wanted]]
    options = label_attr.get("options", {})
    related_id = by_name.get("related") if semantic else None
    related_options = document["attribute"][related_id].get("options", {}) if related_id else {}
    takes = {t.stem: t for t in project.takes.all()}
    view_take: dict[str, Take] = {}
    for vid, view in document["view"].items():
        fids = view.get("fid_list") or []
        if len(fids) != 1 or fids[0] not in document["file"]:
            raise _via_error(f"view {vid}", "needs exactly one known file")
        fname = document["file"][fids[0]].get("fname", "")
        stem = Path(fname).stem
        if stem not in takes:
            raise _via_error(f"file {fname!r}", f"no take {stem!r} in {project.slug}")
        view_take[vid] = takes[stem]
    parsed: dict[str, TakeLabels] = {
        take.stem: TakeLabels(take=take, path=Path(f"{take.stem}.via3"), rows=[])
        for take in view_take.values()
    }
    spans: dict[str, list[tuple[float, float, str]]] = {stem: [] for stem in parsed}
    for mid, item in sorted(document["metadata"].items()):
        vid, z = item.get("vid"), item.get("z")
        if vid not in view_take:
            raise _via_error(f"metadata {mid}", f"unknown view {vid!r}")
        if not (isinstance(z, list) and len(z) == 2 and all(isinstance(v, int | float) for v in z)):
            raise _via_error(f"metadata {mid}", "not a temporal segment [t0, t1]")
        start, end = float(z[0]), float(z[1])
        if not 0 <= start < end:
            raise _via_error(f"metadata {mid}", f"needs 0 ≤ start < end, got {z}")
        values = item.get("av") or {}
        option = values.get(by_name[wanted])
        # An option id (the export's, VIA's radio/select attributes) or the label itself (VIA's
        # default TEXT attribute, or what typing a timeline name stores).
        label = options.get(str(option), option) if option is not None else None
        take = view_take[vid]
        labels = parsed[take.stem]
        spans[take.stem].append((start, end, mid))
        if semantic:
            if label not in SEM_LEVEL_LABELS and label not in SEM_FLAG_LABELS:
                raise _via_error(f"metadata {mid}", f"no level chosen (got {option!r})")
            level = SEM_LEVEL_LABELS.index(label) if label in SEM_LEVEL_LABELS else None
            labels.rows.append(SemRow(label=label, start=start, end=end, score=(level or 0) / 10))
            labels.related.append(
                _via_related(values.get(related_id), related_options, where=f"metadata {mid}")
                if related_id
                else None
            )
            text = values.get(by_name.get("keywords", ""), "") or ""
            labels.keywords.append(_via_keywords(text, take, start, end, where=f"metadata {mid}"))
        else:
            if label not in EMOTION_NAMES:
                raise _via_error(f"metadata {mid}", f"no emotion chosen (got {option!r})")
            labels.rows.append(EmoRow(start=start, end=end, class_id=EMOTION_NAMES.index(label)))
    if not project.allow_overlaps:
        for stem, segments in spans.items():
            _via_no_overlap(stem, segments)
    result = [labels for labels in parsed.values() if labels.rows]
    labels_write(project=project, username=username, parsed=result)
    return result


def _via_related(value: object, options: dict, *, where: str) -> bool | None:
    """Return a VIA segment's "related" answer (option id or text), None when not given."""
    if value is None or value == "":
        return None
    text = str(options.get(str(value), value)).strip().lower()
    if text in ("yes", "1", "true"):
        return True
    if text in ("no", "0", "false"):
        return False
    raise _via_error(where, f"related must be yes or no (got {value!r})")


def _via_no_overlap(stem: str, segments: list[tuple[float, float, str]]) -> None:
    """Raise unless one rater's segments on a take stay apart, as the tool keeps them."""
    ordered = sorted(segments)
    for (start_a, end_a, mid_a), (start_b, end_b, mid_b) in zip(ordered, ordered[1:], strict=False):
        if start_b < end_a - TOUCH_TOLERANCE_S:
            raise _via_error(
                f"metadata {mid_b}",
                f"{start_b:g}–{end_b:g} s overlaps metadata {mid_a} ({start_a:g}–{end_a:g} s) on "
                f"{stem}; one rater's segments may not overlap (nothing was imported)",
            )


def _via_keywords(text: str, take: Take, start: float, end: float, *, where: str) -> list[int]:
    words = list(take.words.order_by("index").values_list("index", "start", "end", "text"))
    by_index = {w[0]: w for w in words}
    found = []
    for token in text.split():
        word, _, index = token.rpartition("#")
        if word and index.isdigit():
            occurrence = by_index.get(int(index))
            if occurrence is None or normalize_word(occurrence[3]) != normalize_word(word):
                raise _via_error(where, f"{token!r} is not a word occurrence of {take.stem}")
            found.append(int(index))
            continue
        position = keyword_occurrence(
            token,
            start=start,
            end=end,
            normalized_words=[normalize_word(w[3]) for w in words],
            word_starts=[w[1] for w in words],
            word_ends=[w[2] for w in words],
        )
        if position is None:
            raise _via_error(where, f"keyword {token!r} does not occur in {take.stem}")
        found.append(words[position][0])
    return sorted(set(found))


def eaf_export(*, project: AnnotationProject, take: Take, fps: float = BEAT_LABEL_FPS) -> str:
    """Return an ELAN .eaf document of a take: words, a tier per rater (+ keywords), fused tracks."""
    (ratings,) = project_annotations(project, take=take, fps=fps)
    root = ET.Element(
        "ANNOTATION_DOCUMENT",
        {
            "AUTHOR": "GestureLab",
            "DATE": time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime()),
            "FORMAT": "3.0",
            "VERSION": "3.0",
            "xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
            "xsi:noNamespaceSchemaLocation": "http://www.mpi.nl/tools/elan/EAFv3.0.xsd",
        },
    )
    header = ET.SubElement(root, "HEADER", {"MEDIA_FILE": "", "TIME_UNITS": "milliseconds"})
    ET.SubElement(
        header,
        "MEDIA_DESCRIPTOR",
        {
            "MEDIA_URL": f"{take.stem}.wav",
            "RELATIVE_MEDIA_URL": f"./{take.stem}.wav",
            "MIME_TYPE": "audio/x-wav",
        },
    )
    order = ET.SubElement(root, "TIME_ORDER")
    slots: dict[int, str] = {}
    tiers: list[tuple[dict, list]] = []

    def slot(seconds: float) -> str:
        ms = int(round(seconds * 1000))
        if ms not in slots:
            slots[ms] = f"ts{len(slots) + 1}"
        return slots[ms]

    def tier(tier_id: str, items, *, ling="default-lt", parent=None) -> None:
        attrs = {"TIER_ID": tier_id, "LINGUISTIC_TYPE_REF": ling}
        if parent:
            attrs["PARENT_REF"] = parent
        tiers.append((attrs, list(items)))

    tier("words", [(w.start, w.end, w.text) for w in take.words.order_by("index")])
    semantic = project.kind == AnnotationProject.Kind.SEMANTIC
    words = dict(take.words.values_list("index", "text"))
    for name, segments in zip(ratings.raters, ratings.segments, strict=True):
        layer = "gesture" if semantic else "emotion"
        values = [
            SEM_LEVEL_LABELS[v] if semantic else EMOTION_NAMES[v] for v in segments.values.tolist()
        ]
        tier(f"{layer}@{name}", zip(segments.starts, segments.ends, values, strict=True))
        if semantic:
            # A keyword annotation names its parent by the parent's position in its tier.
            keyword_items = [
                (k, " ".join(words[i] for i in segments.keywords(k).tolist()))
                for k in range(len(segments))
                if segments.keywords(k).size
            ]
            tier(f"keywords@{name}", keyword_items, ling="keywords", parent=f"{layer}@{name}")
    if ratings.raters:
        if semantic:
            fused = fusion.fuse_semantic(ratings.segments, n_frames=ratings.n_frames, fps=fps)
            runs = fused.runs("score", "consensus_level")
            items = [
                (runs.start[k], runs.end[k], f"{runs.values[0][k]:.4f}")
                for k in range(len(runs))
                if runs.values[1][k] >= 0
            ]
            tier("fused-score", items)
        else:
            emotion = fusion.fuse_emotion(ratings.segments, n_frames=ratings.n_frames, fps=fps)
            runs = emotion.runs("label")
            items = [
                (runs.start[k], runs.end[k], EMOTION_NAMES[int(runs.values[0][k])])
                for k in range(len(runs))
            ]
            tier("fused-emotion", items)

    annotation_id = 0
    tier_elements = []
    parent_ids: dict[tuple[str, int], str] = {}
    for attrs, tier_items in tiers:
        element = ET.Element("TIER", attrs)
        if "PARENT_REF" in attrs:
            for parent_index, value in tier_items:
                annotation_id += 1
                ref = ET.SubElement(
                    ET.SubElement(element, "ANNOTATION"),
                    "REF_ANNOTATION",
                    {
                        "ANNOTATION_ID": f"a{annotation_id}",
                        "ANNOTATION_REF": parent_ids[(attrs["PARENT_REF"], parent_index)],
                    },
                )
                ET.SubElement(ref, "ANNOTATION_VALUE").text = value
            tier_elements.append(element)
            continue
        for index, (start, end, value) in enumerate(tier_items):
            annotation_id += 1
            aid = f"a{annotation_id}"
            wrapper = ET.SubElement(element, "ANNOTATION")
            aligned = ET.SubElement(
                wrapper,
                "ALIGNABLE_ANNOTATION",
                {"ANNOTATION_ID": aid, "TIME_SLOT_REF1": slot(start), "TIME_SLOT_REF2": slot(end)},
            )
            ET.SubElement(aligned, "ANNOTATION_VALUE").text = value
            parent_ids[(attrs["TIER_ID"], index)] = aid
        tier_elements.append(element)
    for ms, slot_id in sorted(slots.items()):
        ET.SubElement(order, "TIME_SLOT", {"TIME_SLOT_ID": slot_id, "TIME_VALUE": str(ms)})
    # ELAN wants time slots in time order, so their ids are renumbered by time.
    renumber = {old: f"ts{i}" for i, (_, old) in enumerate(sorted(slots.items()), start=1)}
    for element in order:
        element.set("TIME_SLOT_ID", renumber[element.attrib["TIME_SLOT_ID"]])
    for element in tier_elements:
        for aligned in element.iter("ALIGNABLE_ANNOTATION"):
            aligned.set("TIME_SLOT_REF1", renumber[aligned.attrib["TIME_SLOT_REF1"]])
            aligned.set("TIME_SLOT_REF2", renumber[aligned.attrib["TIME_SLOT_REF2"]])
        root.append(element)
    ET.SubElement(
        root,
        "LINGUISTIC_TYPE",
        {
            "LINGUISTIC_TYPE_ID": "default-lt",
            "TIME_ALIGNABLE": "true",
            "GRAPHIC_REFERENCES": "false",
        },
    )
    ET.SubElement(
        root,
        "LINGUISTIC_TYPE",
        {
            "LINGUISTIC_TYPE_ID": "keywords",
            "TIME_ALIGNABLE": "false",
            "CONSTRAINTS": "Symbolic_Association",
            "GRAPHIC_REFERENCES": "false",
        },
    )
    for stereotype, description in (
        ("Time_Subdivision", "Time subdivision of parent annotation's time interval"),
        ("Symbolic_Subdivision", "Symbolic subdivision of a parent annotation"),
        ("Symbolic_Association", "1-1 association with a parent annotation"),
        ("Included_In", "Time alignable annotations within the parent annotation's time interval"),
    ):
        ET.SubElement(root, "CONSTRAINT", {"STEREOTYPE": stereotype, "DESCRIPTION": description})
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode")
