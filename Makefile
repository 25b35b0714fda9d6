# Two commands are the whole set-up: `make test` and `make reproduce` create .venv and install the pinned
# dependencies (pyproject.toml, with the `peers` and `calibration` extras the tests cover) whenever they are missing or older than it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PROFILE ?= quick
JOBS ?= 2
STACK ?= 3
SEEDS ?=
ALGOS ?= all
CHECK_ROOT := build/check
# One BLAS/OpenMP thread per process: the harness runs one torch thread per trial (see REFERENCES: oversubscription).
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: help install lint test test-all bench reproduce tables studies tune tuning enter figures animations check baseline clean

help:  ## this list
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:[^#]*## /\t/' | expand -t 12

install: $(STAMP)  ## the pinned environment in .venv (every other target does this first)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e ".[peers,calibration]"
	@touch $(STAMP)

lint: $(STAMP)  ## ruff: the lint rules and the formatter (pyproject.toml), checked, nothing rewritten
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

test: lint  ## lint, then the default suite (about 14 minutes on 2 quiet cores, Intel Xeon AVX-512, 2026-12-22)
	$(PY) -m pytest

test-all: $(STAMP)  ## including the tests marked slow
	$(PY) -m pytest -m "not bench"

BENCH_OUT := results/bench/$(shell date +%Y-%m-%d)-$(shell hostname)
bench: $(STAMP)  ## speed benchmarks (pytest-benchmark) -> results/bench/<date>-<host>.json and .md
	@mkdir -p results/bench
	$(PY) -m pytest tests/bench -m bench -p no:cacheprovider --benchmark-json=$(BENCH_OUT).json
	$(PY) -m harness.analysis.bench $(BENCH_OUT).json > $(BENCH_OUT).md
	@cat $(BENCH_OUT).md

ROOT ?=
ROOT_ARG := $(if $(ROOT),--root $(ROOT))
comma := ,
LEARNERS ?= $(foreach algo,$(subst $(comma), ,$(ALGOS)),$(if $(findstring :,$(algo)),$(algo)))
LEARNER_ARGS := $(foreach learner,$(LEARNERS),--learner $(learner))
MACHINE_OUT := $(if $(ROOT),$(ROOT),build/reproduce)
YES ?=
YES_ARG := $(if $(YES),--yes)
NOT_CONVERGED := profile $(PROFILE) trains fewer episodes than the paper's 20,000: it does not test the paper's converged claims; the answer is README.md's first screen (the paper's budget, default and tuned)
reproduce: $(STAMP)  ## PROFILE=smoke|quick|paper JOBS=2 STACK=3 [SEEDS=0-4] [ALGOS=all] [ROOT=dir] [LEARNERS=pkg.mod:factory] [YES=1]: print the plan and its estimate, run or resume the sweep (a plan over 2 core-hours stops and asks for YES=1), then tables and figures; changes no committed file (with ROOT: a store of its own)
	$(PY) -m harness run --profile $(PROFILE) --algos $(ALGOS) --jobs $(JOBS) --stack $(STACK) $(if $(SEEDS),--seeds $(SEEDS)) $(ROOT_ARG) $(YES_ARG)
	$(PY) -m harness env-report --out $(MACHINE_OUT)/env_report.json
	$(PY) -m harness aggregate --profile $(PROFILE) $(ROOT_ARG)
	$(PY) -m harness tolerance --profile $(PROFILE) $(ROOT_ARG) $(LEARNER_ARGS) --out $(MACHINE_OUT)/tables
	$(PY) -m harness report --profile $(PROFILE) $(if $(ROOT),--tables $(ROOT)/tables --out $(ROOT) --root $(ROOT))
	$(PY) -m harness figures --profile $(PROFILE) $(ROOT_ARG) --out $(MACHINE_OUT)/figures
	$(PY) -m harness scenes --out $(MACHINE_OUT)/figures
	@echo; cat $(if $(ROOT),$(ROOT)/tables,results/tables)/$(PROFILE)_headline.md
	@echo; echo "What depends on this machine's CPU kind (the env report's wall time, the tolerance table, figures) is in $(MACHINE_OUT)/."
	@$(if $(filter paper,$(PROFILE)),true,echo "$(NOT_CONVERGED).")

