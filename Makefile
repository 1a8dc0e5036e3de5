# Set-up from nothing: `make demo` and `make test` create .venv, install conplan with pinned
# dependencies (constraints.txt) and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: install browser demo test test-fast bench lint clean scenarios train archive train-long train-dropout train-follow checkpoints results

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
	$(BIN)/python bench/closed_loop_speed.py; d=$$?; \
	$(BIN)/python bench/training_throughput.py; e=$$?; \
	test $$a -eq 0 -a $$b -eq 0 -a $$c -eq 0 -a $$d -eq 0 -a $$e -eq 0

# The paper's experiment: the four variants x SEEDS on the bundled training splits, one torch thread
# per run so that `make -j2 train SEEDS="0 1 2 3 4"` runs two at a time and gives the same weights
# as -j1. `make checkpoints` copies the seed-0 weights (without optimiser state) into the package.
TRAIN_EPOCHS ?= 8
TRAIN_FLAGS ?=
# Each run's best.pt is its best epoch in closed loop on these validation scenarios (issue 10).
CLOSED_LOOP_FLAGS ?= --closed-loop ind:val:30,trafficjams:val:30 --closed-loop-every-epochs 2 --closed-loop-workers 1
SEEDS ?= 0
TRAIN_DIR := runs/train
SAMPLES_DIR := runs/train/samples
VARIANTS := baseline collision collision+offroad collision+offroad+stuck
# Finished runs are kept in git (best.pt without its optimiser state, about 0.5 MB, and the per-epoch
# metrics.csv), so that a matrix longer than one sitting goes on in a fresh checkout: `make archive`
# copies every finished run of $(TRAIN_DIR) there (docs/architecture.md).
ARCHIVE_DIR = docs/results/$(notdir $(TRAIN_DIR))
TRAIN_RUNS := $(foreach s,$(SEEDS),$(foreach v,$(VARIANTS),$(TRAIN_DIR)/$(v)-s$(s)/finished))

scenarios: $(STAMP)
	$(BIN)/conplan scenarios build

train: $(TRAIN_RUNS)

# A run is finished when its `finished` stamp is there (conplan train writes it after the last epoch:
# best.pt appears at the first validation), and an interrupted run goes on from its last.pt. A run
# kept in $(ARCHIVE_DIR) (make archive) is taken from there instead of trained again.
$(TRAIN_DIR)/%/finished: | scenarios
	run=$*; dir=$(TRAIN_DIR)/$*; kept=$(ARCHIVE_DIR)/$*; \
	if [ -f $$kept/finished ]; then mkdir -p $$dir && cp $$kept/best.pt $$kept/metrics.csv $$dir/ && touch $$dir/finished && exit 0; fi; \
	resume=; if [ -f $$dir/last.pt ]; then resume="--resume $$dir/last.pt"; fi; \
	$(BIN)/conplan train --variant $${run%-s*} --seed $${run##*-s} --data ind,trafficjams \
	  --epochs $(TRAIN_EPOCHS) --threads 1 --samples-cache $(SAMPLES_DIR) --out $$dir --quiet \
	  $(CLOSED_LOOP_FLAGS) $(TRAIN_FLAGS) $$resume

# docs/results.md: every run of $(TRAIN_DIR) (the shipped checkpoints when empty), the rule-based
# planners, ablations with the runs of make train-long, train-dropout and train-follow.
results: $(STAMP)
	$(BIN)/conplan experiment --runs $(TRAIN_DIR) --workers 2

# Twice the main runs' epochs: does the closed-loop validation score still rise after TRAIN_EPOCHS?
train-long:
	$(MAKE) train SEEDS=0 TRAIN_EPOCHS=$$(( 2 * $(TRAIN_EPOCHS) )) TRAIN_DIR=runs/train-long VARIANTS="baseline collision+offroad+stuck"

train-dropout:
	$(MAKE) train SEEDS=0 TRAIN_DIR=runs/train-dropout VARIANTS="baseline collision+offroad+stuck" \
	  TRAIN_FLAGS="--ego-history-dropout 0.5"

# The route-following candidate on the menu in training too (issue 10: added at inference only, mixed).
train-follow:
	$(MAKE) train SEEDS=0 TRAIN_DIR=runs/train-follow VARIANTS="baseline collision+offroad+stuck" \
	  TRAIN_FLAGS="--follow-candidate"

archive: $(STAMP)
	for stamp in $(TRAIN_DIR)/*/finished; do \
	  [ -f "$$stamp" ] || continue; run=$$(basename $$(dirname $$stamp)); kept=$(ARCHIVE_DIR)/$$run; \
	  [ -f $$kept/finished ] && continue; \
	  mkdir -p $$kept && $(BIN)/conplan export-checkpoint $(TRAIN_DIR)/$$run/best.pt $$kept/best.pt \
	    && cp $(TRAIN_DIR)/$$run/metrics.csv $$kept/ && touch $$kept/finished || exit 1; \
	done

checkpoints: $(foreach v,$(VARIANTS),$(TRAIN_DIR)/$(v)-s0/finished)
	for v in $(VARIANTS); do \
	  $(BIN)/conplan export-checkpoint $(TRAIN_DIR)/$$v-s0/best.pt planner/checkpoints/$$v.pt || exit 1; \
	done

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .cache .pytest_cache
