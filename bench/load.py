"""Load: N annotators autosaving and M study participants against gunicorn, per endpoint.

Builds a fresh database (SQLite in a temporary folder, or a fresh database on the PostgreSQL
that scripts/postgres-start.sh starts), seeds it with manage.py commands (demo takes,
import_takes, make_demo_study) and services (raters, assignments, their sessions), starts
gunicorn as deployed (DEBUG off, static files collected and served by WhiteNoise), then drives
the clients from several client processes:

- an annotator opens the tool (page, static files, the assignment's data, the take's media),
  then autosaves every 2 s as the tool does: one PUT of the segment changed since the last
  save (a new segment and an edit of it in turn; --puts 2 sends both every time), and sends
  the lease heartbeat every 60 s;
- a participant opens the study link with a Prolific-style id, reads the consent, instructions
  and demographics pages (a short pause on each), and per clip loads the page and its media,
  waits the clip's length (the browser plays it), reports the playback, pauses, and posts the
  ratings (attention checks answered as asked); a participant who finishes is replaced by a new
  one, so M take part at any time.

Participants and annotators arrive spread over the first seconds. All clients come from
127.0.0.1, so the participant throttle is raised (GESTURELAB_STUDY_THROTTLE_*).

    .venv/bin/python bench/load.py --annotators 100 --participants 100 --seconds 60 \\
        --database both [--workers 2] [--threads 8] [--clients 4] [--puts 1]
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import random
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path
from urllib.parse import urlencode, urlsplit

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
sys.path.insert(0, str(REPO))
from bench._client import Autosaver, Browser, server_env, site_prepare  # noqa: E402
from scripts.devserver import free_port, stop_server, wait_until_listening  # noqa: E402

TARGET_P95_MS = 100.0
STUDY = "load-study"
TAKE_SECONDS = 30.0
HEARTBEAT_S = 60.0
SEGMENT_PUT = "PUT /api/assignments/{n}/segments/{uuid}"
# A participant's pauses (seconds): reading a page, choosing the ratings after a clip.
READ_S = (1.5, 3.0)
RATE_S = (1.0, 2.5)
# People arrive spread over the first ARRIVALS_S seconds (less in runs shorter than 30 s).
ARRIVALS_S = 10.0
WINDOW_S = 10.0

SETUP = """
import json, sys
import django
django.setup()
from django.contrib.auth import BACKEND_SESSION_KEY, HASH_SESSION_KEY, SESSION_KEY
from django.contrib.auth import get_user_model
from django.contrib.auth.hashers import make_password
from django.contrib.sessions.backends.db import SessionStore
from django.core.management import call_command
from annotator.services.assignments import assignment_next
from annotator.models import AnnotationProject
from annotator.services import project_annotators_add

n, data, study = int(sys.argv[1]), sys.argv[2], sys.argv[3]
call_command("import_takes", data, "--project", "load", "--kind", "semantic",
             "--raters-per-take", str(max(1, n)), stdout=open("/dev/null", "w"))
project = AnnotationProject.objects.get(slug="load")
User = get_user_model()
# One password hash for all: the annotators' sessions are made here, not by logging in.
hashed = make_password("load-test-pw")
users = User.objects.bulk_create(
    User(username=f"annotator{i}", password=hashed) for i in range(n)
)
project_annotators_add(project=project, users=users)
out = []
for user in users:
    assignment = assignment_next(project=project, rater=user).assignment
    session = SessionStore()
    session[SESSION_KEY] = str(user.pk)
    session[BACKEND_SESSION_KEY] = "django.contrib.auth.backends.ModelBackend"
    session[HASH_SESSION_KEY] = user.get_session_auth_hash()
    session.create()
    out.append([session.session_key, assignment.pk, assignment.take.duration])
# Short playlists (3 clips and an attention check, each in two parts: 8 clip pages, about a
# minute), so that within a run participants finish and new ones start.
call_command("make_demo_study", study, "--project", "load", "--clips", "3",
             "--attention-checks", "1", stdout=open("/dev/null", "w"))
