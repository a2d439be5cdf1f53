# Two entry points for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV ?= .venv
# PyPI's Linux torch is a multi-GB CUDA build; this pin resolves to the CPU wheel on disk here.
TORCH_SPEC ?= torch==2.13.0
BIN := $(VENV)/bin
# One thread: on 2-core machines multi-threaded torch/BLAS is much slower for small problems.
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: demo test bench install lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/pip install -q "$(TORCH_SPEC)"
	$(BIN)/pip install -q -e ".[test]"
	touch $@

install: $(VENV)/.installed

demo: install
	$(BIN)/suf suf
	$(BIN)/suf plan --task pick-place --objective suf-exact --out out/demo

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

bench: install
	$(BIN)/suf bench suf --out bench/suf.md
	$(BIN)/suf bench trajopt --out bench/trajopt.md

lint: install
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build *.egg-info
