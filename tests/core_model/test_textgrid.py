"""read_textgrid: long and short formats, encodings, tier choice, silence, errors."""

from __future__ import annotations

import pytest

from core_model.formats import FormatError, Word, normalize_word, read_textgrid


def long_textgrid(tiers: list[tuple[str, str, list[tuple[float, float, str]]]]) -> str:
    """A long-format TextGrid; each tier is (class, name, entries)."""
    out = [
        'File type = "ooTextFile"',
        'Object class = "TextGrid"',
        "",
        "xmin = 0 ",
        "xmax = 4 ",
        "tiers? <exists> ",
        f"size = {len(tiers)} ",
        "item []: ",
    ]
    for i, (kind, name, entries) in enumerate(tiers, start=1):
        out += [
            f"    item [{i}]:",
            f'        class = "{kind}" ',
            f'        name = "{name}" ',
            "        xmin = 0 ",
            "        xmax = 4 ",
        ]
        if kind == "IntervalTier":
            out.append(f"        intervals: size = {len(entries)} ")
            for k, (a, b, label) in enumerate(entries, start=1):
                out += [
                    f"        intervals [{k}]:",
                    f"            xmin = {a} ",
                    f"            xmax = {b} ",
                    f'            text = "{label}" ',
                ]
        else:
            out.append(f"        points: size = {len(entries)} ")
            for k, (a, _, label) in enumerate(entries, start=1):
                out += [
                    f"        points [{k}]:",
                    f"            number = {a} ",
                    f'            mark = "{label}" ',
                ]
    return "\n".join(out) + "\n"


def short_textgrid(tiers: list[tuple[str, str, list[tuple[float, float, str]]]]) -> str:
    out = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "0", "4", "<exists>"]
    out.append(str(len(tiers)))
    for kind, name, entries in tiers:
        out += [f'"{kind}"', f'"{name}"', "0", "4", str(len(entries))]
        for a, b, label in entries:
            out += (
                [str(a), str(b), f'"{label}"'] if kind == "IntervalTier" else [str(a), f'"{label}"']
            )
    return "\n".join(out) + "\n"


WORDS = [(0, 0.5, ""), (0.5, 1.25, " Hello, "), (1.25, 2, "   "), (2, 3.5, "World!"), (3.5, 4, "")]
PHONES = [(0, 1, "HH"), (1, 4, "AH")]
EXPECTED = [Word(0.5, 1.25, "Hello,"), Word(2.0, 3.5, "World!")]


def write(tmp_path, text: str, encoding: str = "utf-8", name: str = "take.TextGrid"):
    path = tmp_path / name
    path.write_text(text, encoding=encoding)
    return path


@pytest.mark.parametrize("make", [long_textgrid, short_textgrid])
def test_words_tier_is_chosen_by_name_and_silence_skipped(tmp_path, make):
    text = make([("IntervalTier", "phones", PHONES), ("IntervalTier", "words", WORDS)])
    assert read_textgrid(write(tmp_path, text)) == EXPECTED


@pytest.mark.parametrize("name", ["Word", "WORDS", " words ", "spk1 - words"])
def test_tier_name_variants(tmp_path, name):
    text = long_textgrid([("IntervalTier", "phones", PHONES), ("IntervalTier", name, WORDS)])
    assert read_textgrid(write(tmp_path, text)) == EXPECTED


def test_without_a_words_tier_the_first_interval_tier_is_used(tmp_path):
    text = long_textgrid(
        [
            ("TextTier", "beats", [(0.5, 0, "b")]),
            ("IntervalTier", "transcript", WORDS),
            ("IntervalTier", "phones", PHONES),
        ]
    )
    assert read_textgrid(write(tmp_path, text)) == EXPECTED


def test_intervals_come_back_in_time_order_as_floats(tmp_path):
    text = short_textgrid([("IntervalTier", "words", [(2, 3, "b"), (0, 1, "a"), (1, 2, "")])])
    words = read_textgrid(write(tmp_path, text))
    assert words == [Word(0.0, 1.0, "a"), Word(2.0, 3.0, "b")]
    assert all(isinstance(w.start, float) for w in words)


