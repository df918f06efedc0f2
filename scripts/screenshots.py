"""Regenerate the annotator guide's screenshots and key table from the running app.

    .venv/bin/python scripts/screenshots.py [--keep]

Makes a temporary GESTURELAB_VAR_DIR, migrates it, seeds the demo (2 takes of 20 s), starts
`manage.py runserver --noreload` on a free loopback port and drives the annotation tool in
Debian's Chromium like a rater, with the keyboard: it marks segments (one while playing),
labels them, picks keywords, opens the help overlay, fills an emotion take with neutral, then
looks at the staff pages. Screenshots (1280×800) go to docs/img/; the key map is read from the
page (`window.gesturelab.keymap`, printed with keys.js's own `prettyKey`) and written into
docs/ANNOTATING.md between `<!-- keys:start -->` and `<!-- keys:end -->`, so the guide lists
exactly the keys the tool binds. The server is always stopped at the end; --keep leaves the
temporary folder for a look.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
sys.path.insert(0, str(REPO))
from scripts.devserver import (  # noqa: E402
    CHROMIUM_ARGS,
    chromium_path,
    free_port,
    stop_server,
    wait_until_listening,
)

IMG = REPO / "docs" / "img"
GUIDE = REPO / "docs" / "ANNOTATING.md"
KEYS_START = "<!-- keys:start -->"
KEYS_END = "<!-- keys:end -->"
VIEWPORT = {"width": 1280, "height": 800}
# The order of the key groups in the guide (a group the tool adds later goes at the end).
GROUP_ORDER = ["Playback", "Segments", "Semantic labels", "Emotion labels", "View"]


def prepare(env: dict) -> dict[str, str]:
    """Migrate and seed the temporary folder; return the demo credentials."""
    for args in (
        ["migrate", "--no-input", "-v", "0"],
        ["seed_demo", "--takes", "2", "--seconds", "20"],
    ):
        subprocess.run(
            [PY, "manage.py", *args], cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL
        )
    return json.loads((Path(env["GESTURELAB_VAR_DIR"]) / "demo-credentials.json").read_text())


def start_server(env: dict, port: int) -> subprocess.Popen:
    server = subprocess.Popen(
        [PY, "manage.py", "runserver", "--noreload", f"127.0.0.1:{port}"],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    wait_until_listening(server, port)
    return server


# --- driving the page ----------------------------------------------------------------------


class Rater:
    def __init__(self, page, base: str) -> None:
        self.page = page
        self.base = base

    def log_in(self, username: str, password: str) -> None:
        page = self.page
        page.goto(f"{self.base}/login/")
        page.fill("input[name=username]", username)
        page.fill("input[name=password]", password)
        page.click("button[type=submit]")
        page.wait_for_url(re.compile(r".*/$"))

    def log_out(self) -> None:
        self.page.get_by_role("button", name="Log out").click()
        self.page.wait_for_url(re.compile(r".*/login/.*"))

    def open_next_take(self, slug: str) -> None:
        """From the project page, as a rater would: click 'Annotate the next take'."""
        page = self.page
        page.goto(f"{self.base}/annotation/projects/{slug}/")
        page.click("#start-work")
        page.wait_for_url(re.compile(r".*/annotate/\d+/$"))
        page.wait_for_selector("#tool[data-ready=true]", timeout=30_000)
        # The keys go to the page, not the address bar or a button.
        page.locator(".tool-bar").click()

    def keys(self, *names: str, times: int = 1) -> None:
        for _ in range(times):
            for name in names:
                self.page.keyboard.press(name)

    def seek_seconds(self, seconds: int) -> None:
        """Home, then Shift+→ once per second."""
        self.keys("Home")
        self.keys("Shift+ArrowRight", times=seconds)

    def time(self) -> float:
        return self.page.evaluate("window.gesturelab.audio.currentTime")

    def segment_count(self) -> int:
        return self.page.evaluate("window.gesturelab.state.size")

    def mark_with_keys(self, start_s: int, length_s: int) -> None:
        self.seek_seconds(start_s)
        self.keys("a")
        self.keys("Shift+ArrowRight", times=length_s)
        self.keys("Shift+A")

    def mark_while_playing(self, start_s: float, end_s: float) -> None:
        """Play from a little before start_s; a at start_s, Shift+A at end_s, then pause."""
        page = self.page
        self.seek_seconds(max(0, int(start_s) - 1))
        self.keys("Space")
        page.wait_for_function(
            f"() => window.gesturelab.audio.currentTime >= {start_s}", timeout=15_000
        )
        self.keys("a")
        page.wait_for_function(
            f"() => window.gesturelab.audio.currentTime >= {end_s}", timeout=15_000
        )
        self.keys("Shift+A")
        self.keys("Space")

    def click_chip(self, nth: int = 0) -> None:
        chip = self.page.locator("#keyword-chips button.chip.inside").nth(nth)
        chip.click()
        self.page.wait_for_function(
            "el => el.getAttribute('aria-pressed') === 'true'", arg=chip.element_handle()
        )

    def wait_saved(self, timeout: int = 20_000) -> None:
        self.page.wait_for_function(
            "() => document.getElementById('save-state')?.textContent === 'Saved'", timeout=timeout
        )

    def panel_to_top(self) -> None:
        """Scroll the side panel back to its top, as a rater would with the mouse wheel (selecting
        a segment scrolls the panel to its row in the segment list)."""
        self.page.locator("#panel").evaluate("el => { el.scrollTop = 0; }")

    def settle(self) -> None:
        """Let the animation loop draw the current state (pose, timeline, bar) before a shot."""
        self.page.evaluate(
            "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )
        self.page.wait_for_timeout(300)

    def shot(self, name: str, locator=None, *, max_height: int | None = None) -> Path:
        """A 1280×800 screenshot, or of one element, or (max_height) 1280 wide and as tall as
        the page up to max_height."""
        path = IMG / name
        if max_height is not None:
            height = self.page.evaluate("document.documentElement.scrollHeight")
            clip = {"x": 0, "y": 0, "width": VIEWPORT["width"], "height": min(height, max_height)}
            self.page.screenshot(path=str(path), type="png", full_page=True, clip=clip)
        elif locator is None:
            self.page.screenshot(path=str(path), type="png")
        else:
            locator.screenshot(path=str(path), type="png")
        print(f"  {path.relative_to(REPO)}  {path.stat().st_size // 1024} KB")
        return path

    def keymap(self) -> list[dict]:
        """The page's key map, each key also printed the way the help overlay prints it."""
        return self.page.evaluate(
            """async () => {
                const url = new URL("/static/annotator/keys.js", location.href).href;
                const { prettyKey } = await import(url);
                return window.gesturelab.keymap.map((b) => ({
                    action: b.action,
                    group: b.group,
                    description: b.description,
                    kinds: b.kinds ?? null,
                    keys: b.keys,
                    pretty: b.keys.map(prettyKey),
                }));
            }"""
        )


