"""What the server benchmarks share: their site's set-up and a browser-like HTTP client.

The site: a benchmark server's environment (production-like settings, a private var/) and a
fresh site with demo takes (bench/first_render.py, bench/load.py). The client (bench/autosave.py,
bench/load.py): cookies (session, CSRF), the CSRF header on every request, a
reconnect-and-resend when the server closed an idle keep-alive connection, and the tool's
autosave (one new segment and an edit of the previous one per save).
"""

from __future__ import annotations

import http.client
import json
import os
import re
import subprocess
import sys
import time
import uuid
from pathlib import Path
from urllib.parse import urlencode

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable


def server_env(var_dir: str, **extra: str) -> dict[str, str]:
    """Return the environment of a benchmark's server: production-like settings, a private var/."""
    return {
        **os.environ,
        "DJANGO_SETTINGS_MODULE": "config.settings",
        "GESTURELAB_VAR_DIR": var_dir,
        "SECRET_KEY": "bench-only",
        "DJANGO_DEBUG": "0",
        "GESTURELAB_HTTPS": "0",
        "PYTHONPATH": str(REPO),
        "LOG_LEVEL": "WARNING",
        **extra,
    }


def manage(env: dict[str, str], *args: str) -> None:
    """Run a manage.py command of the benchmark's site, quietly; raise if it fails."""
    subprocess.run(
        [PY, "manage.py", *args], cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL
    )


def site_prepare(env: dict[str, str], *, takes: int, seconds: float, seed: int) -> Path:
    """Return the folder of demo takes made for a fresh site (migrated, static files collected)."""
    data = Path(env["GESTURELAB_VAR_DIR"]) / "data"
    manage(env, "migrate", "--no-input", "-v", "0")
    manage(env, "collectstatic", "--no-input", "-v", "0")
    subprocess.run(
        [
            PY,
            "-c",
            "import sys; from core_model.demo import make_demo_data; "
            f"make_demo_data(sys.argv[1], takes={takes}, seconds={seconds}, seed={seed})",
            str(data),
        ],
        cwd=REPO,
        env=env,
        check=True,
    )
    return data


class Browser:
    """One browser-like client: a session cookie, the CSRF token, a keep-alive connection."""

    def __init__(self, port: int, cookies: dict[str, str] | None = None) -> None:
        self.port = port
        self.cookies: dict[str, str] = dict(cookies or {})
        self.connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)

    def request(self, method: str, path: str, body: bytes | None = None, headers=None):
        """Return (status, headers, body) of one request."""
        try:
            return self._send(method, path, body, headers)
        except (BrokenPipeError, ConnectionResetError, http.client.RemoteDisconnected):
            # The server closed an idle keep-alive connection before reading the request:
            # reconnect and resend once, as a browser does.
            self.connection.close()
            self.connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
            return self._send(method, path, body, headers)

    def form(self, path: str, fields: dict) -> tuple:
        """Return (status, headers, body) of a form POST."""
        return self.request(
            "POST",
            path,
            urlencode(fields).encode(),
            {"Content-Type": "application/x-www-form-urlencoded"},
        )

    def _send(self, method: str, path: str, body: bytes | None, headers):
        headers = dict(headers or {})
        headers["Cookie"] = "; ".join(f"{k}={v}" for k, v in self.cookies.items())
        headers["Host"] = "127.0.0.1"
        if "csrftoken" in self.cookies:
            headers["X-CSRFToken"] = self.cookies["csrftoken"]
            headers["Referer"] = f"http://127.0.0.1:{self.port}/"
        self.connection.request(method, path, body=body, headers=headers)
        response = self.connection.getresponse()
        data = response.read()
        for header, value in response.getheaders():
            if header.lower() == "set-cookie":
                name, _, rest = value.partition("=")
                self.cookies[name] = rest.split(";", 1)[0]
        return response.status, response, data

    def login(self, username: str, password: str) -> None:
        """Log in through the login form; raise RuntimeError when it is refused."""
        _, _, page = self.request("GET", "/login/")
        token = re.search(rb'name="csrfmiddlewaretoken" value="([^"]+)"', page).group(1).decode()
        status, _, _ = self.form(
            "/login/", {"username": username, "password": password, "csrfmiddlewaretoken": token}
        )
        if status != 302:
            raise RuntimeError(f"login of {username} failed with {status}")


class Autosaver:
    """The tool's autosave of one assignment: the segments a rater changed since the last save.

    `puts` per save: 2 sends a new segment and an edit of the last one (a rater changing two
    segments every interval); 1 sends one change, a new segment and an edit of it in turn.
    """

    def __init__(
        self, browser: Browser, assignment: int, take_seconds: float = 60.0, puts: int = 2
    ) -> None:
        self.browser = browser
        self.assignment = assignment
        self.last_start = take_seconds - 5.0
        self.segments: dict[str, int] = {}
        self.start_time = 0.5
        self.puts = puts
        self.saves = 0

    def save(self):
        """Yield (status, seconds, body) for each PUT of one autosave, as it is answered."""
        batch = []
        self.saves += 1
        edit = self.puts == 2 or self.saves % 2 == 0
        if self.segments and edit:
            sid, version = next(reversed(self.segments.items()))
            batch.append((sid, version))
        create = self.puts == 2 or not batch
        if create and self.start_time < self.last_start:
            batch.append((str(uuid.uuid4()), 0))
        for sid, version in batch:
            begin = self.start_time if version == 0 else self.start_time - 0.5
            body = json.dumps(
                {
                    "base_version": version,
                    "start": round(begin, 3),
                    "end": round(begin + 0.4, 3),
                    "level": 1 + version % 9,
                    "keywords": [],
                }
            ).encode()
            sent = time.perf_counter()
            status, _, data = self.browser.request(
                "PUT",
                f"/api/assignments/{self.assignment}/segments/{sid}",
                body,
                {"Content-Type": "application/json"},
            )
            elapsed = time.perf_counter() - sent
            if status == 200:
                self.segments[sid] = json.loads(data)["version"]
            yield status, elapsed, data
        if create:
            self.start_time += 0.5
