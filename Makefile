# cmpbench — the two commands for a fresh machine are `make bench` and `make test`;
# both install what they need first (a virtual environment in .venv with pinned packages).
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
THREADS ?= 2
JOBS   ?= 1
# Test workers (pytest-xdist, one test file per worker at a time: its module fixtures are built once).
TEST_JOBS ?= 2

.PHONY: install test smoke bench bench-all publish publish-suite report paper-pdf perf train docs clean

install: $(STAMP)

$(STAMP): requirements.lock pyproject.toml scripts/system-deps.sh
	bash scripts/system-deps.sh
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.lock
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

test: install
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile

smoke: install
	$(PY) -m cmpbench run cmpbench/suites/smoke.yaml --out results/smoke --resume
	$(PY) -m cmpbench report results/smoke

# `make bench` plans into build/paper (resumable: kill it and run it again), then replaces
# results/paper/ with the finished runs, report, figures and Planner Arena database. The
# stored paths (paths.jsonl, ~20 MB) stay in build/paper: `cmpbench validate build/paper`.
BENCH_DIR ?= build/paper
bench: install
	$(PY) -m cmpbench run cmpbench/suites/paper.yaml --out $(BENCH_DIR) --resume --jobs $(JOBS)
	$(MAKE) --no-print-directory publish

publish:
	$(MAKE) --no-print-directory publish-suite SUITE=paper FROM=$(BENCH_DIR)
	$(PY) scripts/readme_tables.py

# `make bench-all`: every shipped suite (cmpbench/suites/*.yaml but the installation check
# `smoke`), each planned into build/<suite> (resumable) and published under results/<suite>/:
# the paper suite by `make publish`, any other by `make publish-suite SUITE=<name>` (its
# report with --html, runs.csv, manifest.json, the paths archive).
SUITES ?= $(filter-out smoke,$(basename $(notdir $(wildcard cmpbench/suites/*.yaml))))
bench-all: install
	@for s in $(SUITES); do \
	  $(PY) -m cmpbench run $$s --out build/$$s --resume --jobs $(JOBS) || exit 1; \
	  if [ $$s = paper ]; then $(MAKE) --no-print-directory publish BENCH_DIR=build/paper || exit 1; \
	  else $(MAKE) --no-print-directory publish-suite SUITE=$$s || exit 1; fi; \
	done

# One recipe publishes every suite: build/<suite> (or FROM=dir) -> results/<suite>/ with its
# report (the paper suite's adds the paper comparison), runs, manifest and paths archive. The
# Planner Arena database is derived from runs.csv and not committed: `cmpbench export results/<suite>`.
SUITE ?= paper
FROM  ?= build/$(SUITE)
publish-suite:
	$(PY) -m cmpbench report $(FROM) $(if $(filter paper,$(SUITE)),--paper) --html
	rm -rf results/$(SUITE) && mkdir -p results/$(SUITE)
	cp -r $(addprefix $(FROM)/,runs.csv manifest.json report) results/$(SUITE)/
	$(PY) -m cmpbench.rescore archive $(FROM) results/$(SUITE)/paths

report: install
	$(PY) -m cmpbench report results/paper --paper

# One PDF of every LaTeX table in $(REPORT_DIR)/report (needs pdflatex: TeX Live's
# texlive-latex-base and texlive-latex-recommended) -> $(REPORT_DIR)/report/tables.pdf.
REPORT_DIR ?= results/paper
paper-pdf: install
	$(PY) -m cmpbench.report.latex $(REPORT_DIR)

# The documentation (docs/ and the API reference from the docstrings) -> build/site/; --strict
# makes every warning an error (tests/test_docs.py builds it the same way).
docs: install
	$(VENV)/bin/mkdocs build --strict --quiet --site-dir build/site

# Throughput and overhead benchmarks (timings: ratios within one run; see each script's docstring).
PERF_SCRIPTS ?= harness_overhead bunny_distance ur5e_clearance ompl_profile
perf: install
	@for s in $(PERF_SCRIPTS); do echo "== benchmarks/$$s.py"; $(PY) benchmarks/$$s.py || exit 1; done

# Retrain every committed checkpoint (minutes per scenario on a 2-core CPU).
POINT_SCENARIOS := bunny-v1 geometric-v1 geometric-obstacles-v1
ARM_SCENARIOS   := cup-v1 door-v1
train: install
	$(PY) -m cmpbench train cntfields $(foreach s,$(POINT_SCENARIOS) $(ARM_SCENARIOS) sphere-v1,--scenario $(s))
	$(PY) -m cmpbench train pntfields --scenario bunny-v1 --scenario sphere-v1
	$(PY) -m cmpbench train compnetx $(foreach s,geometric-v1 geometric-obstacles-v1 $(ARM_SCENARIOS),--scenario $(s))

clean:
	rm -rf results/smoke build
