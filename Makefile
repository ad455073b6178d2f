# ltlkit: `make test` and `make demo` set everything up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

export HF_HUB_OFFLINE = 1
export TRANSFORMERS_OFFLINE = 1
export MPLBACKEND = Agg
export OMP_WAIT_POLICY = PASSIVE

.PHONY: setup test demo lint bench examples clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# the pinned torch first, so nothing pulls another build; pip finds the CPU wheel in this
	# machine's wheel store. Elsewhere pass PyTorch's CPU wheel index: make TORCH_INDEX=URL
	$(BIN)/python -m pip install -q torch==2.13.0 $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(BIN)/python -m pip install -q -e '.[neural,dev,distributed,ros]'
	touch $(STAMP)

test: setup
	$(BIN)/python -m pytest

demo: setup
	$(BIN)/ltlkit demo

examples: setup
	for f in examples/[0-9]*.py; do echo "== $$f"; LTLKIT_FAST=1 $(BIN)/python $$f || exit 1; done

bench: setup
	for f in benchmarks/[a-z]*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

lint: setup
	$(BIN)/ruff check ltlkit grammar synthesis neural tests benchmarks examples tools
	$(BIN)/mypy ltlkit grammar synthesis neural
	# the layering contracts of pyproject.toml, on the package as installed (see tools/lint_tree.py)
	$(BIN)/python tools/lint_tree.py build/lint
	cd build/lint && PYTHONPATH=. ../../$(BIN)/lint-imports ../../pyproject.toml

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache
