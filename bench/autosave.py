"""Autosave latency under concurrent raters: N simulated raters PUT a segment every 2 s.

Runs a real gunicorn server (the deployment server) on a fresh SQLite database in a temporary
folder, logs every rater in over HTTP, and has each rater autosave its segments as the tool
does (PUT with base_version, edits and new segments), reporting p50/p95/p99 and errors. The
issue's yardstick for comparison: Label Studio 1.23's default set-up answered 50 such clients
at p50 13 s with errors on these machines.

    .venv/bin/python bench/autosave.py [--raters 50] [--seconds 30] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
sys.path.insert(0, str(REPO))
from bench._client import Autosaver, Browser, server_env  # noqa: E402
from scripts.devserver import free_port, stop_server, wait_until_listening  # noqa: E402


def _setup(env: dict, raters: int) -> list[tuple[str, str, int]]:
    script = f"""
import django, json, os
django.setup()
from django.core.management import call_command
from django.contrib.auth import get_user_model
from annotator.services import project_get_or_create, takes_import_dir, project_annotators_add
from annotator.services.assignments import assignment_next
from core_model.demo import make_demo_data
data = os.path.join(os.environ["GESTURELAB_VAR_DIR"], "data")
make_demo_data(data, takes=1, seconds=60, seed=3)
project, _ = project_get_or_create(slug="load", kind="semantic", raters_per_take={raters})
takes_import_dir(root=data, project=project)
out = []
for i in range({raters}):
    user = get_user_model().objects.create_user(f"rater{{i}}", password="load-test-pw")
    project_annotators_add(project=project, users=[user])
    out.append((user.username, "load-test-pw", assignment_next(project=project, rater=user).assignment.pk))
print(json.dumps(out))
"""
    subprocess.run([PY, "manage.py", "migrate", "-v", "0"], cwd=REPO, env=env, check=True)
    result = subprocess.run(
        [PY, "-c", script], cwd=REPO, env=env, check=True, capture_output=True, text=True
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


def _rater_loop(
    rater: Browser, assignment: int, stop: float, latencies: list, errors: list
) -> None:
    autosaver = Autosaver(rater, assignment, take_seconds=60.0)
    while time.monotonic() < stop:
        began = time.perf_counter()
        try:
            for status, elapsed, data in autosaver.save():
                latencies.append(elapsed)
                if status != 200:
                    errors.append(f"{status} {data[:120]!r}")
        except OSError as error:
            errors.append(str(error))
        time.sleep(max(0.0, 2.0 - (time.perf_counter() - began)))


def _login(port: int, username: str, password: str) -> Browser:
    browser = Browser(port)
    browser.login(username, password)
    return browser


def _client_process(port: int, accounts: list, start_at: float, seconds: float) -> tuple:
    raters = [_login(port, name, password) for name, password, _ in accounts]
    latencies: list[float] = []
    errors: list[str] = []
    time.sleep(max(0.0, start_at - time.time()))
    stop = time.monotonic() + seconds
    threads = [
        threading.Thread(target=_rater_loop, args=(r, a[2], stop, latencies, errors))
        for r, a in zip(raters, accounts, strict=True)
    ]
    for thread in threads:
        thread.start()
        time.sleep(2.0 / len(threads))  # spread the first saves over 2 s
    for thread in threads:
        thread.join()
    return latencies, errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raters", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--threads", type=int, default=8)
    parser.add_argument("--clients", type=int, default=4, help="client processes")
    args = parser.parse_args()

    var = tempfile.mkdtemp(prefix="gesturelab-bench-")
    env = server_env(var)
    accounts = _setup(env, args.raters)
    port = free_port()
    server = subprocess.Popen(
        [
            PY,
            "-m",
            "gunicorn",
            "config.wsgi",
            "-b",
            f"127.0.0.1:{port}",
            "-w",
            str(args.workers),
            "--threads",
            str(args.threads),
            "--log-level",
            "warning",
        ],
        cwd=REPO,
        env=env,
        start_new_session=True,
    )
    try:
        wait_until_listening(server, port)
        # Raters are spread over client processes, as real raters sit at separate browsers:
        # one Python process driving 50 threads would add its own GIL waits to the latencies.
        groups = [accounts[i :: args.clients] for i in range(args.clients)]
        # Logins first (a few seconds), then every client starts saving at the same moment.
        start_at = time.time() + 2.0 + 0.15 * len(accounts) / args.clients
        jobs = [(port, g, start_at, args.seconds) for g in groups if g]
        with multiprocessing.get_context("fork").Pool(args.clients) as pool:
            results = pool.starmap(_client_process, jobs)
        latencies = [x for got, _ in results for x in got]
        errors = [e for _, got in results for e in got]
    finally:
        stop_server(server)

    ms = sorted(1000 * x for x in latencies)
    quantile = lambda q: ms[min(len(ms) - 1, int(q * len(ms)))]  # noqa: E731
    print(
        f"{args.raters} raters × {args.seconds:g} s on SQLite, gunicorn {args.workers}×{args.threads}"
    )
    print(f"  requests {len(ms)}  errors {len(errors)}  throughput {len(ms) / args.seconds:.1f}/s")
    print(
        f"  p50 {quantile(0.5):.1f} ms  p95 {quantile(0.95):.1f} ms  p99 {quantile(0.99):.1f} ms"
        f"  mean {statistics.fmean(ms):.1f} ms"
    )
    print(
        f"  target p95 < 50 ms: {'met' if quantile(0.95) < 50 else 'MISSED'}"
        f" (ratio target/p95 = {50 / quantile(0.95):.1f}×; Label Studio 1.23 p50 ≈ 13,000 ms,"
        f" i.e. ~{13000 / quantile(0.5):.0f}× our p50)"
    )
    for error in errors[:5]:
        print("  error:", error)


if __name__ == "__main__":
    main()