print(json.dumps(out))
"""

_UUID = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$")
_PARAM_AFTER = {"s": "{token}", "studies": "{slug}", "files": "{kind}", "media": "{kind}"}


def route(method: str, path: str) -> str:
    """Return the request's route pattern, e.g. 'PUT /api/assignments/{n}/segments/{uuid}'."""
    path = urlsplit(path).path
    if path.startswith("/static/"):
        return f"{method} /static/*"
    parts = path.split("/")
    out = []
    for i, part in enumerate(parts):
        before = parts[i - 1] if i else ""
        if before in _PARAM_AFTER and part:
            out.append(_PARAM_AFTER[before])
        elif _UUID.match(part):
            out.append("{uuid}")
        elif part.isdigit():
            out.append("{n}")
        else:
            out.append(part)
    return f"{method} {'/'.join(out)}"


# --- clients -------------------------------------------------------------------------------


class Client(Browser):
    """A Browser that records every request (route, status, seconds) and caches static files."""

    def __init__(self, port: int, log: list, cookies: dict | None = None) -> None:
        super().__init__(port, cookies)
        self.log = log
        self.cached: set[str] = set()

    def timed(self, method: str, path: str, body: bytes | None = None, headers=None):
        """Return (status, response, body) and record the request."""
        sent, sent_at = time.perf_counter(), time.time()
        try:
            status, response, data = self.request(method, path, body, headers)
        except OSError as error:
            elapsed = time.perf_counter() - sent
            self.log.append((route(method, path), 0, elapsed, str(error), sent_at))
            raise
        note = data[:160].decode(errors="replace") if status >= 400 else ""
        self.log.append((route(method, path), status, time.perf_counter() - sent, note, sent_at))
        return status, response, data

    def page(self, path: str, method: str = "GET", fields: dict | None = None):
        """Return the final (path, status, body) after following same-site redirects."""
        if fields is None:
            status, response, data = self.timed(method, path)
        else:
            body = urlencode(fields).encode()
            status, response, data = self.timed(
                "POST", path, body, {"Content-Type": "application/x-www-form-urlencoded"}
            )
        while status in (301, 302, 303):
            location = response.getheader("Location")
            if not location.startswith("/"):
                return location, status, data  # leaving the site (the study's finish link)
            path = location
            status, response, data = self.timed("GET", path)
        if status == 200:
            self.static(data)
        return path, status, data

    def static(self, html: bytes) -> None:
        # What a browser loads once and then keeps in its cache (stylesheets, scripts, the
        # import map's modules); modules those import are not followed.
        for ref in re.findall(rb'"(/static/[^"\s]+\.(?:js|css))"', html):
            url = ref.decode()
            if url not in self.cached:
                self.cached.add(url)
                self.timed("GET", url)


def _annotator(port: int, account: list, begin: float, stop: float, log: list, puts: int) -> None:
    session, assignment, duration = account
    time.sleep(max(0.0, begin - time.monotonic()))
    client = Client(port, log, {"sessionid": session})
    try:
        client.page(f"/annotation/annotate/{assignment}/")
        _, _, data = client.timed("GET", f"/api/assignments/{assignment}")
        for url in json.loads(data)["take"]["media"].values():
            if url:
                client.timed("GET", url)
        autosaver = Autosaver(client, assignment, take_seconds=duration, puts=puts)
        beat = time.monotonic() + HEARTBEAT_S
        while time.monotonic() < stop:
            began = time.perf_counter()
            try:
                for status, elapsed, body in autosaver.save():
                    note = body[:160].decode(errors="replace") if status >= 400 else ""
                    log.append((SEGMENT_PUT, status, elapsed, note, time.time() - elapsed))
            except OSError as error:
                elapsed = time.perf_counter() - began
                log.append((SEGMENT_PUT, 0, elapsed, str(error), time.time() - elapsed))
            if time.monotonic() >= beat:
                beat += HEARTBEAT_S
                client.timed(
                    "POST",
                    f"/api/assignments/{assignment}/heartbeat",
                    json.dumps({"active_seconds": HEARTBEAT_S}).encode(),
                    {"Content-Type": "application/json"},
                )
            time.sleep(max(0.0, 2.0 - (time.perf_counter() - began)))
    except OSError:
        pass  # recorded by timed(); this annotator gives up


