"""The settings pytest runs with (pyproject DJANGO_SETTINGS_MODULE): config.settings, made fast.

tests/environment.py has already set the environment config.settings reads (debug off, a secret
key, per-run folders). A worker a test starts (tests/workers.py) inherits this module and its
own GESTURELAB_TASKS_BACKEND, so it runs the database backend.
"""

import os

# Tasks run inside the request that enqueues them, unless a test asks for the worker's backend.
os.environ.setdefault(
    "GESTURELAB_TASKS_BACKEND", "django_tasks.backends.immediate.ImmediateBackend"
)

from config.settings import *  # noqa: E402, F403

# PBKDF2's 1,000,000 iterations cost ~0.3 s a user; the tests log in with passwords, never
# store real ones.
PASSWORD_HASHERS = ["django.contrib.auth.hashers.MD5PasswordHasher"]
