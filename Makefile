# Two entry points for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV ?= .venv
# PyPI's Linux torch is a multi-GB CUDA build; this pin resolves to the CPU wheel on disk here.
TORCH_SPEC ?= torch==2.13.0
BIN := $(VENV)/bin
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c
# One thread: on 2-core machines multi-threaded torch/BLAS is much slower for small problems.
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: demo test test-fast bench surrogate-speed results compare ablation checkpoints true-checkpoints gap install lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install -q "$(TORCH_SPEC)"
	$(BIN)/pip install -q -e ".[test]"
	touch $@

install: $(VENV)/.installed

# The main job: plan pick-place on anymal_kinova with the shipped surrogate, judged by the exact SUF.
demo: install
	$(BIN)/suf plan --task pick-place --knots 21 --objective suf-surrogate \
	    --checkpoint checkpoints/anymal_kinova --out out/demo | tee bench/demo.md

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

# Everything but the slow tests (IPOPT chains, brute-force sweeps, the subprocess CLI module).
test-fast: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow"

bench: install
	$(BIN)/suf bench suf --out bench/suf.md
	$(BIN)/suf bench trajopt --out bench/trajopt.md
	$(BIN)/suf bench results

# The learned planner's forms against torque and suf-exact (about 20 minutes on 2 cores).
surrogate-speed: install
	$(BIN)/suf bench surrogate-speed --out bench/surrogate_speed.md
	$(BIN)/suf bench results

# docs/RESULTS.md from every table under bench/ and the shipped cards (no measuring).
results: install
	$(BIN)/suf bench results

compare: install
	$(BIN)/suf bench compare --robot anymal_kinova --out bench/compare-anymal_kinova.md
	$(BIN)/suf bench compare --robot panda --out bench/compare-panda.md
	$(BIN)/suf bench results

# Shipped checkpoints, from nothing, with `suf learn` (datagen → train → rounds of the
# surrogate's own plans; DESIGN §7). Re-running resumes from the last finished step.
# The true-SUF (ρ*) checkpoints: the same loop with --target true (labels both).
LEARN := $(BIN)/suf learn --quiet --overwrite
LEARN_anymal_kinova := --stances 40000 --plans 32 --round-plans 16
LEARN_panda := --stances 20000 --plans 48 --round-plans 16

checkpoints: install
	$(LEARN) --robot anymal_kinova $(LEARN_anymal_kinova) --out checkpoints/anymal_kinova | tee bench/learn-anymal_kinova.md
	$(LEARN) --robot panda $(LEARN_panda) --out checkpoints/panda | tee bench/learn-panda.md

true-checkpoints: install
	$(LEARN) --robot anymal_kinova --target true $(LEARN_anymal_kinova) --out checkpoints/anymal_kinova-true
	$(LEARN) --robot panda --target true $(LEARN_panda) --out checkpoints/panda-true

gap: install
	$(BIN)/suf bench gap --data $(wildcard out/learn/anymal_kinova-true/data/*) \
	  $(wildcard out/learn/panda-true/data/*) --out bench/gap.md
	$(BIN)/suf bench true-suf --robot anymal_kinova --states 500 --out bench/true_suf-anymal_kinova.md
	$(BIN)/suf bench results

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
