# Every target does its own set-up: `make test` and `make run` work on a fresh clone.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test test-all bench run lint docs clean

# What `make run` sweeps (the docs' examples test runs it on a tiny grid of its own).
RUN_GRID ?= grids/quickstart.yaml
RUN_OUT ?= runs/quickstart
# Where torch comes from; e.g. https://download.pytorch.org/whl/cpu for the CPU build on Linux.
TORCH_INDEX ?=

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first, so no dependency can pull another build of it. PyPI's Linux wheel is the
	# CUDA build (several GB): TORCH_INDEX names an index of CPU wheels instead.
	$(PY) -m pip install -q "torch==2.13.0" $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install -q -e ".[dev,sbx]"
	touch $(STAMP)

# Two processes: the timed Ray tests one after another in one, everything else in the other.
# `test` leaves out the system tests of minutes (marked slow: the fault-injecting sweeps, the
# docs pages' example runs, the second draws of the differential tests); `test-all`, which CI
# runs, has them too.
test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup --durations=25 -m "not slow"

test-all: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadgroup --durations=25

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) -m bench.env
	$(PY) -m bench.stl
	$(PY) -m bench.evaluate
	$(PY) -m bench.train
	$(PY) -m bench.sweep
	$(PY) -m bench.cli
	$(PY) -m bench.pruning --quick
	$(PY) -m bench.quality --quick

run: $(STAMP)
	$(VENV)/bin/sweep run $(RUN_GRID) --out $(RUN_OUT)
	$(VENV)/bin/sweep report $(RUN_OUT)

# The reference pages from the code, then the site (strict: a broken link fails).
docs: $(STAMP)
	$(PY) -m quadsweep.cli.reference_docs docs
	$(PY) -m bench.render
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

clean:
	rm -rf $(VENV)
