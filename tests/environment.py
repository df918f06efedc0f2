"""Loaded by pytest before Django's settings (`-p tests.environment` in pyproject.toml).

The tests run with debug off, as production does, so they need a secret key; the media
folder and the SQLite file are per-run temporary paths so tests never touch var/. Each
pytest-xdist worker (`make test`, `make test-fast`) has folders of its own.
"""

import os
import tempfile

_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
_run_dir = tempfile.mkdtemp(
    prefix=f"gesturelab-tests-{_worker}-" if _worker else "gesturelab-tests-"
)
# WhiteNoise warns at start-up when STATIC_ROOT is missing.
os.makedirs(os.path.join(_run_dir, "static"), exist_ok=True)
os.environ["DJANGO_DEBUG"] = "0"
os.environ.setdefault("SECRET_KEY", "tests-only-secret-key-not-for-production")
# A worker inherits the environment of the pytest process that started it: the folders that
# process made for itself are replaced by the worker's own; folders the caller chose are kept.
_parents = os.environ.get("GESTURELAB_TESTS_RUN_DIR")
for _name, _ours in (("GESTURELAB_VAR_DIR", _run_dir), ("MEDIA_ROOT", f"{_run_dir}/media")):
    if _parents is not None and os.environ.get(_name) == _ours.replace(_run_dir, _parents, 1):
        os.environ[_name] = _ours
    os.environ.setdefault(_name, _ours)
os.environ["GESTURELAB_TESTS_RUN_DIR"] = _run_dir
os.environ.setdefault("GESTURELAB_HTTPS", "0")
# Tests that want the demo model run ask for it; the others stay fast.
os.environ.setdefault("GESTURELAB_DEMO_MODEL_RUN", "0")
os.environ.setdefault("GESTURELAB_DEMO_STUDY", "0")