def semantic_session(rater: Rater) -> list[dict]:
    page = rater.page
    rater.open_next_take("demo-semantic")
    rater.keys("Shift+W")  # the whole take in view

    # 1. While playing: a at 1.6 s, Shift+A at 3.0 s; iconic · mid, related, one keyword.
    rater.mark_while_playing(1.6, 3.0)
    rater.keys("i", "2", "r")
    rater.click_chip(0)
    # 2. With the keys: 5–6 s, a beat with the habit flag.
    rater.mark_with_keys(5, 1)
    rater.keys("b", "f")
    # 3. 8–10 s, deictic · high, related, a keyword; then move its end a few frames later.
    rater.mark_with_keys(8, 2)
    rater.keys("d", "3", "r")
    rater.click_chip(0)
    rater.keys("Tab")
    rater.keys(".", times=6)
    # 4. 13–15 s, metaphoric · low, related, two keywords.
    rater.mark_with_keys(13, 2)
    rater.keys("m", "1", "r")
    rater.click_chip(0)
    rater.click_chip(1)
    # 5. 17–18 s: not related, no gesture.
    rater.mark_with_keys(17, 1)
    rater.keys("r", "r", "0")
    if rater.segment_count() != 5:
        raise RuntimeError(f"expected 5 segments, the tool has {rater.segment_count()}")
    rater.wait_saved()

    # Back to the first segment (Esc deselects, so n starts from the playhead), the playhead
    # inside it: the whole tool.
    rater.keys("Escape", "Home", "n")
    rater.keys("ArrowRight", times=60)  # half a second into it (the take has 120 fps)
    rater.panel_to_top()
    rater.settle()
    rater.shot("tool-semantic.png")
    # Segment 3 (deictic · high, a keyword picked): the side panel on its own.
    rater.keys("n", "n")
    rater.panel_to_top()
    rater.settle()
    rater.shot("panel-semantic.png", page.locator("#panel"))

    # The help overlay.
    rater.keys("?")
    page.wait_for_selector("#help-overlay:not([hidden])")
    rater.settle()
    rater.shot("help-overlay.png")
    keymap = rater.keymap()
    rater.keys("Escape")
    return keymap


def emotion_session(rater: Rater) -> list[dict]:
    page = rater.page
    rater.open_next_take("demo-emotion")
    rater.keys("Shift+W")
    rater.mark_with_keys(3, 4)
    rater.keys("1")  # happiness
    rater.mark_with_keys(11, 3)
    rater.keys("5")  # surprise
    page.get_by_role("button", name="Fill the rest as neutral").click()
    page.wait_for_function("() => window.gesturelab.state.size === 5")
    rater.wait_saved()
    rater.keys("Escape", "Home", "n")  # deselect, then the first segment after 0:00 (happiness)
    rater.panel_to_top()
    rater.settle()
    rater.shot("tool-emotion.png")
    return rater.keymap()


