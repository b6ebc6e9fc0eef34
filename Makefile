# bekker's commands. `make help` lists them. Everything installs into ./.venv from the registries.
SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
VENV_ABS := $(abspath $(VENV))
PY := $(VENV)/bin/python
RUNTIME_STAMP := $(VENV)/.runtime-stamp
DEV_STAMP := $(VENV)/.dev-stamp
DOCS_STAMP := $(VENV)/.docs-stamp
# The tests run optimised but without LTO and with parallel codegen (profile `citest`): the same
# arithmetic as the release build, compiled in less than half the time.
CARGO_TEST := cargo test --workspace --exclude bekker-bindings --profile citest
# maturin installs into the venv it finds through VIRTUAL_ENV.
IN_VENV := VIRTUAL_ENV=$(VENV_ABS) PATH=$(VENV_ABS)/bin:$$PATH

.PHONY: help setup dev build wheel test test-steps wheel-background test-rust test-python test-wheel lint docs demo leaderboard step-climb passability generalisation train tune bench bench-ray soak clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

$(RUNTIME_STAMP): requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	touch $@

$(DEV_STAMP): $(RUNTIME_STAMP) requirements-dev.txt
	$(PY) -m pip install --quiet -r requirements-dev.txt
	touch $@

setup: $(RUNTIME_STAMP) ## create .venv and install what bekker needs to build and run (maturin, numpy, gymnasium, matplotlib, …)

dev: $(DEV_STAMP) ## add the test and lint tools (pytest, pytest-xdist, hypothesis, ruff, mypy, pygame) to .venv

build: setup ## build the native extension (release, with cargo's progress) and install bekker into .venv
	$(if $(BUILT),@true,$(IN_VENV) maturin develop --release)

wheel: setup ## the release wheel → ./dist (abi3: one file for CPython ≥ 3.10; manylinux2014 on Linux, linked with zig from PyPI)
	$(PY) -m pip install --quiet -r requirements-wheel.txt
	$(IN_VENV) maturin build --release --zig --compatibility manylinux2014 --out dist

test: dev build ## build, then every Rust and Python test, the lints, the docs build and the wheel (what CI runs)
	@# The wheel's release build (its own target dir: zig links it) runs at the lowest priority
	@# beside the tests instead of after them, on the cycles they leave (3.5 minutes alone on the
	@# 2-core VM).
	@mkdir -p target
	$(MAKE) --no-print-directory -j2 BUILT=1 test-steps wheel-background
	$(PY) scripts/check_wheel.py

# The checks of `make test`, one after another (MAKEFLAGS cleared: no jobs in parallel; BUILT=1:
# the extension is already built and installed).
test-steps:
	MAKEFLAGS= $(MAKE) --no-print-directory BUILT=1 test-rust test-python lint docs

wheel-background:
	@echo "building the release wheel at low priority beside the tests (log: target/wheel.log)"
	@nice -n 19 $(MAKE) --no-print-directory wheel > target/wheel.log 2>&1 \
	  || { cat target/wheel.log; echo "the wheel build failed (target/wheel.log)"; exit 1; }
	@tail -n 1 target/wheel.log

test-rust: ## cargo test over the pure-Rust crates (the pyo3 crate needs Python and has no Rust tests)
	$(CARGO_TEST)

# pytest-xdist: one worker per core, each test file on one worker (a file's module fixtures are
# built once). On the 2-core VM the suite ran in 8 minutes, about half its serial 15.5.
test-python: dev build ## the pytest suite against the installed extension, one worker per core
	$(PY) -m pytest -n auto --dist loadfile

test-wheel: wheel ## install the wheel into a fresh venv with no Rust on PATH and run it
	$(PY) scripts/check_wheel.py

lint: dev build ## cargo fmt/clippy/doc, ruff check/format, mypy, stubtest
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest bekker._native

$(DOCS_STAMP): $(RUNTIME_STAMP) requirements-docs.txt
	$(PY) -m pip install --quiet -r requirements-docs.txt
	touch $@

docs: build $(DOCS_STAMP) ## the docs site (MkDocs; generated pages checked current, warnings as errors) → ./site
	$(PY) scripts/gen_docs.py --check
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

