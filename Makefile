# Quick start: `make demo` and `make test`; both set up first if needed.
PY := .venv/bin/python
SETUP := .venv/.platoon-setup

.PHONY: setup demo test lint bench soak clean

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

clean:
	rm -rf ros_ws/build ros_ws/install ros_ws/log .pytest_cache .mypy_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
