"""GestureLab settings: one module, every deployment difference read from the environment.

Variables: DATABASE_URL, MEDIA_ROOT, DJANGO_DEBUG, SECRET_KEY, ALLOWED_HOSTS,
GESTURELAB_VAR_DIR, GESTURELAB_TASKS_BACKEND, GESTURELAB_MAX_UPLOAD_MB, GESTURELAB_HTTPS,
GESTURELAB_HSTS_SECONDS, GESTURELAB_BEHIND_PROXY, GESTURELAB_DEMO_MODEL_RUN,
GESTURELAB_STUDY_THROTTLE_START, GESTURELAB_STUDY_THROTTLE_PARTICIPANT,
GESTURELAB_SQLITE_TIMEOUT, GESTURELAB_LOGIN_FAILURES_PER_USERNAME,
GESTURELAB_LOGIN_FAILURES_PER_ADDRESS, GESTURELAB_CACHE_URL, GESTURELAB_HSTS_SUBDOMAINS,
GESTURELAB_HSTS_PRELOAD, GESTURELAB_REDIS_URL, GESTURELAB_TINY_RUN_QUEUE,
GESTURELAB_BEAT_RUN_QUEUE, GESTURELAB_TRAIN_DEVICE.
"""

from __future__ import annotations

import os
from pathlib import Path

import dj_database_url
from csp import constants as csp_constants
from django.core.exceptions import ImproperlyConfigured

BASE_DIR = Path(__file__).resolve().parent.parent


def _env_flag(name: str, default: bool = False) -> bool:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    return value.strip().lower() in {"1", "true", "yes", "on"}


DEBUG = _env_flag("DJANGO_DEBUG")

SECRET_KEY = os.environ.get("SECRET_KEY", "")
if not SECRET_KEY:
    if not DEBUG:
        raise ImproperlyConfigured(
            "SECRET_KEY must be set when DJANGO_DEBUG is off "
            "(set DJANGO_DEBUG=1 for local development)."
        )
    SECRET_KEY = "insecure-development-key-only-used-with-DJANGO_DEBUG"

ALLOWED_HOSTS = [
    host.strip()
    for host in os.environ.get("ALLOWED_HOSTS", "127.0.0.1,localhost").split(",")
    if host.strip()
]

VAR_DIR = Path(os.environ.get("GESTURELAB_VAR_DIR", BASE_DIR / "var"))

INSTALLED_APPS = [
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "django.contrib.staticfiles",
    "django_tasks",
    # Before django_tasks_db so that its db_worker command (which first recovers the
    # executions of a worker that was killed) is the one manage.py runs.
    "common",
    "django_tasks_db",
    "ninja",
    "csp",
    "annotator",
    "runs",
    "studies",
    "demo",
]

MIDDLEWARE = [
    "django.middleware.security.SecurityMiddleware",
    "whitenoise.middleware.WhiteNoiseMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
    "csp.middleware.CSPMiddleware",
    "common.error_pages.ParticipantErrorPagesMiddleware",
    "common.envelope.ApiEnvelopeMiddleware",
    "common.busy.DatabaseBusyMiddleware",
]

ROOT_URLCONF = "config.urls"
CSRF_FAILURE_VIEW = "common.error_pages.csrf_failure"

TEMPLATES = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [BASE_DIR / "templates"],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
                "common.error_pages.debug_mode",
            ],
        },
    },
]

WSGI_APPLICATION = "config.wsgi.application"
ASGI_APPLICATION = "config.asgi.application"


def _database_from_url(url: str) -> dict:
    config = dj_database_url.parse(url, conn_max_age=0 if url.startswith("sqlite") else 60)
    if config["ENGINE"] == "django.db.backends.sqlite3":
        config["ENGINE"] = "common.sqlite"
        # WAL lets readers run beside one writer; IMMEDIATE takes the write lock at BEGIN
        # so two writers queue on the busy timeout instead of failing mid-transaction.
        config.setdefault("OPTIONS", {}).update(
            {
                # Seconds a writer waits for the lock before the request answers 503 (busy).
                "timeout": float(os.environ.get("GESTURELAB_SQLITE_TIMEOUT", "20")),
                "transaction_mode": "IMMEDIATE",
                "init_command": (
                    "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL; PRAGMA foreign_keys=ON;"
                ),
            }
        )
        # Tests use a file database beside the real one, so they run in WAL mode too.
        database = Path(config["NAME"])
        config["TEST"] = {"NAME": str(database.with_name(f"test_{database.name}"))}
    return config