tables: $(STAMP)  ## results/tables/<PROFILE>_*.csv and .md from the results store, and the generated sections of the docs [ROOT=dir: <dir>/tables] [LEARNERS=pkg.mod:factory: outside learners whose policies may be rolled out]
	$(PY) -m harness verify --profile $(PROFILE) $(ROOT_ARG)
	$(PY) -m harness aggregate --profile $(PROFILE) $(ROOT_ARG)
	$(PY) -m harness tolerance --profile $(PROFILE) $(ROOT_ARG) $(LEARNER_ARGS)
	$(PY) -m harness report --profile $(PROFILE) $(if $(ROOT),--tables $(ROOT)/tables --out $(ROOT) --root $(ROOT))

STUDY_SEEDS ?= 0-2
studies: $(STAMP)  ## ablations on quick, the schedule and sensitivity variants (configs/quick_*.toml); their tables and doc sections
	$(PY) -m harness run --profile quick --algos ablations --jobs $(JOBS)
	$(PY) -m harness run --profile quick_maddpg_schedule --algos all --seeds $(STUDY_SEEDS) --jobs $(JOBS)
	$(PY) -m harness run --profile quick_reward_equal --algos cd_maddpg,ddpg_single --seeds $(STUDY_SEEDS) --jobs $(JOBS)
	$(PY) -m harness run --profile quick_episode50 --algos cd_maddpg,ddpg_single --seeds $(STUDY_SEEDS) --jobs $(JOBS)
	$(PY) -m harness aggregate --profile quick
	$(PY) -m harness sensitivity
	$(PY) -m harness report --profile quick

TUNE_ALGOS ?= ddpg_single,ddpg,maddpg,cd_maddpg
tune: $(STAMP)  ## TUNE_ALGOS=a,b: run or resume the pre-registered tuning study (harness/protocol.py), one trial at a time
	$(PY) -m harness tune --algos $(TUNE_ALGOS)
	$(PY) -m harness tuning
	$(PY) -m harness read --all
	$(PY) -m harness report --profile paper

tuning: $(STAMP)  ## the tuning study as data (results/tables/tuning_*.csv, figures/tuning_search), its section in paper_repro.md and, once complete, the paper_tuned reading
	$(PY) -m harness tuning
	$(PY) -m harness read --all
	$(PY) -m harness report --profile paper

ENTRANT ?= cd_maddpg
SPACE ?= spaces/$(ENTRANT).toml
STAGE ?= all
enter: $(STAMP)  ## ENTRANT=id|package.module:factory SPACE=file STAGE=search|reading|all [YES=1]: one entrant through the paper-budget protocol (resumes)
	$(PY) -m harness enter $(ENTRANT) --space $(SPACE) --stage $(STAGE) $(if $(YES),--yes)

figures: $(STAMP)  ## figures/<PROFILE>_fig5..9 and the tolerance figure (from files), and the scene figures 3-4 (rendered), PNG and PDF
	$(PY) -m harness figures --profile $(PROFILE)
	$(PY) -m harness scenes

animations: $(STAMP)  ## figures/animations/<PROFILE>_<algo>.gif (each learner's median seed, rendered) and the README section
	$(PY) -m harness animations --profile $(PROFILE) $(LEARNER_ARGS)
	$(PY) -m harness report --profile $(PROFILE)

check: $(STAMP)  ## train the smoke profile afresh and compare with results/baselines/smoke.json
	rm -rf $(CHECK_ROOT)
	$(PY) -m harness run --profile smoke --algos all --jobs $(JOBS) --root $(CHECK_ROOT) --no-progress
	$(PY) -m harness check --profile smoke --root $(CHECK_ROOT)

baseline: $(STAMP)  ## regenerate results/baselines/smoke.json: one entry per CPU kind, from that kind's committed smoke results
	$(PY) -m harness check --profile smoke --write-baseline
	for root in results/reference/check_runs/*; do $(PY) -m harness check --profile smoke --write-baseline --root $$root; done

clean:
	rm -rf $(VENV) .pytest_cache build
