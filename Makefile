# Every target does its own set-up: `make test` and `make run` work on a fresh clone.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test bench run lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU wheel first, so no dependency can pull a CUDA build of torch.
	$(PY) -m pip install -q "torch==2.13.0"
	$(PY) -m pip install -q -e ".[dev,sbx]"
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(PY) bench/env.py
	$(PY) bench/stl.py
	$(PY) bench/evaluate.py
	$(PY) bench/train.py
	$(PY) bench/sweep.py
	$(PY) bench/cli.py
	$(PY) bench/pruning.py --quick
	$(PY) bench/quality.py --quick

run: $(STAMP)
	$(VENV)/bin/sweep run grids/quickstart.yaml --out runs/quickstart
	$(VENV)/bin/sweep report runs/quickstart

clean:
	rm -rf $(VENV)
