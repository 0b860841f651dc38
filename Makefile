# wheelflat_ros: set-up, run and test.
#
# `make run` and `make test` are all that a fresh machine needs: both first
# create .venv (CPython 3.12, found on PATH or through pyenv, see
# tools/find_python.sh) with everything in requirements.txt, then install the
# package itself into it in editable mode.

SHELL := /bin/bash

VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.wheelflat_ros-installed
# The Foxglove WebSocket client of test/test_view.py (npm packages, pinned by its lock file).
NPM_CLIENT := test/foxglove_client
NPM_STAMP := $(NPM_CLIENT)/node_modules/.wheelflat_ros-installed
COLCON_WS := build-colcon

.PHONY: help venv run paper test test-quick bench bench-node benchmark params colcon clean distclean

help:
	@echo 'make run         set up .venv if needed, start the node track_sim with the defaults (Ctrl-C stops)'
	@echo 'make paper       run the paper case offline into results/paper and print its summary'
	@echo 'make test        set up .venv if needed, run every test (slow ones included)'
	@echo 'make test-quick  the tests without the slow paper-length runs'
	@echo 'make bench       time the solver (wheelflat-sim bench)'
	@echo 'make bench-node  time the ROS node (tools/bench_node.py)'
	@echo 'make benchmark   the detector benchmark: the standard dataset (about an hour), the baselines scored, docs/BENCHMARK.md'"'"'s tables'
	@echo 'make params      regenerate config/params.yaml and docs/PARAMETERS.md from the schema'
	@echo 'make colcon      colcon-build the package into $(COLCON_WS)/ (manual check)'
	@echo 'make clean       remove build outputs and caches; make distclean also .venv, results'

venv: $(STAMP) $(NPM_STAMP)

# Re-runs when the pins or the packaging change.  A .venv that is not
# Python 3.12 is replaced.  The editable install keeps the sources (and
# numba's on-disk cache in their __pycache__) in this tree, so the tests,
# the commands and numba all see the same files.  The last step compiles the
# solver's kernels into that cache once, so that the node starts at once.
$(STAMP): requirements.txt setup.py setup.cfg
	@if ! { [ -x $(PY) ] && $(PY) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; }; then \
	    py="$$(bash tools/find_python.sh)" || exit 1; \
	    rm -rf $(VENV); \
	    echo "creating $(VENV) with $$py"; \
	    "$$py" -m venv $(VENV) || exit 1; \
	fi
	$(PY) -m pip install -r requirements.txt
	$(PY) -m pip install --no-deps --no-build-isolation -e .
	$(PY) -m wheelflat_ros.solver.precompile
	@touch $@

# npm ci installs exactly the lock file's versions.  Without npm, or with the
# registry out of reach, the set-up goes on and test/test_view.py says why it
# skips its client tests (it tries npm ci itself first).
$(NPM_STAMP): $(NPM_CLIENT)/package.json $(NPM_CLIENT)/package-lock.json
	@if command -v npm >/dev/null 2>&1; then \
	    if npm ci --prefix $(NPM_CLIENT) --no-audit --no-fund; then touch $@; \
	    else echo "warning: npm ci in $(NPM_CLIENT) failed: test/test_view.py will retry it"; fi; \
	else \
	    echo "warning: no npm on PATH: test/test_view.py skips its Foxglove client tests"; \
	fi

run: venv
	$(VENV)/bin/track_sim --ros-args --params-file config/params.yaml

paper: venv
	$(VENV)/bin/wheelflat-sim run --out results/paper

# Two pytest-xdist workers (the machines have two cores); a file's tests
# stay in one worker, so that its module fixtures are built once.
PYTEST := $(PY) -m pytest -q -n 2 --dist loadfile

test: venv
	$(PYTEST)

test-quick: venv
	$(PYTEST) -m "not slow"

bench: venv
	$(VENV)/bin/wheelflat-sim bench

bench-node: venv
	$(PY) tools/bench_node.py

# The detector benchmark (docs/BENCHMARK.md): the standard dataset (resumes
# if interrupted), each baseline's detections and score, the doc's tables.
BENCHMARK_DIR := results/benchmark
benchmark: venv
	$(VENV)/bin/wheelflat-sim dataset --preset standard --out $(BENCHMARK_DIR)
	for d in wild wild-inertia accel-outlier; do \
	  $(VENV)/bin/wheelflat-sim detect $(BENCHMARK_DIR) --detector $$d \
	    --out $(BENCHMARK_DIR)/detections-$$d.csv && \
	  $(VENV)/bin/wheelflat-sim score $(BENCHMARK_DIR) $(BENCHMARK_DIR)/detections-$$d.csv \
	    --out $(BENCHMARK_DIR)/scores/$$d $$( [ $$d = wild ] && echo --thresholds ) || exit 1; \
	done
	$(PY) tools/benchmark_report.py $(BENCHMARK_DIR)

params: venv
	$(PY) -c 'from wheelflat_ros import schema; print(schema.to_yaml(project=True), end="")' > config/params.yaml.tmp
	mv config/params.yaml.tmp config/params.yaml
	$(PY) tools/sync_docs.py

colcon: venv
	$(PY) tools/colcon_build.py $(COLCON_WS)

clean:
	rm -rf build install log $(COLCON_WS) .pytest_cache .ruff_cache *.egg-info
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -prune -exec rm -rf {} +  # numba caches too

distclean: clean
	rm -rf $(VENV) results $(NPM_CLIENT)/node_modules
