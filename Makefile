# cmpbench — the two commands for a fresh machine are `make bench` and `make test`;
# both install what they need first (a virtual environment in .venv with pinned packages).
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
THREADS ?= 2
JOBS   ?= 1

.PHONY: install test smoke bench report perf train clean

install: $(STAMP)

$(STAMP): requirements.lock pyproject.toml scripts/system-deps.sh
	bash scripts/system-deps.sh
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.lock
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

test: install
	$(PY) -m pytest -q

smoke: install
	$(PY) -m cmpbench run cmpbench/suites/smoke.yaml --out results/smoke --resume
	$(PY) -m cmpbench report results/smoke

bench: install
	$(PY) -m cmpbench run cmpbench/suites/paper.yaml --out results/paper --resume --jobs $(JOBS)
	$(PY) -m cmpbench report results/paper --paper

report: install
	$(PY) -m cmpbench report results/paper --paper

perf: install
	$(PY) -m cmpbench.perf --threads $(THREADS)

train: install
	$(PY) -m cmpbench train all

clean:
	rm -rf results/smoke
