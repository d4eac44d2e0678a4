# pile-task: one-command set-up, demo, tests and benchmarks.
#   make demo   set-up, then one pile-clearing episode of the shipped SVM agent (results/demo/)
#   make test   set-up, then the whole test suite (under 15 minutes on 2 CPU cores)
#   make bench  set-up, then the benchmarks in bench/ (prints medians)
SHELL := /bin/bash
PY := .venv/bin/python
PYTEST_ARGS ?=
DEMO_ARGS ?=

export PYTHONHASHSEED := 0

.PHONY: setup test demo bench info

setup:
	bash scripts/setup.sh

test: setup
	$(PY) -m pytest -q -m "not gpu" tests $(PYTEST_ARGS)

demo: setup
	.venv/bin/pile demo $(DEMO_ARGS)

bench: setup
	@set -e; for f in bench/bench_*.py; do echo "== $$f"; $(PY) $$f; done

info: setup
	.venv/bin/pile info
