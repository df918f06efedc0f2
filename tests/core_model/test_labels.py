"""BEAT sem (.txt) and emo (.csv) annotation files."""

from __future__ import annotations

import json

import pytest

from core_model.formats import (
    EMOTION_NAMES,
    SEM_FLAG_LABELS,
    SEM_LEVEL_LABELS,
    EmoRow,
    FormatError,
    SemRow,
    read_emo,
    read_sem,
    write_emo,
    write_sem,
)


def write(tmp_path, text: str, name: str = "take.txt"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_label_tables():
    assert len(SEM_LEVEL_LABELS) == 11
    assert all(label.startswith(f"{i:02d}_") for i, label in enumerate(SEM_LEVEL_LABELS))
    assert SEM_FLAG_LABELS == ("habit", "need_cut")
    assert EMOTION_NAMES[0] == "neutral" and EMOTION_NAMES[7] == "disgust"


def test_read_sem_tabs_spaces_keywords_and_blank_lines(tmp_path):
    text = (
        "08_metaphoric_l\t31.931\t34.035\t2.104\t0.8\tlove\n"
        "\n"
        "01_beat_align\t34.035\t34.577\t0.542\t0.1\n"
        "05_iconic_l\t35\t36.5\t1.5\t0.5\tNew York\n"
        "06_iconic_m  40.0 41.0   1.0 0.6 big red ball\n"
        "habit 41.0 42.0 1.0 0\n"
        "need_cut\t50\t51\t1\t0\t\n"
        "02_deictic\t52\t53\t1\t0.2\n"
        "   \t \n"
    )
    rows = read_sem(write(tmp_path, text, name="s.txt"))
    assert rows == [
        SemRow("08_metaphoric_l", 31.931, 34.035, 0.8, "love"),
        SemRow("01_beat_align", 34.035, 34.577, 0.1, ""),
        SemRow("05_iconic_l", 35.0, 36.5, 0.5, "New York"),
        SemRow("06_iconic_m", 40.0, 41.0, 0.6, "big red ball"),
        SemRow("habit", 41.0, 42.0, 0.0, ""),
        SemRow("need_cut", 50.0, 51.0, 0.0, ""),
        SemRow("02_deictic", 52.0, 53.0, 0.2, ""),
    ]
    assert [r.level for r in rows] == [8, 1, 5, 6, None, None, 2]
    assert rows[0].duration == pytest.approx(2.104)


def test_sem_windows_line_endings(tmp_path):
    path = tmp_path / "crlf.txt"
    path.write_bytes(b"03_deictic_m\t1\t2\t1\t0.3\tthere\r\n10_metaphoric_h\t2\t3\t1\t1\r\n")
    assert read_sem(path) == [
        SemRow("03_deictic_m", 1.0, 2.0, 0.3, "there"),
        SemRow("10_metaphoric_h", 2.0, 3.0, 1.0, ""),
    ]


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ("01_beat_align\t2\t1\t-1\t0.1", "start 2 is after end 1"),
        ("01_beat_align\t-1\t1\t2\t0.1", "start -1 is negative"),
        ("01_beat_align\tsoon\t1\t1\t0.1", "start is not a number: 'soon'"),
        ("01_beat_align\t0\t1\tx\t0.1", "duration is not a number"),
        ("01_beat_align\t0\t1\t1\tnan", "score is not a number"),
        ("01_beat_align\t0\t1\t1\t1.5", "score 1.5 is outside [0, 1]"),
        ("01_beat_align\t0\t1\t1\t-0.1", "outside [0, 1]"),
        ("11_beyond\t0\t1\t1\t0.5", "unknown gesture type '11_beyond'"),
        ("beat\t0\t1\t1\t0.5", "unknown gesture type 'beat'"),
        ("1_beat\t0\t1\t1\t0.5", "unknown gesture type '1_beat'"),
        ("01_beat_align\t0\t1\t1", "expected 5 or 6 fields"),
        ("01_beat_align 0 1", "got 3"),
    ],
)
def test_bad_sem_rows_name_line_and_reason(tmp_path, line, reason):
    path = write(tmp_path, "00_nogesture\t0\t0.5\t0.5\t0\n\n" + line + "\n")
    with pytest.raises(FormatError) as err:
        read_sem(path)
    assert err.value.line == 3
    assert reason in err.value.reason


def test_write_sem_text_and_round_trip(tmp_path):
    rows = [
        SemRow("08_metaphoric_l", 31.93149, 34.0351, 0.8, "love you"),
        SemRow("01_beat_align", 34.0351, 34.5774, 0.1),
        SemRow("habit", 0.0, 0.0004, 0.0),
    ]
    path = tmp_path / "out.txt"
    write_sem(path, rows)
    assert path.read_text() == (
        "08_metaphoric_l\t31.931\t34.035\t2.104\t0.8\tlove you\n"
        "01_beat_align\t34.035\t34.577\t0.542\t0.1\n"
        "habit\t0.000\t0.000\t0.000\t0\n"
    )
    again = read_sem(path)
    assert [r.label for r in again] == [r.label for r in rows]
    assert [r.keywords for r in again] == ["love you", "", ""]
    for a, b in zip(again, rows, strict=True):
        assert a.start == pytest.approx(b.start, abs=5e-4)
        assert a.end == pytest.approx(b.end, abs=5e-4)


