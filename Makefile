# droneroute: `make run` starts the service, `make test` runs lint and the whole suite.
HOST ?= 127.0.0.1
PORT ?= 8000
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-fast lint bench openapi clean image image-test

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

# Reinstall whenever pyproject.toml changes, so a stale venv never hides a missing dependency.
# Routing's numba kernels (routing.kernels) are compiled at install into numba's on-disk
# cache, so the first `make run` (and the first plan of any worker) loads them instead of
# compiling.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e '.[test]'
	$(BIN)/python -c "from routing.kernels import compile_kernels; compile_kernels()"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	@echo "droneroute: serving on http://$(HOST):$(PORT) (docs /docs); /healthz answers within seconds (once the workers' fork server has loaded the solver stack)," \
	      "/readyz turns 200 when the workers are warm (the log says 'workers warm')"
	$(BIN)/droneroute serve --host $(HOST) --port $(PORT)

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

# Everything but the cases marked slow: the quick loop while developing.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# Every benchmark, each printing JSON lines {"name", "value", "unit"}. QUICK=1 for a smoke run.
BENCH_FLAGS := $(if $(QUICK),--quick,)
bench: $(STAMP)
	@$(BIN)/python bench/energy.py
	@$(BIN)/python bench/routing.py $(BENCH_FLAGS)
	@$(BIN)/python bench/peers.py $(BENCH_FLAGS)
	@$(BIN)/python bench/http.py $(BENCH_FLAGS)
	@$(BIN)/python bench/batch.py $(BENCH_FLAGS)

# The container image (docker/Dockerfile) and its PostgreSQL image, built with podman on a
# local Debian base (debootstrap, made once and cached); BASE=python:3.11-slim-bookworm
# where a registry is reachable. Needs root (podman from Debian's packages if missing).
image:
	docker/image.sh

# Start the image and check it (health, readiness, optimum, plan, plan job), then the
# API + worker + PostgreSQL stack with a plan job on PostgreSQL (docker/image-test.sh).
image-test: image
	docker/image-test.sh

openapi: $(STAMP)
	$(BIN)/droneroute openapi > openapi.json

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
