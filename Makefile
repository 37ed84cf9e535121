# Quick start: `make demo` and `make test`; both set up first if needed.
PY := .venv/bin/python
SETUP := .venv/.platoon-setup

.PHONY: setup demo test test-serial lint docs docs-strict docs-check bench soak fuzz clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) scripts/spawn_platoon.py --N 30 --hp 0.5

# Two workers for the tests that tolerate a loaded machine, then the ones marked `alone` (they time something, or judge
# a killed or stopped process), one at a time; the second part ends with the slowest tests of both (tests/conftest.py).
DURATIONS := .pytest-durations.json
test: setup lint docs-strict
	@rm -f $(DURATIONS)
	PLATOON_DURATIONS=$(DURATIONS) $(PY) -m pytest -n 2 -m "not alone"
	PLATOON_DURATIONS=$(DURATIONS) PLATOON_DURATIONS_LAST=1 $(PY) -m pytest -m alone

# The whole suite in one process, in file order: slower, for a failure that depends on what ran before it.
test-serial: setup lint docs-strict
	$(PY) -m pytest

# The documentation site (Sphinx, Markdown pages, furo) into site/; the graph's picture redrawn from the contract first.
docs: setup
	@command -v dot >/dev/null || { echo "docs: installing graphviz (dot draws the graph's picture)"; apt-get update -qq && apt-get install -y -qq graphviz; }
	$(PY) docs/_tools/graph_picture.py
	$(PY) -m sphinx -q -b html docs site
	@echo "docs: open site/index.html"

# The strict build of make test: from scratch, and any warning (a broken link or reference) fails.
docs-strict: setup
	$(PY) -m sphinx -E -W --keep-going -q -b html docs site

# The built site in a real headless browser (Debian's chromium): headings checked, screenshots in site/_check/.
docs-check: docs
	@command -v chromium >/dev/null || { echo "docs-check: installing chromium"; apt-get update -qq && apt-get install -y -qq chromium; }
	$(PY) docs/_tools/check_site.py

lint: setup
	$(PY) -m ruff check platoon_core platoon_nodes scripts tests bench docs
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
	rm -rf ros_ws/build ros_ws/install ros_ws/log site .pytest_cache .mypy_cache .ruff_cache .pytest-durations.json
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