def staff_session(rater: Rater) -> None:
    page = rater.page
    page.goto(f"{rater.base}/annotation/projects/demo-semantic/progress/")
    page.wait_for_selector("#progress")
    rater.shot("progress.png")
    page.goto(f"{rater.base}/annotation/projects/demo-semantic/agreement/")
    page.wait_for_load_state("networkidle")
    # The whole report: the pooled table, then the per-rater and per-take plots below it.
    rater.shot("agreement.png", max_height=1400)


# --- the key table -------------------------------------------------------------------------

_MD_SPECIAL = re.compile(r"[\\`*_<>&|]")
_ENTITIES = {"<": "&lt;", ">": "&gt;", "&": "&amp;"}


def _kbd(label: str) -> str:
    """A key label as <kbd>, with the characters Markdown would act on written as entities."""
    escaped = _MD_SPECIAL.sub(lambda m: _ENTITIES.get(m.group(), f"&#{ord(m.group())};"), label)
    return f"<kbd>{escaped}</kbd>"


def key_table(semantic: list[dict], emotion: list[dict]) -> str:
    """Markdown tables, one per group: the semantic page's bindings plus the emotion-only ones."""
    bindings = list(semantic) + [b for b in emotion if b["kinds"] == ["emotion"]]
    groups: dict[str, list[dict]] = {}
    for b in bindings:
        groups.setdefault(b["group"], []).append(b)
    order = [g for g in GROUP_ORDER if g in groups] + [g for g in groups if g not in GROUP_ORDER]
    lines = [
        "<!-- Generated by scripts/screenshots.py from the tool's key map "
        "(static/annotator/keys.js); do not edit by hand. -->",
        "",
    ]
    for group in order:
        where = {"Semantic labels": " (semantic task)", "Emotion labels": " (emotion task)"}
        lines += [f"**{group}**{where.get(group, '')}", "", "| Keys | What it does |", "|---|---|"]
        for b in groups[group]:
            keys = " / ".join(_kbd(k) for k in b["pretty"])
            description = b["description"].replace("|", "\\|")
            lines.append(f"| {keys} | {description} |")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def write_key_table(table: str) -> None:
    text = GUIDE.read_text()
    pattern = re.compile(re.escape(KEYS_START) + r".*?" + re.escape(KEYS_END), re.S)
    if not pattern.search(text):
        raise RuntimeError(f"{GUIDE} has no {KEYS_START} … {KEYS_END} block")
    new = pattern.sub(lambda _: f"{KEYS_START}\n{table}{KEYS_END}", text)
    if new != text:
        GUIDE.write_text(new)
        print(f"  {GUIDE.relative_to(REPO)}: key table updated")
    else:
        print(f"  {GUIDE.relative_to(REPO)}: key table unchanged")


# --- main ----------------------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    chromium = chromium_path()
    if not shutil.which(chromium):
        sys.exit(
            f"{chromium} is missing: `scripts/install-system-packages.sh chromium` installs it"
        )
    from playwright.sync_api import sync_playwright

    var = Path(tempfile.mkdtemp(prefix="gesturelab-screenshots-"))
    env = {
        **os.environ,
        "DJANGO_SETTINGS_MODULE": "config.settings",
        "GESTURELAB_VAR_DIR": str(var),
        "MEDIA_ROOT": str(var / "media"),
        "DJANGO_DEBUG": "1",
        "GESTURELAB_TASKS_BACKEND": "django_tasks.backends.immediate.ImmediateBackend",
        "LOG_LEVEL": "WARNING",
        "PYTHONPATH": str(REPO),
    }
    env.pop("DATABASE_URL", None)  # the temporary SQLite file, never a configured database
    server = None
    try:
        print(f"Seeding the demo in {var} …")
        credentials = prepare(env)
        port = free_port()
        server = start_server(env, port)
        base = f"http://127.0.0.1:{port}"
        IMG.mkdir(parents=True, exist_ok=True)
        print("Screenshots:")
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            try:
                context = browser.new_context(viewport=VIEWPORT)
                rater = Rater(context.new_page(), base)
                rater.log_in("annotator1", credentials["annotator1"])
                semantic = semantic_session(rater)
                emotion = emotion_session(rater)
                rater.log_out()
                rater.log_in("demo-staff", credentials["demo-staff"])
                staff_session(rater)
                context.close()
            finally:
                browser.close()
        write_key_table(key_table(semantic, emotion))
    finally:
        if server is not None:
            stop_server(server)
        if args.keep:
            print(f"Kept {var}")
        else:
            shutil.rmtree(var, ignore_errors=True)


if __name__ == "__main__":
    main()