@pytest.mark.parametrize("encoding", ["utf-16", "utf-8-sig", "utf-8"])
def test_encodings(tmp_path, encoding):
    entries = [(0, 1, "café"), (1, 2, "naïve")]
    text = long_textgrid([("IntervalTier", "words", entries)])
    assert [w.text for w in read_textgrid(write(tmp_path, text, encoding))] == ["café", "naïve"]


def test_quotes_inside_labels(tmp_path):
    text = short_textgrid([("IntervalTier", "words", [(0, 1, 'say ""hi""')])])
    assert read_textgrid(write(tmp_path, text)) == [Word(0.0, 1.0, 'say "hi"')]


def test_no_interval_tier(tmp_path):
    text = long_textgrid([("TextTier", "beats", [(0.5, 0, "b")])])
    with pytest.raises(FormatError, match="no interval tier"):
        read_textgrid(write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "line", "reason"),
    [
        ("", None, "empty file"),
        ("hello\nthis is not a TextGrid\n", 1, "not a Praat TextGrid"),
        ('{"start": 0, "end": 1, "tiers": {}}', 1, "not a Praat TextGrid"),
        (
            'File type = "ooTextFile"\nObject class = "Pitch 1"\n',
            2,
            "object class is not 'TextGrid'",
        ),
    ],
)
def test_not_a_textgrid(tmp_path, text, line, reason):
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    assert err.value.line == line and reason in err.value.reason


@pytest.mark.parametrize("make", [long_textgrid, short_textgrid])
def test_truncated_files_are_errors_at_every_cut(tmp_path, make):
    # praatio alone returns partial tiers for many of these cuts.
    text = make([("IntervalTier", "phones", PHONES), ("IntervalTier", "words", WORDS)])
    lines = text.split("\n")
    for cut in range(3, len(lines) - 2):
        path = write(tmp_path, "\n".join(lines[:cut]) + "\n", name=f"cut{cut}.TextGrid")
        with pytest.raises(FormatError, match="truncated TextGrid") as err:
            read_textgrid(path)
        assert err.value.line is not None


@pytest.mark.parametrize("value", ["soon", "nan", "inf"])
def test_malformed_value_names_its_own_line_and_quotes_it(tmp_path, value):
    text = long_textgrid([("IntervalTier", "words", WORDS)]).replace(
        "xmax = 1.25", f"xmax = {value}"
    )
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    assert f"xmax = {value}" in text.split("\n")[err.value.line - 1]
    assert err.value.reason == (
        f"malformed TextGrid: expected the end time of interval 2 of tier 'words', found '{value}'"
    )


def test_a_stray_value_line_in_a_short_textgrid_names_its_line(tmp_path):
    text = short_textgrid([("IntervalTier", "words", [(0, 1.25, "one"), (1.25, 4, "two")])])
    text = text.replace('"words"\n0\n4\n2\n', '"words"\n0\n4\n2\nnan\n')
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    assert text.split("\n")[err.value.line - 1] == "nan"
    assert err.value.reason.endswith("found 'nan'")


@pytest.mark.parametrize("make", [long_textgrid, short_textgrid])
def test_overlapping_intervals_are_named_at_the_later_ones_line(tmp_path, make):
    text = make([("IntervalTier", "words", [(0, 1.5, "one"), (1.25, 4, "two")])])
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    assert err.value.reason == (
        "malformed TextGrid: interval 2 of tier 'words' starts at 1.25 s, before interval 1 "
        "ends (1.5 s): intervals of a tier may not overlap"
    )
    assert "1.25" in text.split("\n")[err.value.line - 1]


def test_a_label_missing_its_closing_quote_is_named_where_it_starts(tmp_path):
    text = long_textgrid([("IntervalTier", "words", WORDS)])
    label = next(w for _, _, w in WORDS if w)
    broken = text.replace(f'text = "{label}"', f'text = "{label}', 1)
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, broken))
    assert f'text = "{label}' in broken.split("\n")[err.value.line - 1]
    assert "is its closing quote missing?" in err.value.reason
    assert f'the text "{label}' in err.value.reason


