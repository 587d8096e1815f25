# spacerobot developer tasks.  Everything runs inside $(VENV), created on demand.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: venv install install-run test derive paper bench mutants clean

venv: $(BIN)/python
$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# Editable install: compiles the Cython/C extensions in place.
# install-run: the package alone (what `make paper` needs); install: plus the test oracles.
install-run: venv
	$(BIN)/python -m pip install -q -e .

install: venv
	$(BIN)/python -m pip install -q -e '.[test]'

test: install
	$(BIN)/python -m pytest

N_MAX ?= 6
SPATIAL_N_MAX ?= 7

# Regenerate generated/ for chains of 1..N_MAX links (one process per n, 2 cores); then `make install`.
derive: venv
	$(BIN)/python -m pip install -q 'sympy==1.14.0'
	$(BIN)/python -m derive generated --n-max $(N_MAX) --spatial-n-max $(SPATIAL_N_MAX)

paper: install-run
	$(BIN)/python -m spacerobot.run examples/paper.toml --out results/paper

# Mutation check of the suite (issue 7 §6): every single-point change in tools/mutants.py
# must fail a test.  Rebuilds in temporary copies, so it needs the build tools in the venv.
mutants: install
	$(BIN)/python -m pip install -q 'cython>=3.0' 'setuptools>=77' wheel
	$(BIN)/python tools/mutants.py

bench: venv
	$(BIN)/python -m pip install -q -e '.[bench]'
	$(BIN)/python -m benchmarks

clean:
	rm -rf build spacerobot/*.so *.egg-info
