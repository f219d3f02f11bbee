# The two front-door commands (see README):
#   make repro                  set up the environment and run the whole pipeline on
#                               params.yaml (dvc repro), after printing its plan
#   make repro PROFILE=quick    the same for profiles/quick.yaml, as the DVC experiment
#                               "quick" (dvc exp run -n quick -S ...; also smoke, authors)
#   make test                   set up the same environment and run the test suite
# Both create or reuse $(VENV): torch 2.13.0 (CPU build) first, then taec[dev].

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.taec-installed

.PHONY: setup repro test bench lint plots mutate clean-venv

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	# Pin torch first: an unpinned torch would pull a multi-GB CUDA build.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	# Offline `dvc plots`: vega inlined into .dvc/tmp, set in .dvc/config.local.
	$(BIN)/python -m taec.report.offline template --configure
	@touch $(STAMP)

PROFILE ?=
DVCPATH := PATH="$(abspath $(BIN)):$$PATH"

# Validate, print the plan, run. A profile run leaves its params.yaml and dvc.lock in the
# workspace (dvc exp run does); the plain target first puts params.yaml's back
# (taec.profiles restore: nothing to do unless a profile ran last).
repro: setup
ifeq ($(strip $(PROFILE)),)
	$(DVCPATH) $(BIN)/python -m taec.profiles restore
	$(BIN)/python -m taec.params params.yaml
	$(DVCPATH) $(BIN)/python -m taec.plan
	$(DVCPATH) $(BIN)/dvc repro
else
	$(BIN)/python -m taec.profiles check $(PROFILE)
	$(DVCPATH) $(BIN)/python -m taec.plan --profile $(PROFILE)
	$(DVCPATH) $(BIN)/python -m taec.profiles run $(PROFILE) --dvc $(abspath $(BIN))/dvc
endif

test: setup   # one worker per core; a module (and its module-scoped fixtures) stays on one worker
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -n auto --dist loadscope

bench: setup
	$(BIN)/python benchmarks/lattice.py

plots: setup   # every dvc plot (Fig. 7, Fig. 10, ...) as offline HTML in dvc_plots/
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/dvc plots show

mutate: setup   # mutation testing (issue 20; [tool.mutmut] in pyproject.toml): slow, by hand
	$(BIN)/python -m pip install --quiet 'mutmut==3.10.0'
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/mutmut run --max-children 2 || true
	$(BIN)/python scripts/mutation_report.py

lint: setup   # ruff everywhere; mypy on the library and the stages (tests: not yet clean)
	$(BIN)/ruff check taec stages tests benchmarks
	$(BIN)/mypy taec stages

clean-venv:
	rm -rf $(VENV)
