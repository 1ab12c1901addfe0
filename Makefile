# The two commands a newcomer runs (each sets up first):
#   make demo   - the shipped trackers on setup 1: Tables II/III (5 episodes a row) + one video
#   make test   - the full test suite (real SAPIEN)
# and for developers: make test-fast (pure functions and config, < 30 s), make lint
# (ruff + the import-linter layer contracts), make docs (mkdocs build --strict), make bench,
# make test-wheel (the wheel installed in a fresh venv runs the demo from an empty folder),
# make test-compat (the MARL libraries and the oldest/newest PettingZoo, each in its own venv under
# .venv-compat/: scripts/compat.sh; COMPAT_REUSE=1 keeps venvs built from the same pins).
PY := .venv/bin/python
CODE := pz_activetrack scripted_targets train eval experiments benchmarks tests docs/hooks examples

.PHONY: setup demo demo-env test test-fast test-wheel test-compat bench lint docs

setup:
	bash scripts/setup.sh

demo: setup
	$(PY) -m eval demo --out demo_output

demo-env: setup
	$(PY) -m pz_activetrack.tools.demo --out demo_output/env

test:
	PZ_TEST_TOOLS=1 bash scripts/setup.sh
	$(PY) -m pytest

test-fast: setup
	$(PY) -m pytest -m fast -q

test-wheel: setup
	bash scripts/wheel_test.sh

test-compat:
	bash scripts/test_compat.sh

bench: setup
	$(PY) -m benchmarks.bench --out benchmarks/results/bench.json

lint: setup
	$(PY) -m ruff check $(CODE)
	.venv/bin/lint-imports

docs: setup
	.venv/bin/mkdocs build --strict --site-dir site
