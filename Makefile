# Wingman: `make validate` (the main job) and `make test` (the test suite) set themselves up.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    ?= out
# pytest-xdist processes for the test suite: one per core
TEST_WORKERS ?= auto

.PHONY: validate test test-all bench lint clean

# constraints.txt pins the tested versions of every package (upgrading is a deliberate commit)
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

validate: $(STAMP)
	$(BIN)/wingman validate --out $(OUT)/report

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)
	$(BIN)/wingman check --out $(OUT)/check

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) -m ''

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_ideal.py
	$(BIN)/python benchmarks/bench_stability.py
	$(BIN)/python benchmarks/bench_flight.py
	$(BIN)/python benchmarks/bench_montecarlo.py
	$(BIN)/python benchmarks/bench_pointmass.py
	$(BIN)/python benchmarks/bench_scale.py
	$(BIN)/python benchmarks/bench_validate.py --workers 1 2 --dask 2

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
