# The Makefile is the dependency graph: data/ + chapters/ + pipeline/ -> reports/.
# The first target that needs Python creates .venv and installs the pinned packages.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LIB    := $(wildcard pipeline/*.py pipeline/*/*.py)

CHAPTERS := chapter4 chapter5 chapter6 chapter7

.PHONY: all $(CHAPTERS) test golden clean browser-check recording-check notebooks bench study physics physics-search sweep sweep-bench

EXAMPLE := reports/studies/two_points/report.html
# ANDES, the peer simulator of the cross-checks (tests and the physics study); defined
# before `all` names it (a variable defined later is empty there).
PEERS := $(VENV)/.peers

# One process: imports once, runs every out-of-date stage (chapters, the example study,
# physics; inputs as in the rules below) two at a time, then the index.
all: $(STAMP) $(PEERS)
	$(PY) -m pipeline all

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test]'
	$(VENV)/bin/rerun analytics disable >/dev/null  # the rerun CLI must never phone home
	touch $@

$(PEERS): $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test,peers]'
	touch $@

$(CHAPTERS): %: reports/%/report.html

# One rule for every chapter: its script, its model and printed-value files, the library.
reports/%/report.html: $(STAMP) $(LIB) chapters/%.py data/models/%.toml data/thesis/%.toml \
		data/thesis/claims.toml
	@printf '[%s/%s] %s\n' "$$(echo $(CHAPTERS) | tr ' ' '\n' | grep -n '^$*$$' | cut -d: -f1)" \
		"$(words $(CHAPTERS))" "$*"
	$(PY) -m pipeline $*

reports/index.html: $(STAMP) $(LIB) chapters/index.py $(CHAPTERS:%=reports/%/report.html)
	@echo "[index] reports/conclusions/claims.csv, reports/index.html"
	$(PY) -m pipeline conclusions
	$(PY) -m pipeline index

# The tests (tests/test_layout.py checks the layout's import contract too).
test: $(STAMP) $(PEERS)
	$(PY) -m pytest -q

# Refresh the committed golden tables from a fresh run (review the diff before committing).
golden: $(CHAPTERS)
	for c in $(CHAPTERS); do mkdir -p tests/golden/$$c && \
		cp reports/$$c/comparison.csv reports/$$c/claims.csv reports/$$c/tables/*.csv \
		tests/golden/$$c/; done

# Each chapter as an executed notebook (jupytext), for people who work in Jupyter.
# Their outputs go to notebooks/reports/ (PIPELINE_REPORTS), never into reports/.
notebooks: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[notebooks]'
	mkdir -p notebooks
	for c in $(CHAPTERS); do cp chapters/$$c.py notebooks/ && \
		PIPELINE_REPORTS=$(CURDIR)/notebooks/reports $(VENV)/bin/jupytext --to ipynb --execute \
		notebooks/$$c.py && rm notebooks/$$c.py; done
	$(PY) tests/notebook_check.py $(CHAPTERS:%=notebooks/%.ipynb)

# Open the reports in headless Chromium (Debian's `chromium`): screenshot, images, tables.
browser-check: reports/index.html $(EXAMPLE) reports/physics/report.html
	$(PY) tests/browser_check.py reports/index.html $(CHAPTERS:%=reports/%/report.html) \
		$(EXAMPLE) reports/physics/report.html

# Open every recording in the rerun web viewer (headless Chromium, 10-30 s each): fails on
# a blank or error-showing viewer, or a recording that takes over 5 s to appear once the
# viewer has started; the screenshots go to reports/screenshots/.
recording-check: reports/index.html $(EXAMPLE) reports/physics/report.html
	$(PY) tests/rerun_check.py $(foreach c,$(CHAPTERS),reports/$(c)/$(c).rrd) \
		reports/studies/two_points/two_points.rrd reports/physics/physics.rrd

# From machine data to the models, and the designs through a fault (about a minute).
physics: reports/physics/report.html
reports/physics/report.html: $(STAMP) $(PEERS) $(LIB) chapters/physics.py data/physics/plants.toml \
		data/physics/fit_search.toml data/models/chapter4.toml data/models/chapter6.toml
	@echo "[physics] reports/physics"
	$(PY) -m pipeline physics

# The column-assignment search of the physics report's fits (384 assignments per print, a
# few minutes): a research result stored as data/physics/fit_search.toml, which the physics
# stage rebuilds and checks. Rerun after changing the fit code or the printed models.
physics-search: $(STAMP)
	$(PY) -m pipeline.replication.physics_fits

# A study on your own system (a study file: schema in data/README.md); the example is part
# of `make all`.
STUDY ?= data/studies/two_points.toml
study: $(STAMP)
	$(PY) -m pipeline study $(STUDY)

$(EXAMPLE): $(STAMP) $(LIB) data/studies/two_points.toml
	@echo "[study] data/studies/two_points.toml"
	$(PY) -m pipeline study data/studies/two_points.toml

# A sweep on Dask (a LocalCluster on this machine's cores; SCHEDULER=tcp://host:8786 for an
# existing cluster). The default grid takes about 20 s here.
SWEEP ?= data/sweeps/default.toml
sweep: $(STAMP)
	$(PY) -m pipeline sweep $(SWEEP) $(if $(SCHEDULER),--scheduler $(SCHEDULER))

# Sweep scale: tasks per second in a plain loop and on 1 and 2 Dask workers.
sweep-bench: $(STAMP)
	$(PY) bench/sweep_benchmark.py

# Simulator benchmark (a script, never a timed test).
# The simulator against the best solve_ivp set-up per case (about 20 min: the search).
bench: $(STAMP)
	$(PY) bench/benchmark.py

clean:
	rm -rf reports/chapter* reports/.chapter* reports/studies reports/physics reports/sweeps reports/index.html reports/README.md notebooks/
