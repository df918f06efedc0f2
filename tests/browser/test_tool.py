"""The annotation tool in a real browser: keyboard editing, autosave through network failures and
reloads, conflicts between two tabs, the player on the audio clock, the help overlay.

Every test seeds one 8 s demo take, logs in as a demo annotator and opens the tool through
/work/<project>/ (which hands out an assignment), then drives it with the keyboard like a
person; results are checked in the database through the ORM and in the reloaded page.
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
from pathlib import Path

import pytest
from django.core.management import call_command
from django.urls import reverse
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError
from playwright.sync_api import expect

from annotator.models import Assignment, Segment

pytestmark = [pytest.mark.browser, pytest.mark.django_db(transaction=True)]

SEMANTIC = "demo-semantic"
EMOTION = "demo-emotion"


@pytest.fixture
def demo(settings):
    call_command("seed_demo", takes=1, seconds=8, stdout=io.StringIO())
    return json.loads((Path(settings.VAR_DIR) / "demo-credentials.json").read_text())


def log_in(page, live_server, credentials, user="annotator1"):
    page.goto(live_server.url + "/login/")
    page.fill("input[name=username]", user)
    page.fill("input[name=password]", credentials[user])
    page.click("button[type=submit]")
    page.wait_for_url(re.compile(r".*/$"))


def open_tool(page, live_server, project=SEMANTIC):
    """Open the project's next take in the tool; return its Assignment."""
    page.goto(live_server.url + reverse("annotator:work", args=[project]))
    page.wait_for_url(re.compile(r".*/annotate/\d+/$"))
    wait_ready(page)
    assignment_id = int(re.search(r"/annotate/(\d+)/", page.url).group(1))
    return Assignment.objects.select_related("take", "project").get(pk=assignment_id)


def wait_ready(page):
    page.wait_for_selector("#tool[data-ready=true]", timeout=20_000)
    # keys go to the page, not to the address bar or a button
    page.locator(".tool-bar").click()


def save_state(page):
    return page.locator("#save-state")


def wait_saved(page, timeout=15_000):
    expect(save_state(page)).to_have_text("Saved", timeout=timeout)


def current_time(page) -> float:
    return page.evaluate("window.gesturelab.audio.currentTime")


def live_segments(assignment):
    return list(
        Segment.objects.filter(assignment=assignment, deleted=False)
        .prefetch_related("keywords")
        .order_by("start")
    )


def test_player_renders_and_follows_the_audio_clock(live_server, page, demo):
    log_in(page, live_server, demo)
    open_tool(page, live_server)
    canvas = page.locator("#player canvas.player-canvas")
    expect(canvas).to_be_visible()
    assert page.evaluate("window.gesturelab.player.webgl") is True
    assert page.evaluate("window.gesturelab.player.renders") > 0

    for _ in range(3):
        page.keyboard.press("Shift+ArrowRight")
    expect(page.locator("#tool-frame")).to_have_text("frame 90")
    assert abs(current_time(page) - 3.0) < 1e-6
    for _ in range(12):  # one frame of the take (120 fps) each: 0.1 s
        page.keyboard.press("ArrowRight")
    assert abs(current_time(page) - 3.1) < 1e-6
    expect(page.locator("#tool-frame")).to_have_text("frame 93")

    # Clicking the waveform seeks, and the pose follows.
    wave = page.locator(".tl-wave")
    box = wave.bounding_box()
    wave.click(position={"x": box["width"] * 0.75, "y": box["height"] / 2})
    t = current_time(page)
    assert 5.5 < t < 6.5
    expect(page.locator("#tool-frame")).to_have_text(f"frame {round(t * 30)}")
    assert page.evaluate("window.gesturelab.player.currentFrame") == round(t * 30)


def mark_segment(page, start_presses, length_presses=1, end_key="Shift+A"):
    """From the start of the take, mark a segment with the keyboard: Shift+→ moves 1 s."""
    page.keyboard.press("Home")
    for _ in range(start_presses):
        page.keyboard.press("Shift+ArrowRight")
    page.keyboard.press("a")
    for _ in range(length_presses):
        page.keyboard.press("Shift+ArrowRight")
    page.keyboard.press(end_key)


def segment_rows(page):
    return page.locator("#segment-list tr")


