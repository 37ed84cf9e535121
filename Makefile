# Quick start: `make demo` and `make test`; both set up first if needed.
PY := .venv/bin/python
SETUP := .venv/.platoon-setup

.PHONY: setup demo test lint bench soak fuzz clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) scripts/spawn_platoon.py --N 30 --hp 0.5

test: setup lint
	$(PY) -m pytest

lint: setup
	$(PY) -m ruff check platoon_core platoon_nodes scripts tests bench
	$(PY) -m mypy

bench: setup
	$(PY) bench/run_all.py

soak: setup
	$(PY) bench/soak.py

# The fuzzers of the suite with FUZZ_SCALE times their CI budget (and time limit), and the DDS forger with several seeds.
FUZZ_SCALE ?= 20
fuzz: setup
	PLATOON_FUZZ_SCALE=$(FUZZ_SCALE) $(PY) -m pytest -q -p no:cacheprovider --hypothesis-show-statistics --timeout $$((300 * $(FUZZ_SCALE))) \
		tests/core/test_fuzz_inputs.py tests/faults/test_fuzz_bags.py tests/core/graph/test_streams.py \
		tests/core/bag/test_mcapscan.py tests/core/bag/test_mcapwrite.py tests/core/run/test_bagread.py tests/core/bag/test_playback.py
	for seed in 1 2 3 4 5; do PLATOON_FORGER_SEED=$$seed $(PY) -m pytest -q -p no:cacheprovider tests/faults/test_hostile_graph.py || exit 1; done

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log .pytest_cache .mypy_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
