# Set-up from nothing: `make demo` and `make test` create .venv, install conplan with pinned
# dependencies (constraints.txt) and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: install browser demo test test-fast bench lint clean train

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

# The four variants of the paper, seed 0, on the bundled training split (about 20 minutes each here).
TRAIN_EPOCHS ?= 6
VARIANTS := baseline collision collision+offroad collision+offroad+stuck
train: $(STAMP)
	$(BIN)/conplan scenarios build
	for v in $(VARIANTS); do \
	  $(BIN)/conplan train --variant $$v --seed 0 --data ind,trafficjams --epochs $(TRAIN_EPOCHS) --threads 2 \
	    --out runs/train/$$v-s0 --quiet || exit 1; \
	done

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .cache .pytest_cache
