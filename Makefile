# Convenience targets; the README's two commands are the reference.
PY ?= python3
VENV := .venv
CORES ?= all

$(VENV)/.installed: pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q -e ".[test,dev]"
	touch $@

.PHONY: setup reproduce test lint bench
setup: $(VENV)/.installed

reproduce: setup
	$(VENV)/bin/snakemake --cores $(CORES) reproduce-all

test: lint
	$(VENV)/bin/python -m pytest

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/snakefmt --check Snakefile workflow/rules
	$(VENV)/bin/snakemake --lint

bench: setup
	for b in benchmarks/bench_*.py; do $(VENV)/bin/python $$b; done
