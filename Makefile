# Two commands are the whole set-up: `make test` and `make reproduce` create .venv and install the pinned
# dependencies (pyproject.toml) whenever they are missing or older than pyproject.toml.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: install test test-all reproduce clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e .
	@touch $(STAMP)

test: $(STAMP)  ## the default suite (under 10 minutes on 2 cores)
	$(PY) -m pytest

test-all: $(STAMP)  ## including tests marked slow
	$(PY) -m pytest -m "not bench"

reproduce: $(STAMP)  ## the task's reference numbers: reachability and the scripted IK ceiling
	$(PY) -m envs.report --out results/reference/env_report.json

clean:
	rm -rf $(VENV) .pytest_cache
