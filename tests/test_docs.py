"""Checks that keep the docs true.

The annotator guide's key table is generated from the tool (scripts/screenshots.py); these
checks read static/annotator/keys.js directly so the guide cannot drift from the key map
silently. If one fails, run `.venv/bin/python scripts/screenshots.py`.

Links: every relative link in docs/ and README.md, and every docs/design/ citation in code,
resolves to a file (and heading) of the repository, and no file points outside it."""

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


# --- Links and citations: the docs and the code point only at things inside the repository. ---

_FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
_INLINE_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$", re.M)
_HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
_HTML_ID = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.I)
_DESIGN_CITATION = re.compile(r"docs/design/[\w./-]*\w(?:#[\w-]+)?")
_CODE_SUFFIXES = {".py", ".js", ".mjs", ".html"}
# Written so that this file does not match its own patterns.
_FORBIDDEN = {
    "a path to the shared folder outside the repository": re.compile(
        r"\.\./shar[e]d|/work/shar[e]d"
    ),
    "a citation of the old design file (cite docs/design/ instead)": re.compile(
        r"DESIG[N](\.md)? ?§|beat-referenc[e]", re.I
    ),
    "a path into the gitignored .spec folder": re.compile(r"(?<![\w/])\.spe[c]/"),
}


def repo_files() -> list[Path]:
    """Return the repository's files (tracked, or new and not ignored) that exist on disk."""
    import subprocess

    try:
        listing = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
            cwd=REPO,
            capture_output=True,
            check=True,
        ).stdout.decode()
    except (OSError, subprocess.CalledProcessError):
        import pytest

        pytest.skip("not a git checkout")
    return [REPO / name for name in listing.split("\0") if name and (REPO / name).is_file()]


def markdown_files() -> list[Path]:
    """Return README.md and every Markdown file under docs/."""
    return [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def slug(heading: str) -> str:
    """Return GitHub's anchor for a heading's text (formatting and punctuation dropped)."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = re.sub(r"<[^>]+>", "", text).strip().lower()
    text = "".join(c for c in text if c.isalnum() or c in " -_")
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Return the anchors a Markdown file defines: its headings' slugs and explicit ids."""
    text = _FENCE.sub("", path.read_text())
    found: set[str] = set(_HTML_ID.findall(text))
    seen: dict[str, int] = {}
    for _, heading in _HEADING.findall(text):
        base = slug(heading)
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def link_problem(source: Path, target: str) -> str | None:
    """Return why a relative link from source does not resolve, or None when it does."""
    if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):
        return None  # http:, https:, mailto:
    path_part, _, anchor = target.partition("#")
    if path_part.startswith("/"):
        return "an absolute path (write a relative link)"
    resolved = (source.parent / path_part).resolve() if path_part else source.resolve()
    if not resolved.is_relative_to(REPO):
        return "a path outside the repository"
    if not resolved.exists():
        return "no such file"
    if anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
        return f"no heading #{anchor} in {resolved.relative_to(REPO)}"
    return None


def markdown_links(path: Path) -> list[str]:
    """Return the link targets of a Markdown file, code blocks left out."""
    text = _FENCE.sub("", path.read_text())
    text = re.sub(r"`[^`\n]*`", "", text)
    return _INLINE_LINK.findall(text) + _REFERENCE_LINK.findall(text)


def test_slugs_follow_github():
    assert slug("Architecture (config `beat`)") == "architecture-config-beat"
    assert slug("What differs from the reference code, and why") == (
        "what-differs-from-the-reference-code-and-why"
    )
    assert slug("The 15 fps label grid") == "the-15-fps-label-grid"
    assert slug("Semantic — `fuse_semantic(raters)` -> x") == "semantic--fuse_semanticraters---x"


def test_every_relative_markdown_link_resolves():
    checked = 0
    problems = []
    for path in markdown_files():
        for target in markdown_links(path):
            checked += 1
            problem = link_problem(path, target)
            if problem:
                problems.append(f"{path.relative_to(REPO)}: ({target}) {problem}")
    # A floor, so a link pattern that silently matches nothing cannot pass.
    assert checked > 40
    assert not problems, "\n".join(problems)


def test_every_design_citation_in_code_resolves():
    cited = 0
    problems = []
    for path in repo_files():
        if path.suffix not in _CODE_SUFFIXES:
            continue
        for citation in _DESIGN_CITATION.findall(path.read_text(errors="replace")):
            cited += 1
            problem = link_problem(REPO / "citation", citation)
            if problem:
                problems.append(f"{path.relative_to(REPO)}: {citation}: {problem}")
    assert cited >= 15
    assert not problems, "\n".join(problems)


def test_no_file_points_outside_the_repository():
    problems = []
    for path in repo_files():
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for why, pattern in _FORBIDDEN.items():
            for match in pattern.finditer(text):
                line = text.count("\n", 0, match.start()) + 1
                problems.append(f"{path.relative_to(REPO)}:{line}: {why}")
    assert len(repo_files()) > 100
    assert not problems, "\n".join(problems)
