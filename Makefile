# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Both create .venv when it is missing, install the package with the pinned versions, and are
# quick when everything is already in place. The demo needs the package alone; the tests add the
# dev and Ray extras.

VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
DEMO_STAMP := $(VENV)/.demo-stamp
SOURCES := sharp_mj tasks replay robots_xml tools tests
export OMP_NUM_THREADS ?= 1
export MUJOCO_GL ?= egl
export PYTHONHASHSEED := 0

.PHONY: install demo test lint typecheck unit bench clean

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[dev,ray]"
	@touch $(STAMP)

$(DEMO_STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e .
	@touch $(DEMO_STAMP)

install: $(STAMP)

# SHARP on map S1, task 0, with the Husky and the shipped predictor weights: learns (or reuses,
# from runs/library) the options of the plan, executes the composed policy 20 times under control
# noise, writes runs/demo/solve.json and the recordings (.rrd, .mcap) under runs/recordings.
demo: $(DEMO_STAMP)
	$(VENV)/bin/sharp demo --out runs

lint: $(STAMP)
	$(VENV)/bin/ruff check $(SOURCES)
	$(VENV)/bin/ruff format --check $(SOURCES)

# mypy sees the package as installed: sharp_mj/ with tasks/, replay/ and robots_xml/ mounted
# inside it as sharp_mj.tasks, sharp_mj.replay and sharp_mj.robots_xml.
TYPECHECK_DIR := build/typecheck
typecheck: $(STAMP)
	@rm -rf $(TYPECHECK_DIR) && mkdir -p $(TYPECHECK_DIR)/sharp_mj
	@for f in sharp_mj/*; do ln -s "$(CURDIR)/$$f" $(TYPECHECK_DIR)/sharp_mj/; done
	@ln -s "$(CURDIR)/tasks" $(TYPECHECK_DIR)/sharp_mj/tasks
	@ln -s "$(CURDIR)/replay" $(TYPECHECK_DIR)/sharp_mj/replay
	@ln -s "$(CURDIR)/robots_xml" $(TYPECHECK_DIR)/sharp_mj/robots_xml
	cd $(TYPECHECK_DIR) && $(CURDIR)/$(VENV)/bin/mypy --config-file $(CURDIR)/pyproject.toml -p sharp_mj

unit: $(STAMP)
	$(PY) -m pytest -q -n 2 -m "not slow"

test: lint typecheck unit

bench: $(STAMP)
	$(PY) tools/bench_suite.py
	$(PY) tools/bench_robots.py
	$(PY) tools/bench_maps.py --env s1 --env l1
	$(PY) tools/bench_throughput.py run

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