DATABASES = {
    "default": _database_from_url(
        os.environ.get("DATABASE_URL", f"sqlite:///{VAR_DIR / 'gesturelab.sqlite3'}")
    )
}

DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

AUTH_PASSWORD_VALIDATORS = [
    {"NAME": "django.contrib.auth.password_validation.UserAttributeSimilarityValidator"},
    {"NAME": "django.contrib.auth.password_validation.MinimumLengthValidator"},
    {"NAME": "django.contrib.auth.password_validation.CommonPasswordValidator"},
    {"NAME": "django.contrib.auth.password_validation.NumericPasswordValidator"},
]

LOGIN_URL = "login"
LOGIN_REDIRECT_URL = "annotator:home"
LOGOUT_REDIRECT_URL = "login"

LANGUAGE_CODE = "en-us"
TIME_ZONE = "UTC"
USE_I18N = True
USE_TZ = True

STATIC_URL = "static/"
STATIC_ROOT = VAR_DIR / "static"
# Third-party browser libraries come from npm; only their distributable folders are served.
STATICFILES_DIRS = [
    BASE_DIR / "static",
    ("vendor/three/build", BASE_DIR / "node_modules" / "three" / "build"),
    ("vendor/three/examples/jsm", BASE_DIR / "node_modules" / "three" / "examples" / "jsm"),
    ("vendor/wavesurfer.js", BASE_DIR / "node_modules" / "wavesurfer.js" / "dist"),
]
STORAGES = {
    "default": {"BACKEND": "django.core.files.storage.FileSystemStorage"},
    "staticfiles": {"BACKEND": "django.contrib.staticfiles.storage.StaticFilesStorage"},
}

MEDIA_ROOT = Path(os.environ.get("MEDIA_ROOT", VAR_DIR / "media"))
MEDIA_URL = "media/"

# Uploads larger than this are refused before they are read (the import page says so).
GESTURELAB_MAX_UPLOAD_BYTES = int(os.environ.get("GESTURELAB_MAX_UPLOAD_MB", "2048")) * 1024 * 1024
DATA_UPLOAD_MAX_MEMORY_SIZE = 10 * 1024 * 1024
FILE_UPLOAD_MAX_MEMORY_SIZE = 10 * 1024 * 1024
DATA_UPLOAD_MAX_NUMBER_FILES = 5000

_TASKS_BACKEND = os.environ.get("GESTURELAB_TASKS_BACKEND", "django_tasks_db.DatabaseBackend")
TASK_QUEUES = ["default", "gpu"]
TASKS = {"default": {"BACKEND": _TASKS_BACKEND, "QUEUES": TASK_QUEUES}}
if _TASKS_BACKEND == "django_tasks_rq.RQBackend":
    # A worker fleet on Redis (requirements-fleet.txt, docs/DEPLOY.md): `manage.py rqworker`.
    INSTALLED_APPS += ["django_rq", "django_tasks_rq"]
    _REDIS_URL = os.environ.get("GESTURELAB_REDIS_URL", "redis://127.0.0.1:6379/0")
    # Training a beat-config run takes hours: no queue-level timeout should kill it.
    RQ_QUEUES = {name: {"URL": _REDIS_URL, "DEFAULT_TIMEOUT": -1} for name in TASK_QUEUES}

# The queue each model-run config goes to (beat runs to GPU workers: GESTURELAB_BEAT_RUN_QUEUE=gpu)
# and the device a worker trains on ("auto": CUDA when the worker's torch sees a GPU).
GESTURELAB_RUN_QUEUES = {
    "tiny": os.environ.get("GESTURELAB_TINY_RUN_QUEUE", "default"),
    "beat": os.environ.get("GESTURELAB_BEAT_RUN_QUEUE", "default"),
    "beat_recipe": os.environ.get("GESTURELAB_BEAT_RUN_QUEUE", "default"),
}
GESTURELAB_TRAIN_DEVICE = os.environ.get("GESTURELAB_TRAIN_DEVICE", "auto")

# seed_demo queues a tiny CaMN run for the demo project (the worker trains it).
GESTURELAB_DEMO_MODEL_RUN = _env_flag("GESTURELAB_DEMO_MODEL_RUN", True)
# ... and a demo Likert study of the demo takes' ground truth and baselines.
GESTURELAB_DEMO_STUDY = _env_flag("GESTURELAB_DEMO_STUDY", True)