def _trial(client: Client, path: str, html: bytes, rng: random.Random, stop: float):
    config = json.loads(
        re.search(rb'id="trial-config" type="application/json">(.*?)</script>', html, re.S)
        .group(1)
        .decode()
    )
    for kind in ("audio", "video", "motion", "skeleton"):
        if config.get(kind):
            client.timed("GET", config[kind])
    # The browser plays the clip to its end, then reports the seconds it played.
    time.sleep(min(config["duration"], max(0.0, stop - time.monotonic())))
    if time.monotonic() >= stop:
        return None
    body = urlencode({"play_seconds": f"{config['duration']:.3f}"}).encode()
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    client.timed("POST", config["played_url"], body, form)
    expected = re.search(rb"please select <strong>(\d+)</strong>", html)
    answers = {}
    for name in dict.fromkeys(re.findall(rb'name="(q_[^"]+)"', html)):
        points = max(int(v) for v in re.findall(rb'name="%s" value="(\d+)"' % name, html))
        answers[name.decode()] = int(expected.group(1)) if expected else rng.randint(1, points)
    time.sleep(rng.uniform(*RATE_S))
    return client.page(path, fields=answers)


def _participant(port: int, index: int, begin: float, stop: float, log: list) -> None:
    rng = random.Random(index)
    time.sleep(max(0.0, begin - time.monotonic()))
    serial = 0
    while time.monotonic() < stop:
        serial += 1
        client = Client(port, log)  # a new person, a new browser
        query = urlencode({"PROLIFIC_PID": f"p{index}x{serial}", "STUDY_ID": "load"})
        try:
            path, status, html = client.page(f"/studies/{STUDY}/start/?{query}")
            while status == 200 and time.monotonic() < stop:
                if b'id="trial-config"' in html:
                    got = _trial(client, path, html, rng, stop)
                    if got is None:
                        break
                    path, status, html = got
                    continue
                time.sleep(rng.uniform(*READ_S))
                if time.monotonic() >= stop:
                    break
                if b'name="consent"' in html:
                    path, status, html = client.page(path, fields={"consent": "yes"})
                elif b'name="age_range"' in html:
                    fields = {"age_range": "25-34", "gender": "woman", "first_language": "English"}
                    path, status, html = client.page(path, fields=fields)
                elif path.endswith("/instructions/"):
                    path, status, html = client.page(path, fields={})
                else:
                    break  # the done page (or a page the flow does not know: counted as seen)
        except OSError:
            time.sleep(1.0)


def _client_process(
    port: int, annotators: list, participants: list, start_at: float, seconds: float, puts: int
):
    log: list = []
    time.sleep(max(0.0, start_at - time.time()))
    now = time.monotonic()
    stop = now + seconds
    ramp = min(ARRIVALS_S, seconds / 3)
    threads = [
        threading.Thread(
            target=_annotator, args=(port, account, now + offset * ramp, stop, log, puts)
        )
        for account, offset in annotators
    ] + [
        threading.Thread(target=_participant, args=(port, index, now + offset * ramp, stop, log))
        for index, offset in participants
    ]
    cpu = resource.getrusage(resource.RUSAGE_SELF)
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    end = resource.getrusage(resource.RUSAGE_SELF)
    return log, (end.ru_utime + end.ru_stime) - (cpu.ru_utime + cpu.ru_stime)


# --- the server and its database -----------------------------------------------------------


