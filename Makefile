# scod-bench: `make demo` runs the embedded default, `make test` runs the test suite.
# Both run `make setup` first, which is idempotent (scripts/setup.sh).
VENV ?= .venv
PY := $(VENV)/bin/python
export XDG_RUNTIME_DIR ?= /tmp/scod-bench-runtime-$(shell id -u)

.PHONY: setup demo test bench doctor

setup:
	@bash scripts/setup.sh

demo: setup
	@mkdir -p -m 700 $(XDG_RUNTIME_DIR)
	$(VENV)/bin/scod-bench demo --out out/demo

test: setup
	@mkdir -p -m 700 $(XDG_RUNTIME_DIR)
	$(PY) -m pytest -q -n 2 --dist loadfile tests

bench: setup
	@mkdir -p -m 700 $(XDG_RUNTIME_DIR)
	$(PY) bench/bench_experiment.py
	$(PY) bench/bench_tuple_floor.py

doctor: setup
	$(VENV)/bin/scod-bench doctor
