# One entry point for set-up, the demo, tests and benchmarks. Everything installs into .venv/ and
# target/; nothing needs to be installed by hand beyond Python 3.10+ and a Rust toolchain.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.requirements-installed
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: gmg gmg-tiny tabletop tabletop-tiny demo test test-slow setup develop bench bench-quick lint fmt clean

## gmg: set everything up, then run the main job: the thesis' goal-misgeneralization experiment at
## CPU scale (data, backbone, CLIPT, RCBC/GCBC x 3 seeds, evaluation) into results/gmg-small
gmg: develop
	$(BIN)/nlgoals reproduce gmg --scale small --out results/gmg-small

## gmg-tiny: the same pipeline in about two minutes (what CI runs; checks the stages, not the science)
gmg-tiny: develop
	$(BIN)/nlgoals reproduce gmg --scale tiny --out results/gmg-tiny

## tabletop: the thesis' CALVIN experiment (§4.1) on our tabletop at CPU scale: data, backbone,
## CLIPT, GCBC with the DLML actor, Table 4.4's evaluation and 5-task chains, into results/tabletop-small
tabletop: develop
	$(BIN)/nlgoals reproduce tabletop --scale small --out results/tabletop-small

## tabletop-tiny: the same pipeline in about three minutes (checks the stages, not the science)
tabletop-tiny: develop
	$(BIN)/nlgoals reproduce tabletop --scale tiny --out results/tabletop-tiny

## demo: step a world with random actions, write PNGs to results/demo
demo: develop
	$(BIN)/nlgoals demo --out results/demo

## test: set everything up, then run every test (Rust unit/integration, Python differential)
test: develop
	cargo test --release
	$(BIN)/python -m pytest -n auto --dist loadgroup

## test-slow: the long sweeps kept out of CI (run before resolving an issue)
test-slow: develop
	$(BIN)/python -m pytest -n auto --dist loadgroup -m slow --timeout 3600

$(STAMP): py/requirements-dev.txt py/pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r py/requirements-dev.txt
	touch $(STAMP)

setup: $(STAMP)

## develop: build the native module (release) into the virtual environment
develop: setup
	$(BIN)/maturin develop --release --quiet -m py/Cargo.toml

## bench: criterion benches, then the ratio tables against Minigrid, the thesis reference and PyBullet
bench: develop
	cargo bench -p gridworld
	$(BIN)/python bench/bench_gridworld.py
	$(BIN)/python bench/bench_babyai.py
	$(BIN)/python bench/bench_bot.py
	$(BIN)/python bench/bench_gen.py
	$(BIN)/python bench/bench_loader.py
	$(BIN)/python bench/bench_train.py
	$(BIN)/python bench/bench_tabletop.py

## bench-quick: the same in a minute or two (CI; timings are informational)
bench-quick: develop
	cargo bench -p gridworld -- --warm-up-time 0.5 --measurement-time 1 --noplot
	$(BIN)/python bench/bench_gridworld.py --quick
	$(BIN)/python bench/bench_babyai.py --quick
	$(BIN)/python bench/bench_bot.py --quick
	$(BIN)/python bench/bench_gen.py --quick
	$(BIN)/python bench/bench_loader.py --quick
	$(BIN)/python bench/bench_train.py --quick
	$(BIN)/python bench/bench_tabletop.py --quick

## lint: formatting and lints, Rust and Python
lint: setup
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(BIN)/ruff check py tests bench crates/fuzz
	$(BIN)/ruff format --check py tests bench crates/fuzz

fmt: setup
	cargo fmt --all
	$(BIN)/ruff format py tests bench crates/fuzz
	$(BIN)/ruff check --fix py tests bench crates/fuzz

clean:
	rm -rf $(VENV) target results
