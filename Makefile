# stormbo: `make demo` sets up and runs the main job; `make test` sets up and runs the fast tests,
# `make test-all` every test (CI; tests/conftest.py says which are slow).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup demo test test-all bench results docs

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# setuptools says "Editable installation" (an information-only UserWarning) for our flat layout
	PYTHONWARNINGS=ignore::UserWarning $(PY) -m pip install -q -e ".[test]"
	# the hebo peer: HEBO's metadata pins an old numpy; it runs on ours (see pyproject's peers extra)
	$(PY) -m pip install -q --no-deps "hebo==0.3.6"
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(VENV)/bin/stormbo compare gamma --optimizers bo,ga,random --seeds 3 --budget 30 --out demo
	$(VENV)/bin/stormbo simulate gamma --actions 0.34,1,0.21,0.2 --plot demo/gamma.png

# extra pytest options, e.g. `make test-all PYTEST_ARGS=--durations=25` (.ci/run)
PYTEST_ARGS ?=

# the fast tier: every module and every public behaviour on short simulations, in minutes;
# one pytest process a core (pytest-xdist)
test: setup
	$(PY) -m pytest -ra -n auto -m "not slow" $(PYTEST_ARGS) tests

# everything: the fast tier and the slow one (whole networks against pystorms, Dask processes,
# the notebooks, the peer optimizers' whole checks)
test-all: setup
	$(PY) -m pytest -ra -n auto $(PYTEST_ARGS) tests

bench: setup
	$(PY) benchmarks/envs.py

# docs/results.md: the full tables, every optimizer of the registry; each experiment keeps its runs in one
# table (results/*/evaluations.csv.gz, runs.json): finished runs are read back, unfinished ones resume
ALL_OPTIMIZERS := bo,ga,ga-paper,random,tpe,optuna-gp,cmaes,ax,hebo,smac
# epsilon's 30 seeds: BO, the paper's GA (the paper's pair) and the strongest peer of its 10-seed table;
# results/heldout/: the same comparisons on seeds from 1000 on, which no A/B of BO's defaults used
EPSILON_30 := bo,ga-paper,hebo
results: setup
	$(VENV)/bin/stormbo compare gamma --optimizers $(ALL_OPTIMIZERS) --seeds 30 --budget 30 --out results/gamma
	$(VENV)/bin/stormbo compare epsilon --optimizers $(ALL_OPTIMIZERS) --seeds 10 --budget 30 --out results/epsilon
	$(VENV)/bin/stormbo compare epsilon --optimizers $(EPSILON_30) --seeds 30 --budget 30 --out results/epsilon
	$(VENV)/bin/stormbo compare gamma --optimizers $(ALL_OPTIMIZERS) --seeds 1000-1029 --budget 30 --out results/heldout/gamma
	$(VENV)/bin/stormbo compare epsilon --optimizers $(EPSILON_30) --seeds 1000-1009 --budget 30 --out results/heldout/epsilon
	$(VENV)/bin/stormbo uq --out results/uq
	$(PY) benchmarks/control.py --out results/control
	$(PY) -m stormbo.experiments.risk theta
	$(PY) -m stormbo.experiments.risk gamma
	$(PY) benchmarks/results.py results/gamma results/epsilon results/heldout/gamma results/heldout/epsilon results/uq results/control results/risk > docs/results.md

# the documentation (docs/): Sphinx with MyST, the API reference from the docstrings; warnings are errors
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(PY) -c "import sphinx, myst_parser" 2>/dev/null || PYTHONWARNINGS=ignore::UserWarning $(PY) -m pip install -q -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	rm -rf docs/api  # generated from the package: stale pages of removed modules go
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs docs/_build/html