def _postgres_database(name: str) -> str:
    url = subprocess.run(
        ["bash", str(REPO / "scripts" / "postgres-start.sh")],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    import psycopg

    with psycopg.connect(url, autocommit=True) as connection:
        connection.execute(f'DROP DATABASE IF EXISTS "{name}"')
        connection.execute(f'CREATE DATABASE "{name}"')
    return url.rsplit("/", 1)[0] + "/" + name


def _postgres_drop(url: str) -> None:
    import psycopg

    base, name = url.rsplit("/", 1)
    with psycopg.connect(base + "/gesturelab", autocommit=True) as connection:
        connection.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


def _setup(env: dict, annotators: int) -> list:
    data = site_prepare(env, takes=4, seconds=TAKE_SECONDS, seed=3)
    out = subprocess.run(
        [PY, "-c", SETUP, str(annotators), str(data), STUDY],
        cwd=REPO,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _warm_up(port: int, connections: int) -> None:
    # A worker imports the URLconf and the API on its first request (a second or more here);
    # a deployment has served requests before its peak, so the run starts with warm workers.
    def fetch() -> None:
        client = Browser(port)
        for path in ("/login/",):  # the URLconf imports the API too
            client.request("GET", path)

    threads = [threading.Thread(target=fetch) for _ in range(2 * connections)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


def _cpu_seconds(group: int) -> tuple[float, float]:
    """Return the CPU seconds used so far by a process group, and by all postgres processes."""
    ours = postgres = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        name, fields = text[text.index("(") + 1 : text.rindex(")")], text.rsplit(")", 1)[1].split()
        ticks = int(fields[11]) + int(fields[12])
        if int(fields[2]) == group:
            ours += ticks
        elif name == "postgres":
            # With the children it reaped: backends whose connection closed during the run.
            postgres += ticks + int(fields[13]) + int(fields[14])
    clock = os.sysconf("SC_CLK_TCK")
    return ours / clock, postgres / clock


def _busy() -> tuple[float, float]:
    values = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = values[3] + values[4]
    return sum(values) - idle, sum(values)


def _box_speed() -> float:
    """Return the CPU seconds a fixed pure-Python loop takes now (the box's own speed drifts)."""
    began = time.process_time()
    total = 0
    for i in range(5_000_000):
        total += i * i % 7
    return time.process_time() - began


def _busy_by_window(start_at: float, seconds: float, out: list[float]) -> None:
    """Append the box's busy share of each WINDOW_S of the run, as it ends."""
    time.sleep(max(0.0, start_at - time.time()))
    before = _busy()
    for index in range(1, math.ceil(seconds / WINDOW_S) + 1):
        time.sleep(max(0.0, start_at + index * WINDOW_S - time.time()))
        after = _busy()
        ticks = after[1] - before[1]
        out.append((after[0] - before[0]) / ticks if ticks else 0.0)
        before = after


def run(database: str, args) -> dict:
    """Return the measurements of one run on one database."""
    var = tempfile.mkdtemp(prefix="gesturelab-load-")
    # Every simulated participant comes from 127.0.0.1: the per-address start limit (30 a
    # minute) would refuse them.
    env = server_env(
        var,
        GESTURELAB_DEMO_MODEL_RUN="0",
        GESTURELAB_STUDY_THROTTLE_START="100000",
        GESTURELAB_STUDY_THROTTLE_PARTICIPANT="100000",
        LOG_LEVEL="ERROR",
    )
    if database == "postgres":
        env["DATABASE_URL"] = _postgres_database(f"gesturelab_load_{os.getpid()}")
    else:
        env.pop("DATABASE_URL", None)
    began = time.perf_counter()
    accounts = _setup(env, args.annotators)
    setup_s = time.perf_counter() - began
    port = free_port()
    command = [PY, "-m", "gunicorn", "config.wsgi", "-b", f"127.0.0.1:{port}"]
    command += ["-w", str(args.workers), "--threads", str(args.threads), "--log-level", "warning"]
    server = subprocess.Popen(command, cwd=REPO, env=env, start_new_session=True)
    try:
        wait_until_listening(server, port)
        _warm_up(port, args.workers * args.threads)
        spread = random.Random(1)
        groups: list[tuple[list, list]] = [([], []) for _ in range(args.clients)]
        for i, account in enumerate(accounts):
            groups[i % args.clients][0].append((account, spread.random()))
        for i in range(args.participants):
            groups[i % args.clients][1].append((i, spread.random()))
        speed_before = _box_speed()
        start_at = time.time() + 1.0
        load_before = os.getloadavg()
        busy_before, cpu_before = _busy(), _cpu_seconds(server.pid)
        jobs = [(port, a, p, start_at, args.seconds, args.puts) for a, p in groups if a or p]
        busy_windows: list[float] = []
        sampler = threading.Thread(
            target=_busy_by_window, args=(start_at, args.seconds, busy_windows), daemon=True
        )
        sampler.start()
        with multiprocessing.get_context("fork").Pool(len(jobs)) as pool:
            results = pool.starmap(_client_process, jobs)
        busy_after, cpu_after = _busy(), _cpu_seconds(server.pid)
        sampler.join()
        speed_after = _box_speed()
        load_after = os.getloadavg()
    finally:
        stop_server(server)
        if database == "postgres":
            _postgres_drop(env["DATABASE_URL"])
        shutil.rmtree(var, ignore_errors=True)  # the collected static files alone are ~170 MB
    ticks = busy_after[1] - busy_before[1]
    return {
        "database": database,
        "log": [entry for got, _ in results for entry in got],
        "start_at": start_at,
        "client_cpu_s": sum(cpu for _, cpu in results),
        "server_cpu_s": cpu_after[0] - cpu_before[0],
        "postgres_cpu_s": cpu_after[1] - cpu_before[1],
        "box_busy": (busy_after[0] - busy_before[0]) / ticks if ticks else 0.0,
        "busy_windows": busy_windows,
        "box_speed": (speed_before, speed_after),
        "load": (load_before, load_after),
        "setup_s": setup_s,
    }


# --- the report ----------------------------------------------------------------------------


def _quantile(ms: list[float], q: float) -> float:
    return ms[min(len(ms) - 1, int(q * len(ms)))] if ms else float("nan")


def _p95_windows(log: list, start_at: float, seconds: float) -> list[str]:
    """Return "a–b s: p95" for each window of the run, by the time the requests were sent."""
    windows: dict[int, list[float]] = defaultdict(list)
    for entry in log:
        if entry[1]:
            windows[int(max(0.0, entry[4] - start_at) // WINDOW_S)].append(1000 * entry[2])
    labels = []
    for index in range(math.ceil(seconds / WINDOW_S)):
        ms = sorted(windows.get(index, []))
        begin = index * WINDOW_S
        labels.append(f"{begin:g}–{begin + WINDOW_S:g} s {_quantile(ms, 0.95):.0f} ms")
    return labels


def report(result: dict, args) -> bool:
    """Print the run's table; return True when the target is met (p95 < 100 ms, no errors)."""
    by_route: dict[str, list] = defaultdict(list)
    for entry in result["log"]:
        by_route[entry[0]].append(entry)
    seconds = args.seconds
    name = {"sqlite": "SQLite", "postgres": "PostgreSQL"}[result["database"]]
    print(
        f"\n{name}: {args.annotators} annotators + {args.participants} participants × "
        f"{seconds:g} s, gunicorn {args.workers} workers × {args.threads} threads, "
        f"{args.clients} client processes, {args.puts} PUT(s) per autosave"
    )
    header = f"{'endpoint':58s} {'requests':>8s} {'per s':>6s} {'p50':>7s} {'p95':>7s}"
    print(f"  {header} {'p99':>7s} {'errors':>6s} {'409':>4s}")
    rows = sorted(by_route.items(), key=lambda item: -len(item[1]))
    for label, entries in [*rows, ("all", result["log"])]:
        ms = sorted(1000 * e[2] for e in entries if e[1])
        errors = sum(1 for e in entries if e[1] == 0 or (e[1] >= 400 and e[1] != 409))
        conflicts = sum(1 for e in entries if e[1] == 409)
        print(
            f"  {label:58s} {len(entries):8d} {len(entries) / seconds:6.1f}"
            f" {_quantile(ms, 0.5):7.1f} {_quantile(ms, 0.95):7.1f} {_quantile(ms, 0.99):7.1f}"
            f" {errors:6d} {conflicts:4d}"
        )
    log = result["log"]
    print(f"  by {WINDOW_S:g} s of the run (people arrive in the first {ARRIVALS_S:g} s):")
    windows = _p95_windows(log, result["start_at"], seconds)
    busy = [f"{100 * share:.0f}%" for share in result["busy_windows"]]
    print("    p95 " + "; ".join(windows))
    print("    box busy " + "; ".join(busy))
    ms = sorted(1000 * e[2] for e in log if e[1])
    errors = [e for e in log if e[1] == 0 or (e[1] >= 400 and e[1] != 409)]
    for entry in [*errors[:5], *[e for e in log if e[1] == 409][:3]]:
        print(f"  {'error' if entry in errors else '409'}: {entry[0]} {entry[1]} {entry[3]!r}")
    (before1, _, _), (after1, _, _) = result["load"]
    database_cpu = (
        f", PostgreSQL (all its processes) {result['postgres_cpu_s']:.1f} s"
        if result["database"] == "postgres"
        else ""
    )
    print(
        f"  CPU over the run: box {100 * result['box_busy']:.0f}% busy of {os.cpu_count()} cores;"
        f" gunicorn {result['server_cpu_s']:.1f} s"
        f" ({1000 * result['server_cpu_s'] / max(1, len(log)):.1f} ms a request){database_cpu},"
        f" clients {result['client_cpu_s']:.1f} s; load average {before1:.2f} → {after1:.2f};"
        f" setup {result['setup_s']:.0f} s"
    )
    before, after = result["box_speed"]
    print(
        f"  box speed: a fixed Python loop took {before:.2f} s before the run and {after:.2f} s"
        f" after (longer when the host is loaded: compare runs by it)"
    )
    # Clients wait for each answer, so a slow server also lowers the rate it is asked for.
    puts = sum(1 for e in log if e[0] == SEGMENT_PUT) / seconds
    scheduled = args.annotators * args.puts / 2
    print(f"  autosave PUTs {puts:.1f}/s (the annotators schedule up to {scheduled:g}/s)")
    p95 = _quantile(ms, 0.95)
    met = p95 < TARGET_P95_MS and not errors
    verdict = "PASS" if met else "FAIL"
    print(
        f"  {verdict}: p95 {p95:.1f} ms (target < {TARGET_P95_MS:g} ms), {len(errors)} errors"
        f" (target 0) on {name}"
    )
    return met


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--annotators", type=int, default=100)
    parser.add_argument("--participants", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--database", choices=["sqlite", "postgres", "both"], default="both")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--threads", type=int, default=8)
    parser.add_argument("--clients", type=int, default=4, help="client processes")
    parser.add_argument(
        "--puts",
        type=int,
        choices=[1, 2],
        default=1,
        help="segment PUTs per 2-s autosave: 1 (one change) or 2 (a new segment and an edit)",
    )
    args = parser.parse_args()
    databases = ["postgres", "sqlite"] if args.database == "both" else [args.database]
    verdicts = {db: report(run(db, args), args) for db in databases}
    if "postgres" in verdicts:
        print(f"\n{'PASS' if verdicts['postgres'] else 'FAIL'} (the target is for PostgreSQL)")


if __name__ == "__main__":
    main()