# Participant requests per minute: study starts per client address, page and play requests per
# participant (studies/throttle.py has the defaults). A lab whose participants share one address
# (a classroom behind NAT, bench/load.py on 127.0.0.1) raises them.
GESTURELAB_STUDY_THROTTLE = {
    scope: int(value)
    for scope, value in (
        ("start", os.environ.get("GESTURELAB_STUDY_THROTTLE_START")),
        ("participant", os.environ.get("GESTURELAB_STUDY_THROTTLE_PARTICIPANT")),
    )
    if value
}

# Failed log-ins allowed per 15 minutes: per username from one client address, and per client
# address over all usernames (common/login.py).
GESTURELAB_LOGIN_THROTTLE = {
    kind: int(value)
    for kind, value in (
        ("username", os.environ.get("GESTURELAB_LOGIN_FAILURES_PER_USERNAME")),
        ("address", os.environ.get("GESTURELAB_LOGIN_FAILURES_PER_ADDRESS")),
    )
    if value
}

# The cache holds the throttles' counters. Local memory counts per server process; several
# processes or hosts share one Redis (redis://…; needs the `redis` package, docs/DEPLOY.md).
_CACHE_URL = os.environ.get("GESTURELAB_CACHE_URL", "")
if _CACHE_URL and not _CACHE_URL.startswith(("redis://", "rediss://", "unix://")):
    raise ImproperlyConfigured(f"GESTURELAB_CACHE_URL must be a redis:// URL, not {_CACHE_URL!r}")
CACHES = {
    "default": (
        {"BACKEND": "django.core.cache.backends.redis.RedisCache", "LOCATION": _CACHE_URL}
        if _CACHE_URL
        else {"BACKEND": "django.core.cache.backends.locmem.LocMemCache"}
    )
}

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "handlers": {"console": {"class": "logging.StreamHandler"}},
    "root": {"handlers": ["console"], "level": os.environ.get("LOG_LEVEL", "INFO")},
}

# Content-Security-Policy (django-csp): scripts only from this server, plus the inline import
# maps, which carry the request's nonce; wavesurfer.js and swagger-ui set inline styles; audio
# and waveform data may be blob: URLs.
CONTENT_SECURITY_POLICY = {
    "DIRECTIVES": {
        "default-src": [csp_constants.SELF],
        "script-src": [csp_constants.SELF, csp_constants.NONCE],
        "style-src": [csp_constants.SELF, "'unsafe-inline'"],
        "img-src": [csp_constants.SELF, "data:", "blob:"],
        "media-src": [csp_constants.SELF, "blob:"],
        "connect-src": [csp_constants.SELF],
        "worker-src": [csp_constants.SELF, "blob:"],
        "font-src": [csp_constants.SELF, "data:"],
        "object-src": [csp_constants.NONE],
        "base-uri": [csp_constants.SELF],
        "form-action": [csp_constants.SELF],
        "frame-ancestors": [csp_constants.NONE],
    }
}
SECURE_CROSS_ORIGIN_OPENER_POLICY = "same-origin"

SESSION_COOKIE_HTTPONLY = True
CSRF_COOKIE_HTTPONLY = False
X_FRAME_OPTIONS = "DENY"
SECURE_CONTENT_TYPE_NOSNIFF = True
SECURE_REFERRER_POLICY = "same-origin"
if not DEBUG and _env_flag("GESTURELAB_HTTPS", True):
    # Production is served over HTTPS (set GESTURELAB_HTTPS=0 only for local, non-debug runs).
    SESSION_COOKIE_SECURE = CSRF_COOKIE_SECURE = True
    SECURE_SSL_REDIRECT = True
    SECURE_HSTS_SECONDS = int(os.environ.get("GESTURELAB_HSTS_SECONDS", "3600"))
    # The preload directive only allows submitting the host to the browsers' preload list.
    SECURE_HSTS_INCLUDE_SUBDOMAINS = _env_flag("GESTURELAB_HSTS_SUBDOMAINS", True)
    SECURE_HSTS_PRELOAD = _env_flag("GESTURELAB_HSTS_PRELOAD", True)
    if _env_flag("GESTURELAB_BEHIND_PROXY"):
        SECURE_PROXY_SSL_HEADER = ("HTTP_X_FORWARDED_PROTO", "https")