def test_keyboard_create_edit_delete_undo_and_reload(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    expect(save_state(page)).to_have_text("Saved")

    # Create [1, 2] with a … Shift+A, label it iconic · mid (i, 2), related (r).
    mark_segment(page, 1)
    expect(segment_rows(page)).to_have_count(1)
    page.keyboard.press("i")
    page.keyboard.press("2")
    page.keyboard.press("r")
    expect(page.locator("#level-now")).to_have_text("6 · 06_iconic_m")
    expect(page.locator("#keyword-warning")).to_be_visible()  # level ≥ 2 needs a keyword
    # Move the end edge two frames (120 fps) later with Tab then . .
    page.keyboard.press("Tab")
    page.keyboard.press(".")
    page.keyboard.press(".")
    expect(page.locator("input.seg-end")).to_have_value("2.016")
    # Pick a keyword by clicking a word of the transcript inside the segment.
    chip = page.locator("#keyword-chips button.chip.inside").first
    keyword = int(chip.get_attribute("data-index"))
    chip.click()
    expect(chip).to_have_attribute("aria-pressed", "true")
    expect(page.locator("#keyword-warning")).to_have_count(0)
    # Change the level to metaphoric (keeps the intensity: 9), then undo it.
    page.keyboard.press("m")
    expect(page.locator("#level-now")).to_have_text("9 · 09_metaphoric_m")
    page.keyboard.press("Control+z")
    expect(page.locator("#level-now")).to_have_text("6 · 06_iconic_m")

    # A second segment with Enter (segmentation mode), labelled beat.
    page.keyboard.press("Home")
    for _ in range(4):
        page.keyboard.press("Shift+ArrowRight")
    page.keyboard.press("Enter")
    page.keyboard.press("Shift+ArrowRight")
    page.keyboard.press("Enter")
    page.keyboard.press("b")
    expect(segment_rows(page)).to_have_count(2)
    wait_saved(page)
    assert len(live_segments(assignment)) == 2

    # Delete it (saved as a delete), then undo the delete (saved as a revival).
    page.keyboard.press("Delete")
    expect(segment_rows(page)).to_have_count(1)
    wait_saved(page)
    assert len(live_segments(assignment)) == 1
    page.keyboard.press("Control+z")
    expect(segment_rows(page)).to_have_count(2)
    wait_saved(page)

    first, second = live_segments(assignment)
    assert (first.start, first.end, first.level, first.related) == (1.0, 2.016, 6, True)
    assert [w.index for w in first.keywords.all()] == [keyword]
    assert (second.start, second.end, second.level) == (4.0, 5.0, 1)
    assert Segment.objects.filter(assignment=assignment).count() == 2
    assert page.evaluate("localStorage.length") == 0  # nothing left unsent

    page.reload()
    wait_ready(page)
    expect(save_state(page)).to_have_text("Saved")
    expect(segment_rows(page)).to_have_count(2)
    expect(segment_rows(page).nth(0)).to_contain_text("iconic · mid")
    expect(segment_rows(page).nth(1)).to_contain_text("beat")
    segment_rows(page).nth(0).click()
    expect(page.locator("#level-now")).to_have_text("6 · 06_iconic_m")
    expect(page.locator('.seg-related button[data-related="true"]')).to_have_attribute(
        "aria-pressed", "true"
    )
    expect(page.locator(f'#keyword-chips button[data-index="{keyword}"]')).to_have_attribute(
        "aria-pressed", "true"
    )
    expect(page.locator("input.seg-end")).to_have_value("2.016")


def test_network_cut_lost_responses_and_a_crash_lose_nothing_and_duplicate_nothing(
    live_server, page, demo
):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)

    # 1. The network is cut while editing: the indicator says so, the edits wait.
    page.route("**/api/**", lambda route: route.abort())
    mark_segment(page, 1)
    page.keyboard.press("b")
    expect(save_state(page)).to_have_text("Offline — 1 change waiting", timeout=10_000)
    mark_segment(page, 3)
    page.keyboard.press("0")
    expect(save_state(page)).to_have_text("Offline — 2 changes waiting", timeout=15_000)
    assert Segment.objects.filter(assignment=assignment).count() == 0
    # Leaving now would lose them: the page asks first (dismissed: we stay).
    asked = []
    page.once("dialog", lambda dialog: (asked.append(dialog.type), dialog.dismiss()))
    with pytest.raises(PlaywrightTimeoutError):
        page.reload(timeout=1500)
    assert asked == ["beforeunload"]
    expect(save_state(page)).to_contain_text("Offline")

    # 2. Back, but the answers get lost: the server applies the writes, the page hears nothing.
    page.unroute("**/api/**")
    applied = []

    def lose_answer(route):
        if route.request.method == "PUT":
            applied.append(route.fetch().status)
            route.abort()
        else:
            route.continue_()

    page.route("**/api/**", lose_answer)
    for _ in range(60):
        if Segment.objects.filter(assignment=assignment).count() == 2:
            break
        page.wait_for_timeout(500)
    assert Segment.objects.filter(assignment=assignment).count() == 2
    expect(save_state(page)).to_contain_text("Offline")

    # 3. The network is fine again: the repeats are answered idempotently, nothing doubles.
    page.unroute("**/api/**")
    wait_saved(page, timeout=30_000)
    rows = list(Segment.objects.filter(assignment=assignment).order_by("start"))
    assert [(s.start, s.end, s.level, s.version, s.deleted) for s in rows] == [
        (1.0, 2.0, 1, 1, False),
        (3.0, 4.0, 0, 1, False),
    ]
    assert all(status == 200 for status in applied)

    # 4. Offline again, an edit, then the tab's renderer crashes: a new tab restores the edit
    # from localStorage and sends it. A crash, not page.close(): closing runs the page's
    # "visibilitychange" flush, a keepalive request that the browser may still deliver once it
    # is back online, and then there would be nothing left to restore.
    context = page.context
    context.set_offline(True)
    segment_rows(page).nth(0).click()
    page.keyboard.press("r")
    expect(save_state(page)).to_contain_text("Offline", timeout=10_000)
    processes = context.browser.new_browser_cdp_session().send("SystemInfo.getProcessInfo")
    for process in processes["processInfo"]:
        if process["type"] == "renderer":
            os.kill(process["id"], signal.SIGKILL)
    with pytest.raises(PlaywrightError, match="crashed"):
        page.wait_for_timeout(5_000)
    page.close()
    assert Segment.objects.get(assignment=assignment, start=1.0).related is None
    context.set_offline(False)
    fresh = context.new_page()
    fresh.goto(live_server.url + reverse("annotator:tool", args=[assignment.pk]))
    wait_ready(fresh)
    expect(fresh.locator("#tool-message")).to_contain_text("Restored 1 unsent change")
    wait_saved(fresh)
    first = Segment.objects.get(assignment=assignment, start=1.0)
    assert (first.related, first.level, first.version) == (True, 1, 2)
    assert Segment.objects.filter(assignment=assignment).count() == 2
    assert fresh.evaluate("localStorage.length") == 0


