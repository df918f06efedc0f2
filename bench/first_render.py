"""First render of a 10-minute take in the annotation tool, in headless Chromium.

    .venv/bin/python bench/first_render.py [--runs 9] [--seconds 600] [--segments 200]

Builds a realistic take in a temporary GESTURELAB_VAR_DIR: `make_demo_data` (one 600 s BEAT
take: 120 fps BVH, 16 kHz WAV, TextGrid words) imported with `manage.py import_takes` (which
prepares the 30 fps playback motion), and a rater's assignment with 200 segments written
through `annotator.services.segments.segment_put` (levels, flags, keywords on the words they cover).
The deployment server (gunicorn, debug off, static files collected and served by WhiteNoise)
runs on a loopback port; Debian's Chromium opens `/annotation/annotate/<id>/` logged in as the rater.

Measured per load, from navigation start (performance.now() in the page):
  ready  — `#tool[data-ready="true"]` (a MutationObserver in an init script)
  pose   — the first skeleton frame drawn (`window.gesturelab.player.renders > 0`, checked each
           animation frame after the tool's own loop)
Reference in the same run: the same page with `annotator/tool.js` replaced by a few lines that
fetch exactly the data the tool needs (the assignment JSON, then the audio's first bytes, the
waveform peaks, the skeleton and the motion) and stop; and the same requests made from Python
with urllib. The first load after the server starts is reported separately (cold); the
medians are over --runs warm loads (warm server, each in a fresh tab), once with the browser
cache empty ("cache off": each load in a new browser context holding only the login cookie, so
everything is downloaded, as on a rater's first visit; no DevTools network instrumentation) and
once with it filled ("cache on": tabs of one context, a repeat visit).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
sys.path.insert(0, str(REPO))
from bench._client import manage, server_env, site_prepare  # noqa: E402
from scripts.devserver import (  # noqa: E402
    CHROMIUM_ARGS,
    chromium_path,
    free_port,
    stop_server,
    wait_until_listening,
)

TARGET_S = 1.5
USER, PASSWORD = "rater1", "first-render-bench-pw"
VIEWPORT = {"width": 1280, "height": 800}

SETUP = """
import json, os, uuid
import django
django.setup()
import numpy as np
from django.contrib.auth import get_user_model
from annotator.services.assignments import assignment_next
from annotator.models import AnnotationProject, Word
from annotator.services.segments import SegmentData, segment_put
from annotator.services import project_annotators_add

project = AnnotationProject.objects.get(slug="first-render")
user = get_user_model().objects.create_user({user!r}, password={password!r})
project_annotators_add(project=project, users=[user])
assignment = assignment_next(project=project, rater=user).assignment
take = assignment.take
words = list(Word.objects.filter(take=take).order_by("start").values("index", "start", "end"))
rng = np.random.default_rng(11)
n = {segments}
slot = take.duration / n
for i in range(n):
    start = i * slot + rng.uniform(0.05, 0.3) * slot
    end = min(start + rng.uniform(0.25, 0.65) * slot, (i + 1) * slot)
    level = int(rng.integers(0, 11))
    inside = [w["index"] for w in words if w["end"] > start and w["start"] < end]
    keywords = tuple(inside[: int(rng.integers(1, 3))]) if level >= 2 and inside else ()
    segment_put(
        assignment_id=assignment.pk,
        user=user,
        segment_id=uuid.uuid4(),
        base_version=0,
        data=SegmentData(
            start=start,
            end=end,
            related=level >= 2 or None,
            level=level,
            flag=["", "", "", "habit", "need_cut"][i % 5] if level <= 1 else "",
            keywords=keywords,
        ),
    )
