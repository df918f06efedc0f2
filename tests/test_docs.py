"""The annotator guide's key table is generated from the tool (scripts/screenshots.py); these
checks read static/annotator/keys.js directly so the guide cannot drift from the key map
silently. If one fails, run `.venv/bin/python scripts/screenshots.py`."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

from core_model.formats import EMOTION_NAMES

REPO = Path(__file__).resolve().parent.parent
KEYS_JS = REPO / "static" / "annotator" / "keys.js"
GUIDE = REPO / "docs" / "ANNOTATING.md"
IMG = REPO / "docs" / "img"

_STRING = r'"(?:[^"\\]|\\.)*"'


def _keymap_source() -> str:
    source = KEYS_JS.read_text()
    start = source.index("export function buildKeymap")
    return source[start : source.index("\nconst NAMED", start)]


def bound_keys() -> set[str]:
    """Every key name the key map binds, read from the JS source."""
    source = _keymap_source()
    keys: set[str] = set()
    arrays = re.findall(r"keys:\s*\[((?:\s*" + _STRING + r"\s*,?)+)\]", source)
    for array in arrays:
        keys.update(json.loads(s) for s in re.findall(_STRING, array))
    # The emotion classes are bound in a loop over the API's emotions: keys: [String(id)].
    if "keys: [String(id)]" in source:
        loop = re.search(r"for \(const \{ id \} of labels\?\.emotions", source)
        assert loop, "keys.js binds keys: [String(id)] in a loop this test does not recognise"
        keys.update(str(i) for i in range(len(EMOTION_NAMES)))
    every_keys = len(re.findall(r"\bkeys:", source))
    assert len(arrays) + ("keys: [String(id)]" in source) == every_keys, (
        "a binding's keys are not a list of string literals; teach tests/test_docs.py to read it"
    )
    return keys


def literal_descriptions() -> list[str]:
    """The descriptions written as plain string literals (template strings are left out)."""
    return [
        json.loads(s) for s in re.findall(r"description:\s*(" + _STRING + ")", _keymap_source())
    ]


def pretty(name: str) -> str:
    """keys.js's prettyKey, with its PRETTY table read from the source."""
    table = re.search(r"const PRETTY = \{(.*?)\};", KEYS_JS.read_text(), re.S).group(1)
    names = dict(re.findall(r"(\w+):\s*(" + _STRING + ")", table))
    if name == "+":
        return "+"
    *mods, key = name.split("+")
    return "+".join([*mods, json.loads(names[key]) if key in names else key])


def guide_block() -> str:
    text = GUIDE.read_text()
    match = re.search(r"<!-- keys:start -->(.*?)<!-- keys:end -->", text, re.S)
    assert match, "docs/ANNOTATING.md lost its <!-- keys:start --> … <!-- keys:end --> markers"
    return match.group(1)


def test_the_key_map_is_read_from_keys_js():
    keys = bound_keys()
    # A sanity floor, so a regex that silently matches nothing cannot pass the next test.
    assert {"Space", "a", "Shift+A", "Ctrl+Z", "[", "]", "\\", "?", "7", "Shift+N"} <= keys
    assert len(keys) > 50


def test_the_guide_lists_exactly_the_keys_the_tool_binds():
    documented = {html.unescape(k) for k in re.findall(r"<kbd>(.*?)</kbd>", guide_block())}
    expected = {pretty(k) for k in bound_keys()}
    assert not expected - documented, (
        f"keys missing from docs/ANNOTATING.md: {sorted(expected - documented)}"
    )
    assert not documented - expected, f"keys no longer bound: {sorted(documented - expected)}"


def test_the_guide_uses_the_key_maps_descriptions():
    block = guide_block().replace("\\|", "|")
    missing = [d for d in literal_descriptions() if d not in block]
    assert len(literal_descriptions()) > 30
    assert not missing, f"descriptions that changed in keys.js: {missing}"


def test_the_guide_s_images_exist_and_stay_small():
    images = re.findall(r"!\[[^\]]*\]\((img/[^)]+\.png)\)", GUIDE.read_text())
    assert len(images) >= 6
    for image in images:
        path = GUIDE.parent / image
        assert path.is_file(), f"{image} is missing: run scripts/screenshots.py"
        assert path.stat().st_size < 400_000, f"{image} is {path.stat().st_size} bytes"