demo: build ## the main job: the paper's slope and ditch experiments with the baselines → ./results (plots, CSV, table, a video of the ditch)
	$(PY) -m bekker reproduce --out results
	$(PY) -m bekker video --scenario paper-ditch --controller smc --seconds 45 --every 2 --speed 4 --out results/ditch_smc.mp4

# The suite `make leaderboard` and `make passability` run (`make leaderboard SUITE=traction-v3`):
# traction-v2's results go to results/benchmark and results/passability, another suite's to
# folders named after it.
SUITE ?= traction-v2
SUITE_TAG := $(if $(filter traction-v2,$(SUITE)),,-$(SUITE))

leaderboard: build ## every baseline, reference policy, the planner ceiling and the pretrained policies on traction-v2's test split → results/benchmark (≈ 6 min; SUITE=traction-v3: v3's → results/benchmark-traction-v3, ≈ 9 min)
	$(PY) -m bekker evaluate --baselines all --suite $(SUITE) --out results/benchmark$(SUITE_TAG)

step-climb: dev build ## the largest rigid step the rover climbs, simulated (200 and 50 m/h) against the independent quasi-static force balance → results/step_climb.json (≈ 40 s)
	mkdir -p results
	$(PY) scripts/step_climb.py --json results/step_climb.json

passability: build ## which of traction-v2's test seeds the planner passes within the speed band (default, then thorough) → results/passability (≈ 5 min; 30 s after make leaderboard; SUITE=traction-v3: v3's → results/passability-traction-v3)
	$(PY) scripts/passability.py --suite $(SUITE) --out results/passability$(SUITE_TAG) \
	  --cache results/benchmark$(SUITE_TAG)/cache

generalisation: build ## the pretrained policies and the SMCs on the held-out soil, terrain family and twice the sensing noise → results/generalisation.json (≈ 3 min)
	mkdir -p results
	$(PY) scripts/generalisation.py --suite $(SUITE) --json results/generalisation$(SUITE_TAG).json

train: build ## the headline recipe, the shipped pretrained/ars-linear-torque-band-v2 retrained on traction-v2: ARS, linear, torque (252 iterations, 15–22 min → results/train/ars-linear-torque-v2), then fine-tuned with the steps above the speed band priced (67 iterations, 15 min) → results/train/ars-linear-torque-band-v2, then its leaderboard (40 min in all on the 2-core VM)
	$(PY) -m bekker train --suite traction-v2 --seed 0 --action-mode torque --iterations 252 \
	  --step-size 0.02 --noise 0.05 --no-leaderboard --out results/train/ars-linear-torque-v2
	$(PY) -m bekker train --suite traction-v2 --seed 0 --action-mode torque --iterations 67 \
	  --tasks-per-iteration 9 --step-size 0.01 --noise 0.03 --cost-weight 3 \
	  --init results/train/ars-linear-torque-v2/policy.npz --out results/train/ars-linear-torque-band-v2

tune: dev build ## tune the SMC's gains (ε, k, Δ, r1, r2) by Ray Tune + Optuna on traction-v1's train split (40 trials, ≤ 14 min of trials) → results/tune-smc, beside the default on the test split
	$(PY) -m bekker tune --baseline smc --samples 40 --seed 0 --train-seeds 4 --minutes 14 --out results/tune-smc

bench-ray: dev build ## RayVectorEnv with 1 and 2 actors against the local vector env at N = 256: steps/s and the per-step overhead
	$(PY) scripts/bench_ray.py --num-envs 256

bench: build ## the peers (gymnasium[mujoco], envpool), criterion benchmarks of the kernels, then `python -m bekker bench` side by side
	$(PY) -m pip install --quiet -r requirements-bench.txt
	cargo bench -p bekker-env-core
	$(PY) scripts/bench_python.py
	$(PY) -m bekker bench

soak: dev build ## 3 minutes of a 256-sub-env vector env with saved states and rollouts beside, printing resident memory; fails if it grows
	$(PY) scripts/soak.py --minutes 3

clean: ## remove build products and the venv
	cargo clean
	rm -rf $(VENV) dist site .pytest_cache .mypy_cache .ruff_cache