print(json.dumps({{
    "assignment": assignment.pk,
    "duration": take.duration,
    "fps": take.fps,
    "words": len(words),
    "segments": assignment.segments.filter(deleted=False).count(),
    "files": {{f.kind: f.size for f in take.files.all()}},
}}))
"""

# Installed before any page script: timestamps relative to navigation start.
PROBE = """
(() => {
  const marks = (window.__firstRender = {});
  const watch = () => {
    const tool = document.getElementById("tool");
    if (!tool) return false;
    const seen = () => {
      if (tool.dataset.ready === "true" && marks.ready == null) {
        marks.ready = performance.now();
        const pose = () => {
          const p = window.gesturelab && window.gesturelab.player;
          if (p && p.renders > 0) marks.pose = performance.now();
          else requestAnimationFrame(pose);
        };
        requestAnimationFrame(pose);
      }
    };
    new MutationObserver(seen).observe(tool, { attributes: true, attributeFilter: ["data-ready"] });
    seen();
    return true;
  };
  if (!watch()) document.addEventListener("DOMContentLoaded", watch, { once: true });
})();
"""

# Served in place of annotator/tool.js for the reference load: the tool's data, nothing else.
BASELINE_JS = """
const config = JSON.parse(document.getElementById("tool-config").textContent);
const get = (url, init = {}) => fetch(url, { credentials: "same-origin", ...init });
const detail = await (await get(`${config.api_base}assignments/${config.assignment_id}`)).json();
const media = detail.take.media;
await Promise.all([
  get(media.audio, { headers: { Range: "bytes=0-1" } }).then((r) => r.arrayBuffer()),
  get(media.peaks).then((r) => r.json()),
  get(media.playback_skeleton).then((r) => r.json()),
  get(media.playback_motion).then((r) => r.arrayBuffer()),
]);
window.__firstRender = { ready: performance.now() };
document.getElementById("tool").dataset.baseline = "done";
"""


def prepare(env: dict, seconds: float, segments: int) -> dict:
    started = time.perf_counter()
    data = site_prepare(env, takes=1, seconds=seconds, seed=5)
    made = time.perf_counter()
    manage(env, "import_takes", str(data), "--project", "first-render", "--kind", "semantic")
    imported = time.perf_counter()
    script = SETUP.format(user=USER, password=PASSWORD, segments=segments)
    out = subprocess.run(
        [PY, "-c", script], cwd=REPO, env=env, check=True, capture_output=True, text=True
    )
    info = json.loads(out.stdout.strip().splitlines()[-1])
    info["bvh_bytes"] = sum(p.stat().st_size for p in data.glob("*.bvh"))
    print(
        f"setup: demo data {made - started:.1f} s, import_takes {imported - made:.1f} s, "
        f"{info['segments']} segments {time.perf_counter() - imported:.1f} s"
    )
    return info


def start_server(env: dict, port: int) -> subprocess.Popen:
    server = subprocess.Popen(
        [PY, "-m", "gunicorn", "config.wsgi", "-b", f"127.0.0.1:{port}", "-w", "2"]
        + ["--threads", "4", "--log-level", "warning"],
        cwd=REPO,
        env=env,
        start_new_session=True,
    )
    wait_until_listening(server, port)
    return server


# --- the browser ---------------------------------------------------------------------------


def log_in(context, base: str) -> None:
    page = context.new_page()
    page.goto(f"{base}/login/")
    page.fill("input[name=username]", USER)
    page.fill("input[name=password]", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_url(re.compile(r".*/$"))
    page.close()


def load(browser, context, url: str, *, cache: bool, baseline: bool = False) -> dict:
    """One navigation in a fresh tab; returns the marks (ms from navigation start).

    cache=False opens the tab in a new browser context holding only the login cookie, so the
    HTTP cache is empty (no DevTools instrumentation); cache=True reuses `context`'s cache."""
    own = None
    if cache:
        page = context.new_page()
    else:
        own = browser.new_context(viewport=VIEWPORT, storage_state=context.storage_state())
        own.add_init_script(PROBE)
        page = own.new_page()
    if baseline:
        page.route(
            re.compile(r".*/static/annotator/tool\.js$"),
            lambda route: route.fulfill(
                status=200, body=BASELINE_JS, headers={"Content-Type": "text/javascript"}
            ),
        )
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(url, wait_until="commit")
    if baseline:
        page.wait_for_selector("#tool[data-baseline=done]", state="attached", timeout=60_000)
    else:
        page.wait_for_function(
            "() => window.__firstRender && window.__firstRender.pose != null", timeout=60_000
        )
    marks = page.evaluate("window.__firstRender")
    marks["bytes"] = page.evaluate(
        "performance.getEntriesByType('navigation').concat(performance.getEntriesByType('resource'))"
        ".reduce((n, e) => n + (e.transferSize || 0), 0)"
    )
    if not baseline:
        marks["webgl"] = page.evaluate("window.gesturelab.player.webgl")
        marks["frames"] = page.evaluate("window.gesturelab.player.frameCount")
        marks["rows"] = page.locator("#segment-list tr").count()
        marks["timeline"] = page.evaluate(
            r"""performance.getEntriesByType("navigation")
                .concat(performance.getEntriesByType("resource").filter((e) =>
                    /annotator\/tool\.js|three\.(core|module)|assignments\/|peaks|playback_|\/wav\//
                        .test(e.name)))
                .map((e) => [e.name.replace(/^.*?\/\/[^/]+/, "") + (e.entryType === "navigation"
                             ? " (the page)" : ""), Math.round(e.startTime),
                             Math.round(e.responseEnd), e.transferSize])"""
        )
    page.close()
    if own is not None:
        own.close()
    if errors:
        raise RuntimeError(f"page errors: {errors}")
    return marks


