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

.PHONY: demo test test-fast bench surrogate-speed results compare datasets checkpoints true-datasets true-checkpoints gap install lint clean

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
	$(BIN)/suf bench rounds --data $(ROUNDS_anymal_kinova) --out bench/rounds-anymal_kinova.md
	$(BIN)/suf bench rounds --data $(ROUNDS_panda) --out bench/rounds-panda.md
	$(BIN)/suf bench rounds --target true --out bench/rounds-anymal_kinova-true.md \
	  --data $(foreach r,$(TRUE_ROUNDS_anymal_kinova),$(DATA)/anymal_kinova-true-round$(r))
	$(BIN)/suf bench rounds --target true --out bench/rounds-panda-true.md \
	  --data $(foreach r,$(TRUE_ROUNDS_panda),$(DATA)/panda-true-round$(r))
	$(BIN)/suf bench results

# Datasets and shipped checkpoints, from nothing (about an hour on 2 cores). Re-running
# resumes: datasets continue from their finished shards, trained rounds are kept.
DATA := out/datasets
DATAGEN := $(BIN)/suf datagen --quiet
BASE_anymal_kinova := $(DATA)/anymal_kinova-stances $(DATA)/anymal_kinova-plans
BASE_panda := $(DATA)/panda-stances $(DATA)/panda-plans
ROUNDS := 1 2 3
ROUNDS_anymal_kinova := $(foreach r,$(ROUNDS),$(DATA)/anymal_kinova-round$(r))
ROUNDS_panda := $(foreach r,$(ROUNDS),$(DATA)/panda-round$(r))
ROUND_SAMPLES := 16

datasets: install
	$(DATAGEN) --robot anymal_kinova --source stances --samples 40000 --seed 1 --out $(DATA)/anymal_kinova-stances
	$(DATAGEN) --robot panda --source stances --samples 20000 --seed 1 --out $(DATA)/panda-stances
	$(DATAGEN) --robot panda --source plans --samples 150 --seed 2 --out $(DATA)/panda-plans
	$(DATAGEN) --robot anymal_kinova --source plans --samples 48 --seed 2 --out $(DATA)/anymal_kinova-plans

# Round 0 trains on stances + plans; round r labels the round r-1 surrogate's own plans
# (same seed every round, so the same instances) and fine-tunes on everything so far.
checkpoints: datasets
	for robot in anymal_kinova panda; do \
	  base="$(DATA)/$$robot-stances $(DATA)/$$robot-plans"; \
	  test -f out/ck/$$robot-round0/model.pt || \
	    $(BIN)/suf train --quiet --data $$base --hidden 128 128 --out out/ck/$$robot-round0; \
	  data="$$base"; \
	  for r in $(ROUNDS); do \
	    prev=out/ck/$$robot-round$$((r - 1)); \
	    $(DATAGEN) --robot $$robot --source plans --objective suf-surrogate --checkpoint $$prev \
	      --samples $(ROUND_SAMPLES) --seed 11 --out $(DATA)/$$robot-round$$r; \
	    data="$$data $(DATA)/$$robot-round$$r"; \
	    test -f out/ck/$$robot-round$$r/model.pt || \
	      $(BIN)/suf train --quiet --data $$data --init $$prev --out out/ck/$$robot-round$$r; \
	  done; \
	  rm -rf checkpoints/$$robot && cp -r out/ck/$$robot-round$(lastword $(ROUNDS)) checkpoints/$$robot; \
	done

# The true SUF ρ* (DESIGN §3.2): the datasets above re-labelled with both labels (their
# states unchanged), a ρ* surrogate trained on all of them, then TRUE_ROUNDS rounds of
# its own suf-surrogate plans (labelled both) and fine-tuning, as for the affine surrogate
# (two rounds for anymal_kinova, one for panda, where ρ* equals the affine SUF).
TRUE_ROUNDS_anymal_kinova := 1 2
TRUE_ROUNDS_panda := 1
LABELLED_anymal_kinova := $(foreach d,$(BASE_anymal_kinova) $(ROUNDS_anymal_kinova),$(d)-both)
LABELLED_panda := $(foreach d,$(BASE_panda) $(ROUNDS_panda),$(d)-both)

true-datasets: checkpoints
	for d in $(BASE_anymal_kinova) $(ROUNDS_anymal_kinova) $(BASE_panda) $(ROUNDS_panda); do \
	  robot=$$(basename $$d); robot=$${robot%%-*}; \
	  $(DATAGEN) --robot $$robot --source dataset --from $$d --label both --out $$d-both; \
	done

true-checkpoints: true-datasets
	for robot in anymal_kinova panda; do \
	  if [ $$robot = panda ]; then data="$(LABELLED_panda)"; rounds="$(TRUE_ROUNDS_panda)"; \
	  else data="$(LABELLED_anymal_kinova)"; rounds="$(TRUE_ROUNDS_anymal_kinova)"; fi; \
	  test -f out/ck/$$robot-true-round0/model.pt || \
	    $(BIN)/suf train --quiet --target true --data $$data --hidden 128 128 --out out/ck/$$robot-true-round0; \
	  for r in $$rounds; do \
	    prev=out/ck/$$robot-true-round$$((r - 1)); \
	    $(DATAGEN) --robot $$robot --source plans --objective suf-surrogate --checkpoint $$prev --label both \
	      --samples $(ROUND_SAMPLES) --seed 11 --out $(DATA)/$$robot-true-round$$r; \
	    data="$$data $(DATA)/$$robot-true-round$$r"; \
	    test -f out/ck/$$robot-true-round$$r/model.pt || \
	      $(BIN)/suf train --quiet --target true --data $$data --init $$prev --out out/ck/$$robot-true-round$$r; \
	  done; \
	  rm -rf checkpoints/$$robot-true && cp -r out/ck/$$robot-true-round$$r checkpoints/$$robot-true; \
	done

gap: install
	$(BIN)/suf bench gap --data $(LABELLED_anymal_kinova) $(LABELLED_panda) --out bench/gap.md
	$(BIN)/suf bench true-suf --robot anymal_kinova --states 500 --out bench/true_suf-anymal_kinova.md
	$(BIN)/suf bench results

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
