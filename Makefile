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

.PHONY: install demo test test-fast lint clean bench speed surrogate-speed results compare compare-true vertex gap \
	chapter3 ablation ablation-anymal ablation-panda b1_z1 \
	checkpoints true-checkpoints concave-checkpoint cone-checkpoints best-checkpoint rl-v1

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install -q "$(TORCH_SPEC)"
	$(BIN)/pip install -q -e ".[test]"
	touch $@

install: $(VENV)/.installed

# The main job: plan pick-place on anymal_kinova with the shipped surrogate, judged by the exact SUF.
# Writes under out/ only: the plan in out/demo/, what it printed in out/demo.md.
demo: install
	mkdir -p out
	$(BIN)/suf plan --task pick-place --knots 21 --objective suf-surrogate \
	    --checkpoint checkpoints/anymal_kinova --overwrite --out out/demo | tee out/demo.md

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

# Everything but the slow tests (IPOPT chains, brute-force sweeps, the subprocess CLI module).
test-fast: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow"

bench: install
	$(BIN)/suf bench suf --overwrite --out bench/suf.md
	$(BIN)/suf bench trajopt --overwrite --out bench/trajopt.md
	$(BIN)/suf bench levers --overwrite --tasks pick-place --without "squared, variable scaling" "1e-2, variable scaling" \
		--out bench/levers-pick-place.md
	$(BIN)/suf bench levers --overwrite --tasks hand-wheel --out bench/levers-hand-wheel.md
	$(BIN)/suf bench results --overwrite

# Per-knot functions (DESIGN §4.3): expanded vs virtual machine vs compiled, cold and warm cache.
speed: install
	$(BIN)/suf bench speed --overwrite --out bench/speed.md
	$(BIN)/suf bench results --overwrite

# The learned planner's forms against torque and suf-exact (about 20 minutes on 2 cores).
surrogate-speed: install
	$(BIN)/suf bench surrogate-speed --overwrite --out bench/surrogate_speed.md
	$(BIN)/suf bench results --overwrite

# docs/RESULTS.md from every table under bench/ and the shipped cards (no measuring).
results: install
	$(BIN)/suf bench results --overwrite

compare: install
	$(BIN)/suf bench compare --overwrite --robot anymal_kinova --instances 5 --out bench/compare-anymal_kinova.md
	$(BIN)/suf bench compare --overwrite --robot panda --instances 5 --out bench/compare-panda.md

# Planning for ρ* (issue 15): suf-vertex with 12 and 42 vertices against suf-surrogate-true,
# 5 held-out instances of pick-place and hand-wheel at 21 knots; and the vertex rule per state.
compare-true: install
	$(BIN)/suf bench compare --overwrite --robot anymal_kinova --target true --directions 12 42 --instances 5 --knots 21 \
		--out bench/compare-true-anymal_kinova.md
vertex: install
	$(BIN)/suf bench vertex --overwrite --robot anymal_kinova --states 200
	$(BIN)/suf bench vertex --overwrite --robot panda --states 200 --directions 12 42
	$(BIN)/suf bench results --overwrite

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
	$(LEARN) --robot anymal_kinova --target true $(LEARN_anymal_kinova) --budget-min 75 --out checkpoints/anymal_kinova-true
	$(LEARN) --robot panda --target true $(LEARN_panda) --out checkpoints/panda-true

# Networks concave in the torques and forces (DESIGN §7.2), planned with κ = 0, and the
# growth bench of the learned cost with them (DESIGN §4.2).
concave-checkpoint: install
	$(LEARN) --robot anymal_kinova --concave --kappa 0 $(LEARN_anymal_kinova) --budget-min 80 \
		--out checkpoints/anymal_kinova-concave
	$(BIN)/suf bench trajopt --overwrite --objectives suf-surrogate --checkpoint checkpoints/anymal_kinova-concave \
		--out bench/trajopt-concave.md
	$(BIN)/suf bench compare --overwrite --robot anymal_kinova --checkpoint anymal_kinova=checkpoints/anymal_kinova-concave \
		--no-true --instances 5 --out bench/compare-concave-anymal_kinova.md
	$(BIN)/suf bench compare --overwrite --robot anymal_kinova --no-true --instances 5 --out bench/compare-default-anymal_kinova.md

# The thesis' chapter 3 (issue 16): g_A–g_F on panda, without and with a 2 kg payload. g_F plans
# with learned cone-volume surrogates (suf learn --target cone), one per robot spec.
CONE_LEARN := --target cone --stances 20000 --plans 48 --round-plans 16 --max-rounds 4
cone-checkpoints: install
	$(LEARN) --robot panda $(CONE_LEARN) --out checkpoints/panda-cone
	$(LEARN) --robot bench/specs/panda-2kg.toml $(CONE_LEARN) --out checkpoints/panda-2kg-cone
chapter3: install
	$(BIN)/suf bench chapter3 --overwrite --out bench/chapter3.md

# RobustStance-v1 (issue 17): the ρ_best surrogate (suf learn --target best); PPO and SAC × 3 seeds
# on the exact ρ_best reward with their learning curves; the shipped policy (PPO, 100k steps) and
# its evaluation against nominal, random postures and the per-episode optimiser; the step by part.
RL_V1 := out/rl/v1
RL_V1_REWARD := best
# Its shipped round 0 planned 1 of 11 measured instances below torque: shipping it needs the flag.
best-checkpoint: install
	$(LEARN) --robot anymal_kinova --target best --stances 30000 --plans 24 --round-plans 12 --max-rounds 3 \
		--budget-min 40 --ship-below-torque --out checkpoints/anymal_kinova-best
