# GestureLab: `make run` (install, migrate, demo data, server + task worker) and `make test`.
PYTHON ?= python3.11
# Test processes (pytest-xdist): one per core; PYTEST_WORKERS=0 runs the tests in this process.
PYTEST_WORKERS ?= auto
VENV := .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
# make run is local development: debug on unless the caller says otherwise.
DEV_ENV := DJANGO_DEBUG=$${DJANGO_DEBUG:-1}

.PHONY: run test test-fast deps test-deps migrate seed worker server bench lint format clean

$(VENV)/.app-installed: requirements.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "Python 3.11 is needed ($(PYTHON) not found)"; exit 1; }
	[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	touch $@

$(VENV)/.test-installed: $(VENV)/.app-installed requirements-test.txt requirements-fleet.txt
	$(PY) -m pip install -q -r requirements-test.txt
	touch $@

node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error
	touch $@

deps: $(VENV)/.app-installed node_modules/.installed

test-deps: $(VENV)/.test-installed node_modules/.installed
	scripts/install-system-packages.sh chromium redis-server

migrate: deps
	mkdir -p var/static
	$(DEV_ENV) $(PY) manage.py migrate --no-input -v 0

seed: migrate
	$(DEV_ENV) $(PY) manage.py seed_demo

# The worker runs in the background for as long as the server does.
run: seed
	@echo "Starting the task worker and the server on http://$(HOST):$(PORT)/ (Ctrl-C stops both)"
	@$(DEV_ENV) $(PY) manage.py db_worker --queue-name '*' & worker=$$!; \
	trap 'kill $$worker 2>/dev/null' EXIT INT TERM; \
	$(DEV_ENV) $(PY) manage.py runserver --noreload $(HOST):$(PORT)

worker: migrate
	$(DEV_ENV) $(PY) manage.py db_worker --queue-name '*'

test: test-deps
	$(VENV)/bin/pytest -n $(PYTEST_WORKERS) $(PYTEST_ARGS)

# Everything but the browser and the slow tests; needs no Chromium.
test-fast: $(VENV)/.test-installed node_modules/.installed
	$(VENV)/bin/pytest -n $(PYTEST_WORKERS) -m "not browser and not slow" $(PYTEST_ARGS)

bench: deps
	$(PY) bench/bvh_read.py

lint: test-deps
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	# Types of the services and selectors (pyproject [tool.mypy]); the settings load in debug
	# mode only so that no SECRET_KEY is needed to read the models.
	DJANGO_DEBUG=1 $(VENV)/bin/mypy
	$(VENV)/bin/lint-imports
	npm run --silent lint:js
	npm run --silent types:js

format: test-deps
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .
	npm run --silent format:js

clean:
	rm -rf $(VENV) node_modules var/static