def urllib_reference(base: str, cookies: dict[str, str], assignment: int) -> float:
    """The same requests as the tool's critical data, from Python, one after another."""
    header = {"Cookie": "; ".join(f"{k}={v}" for k, v in cookies.items())}

    def get(path: str, extra: dict | None = None) -> bytes:
        request = urllib.request.Request(base + path, headers={**header, **(extra or {})})
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.read()

    started = time.perf_counter()
    get(f"/annotation/annotate/{assignment}/")
    detail = json.loads(get(f"/api/assignments/{assignment}"))
    media = detail["take"]["media"]
    get(media["audio"], {"Range": "bytes=0-1"})
    for kind in ("peaks", "playback_skeleton", "playback_motion"):
        get(media[kind])
    return time.perf_counter() - started


def median(values: list[float]) -> float:
    return statistics.median(values)


def spread(values: list[float]) -> str:
    return f"{median(values):.0f} ms (min {min(values):.0f}, max {max(values):.0f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--segments", type=int, default=200)
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    chromium = chromium_path()
    if not shutil.which(chromium):
        sys.exit(
            f"{chromium} is missing: `scripts/install-system-packages.sh chromium` installs it"
        )
    os.environ["DJANGO_ALLOW_ASYNC_UNSAFE"] = "true"
    from playwright.sync_api import sync_playwright

    var = Path(tempfile.mkdtemp(prefix="gesturelab-first-render-"))
    env = server_env(
        str(var),
        MEDIA_ROOT=str(var / "media"),
        GESTURELAB_TASKS_BACKEND="django_tasks.backends.immediate.ImmediateBackend",
    )
    env.pop("DATABASE_URL", None)
    server = None
    try:
        load_before = " ".join(f"{x:.1f}" for x in os.getloadavg())
        info = prepare(env, args.seconds, args.segments)
        files = info["files"]
        print(
            f"take: {info['duration']:.0f} s, BVH {info['fps']:g} fps ({info['bvh_bytes'] / 1e6:.0f} MB),"
            f" playback motion {files.get('playback_motion', 0) / 1e6:.1f} MB,"
            f" WAV {files.get('wav', 0) / 1e6:.1f} MB, {info['words']} words,"
            f" {info['segments']} segments"
        )
        port = free_port()
        server = start_server(env, port)
        base = f"http://127.0.0.1:{port}"
        url = f"{base}/annotation/annotate/{info['assignment']}/"
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
            try:
                context = browser.new_context(viewport=VIEWPORT)
                context.add_init_script(PROBE)
                log_in(context, base)
                cookies = {c["name"]: c["value"] for c in context.cookies()}

                cold = load(browser, context, url, cache=False)
                print(
                    f"cold (first load after the server started, cache empty): "
                    f"ready {cold['ready']:.0f} ms, pose {cold['pose']:.0f} ms, "
                    f"{cold['bytes'] / 1e6:.1f} MB transferred; player: webgl={cold['webgl']}, "
                    f"{cold['frames']} frames; {cold['rows']} segment rows"
                )
                load(browser, context, url, cache=False, baseline=True)  # warm that path too
                results: dict[str, dict[str, list[float]]] = {}
                timeline = None
                for cache in (False, True):
                    if cache:  # fill the cache once
                        load(browser, context, url, cache=True)
                        load(browser, context, url, cache=True, baseline=True)
                    tool = {"ready": [], "pose": [], "bytes": []}
                    ref = {"ready": [], "bytes": []}
                    for _ in range(args.runs):  # interleaved, so load changes hit both
                        marks = load(browser, context, url, cache=cache)
                        for key in tool:
                            tool[key].append(marks[key])
                        if not cache and (timeline is None or marks["ready"] < timeline[0]):
                            timeline = (marks["ready"], marks["pose"], marks["timeline"])
                        marks = load(browser, context, url, cache=cache, baseline=True)
                        for key in ref:
                            ref[key].append(marks[key])
                    results["cache off" if not cache else "cache on"] = {"tool": tool, "ref": ref}
                context.close()
            finally:
                browser.close()
        python_ref = [
            1000 * urllib_reference(base, cookies, info["assignment"]) for _ in range(args.runs)
        ]
    finally:
        if server is not None:
            stop_server(server)
        if args.keep:
            print(f"kept {var}")
        else:
            shutil.rmtree(var, ignore_errors=True)

    print(f"warm, median of {args.runs} loads (each in a fresh tab):")
    for mode, r in results.items():
        tool, ref = r["tool"], r["ref"]
        print(
            f"  {mode}: tool ready {spread(tool['ready'])}, first pose {spread(tool['pose'])}"
            f" [{median(tool['bytes']) / 1e6:.1f} MB]"
        )
        print(
            f"  {mode}: reference (same page, tool.js replaced by fetching its data)"
            f" {spread(ref['ready'])} [{median(ref['bytes']) / 1e6:.1f} MB]"
            f" → ratio tool/reference {median(tool['ready']) / median(ref['ready']):.2f}×"
        )
    off = results["cache off"]["tool"]
    print(
        f"  urllib, the same requests one after another: {spread(python_ref)}"
        f" → ratio tool (cache off)/urllib {median(off['ready']) / median(python_ref):.1f}×"
    )
    for title, (ready, pose, entries) in (
        ("the fastest warm cache-off load", timeline),
        ("the cold load", (cold["ready"], cold["pose"], cold["timeline"])),
    ):
        print(f"where the time goes ({title}; ms from navigation start):")
        for name, begin, finish, size in entries:
            print(f"  {begin:5d} → {finish:5d}  {size / 1e6:6.2f} MB  {name}")
        print(f"  ready {ready:.0f}, first pose {pose:.0f}")
    print(
        f"load average: {load_before} before, {' '.join(f'{x:.1f}' for x in os.getloadavg())} after"
    )
    verdict = "met" if median(off["pose"]) <= 1000 * TARGET_S else "MISSED"
    print(
        f"target: first render ≤ {TARGET_S} s with the cache disabled: {verdict} "
        f"(median first pose {median(off['pose']):.0f} ms, cold {cold['pose']:.0f} ms)"
    )


if __name__ == "__main__":
    main()
