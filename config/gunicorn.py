"""gunicorn settings for a lab deployment: `gunicorn -c config/gunicorn.py config.wsgi`.

Every value can be changed from the environment (GUNICORN_BIND, GUNICORN_WORKERS,
GUNICORN_THREADS, GUNICORN_TIMEOUT) or overridden on the command line.
"""

import multiprocessing
import os

bind = os.environ.get("GUNICORN_BIND", "127.0.0.1:8000")
# Threads per process serve the many small autosave and participant requests; a few processes
# use the cores. The default suits a 2-8 core host in front of PostgreSQL.
workers = int(os.environ.get("GUNICORN_WORKERS", min(2 * multiprocessing.cpu_count(), 8)))
threads = int(os.environ.get("GUNICORN_THREADS", 4))
worker_class = "gthread"
# Load Django and the URLconf once, before forking: the first request of each worker does not
# pay for importing the app (2.2 s vs 0.9 s for the tool's first render, docs/BENCHMARKS.md).
preload_app = True
timeout = int(os.environ.get("GUNICORN_TIMEOUT", 60))
graceful_timeout = 30
keepalive = 5
# Behind a reverse proxy (GESTURELAB_BEHIND_PROXY=1): trust its X-Forwarded-* headers.
forwarded_allow_ips = os.environ.get("GUNICORN_FORWARDED_ALLOW_IPS", "127.0.0.1")
accesslog = os.environ.get("GUNICORN_ACCESS_LOG", "-")
errorlog = "-"
