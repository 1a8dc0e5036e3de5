# Set-up from nothing: `make demo` and `make test` create .venv, install conplan with pinned
# dependencies (constraints.txt) and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: install browser demo test test-fast bench lint clean scenarios

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev,distributed]'
	touch $(STAMP)

install: $(STAMP)

# Headless Chromium for the report test (tests/eval/test_report.py screenshots the HTML report).
browser:
	test -x /usr/bin/chromium || (apt-get update && apt-get install -y chromium)

demo: $(STAMP)
	$(BIN)/conplan demo

test: $(STAMP) browser
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not sumo and not slow"

bench: $(STAMP)
	$(BIN)/python bench/bridge_overhead.py; a=$$?; \
	$(BIN)/python bench/planner_latency.py; b=$$?; \
	$(BIN)/python bench/batch_scaling.py; c=$$?; \
	test $$a -eq 0 -a $$b -eq 0 -a $$c -eq 0

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .cache .pytest_cache
