"""Faults under a rater's hands: the app server SIGKILLed and restarted mid-editing, and a
database locked past its timeout. Nothing is lost, nothing is doubled, the indicator tells.

The app runs as production runs it, in its own process group (gunicorn with config/gunicorn.py,
debug off, static files collected) on a file SQLite database in a temporary folder; the test kills that process group
and starts it again on the same port and database. Results are read from the database file
with sqlite3 (this process's Django talks to its own test database).
"""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from django.urls import reverse
from playwright.sync_api import expect

from scripts.devserver import free_port, stop_server, wait_until_listening
from tests.browser.test_tool import (
    SEMANTIC,
    log_in,
    mark_segment,
    save_state,
    segment_rows,
    wait_ready,
    wait_saved,
)
from tests.busy import sqlite_write_lock

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
# A write gives up on a locked database after this many seconds and answers 503.
LOCK_TIMEOUT_S = 2


class AppServer:
    """gunicorn serving the app from `var`, startable again on the same port and database."""

    def __init__(self, var: Path) -> None:
        self.var = var
        self.db = str(var / "gesturelab.sqlite3")
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen | None = None
        self.env = {
            **os.environ,
            "DJANGO_SETTINGS_MODULE": "config.settings",
            "DATABASE_URL": f"sqlite:///{self.db}",
            "GESTURELAB_VAR_DIR": str(var),
            "GESTURELAB_SQLITE_TIMEOUT": str(LOCK_TIMEOUT_S),
            "GESTURELAB_DEMO_MODEL_RUN": "0",
            "GESTURELAB_DEMO_STUDY": "0",
            "SECRET_KEY": "fault-tests-only",
            "DJANGO_DEBUG": "0",
            "GESTURELAB_HTTPS": "0",
            "LOG_LEVEL": "WARNING",
            "GUNICORN_ACCESS_LOG": os.devnull,
        }

    def manage(self, *args: str) -> None:
        subprocess.run(
            [sys.executable, "manage.py", *args],
            cwd=REPO,
            env=self.env,
            check=True,
            stdout=subprocess.DEVNULL,
        )

    def start(self) -> None:
        if self.running:
            return
        self.process = subprocess.Popen(
            [sys.executable, "-m", "gunicorn", "-c", "config/gunicorn.py", "config.wsgi"]
            + ["-b", f"127.0.0.1:{self.port}", "-w", "2", "--log-level", "warning"],
            cwd=REPO,
            env=self.env,
            start_new_session=True,
        )
        wait_until_listening(self.process, self.port)

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def kill(self) -> None:
        """SIGKILL the master and its workers at once: no shutdown, no answers finished."""
        os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()

    def rows(self, assignment_id: int) -> list[tuple]:
        with sqlite3.connect(self.db) as db:
            return db.execute(
                'SELECT start, "end", related, level, flag, version, deleted '
                "FROM annotator_segment WHERE assignment_id = ? ORDER BY start",
                (assignment_id,),
            ).fetchall()


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    server = AppServer(tmp_path_factory.mktemp("fault-app"))
    server.manage("migrate", "--no-input", "-v", "0")
    server.manage("seed_demo", "--takes", "1", "--seconds", "8")
    server.manage("collectstatic", "--no-input", "-v", "0")
    server.credentials = json.loads((server.var / "demo-credentials.json").read_text())
    yield server
    if server.process is not None:
        stop_server(server.process)


def open_tool(page, app: AppServer, user: str) -> int:
    """Log in as `user`, open the semantic project's next take; return the assignment id."""
    log_in(page, app, app.credentials, user=user)
    page.goto(app.url + reverse("annotator:work", args=[SEMANTIC]))
    page.wait_for_url(re.compile(r".*/annotate/\d+/$"))
    wait_ready(page)
    return int(re.search(r"/annotate/(\d+)/", page.url).group(1))


def put_statuses(page) -> list[int]:
    """Collect the status of every segment PUT the page gets an answer to."""
    statuses: list[int] = []
    page.on(
        "response",
        lambda r: statuses.append(r.status) if r.request.method == "PUT" else None,
    )
    return statuses


def test_server_killed_mid_put_and_restarted_while_editing_loses_and_doubles_nothing(app, page):
    app.start()
    assignment = open_tool(page, app, "annotator1")
    statuses = put_statuses(page)
    mark_segment(page, 1)  # A: [1, 2] s
    page.keyboard.press("b")
    wait_saved(page)
    assert app.rows(assignment) == [(1.0, 2.0, None, 1, "", 1, 0)]

    # A's next save reaches the server while another process holds the database's write lock,
    # so the PUT is waiting inside the server when the whole server is killed.
    with sqlite_write_lock(app.db):
        segment_rows(page).nth(0).click()
        with page.expect_request(lambda r: r.method == "PUT"):
            page.keyboard.press("r")  # A related
        app.kill()
    expect(save_state(page)).to_have_text("Offline — 1 change waiting", timeout=10_000)

    # Editing goes on while the server is away; the indicator keeps saying what waits.
    mark_segment(page, 3)  # B: [3, 4] s, no gesture
    page.keyboard.press("0")
    mark_segment(page, 5)  # C: [5, 6] s, made and deleted without ever reaching the server
    page.keyboard.press("b")
    page.keyboard.press("Delete")
    segment_rows(page).nth(0).click()
    page.keyboard.press("0")  # A again: no gesture (still related)
    expect(segment_rows(page)).to_have_count(2)
    expect(save_state(page)).to_have_text(re.compile(r"^Offline — \d changes waiting$"))
    expect(save_state(page)).to_have_attribute("data-state", "offline")
    assert app.rows(assignment) == [(1.0, 2.0, None, 1, "", 1, 0)]

    # Back on the same port and database: the page finds it by itself, no reload, no click.
    app.start()
    wait_saved(page, timeout=30_000)
    assert app.rows(assignment) == [
        (1.0, 2.0, 1, 0, "", 2, 0),  # one version for the killed write and the later one
        (3.0, 4.0, None, 0, "", 1, 0),
    ]
    assert 500 not in statuses
    assert page.evaluate("localStorage.length") == 0

    page.reload()
    wait_ready(page)
    expect(save_state(page)).to_have_text("Saved")
    expect(segment_rows(page)).to_have_count(2)
    assert page.evaluate(
        "window.gesturelab.state.sorted().map(s => [s.start, s.end, s.related, s.level])"
    ) == [[1, 2, True, 0], [3, 4, None, 0]]


def test_a_locked_database_shows_saving_and_saves_once_when_released(app, page):
    app.start()
    assignment = open_tool(page, app, "annotator2")
    statuses = put_statuses(page)
    with sqlite_write_lock(app.db):
        mark_segment(page, 2)  # [2, 3] s, beat
        page.keyboard.press("b")
        busy = save_state(page)
        expect(busy).to_have_text("Saving… server busy, 1 change waiting", timeout=15_000)
        expect(busy).to_have_attribute("data-state", "saving")
        expect(page.locator("#tool-message")).not_to_contain_text("not being saved")
        assert 503 in statuses
        assert app.rows(assignment) == []
    wait_saved(page, timeout=20_000)
    assert app.rows(assignment) == [(2.0, 3.0, None, 1, "", 1, 0)]
    assert set(statuses) == {503, 200}
    assert page.evaluate("localStorage.length") == 0
