"""Helpers shared by the scripts, benchmarks and browser tests: Chromium and local servers."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time

# Debian's Chromium (playwright cannot download browsers here) unless GESTURELAB_CHROMIUM names
# another binary, with the flags that keep it from reaching for the network at start-up.
CHROMIUM_DEFAULT = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def chromium_path() -> str:
    """Return the Chromium binary to drive: $GESTURELAB_CHROMIUM, else Debian's /usr/bin/chromium."""
    return os.environ.get("GESTURELAB_CHROMIUM") or CHROMIUM_DEFAULT


def free_port() -> int:
    """Return a free TCP port on the loopback interface."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_until_listening(server: subprocess.Popen, port: int, *, timeout: float = 30) -> None:
    """Return once something listens on the port; raise if the server exits or never does."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError(f"the server exited with {server.returncode}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError(f"the server did not start within {timeout:g} s")


def stop_server(server: subprocess.Popen) -> None:
    """Stop a server started with start_new_session=True, and everything it started."""
    if server.poll() is None:
        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()