def test_read_emo(tmp_path):
    text = "00_netural,0.0,600,600,0\n\n03_sadness, 600 , 630.5 ,30.5, 3\nanger,631,632,1,2\n,700,701,1,7\n"
    rows = read_emo(write(tmp_path, text, "e.csv"))
    assert rows == [
        EmoRow(0.0, 600.0, 0, "00_netural"),
        EmoRow(600.0, 630.5, 3, "03_sadness"),
        EmoRow(631.0, 632.0, 2, "anger"),
        EmoRow(700.0, 701.0, 7, ""),
    ]
    assert rows[1].duration == pytest.approx(30.5)


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ("00_neutral,0,1,1", "expected 5 comma-separated fields"),
        ("00_neutral,0,1,1,0,extra", "got 6"),
        ("08_pride,0,1,1,0", "unknown emotion name '08_pride'"),
        ("00_neutral,0,1,1,8", "class '8' is not an id 0-7"),
        ("00_neutral,0,1,1,1.5", "class '1.5' is not an id 0-7"),
        ("00_neutral,0,1,1,x", "class is not a number"),
        ("01_happiness,0,1,1,2", "name '01_happiness' disagrees with class 2"),
        ("00_neutral,5,1,-4,0", "start 5 is after end 1"),
        ("00_neutral,a,1,1,0", "start is not a number"),
    ],
)
def test_bad_emo_rows_name_line_and_reason(tmp_path, line, reason):
    path = write(tmp_path, "00_netural,0,1,1,0\n" + line + "\n", "e.csv")
    with pytest.raises(FormatError) as err:
        read_emo(path)
    assert err.value.line == 2
    assert reason in err.value.reason


def test_write_emo_text_and_round_trip(tmp_path):
    rows = [EmoRow(0, 30.0004, 0), EmoRow(30.0004, 45.5, 5, "05_surprise"), EmoRow(45.5, 50, 7)]
    path = tmp_path / "out.csv"
    write_emo(path, rows)
    assert path.read_text() == (
        "00_neutral,0.000,30.000,30.000,0\n"
        "05_surprise,30.000,45.500,15.500,5\n"
        "07_disgust,45.500,50.000,4.500,7\n"
    )
    again = read_emo(path)
    assert [(r.class_id, r.start, r.end) for r in again] == [
        (0, 0, 30),
        (5, 30, 45.5),
        (7, 45.5, 50),
    ]


def test_non_utf8_and_empty_files(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_bytes(b"01_beat_align\t0\t1\t1\t0.1\tcaf\xe9\n")
    with pytest.raises(FormatError) as err:
        read_sem(path)
    assert err.value.line == 1 and "not UTF-8" in err.value.reason
    assert read_sem(write(tmp_path, "", "empty.txt")) == []
    assert read_emo(write(tmp_path, "\n\n", "empty.csv")) == []


def test_the_vocabulary_is_consistent_and_is_what_the_js_tests_read():
    from pathlib import Path

    from core_model.formats import (
        EMOTION_CLASS_MAX,
        EMOTION_CLASSES,
        SEM_GRADED_TYPES,
        SEM_INTENSITIES,
        SEM_LEVEL_INTENSITIES,
        SEM_LEVEL_MAX,
        SEM_LEVEL_TYPES,
        SEM_TYPES,
        label_vocabulary,
    )

    assert (SEM_LEVEL_MAX, EMOTION_CLASSES, EMOTION_CLASS_MAX) == (10, 8, 7)
    assert len(SEM_LEVEL_TYPES) == len(SEM_LEVEL_INTENSITIES) == len(SEM_LEVEL_LABELS) == 11
    # Each level's label spells its type and intensity: 06_iconic_m is iconic at mid.
    for n, label in enumerate(SEM_LEVEL_LABELS):
        kind, intensity = SEM_LEVEL_TYPES[n], SEM_LEVEL_INTENSITIES[n]
        assert label.startswith(f"{n:02d}_")
        assert kind in SEM_TYPES and (intensity is None) == (kind not in SEM_GRADED_TYPES)
        if intensity:
            assert label == f"{n:02d}_{kind}_{intensity[0]}"
    assert [SEM_LEVEL_INTENSITIES[n] for n in (2, 6, 10)] == list(SEM_INTENSITIES)
    # tests/js/vocabulary.json stands in for the API in node --test; it must not drift.
    fixture = Path(__file__).resolve().parents[1] / "js" / "vocabulary.json"
    assert json.loads(fixture.read_text()) == label_vocabulary()