@pytest.mark.parametrize("value", ["1e999", "9" * 400])
def test_an_infinite_time_is_a_format_error(tmp_path, value):
    # Found by the fuzz tests: praatio read these as inf and the word came back with end = inf.
    text = long_textgrid([("IntervalTier", "words", WORDS)]).replace(
        "xmax = 3.5", f"xmax = {value}"
    )
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    line = next(i for i, row in enumerate(text.split("\n"), start=1) if value in row)
    assert err.value.line == line and "out of range" in err.value.reason


@pytest.mark.parametrize("make", [long_textgrid, short_textgrid])
@pytest.mark.parametrize(
    "entries, reason",
    [
        (
            [(-2, 0.5, "hi"), (0.5, 4, "there")],
            "the start time of interval 1 of tier 'words' is -2 s; times cannot be negative",
        ),
        (
            [(0, -0.5, "hi"), (0.5, 4, "there")],
            "the end time of interval 1 of tier 'words' is -0.5 s; times cannot be negative",
        ),
        (
            [(0, 2, "hi"), (3, 2.5, "there")],
            "interval 2 of tier 'words' ends at 2.5 s, before it starts (3 s)",
        ),
    ],
    ids=["negative start", "negative end", "reversed"],
)
def test_negative_and_reversed_times_are_named_with_their_line(tmp_path, make, entries, reason):
    # praatio's long-format reader drops a time's minus sign, and its short-format reader keeps
    # a negative start: neither may reach the take.
    text = make([("IntervalTier", "words", entries)])
    bad = next(str(v) for a, b, _ in entries for v in (a, b) if v < 0 or (v == b and b < a))
    with pytest.raises(FormatError) as err:
        read_textgrid(write(tmp_path, text))
    assert err.value.reason == f"malformed TextGrid: {reason}"
    lines = text.split("\n")
    assert bad in lines[err.value.line - 1]


@pytest.mark.parametrize("make", [long_textgrid, short_textgrid])
def test_a_count_of_thousands_of_digits_is_a_format_error(tmp_path, make):
    # Found by the fuzz tests: int() refuses over 4300 digits with a ValueError.
    text = make([("IntervalTier", "words", WORDS)])
    text = text.replace("size = 5", "size = " + "1" * 5000).replace(
        "\n5\n", "\n" + "1" * 5000 + "\n"
    )
    with pytest.raises(FormatError, match="malformed TextGrid") as err:
        read_textgrid(write(tmp_path, text))
    line = next(i for i, row in enumerate(text.split("\n"), start=1) if "1" * 5000 in row)
    assert err.value.line == line


def test_a_stray_value_line_in_a_short_textgrid_is_a_format_error(tmp_path):
    # Found by the fuzz tests: praatio's line-based reader took "nan" as a start time and
    # returned Word(nan, 0.0, ".25"); the token check skipped the line as a comment.
    text = short_textgrid([("IntervalTier", "words", [(0, 1.25, "one"), (1.25, 4, "two")])])
    text = text.replace('"words"\n0\n4\n2\n', '"words"\n0\n4\n2\nnan\n')
    with pytest.raises(FormatError, match="malformed TextGrid"):
        read_textgrid(write(tmp_path, text))


def test_non_utf8_bytes(tmp_path):
    path = tmp_path / "bad.TextGrid"
    path.write_bytes(
        long_textgrid([("IntervalTier", "words", WORDS)]).encode().replace(b"World", b"W\xf6rld")
    )
    with pytest.raises(FormatError) as err:
        read_textgrid(path)
    assert "not UTF-8" in err.value.reason and err.value.line == 30


@pytest.mark.parametrize(
    ("raw", "normal"),
    [
        ("Hello,", "hello"),
        ("WORLD!", "world"),
        ("don't", "don't"),
        ("Don\u2019t", "don't"),
        ("well-known", "well-known"),
        ("\u201cquoted\u201d", "quoted"),
        ("'tis", "tis"),
        ("--", ""),
        ("U.S.A.", "u s a"),
        ("  two   words ", "two words"),
        ("Straße", "straße"),
    ],
)
def test_normalize_word(raw, normal):
    assert normalize_word(raw) == normal