def test_two_tabs_on_one_segment_the_stale_tab_is_told_and_nothing_is_lost(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    mark_segment(page, 1)
    wait_saved(page)
    other = page.context.new_page()
    other.goto(page.url)
    wait_ready(other)
    other.keyboard.press("n")  # select the segment there too

    page.keyboard.press("r")  # tab A: related
    wait_saved(page)
    other.keyboard.press("b")  # tab B, still on version 1: beat
    conflict = other.locator("#conflicts .conflict")
    expect(conflict).to_be_visible(timeout=10_000)
    expect(conflict).to_contain_text("Conflict")
    expect(conflict).to_contain_text("0:01.000–0:02.000")
    expect(save_state(other)).to_have_text("Conflict")
    # B now shows the saved version (A's) and keeps its own until the rater decides.
    expect(other.locator('.seg-related button[data-related="true"]')).to_have_attribute(
        "aria-pressed", "true"
    )
    segment = Segment.objects.get(assignment=assignment)
    assert (segment.related, segment.level, segment.version) == (True, None, 2)
    other.get_by_role("button", name="Re-apply mine").click()
    wait_saved(other)
    expect(other.locator("#conflicts .conflict")).to_have_count(0)
    segment.refresh_from_db()
    assert (segment.related, segment.level, segment.version) == (True, 1, 3)

    # A is stale now; its next edit is refused, it is told, and re-applying keeps all three.
    page.keyboard.press("f")  # habit
    expect(page.locator("#conflicts .conflict")).to_be_visible(timeout=10_000)
    page.get_by_role("button", name="Re-apply mine").click()
    wait_saved(page)
    segment.refresh_from_db()
    assert (segment.related, segment.level, segment.flag, segment.version) == (True, 1, "habit", 4)
    assert Segment.objects.filter(assignment=assignment).count() == 1


def test_a_practice_take_says_so_and_a_real_one_does_not(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    for purpose in (Assignment.Purpose.WORK, Assignment.Purpose.QUALIFICATION):
        Assignment.objects.filter(pk=assignment.pk).update(purpose=purpose)
        page.reload()
        wait_ready(page)
        expect(page.locator(".tool-title strong")).to_have_text(assignment.take.stem)
        if purpose == Assignment.Purpose.WORK:
            expect(page.locator("#practice-badge")).to_have_count(0)
    badge = page.locator("#practice-badge")
    expect(badge).to_have_text("Practice take")
    assert "compared with it" in badge.get_attribute("title")
    # On the bar, beside the take's name, not cut off by it.
    box, bar = badge.bounding_box(), page.locator(".tool-bar").bounding_box()
    assert box["width"] > 40 and box["x"] + box["width"] <= bar["x"] + bar["width"]


def test_help_overlay_lists_every_key_of_the_key_map(live_server, page, demo):
    log_in(page, live_server, demo)
    open_tool(page, live_server)
    overlay = page.locator("#help-overlay")
    expect(overlay).to_be_hidden()
    page.keyboard.press("?")
    expect(overlay).to_be_visible()
    keymap = page.evaluate("window.gesturelab.keymap.map(b => ({action: b.action, keys: b.keys}))")
    rows = overlay.locator("tr.help-row")
    expect(rows).to_have_count(len(keymap))
    listed = [k.get_attribute("data-key") for k in overlay.locator("kbd[data-key]").all()]
    bound = [key for binding in keymap for key in binding["keys"]]
    assert sorted(listed) == sorted(bound)
    assert len(set(bound)) == len(bound)
    for key in [
        "Space",
        "ArrowLeft",
        "Shift+ArrowRight",
        "a",
        "Shift+A",
        "Enter",
        ",",
        ".",
        "Tab",
        "n",
        "p",
        "s",
        "Delete",
        "Ctrl+Z",
        "Ctrl+Shift+Z",
        "Ctrl+Y",
        "[",
        "]",
        "r",
        "b",
        "d",
        "i",
        "m",
        "1",
        "2",
        "3",
        "+",
        "-",
        "?",
        "h",
    ]:
        assert key in bound, key
    for row in rows.all():
        assert row.locator("td").nth(1).inner_text().strip()  # every key is described
    page.keyboard.press("h")
    expect(overlay).to_be_hidden()
    page.keyboard.press("h")
    expect(overlay).to_be_visible()
    page.keyboard.press("Escape")
    expect(overlay).to_be_hidden()


def test_playback_speed_zoom_and_dragging_an_edge_stops_at_the_neighbour(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    # Speed 0.1×–2× from the keyboard, shown in the bar.
    for _ in range(12):
        page.keyboard.press("]")
    expect(page.locator("#tool-speed")).to_have_text("2.0×")
    for _ in range(25):
        page.keyboard.press("[")
    expect(page.locator("#tool-speed")).to_have_text("0.1×")
    page.keyboard.press("\\")
    expect(page.locator("#tool-speed")).to_have_text("1.0×")

    # Playing moves the clock; the pose is the frame of the audio time.
    page.keyboard.press("Space")
    page.wait_for_function("() => window.gesturelab.audio.currentTime > 0.4", timeout=10_000)
    page.keyboard.press("Space")
    t = current_time(page)
    expect(page.locator("#tool-frame")).to_have_text(f"frame {round(t * 30)}")

    # Zoom from the whole take (8 s) down to 2 s and back, with keys and with the wheel.
    visible = "window.gesturelab.timeline.viewport.visibleSeconds"
    assert abs(page.evaluate(visible) - 8) < 0.01
    for _ in range(6):
        page.keyboard.press("+")
    assert abs(page.evaluate(visible) - 2) < 0.01
    for _ in range(6):
        page.keyboard.press("-")
    assert abs(page.evaluate(visible) - 8) < 0.01
    page.locator(".tl-words").hover()
    page.mouse.wheel(0, -400)
    page.wait_for_function(f"() => {visible} < 4")
    page.keyboard.press("Shift+W")
    assert abs(page.evaluate(visible) - 8) < 0.01

    # Marking while playing: a at one moment, Shift+A later makes the segment in between.
    page.keyboard.press("End")
    page.keyboard.press("Shift+ArrowLeft")
    page.keyboard.press("Shift+ArrowLeft")
    page.keyboard.press("Space")
    page.wait_for_function("() => window.gesturelab.audio.currentTime > 6.2", timeout=15_000)
    page.keyboard.press("a")
    page.wait_for_function("() => window.gesturelab.audio.currentTime > 6.8", timeout=5_000)
    page.keyboard.press("Shift+A")
    page.keyboard.press("Space")
    expect(segment_rows(page)).to_have_count(1)
    played = page.evaluate("window.gesturelab.state.sorted()[0]")
    assert 6.2 <= played["start"] < played["end"] <= 8.0
    # s plays the selected segment and stops at its end.
    page.keyboard.press("s")
    page.wait_for_function(
        f"() => window.gesturelab.audio.paused && window.gesturelab.audio.currentTime == {played['end']}",
        timeout=10_000,
    )
    page.keyboard.press("Delete")
    expect(segment_rows(page)).to_have_count(0)

    # Two segments; dragging the first one's end past the second stops at its start.
    mark_segment(page, 1)
    mark_segment(page, 3)
    expect(segment_rows(page)).to_have_count(2)
    row = page.locator(".tl-segments")
    box = row.bounding_box()
    x_of = lambda t: box["x"] + box["width"] * t / 8  # noqa: E731
    y = box["y"] + box["height"] / 2
    page.mouse.move(x_of(2.0), y)
    page.mouse.down()
    page.mouse.move(x_of(3.0), y, steps=5)
    page.mouse.move(x_of(3.6), y, steps=5)
    page.mouse.up()
    expect(segment_rows(page).nth(0)).to_contain_text("0:01.000–0:03.000")
    # Drawing on the empty row makes a third segment.
    page.mouse.move(x_of(5.0), y)
    page.mouse.down()
    page.mouse.move(x_of(6.0), y, steps=5)
    page.mouse.up()
    expect(segment_rows(page)).to_have_count(3)
    wait_saved(page)
    spans = [(s.start, s.end) for s in live_segments(assignment)]
    assert spans[:2] == [(1.0, 3.0), (3.0, 4.0)]
    assert abs(spans[2][0] - 5.0) < 0.05 and abs(spans[2][1] - 6.0) < 0.05


def test_emotion_classes_and_fill_the_rest_as_neutral(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server, EMOTION)
    mark_segment(page, 2)
    page.keyboard.press("1")  # happiness
    expect(segment_rows(page).nth(0)).to_contain_text("happiness")
    page.get_by_role("button", name="Fill the rest as neutral").click()
    expect(segment_rows(page)).to_have_count(3)
    wait_saved(page)
    spans = [(s.start, s.end, s.emotion) for s in live_segments(assignment)]
    assert spans == [(0.0, 2.0, 0), (2.0, 3.0, 1), (3.0, 8.0, 0)]
    page.keyboard.press("Control+z")  # one step undoes the whole fill
    expect(segment_rows(page)).to_have_count(1)
    page.keyboard.press("Control+Shift+Z")
    expect(segment_rows(page)).to_have_count(3)
    page.keyboard.press("Control+z")
    wait_saved(page)
    assert [(s.start, s.end, s.emotion) for s in live_segments(assignment)] == [(2.0, 3.0, 1)]


def test_submit_lists_the_problems_then_submits_and_the_take_becomes_read_only(
    live_server, page, demo
):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    mark_segment(page, 1)
    page.keyboard.press("d")  # deictic · low = level 2: needs a keyword
    wait_saved(page)
    page.on("dialog", lambda dialog: dialog.accept())
    page.get_by_role("button", name="Submit").click()
    problems = page.locator("#problems")
    expect(problems).to_contain_text("keywords required")
    expect(problems).to_contain_text("0:01.000–0:02.000")
    page.locator("#keyword-chips button.chip.inside").first.click()
    page.get_by_role("button", name="Submit").click()
    page.wait_for_url(
        re.compile(".*" + re.escape(reverse("annotator:work", args=[SEMANTIC])) + "$")
    )
    assignment.refresh_from_db()
    assert assignment.status == Assignment.Status.SUBMITTED

    page.goto(live_server.url + reverse("annotator:tool", args=[assignment.pk]))
    wait_ready(page)
    expect(save_state(page)).to_have_text("Read-only")
    expect(segment_rows(page)).to_have_count(1)
    page.keyboard.press("n")
    expect(page.locator("#level-now")).to_have_text("2 · 02_deictic_l")
    page.keyboard.press("Delete")
    expect(page.locator("#tool-message")).to_contain_text("Read-only")
    expect(segment_rows(page)).to_have_count(1)
    assert page.locator('button[data-level="5"]').is_disabled()


def ten_minute_take(detail: dict, seconds: int = 600) -> dict[str, tuple[str, bytes]]:
    """Synthetic 10-minute media (30 fps × 75 joints motion, 8 kHz audio, 1,500 words,
    300 segments) served in place of the demo take's, keyed by URL path."""
    import wave

    import numpy as np

    rng = np.random.default_rng(0)
    joints, fps = 75, 30
    frames = seconds * fps
    parents = [-1] + [max(0, i - 1 - (i % 5 == 0) * 3) for i in range(1, joints)]
    rest = np.cumsum(rng.normal(0, 4, (joints, 3)), axis=0) + [0, 100, 0]
    sway = np.sin(np.arange(frames)[:, None, None] / 20.0 + np.arange(joints)[None, :, None])
    motion = (rest[None] + 5 * sway).astype("<f4")
    skeleton = {
        "format": "float32-le, frames x joints x 3",
        "fps": float(fps),
        "frame_count": frames,
        "joint_names": [f"j{i}" for i in range(joints)],
        "parents": parents,
        "bones": [[p, c] for c, p in enumerate(parents) if p >= 0],
        "bounds": {
            "min": motion.reshape(-1, 3).min(0).tolist(),
            "max": motion.reshape(-1, 3).max(0).tolist(),
        },
    }
    rate = 8000
    t = np.arange(seconds * rate) / rate
    samples = (0.3 * np.sin(2 * np.pi * 180 * t) * (np.sin(t * 3) > 0)).astype(np.float32)
    buffer = io.BytesIO()
    with wave.open(buffer, "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes((samples * 32767).astype("<i2").tobytes())
    env = np.abs(samples).reshape(-1, rate // 100).max(axis=1)
    peaks = {"sample_rate": 100, "duration": seconds, "peaks": [[-float(v), float(v)] for v in env]}
    words = [
        {"index": i, "start": round(i * 0.4, 3), "end": round(i * 0.4 + 0.3, 3), "text": f"word{i}"}
        for i in range(seconds * 5 // 2)
    ]
    segments = [
        {
            "id": f"00000000-0000-4000-8000-{i:012d}",
            "version": 1,
            "start": i * 2.0,
            "end": i * 2.0 + 1.5,
            "related": True,
            "level": i % 11,
            "flag": "",
            "emotion": None,
            "keywords": [],
            "updated_at": "2026-01-01T00:00:00Z",
        }
        for i in range(seconds // 2)
    ]
    base = "/big-take/"
    detail = {**detail, "words": words, "segments": segments}
    detail["take"] = {
        **detail["take"],
        "duration": float(seconds),
        "media": {
            "audio": base + "wav",
            "video": None,
            "playback_motion": base + "motion",
            "playback_skeleton": base + "skeleton",
            "peaks": base + "peaks",
        },
    }
    return {
        f"/api/assignments/{detail['id']}": ("application/json", json.dumps(detail).encode()),
        base + "wav": ("audio/wav", buffer.getvalue()),
        base + "motion": ("application/octet-stream", motion.tobytes()),
        base + "skeleton": ("application/json", json.dumps(skeleton).encode()),
        base + "peaks": ("application/json", json.dumps(peaks).encode()),
    }


def test_a_ten_minute_take_loads_and_plays_smoothly(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    detail = page.evaluate("window.gesturelab.detail")
    served = ten_minute_take(detail)

    def serve(route):
        path = re.sub(r"^https?://[^/]+", "", route.request.url).split("?")[0]
        if path in served and route.request.method == "GET":
            content_type, body = served[path]
            route.fulfill(status=200, body=body, headers={"Content-Type": content_type})
        else:
            route.continue_()

    page.route("**/*", serve)
    page.reload()
    wait_ready(page)
    assert page.evaluate("window.gesturelab.player.frameCount") == 18_000
    expect(segment_rows(page)).to_have_count(300)
    page.keyboard.press("End")
    expect(page.locator("#tool-frame")).to_have_text("frame 17999")
    page.keyboard.press("Home")
    for _ in range(14):  # down to 2 s in view
        page.keyboard.press("+")
    start_view = page.evaluate("window.gesturelab.timeline.viewport.start")
    page.evaluate("Object.assign(window.gesturelab.loopStats, {frames: 0, totalMs: 0, maxMs: 0})")
    page.keyboard.press("]")  # 1.1×
    page.keyboard.press("Space")
    page.wait_for_function("() => window.gesturelab.audio.currentTime > 3", timeout=15_000)
    page.keyboard.press("Space")
    stats = page.evaluate("window.gesturelab.loopStats")
    mean = stats["totalMs"] / stats["frames"]
    # One loop = read the clock, write the pose, render (SwiftShader: software GL), draw the
    # timeline. It must leave most of a 16 ms frame free, even on a 10-minute take.
    assert stats["frames"] > 30
    assert mean < 8, stats
    assert page.evaluate("window.gesturelab.timeline.viewport.start") > start_view  # followed
    t = current_time(page)
    expect(page.locator("#tool-frame")).to_have_text(f"frame {round(t * 30)}")
    assert Segment.objects.filter(assignment=assignment).count() == 0  # nothing was written


def test_k_adds_only_a_word_offered_near_the_segment(live_server, page, demo):
    log_in(page, live_server, demo)
    assignment = open_tool(page, live_server)
    words = page.evaluate("window.gesturelab.detail.words")
    last = max(words, key=lambda w: w["end"])  # the demo's 8 s take speaks until ~3 s
    assert last["end"] < 4

    def k_at(word):
        page.evaluate(f"window.gesturelab.audio.currentTime = {(word['start'] + word['end']) / 2}")
        page.keyboard.press("k")

    mark_segment(page, 2)  # [2, 3] s: the last word is offered
    k_at(last)
    chip = page.locator(f'#keyword-chips button[data-index="{last["index"]}"]')
    expect(chip).to_have_attribute("aria-pressed", "true")
    mark_segment(page, 7)  # [7, 8] s, now selected: words before 5 s are not offered
    k_at(last)
    expect(page.locator("#tool-message")).to_contain_text(
        f"“{last['text']}” is more than 2 s from this segment"
    )
    expect(page.locator("#keyword-chips button[aria-pressed=true]")).to_have_count(0)
    wait_saved(page)
    stored = sorted(
        (s.start, [w.index for w in s.keywords.all()]) for s in live_segments(assignment)
    )
    assert stored == [(2.0, [last["index"]]), (7.0, [])]


def test_keys_behind_the_open_help_do_nothing_until_it_closes(live_server, page, demo):
    log_in(page, live_server, demo)
    open_tool(page, live_server)
    overlay = page.locator("#help-overlay")
    page.keyboard.press("?")
    expect(overlay).to_be_visible()
    before = current_time(page)
    for key in ["Shift+ArrowRight", "a", "Shift+ArrowRight", "Shift+A", "Enter", "Space"]:
        page.keyboard.press(key)
    expect(overlay).to_be_visible()
    assert current_time(page) == before
    assert page.evaluate("window.gesturelab.audio.paused")
    expect(segment_rows(page)).to_have_count(0)
    page.keyboard.press("Escape")
    expect(overlay).to_be_hidden()
    mark_segment(page, 1)  # the same keys work once it is closed
    expect(segment_rows(page)).to_have_count(1)
