# The two commands a newcomer runs (each sets up first):
#   make demo   - the shipped trackers on setup 1: Tables II/III (5 episodes a row) + one video, ~4 min
#   make test   - the test suite
PY := .venv/bin/python

.PHONY: setup demo demo-env test bench lint

setup:
	bash scripts/setup.sh

demo: setup
	$(PY) -m eval demo --out demo_output

demo-env: setup
	$(PY) -m pz_activetrack.demo --out demo_output/env

test:
	PZ_TEST_TOOLS=1 bash scripts/setup.sh
	$(PY) -m pytest

bench: setup
	$(PY) -m pz_activetrack.bench --out benchmarks/results/bench.json

lint: setup
	$(PY) -m ruff check pz_activetrack scripted_targets train eval benchmarks tests