rl-v1: install
	for seed in 0 1 2; do for algo in PPO SAC; do \
		$(BIN)/suf rl train --algo $$algo --seed $$seed --timesteps 30000 --envs 1 --quiet \
			--overwrite --out $(RL_V1)/$$algo-$$seed; done; done
	$(BIN)/suf rl curves --overwrite $(RL_V1)/PPO-0 $(RL_V1)/PPO-1 $(RL_V1)/PPO-2 $(RL_V1)/SAC-0 $(RL_V1)/SAC-1 \
		$(RL_V1)/SAC-2 --out bench/rl_v1_curves.png
	$(BIN)/suf rl train --algo PPO --seed 0 --timesteps 100000 --envs 1 --quiet \
		--reward $(RL_V1_REWARD) --overwrite --out checkpoints/rl-ppo-v1
	$(BIN)/suf rl eval checkpoints/rl-ppo-v1 --episodes 100
	$(BIN)/suf rl bench --overwrite --steps 300
	$(BIN)/suf bench results --overwrite

# Which fidelity technique helps (DESIGN §7), on held-out tasks. anymal_kinova: planning
# variants of the shipped checkpoint and of its round 0 (the checkpoint before suf learn, a
# retired format-1 file, is no longer a variant: bench/NOTES.md §ablation).
# panda (retraining is cheap there): from scratch on the final suf learn data, with plan-row
# weight 3 or 1, and with Sobolev training on gradient labels added to the same states.
DATAGEN := $(BIN)/suf datagen --quiet
ABL := out/ablation
PANDA_DATA = $(sort $(wildcard out/learn/panda/data/*))
ablation: ablation-anymal ablation-panda
	$(BIN)/suf bench results --overwrite

ablation-anymal: install
	$(BIN)/suf bench ablation --overwrite --robot anymal_kinova --task pick-place --task hand-wheel --instances 5 --quiet \
	  --variant "round 0, 1 net=out/learn/anymal_kinova/round-0,members=1,kappa=0" \
	  --variant "round 0, ensemble κ 1=out/learn/anymal_kinova/round-0,kappa=1" \
	  --variant "shipped, 1 net=checkpoints/anymal_kinova,members=1,kappa=0" \
	  --variant "shipped, ensemble mean=checkpoints/anymal_kinova,kappa=0" \
	  --variant "shipped, ensemble κ 1=checkpoints/anymal_kinova,kappa=1" \
	  --variant "shipped, κ 1, trust β 0.2=checkpoints/anymal_kinova,kappa=1,trust=0.2" \
	  --variant "shipped, κ 1, trust β 1=checkpoints/anymal_kinova,kappa=1,trust=1" \
	  --variant "round 0, κ 1, trust β 1=out/learn/anymal_kinova/round-0,kappa=1,trust=1" \
	  --out bench/ablation-anymal_kinova.md

ablation-panda: install
	for d in $(PANDA_DATA); do $(DATAGEN) --robot panda --source dataset --from $$d --gradients 2 \
	  --out $(ABL)/panda-grad-$$(basename $$d); done
	test -f $(ABL)/panda-scratch/model.pt || $(BIN)/suf train --quiet --data $(PANDA_DATA) --members 3 \
	  --kappa 1 --plan-weight 3 --hidden 128 128 --out $(ABL)/panda-scratch
	test -f $(ABL)/panda-weight1/model.pt || $(BIN)/suf train --quiet --data $(PANDA_DATA) --members 3 \
	  --kappa 1 --plan-weight 1 --hidden 128 128 --out $(ABL)/panda-weight1
	test -f $(ABL)/panda-sobolev/model.pt || $(BIN)/suf train --quiet --members 3 --kappa 1 --plan-weight 3 \
	  --hidden 128 128 --sobolev 0.3 --out $(ABL)/panda-sobolev \
	  --data $(foreach d,$(PANDA_DATA),$(ABL)/panda-grad-$(notdir $(d)))
	$(BIN)/suf bench ablation --overwrite --robot panda --task arm-line --instances 8 --quiet \
	  --variant "round 0, 1 net=out/learn/panda/round-0,members=1,kappa=0" \
	  --variant "shipped=checkpoints/panda" \
	  --variant "scratch on final data=$(ABL)/panda-scratch" \
	  --variant "scratch, plan weight 1=$(ABL)/panda-weight1" \
	  --variant "scratch, Sobolev 0.3=$(ABL)/panda-sobolev" \
	  --out bench/ablation-panda.md

# suf learn on a robot given only as a spec file (B1 + Z1), then its held-out comparison.
b1_z1: install
	$(LEARN) --robot bench/specs/b1_z1.toml --work out/learn/b1_z1 --budget-min 60 --workers 1 --out out/ck/b1_z1 \
		| tee bench/learn-b1_z1.md
	$(BIN)/suf bench compare --overwrite --robot bench/specs/b1_z1.toml --task pick-place --task hand-wheel \
		--checkpoint bench/specs/b1_z1.toml=out/ck/b1_z1 --instances 3 --out bench/compare-b1_z1.md

gap: install
	$(BIN)/suf bench gap --overwrite --data $(wildcard out/learn/anymal_kinova-true/data/*) \
	  $(wildcard out/learn/panda-true/data/*) --out bench/gap.md
	$(BIN)/suf bench true-suf --overwrite --robot anymal_kinova --states 500 --out bench/true_suf-anymal_kinova.md
	$(BIN)/suf bench results --overwrite

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
