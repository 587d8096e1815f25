# spacerobot developer tasks.  Everything runs inside $(VENV), created on demand.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: venv install install-run test package-check docs derive paper bench mutants clean FORCE

venv: $(BIN)/python
$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# Editable install: compiles the Cython/C extensions in place.
# install-run: the package alone (what `make paper` needs); install: plus the test oracles and the docs tools.
install-run: venv
	$(BIN)/python -m pip install -q -e .

# The compiled sources: an editable install rebuilds the extensions only when one of these (or the build
# configuration) is newer than its stamp; Python edits need no rebuild.
BUILD_INPUTS := pyproject.toml setup.py $(wildcard generated/*) $(wildcard spacerobot/*/*.pyx spacerobot/*/*.c spacerobot/*/*.h)

# The build switches (docs/install.md) are an input too: the file changes when they do.
BUILD_SWITCHES := SPACEROBOT_AVX2=$(SPACEROBOT_AVX2) SPACEROBOT_NO_LIBMVEC=$(SPACEROBOT_NO_LIBMVEC)
$(VENV)/.build-switches: FORCE | venv
	@echo '$(BUILD_SWITCHES)' | cmp -s - $@ || echo '$(BUILD_SWITCHES)' > $@

install: $(VENV)/.installed-test
$(VENV)/.installed-test: $(BUILD_INPUTS) $(VENV)/.build-switches | venv
	$(BIN)/python -m pip install -q -e '.[test,docs]'
	touch $@

FORCE:

test: install
	$(BIN)/python -m pytest

# The documentation site (docs/, Sphinx) into docs/_build/html; every warning is an error, every
# cross-reference must resolve.
docs: install
	$(BIN)/python -m sphinx -b html -n -W --keep-going docs docs/_build/html

# The package as a user gets it: sdist, the wheel built from it, installed into a bare venv, every module
# imported and two examples run from outside the checkout (tools/package_check.py).
package-check: venv
	$(BIN)/python -m pip install -q build
	$(BIN)/python tools/package_check.py

N_MAX ?= 6
SPATIAL_N_MAX ?= 7

# Regenerate generated/ for chains of 1..N_MAX links (one process per n, 2 cores); then `make install`.
derive: venv
	$(BIN)/python -m pip install -q 'sympy==1.14.0'
	$(BIN)/python -m derive generated --n-max $(N_MAX) --spatial-n-max $(SPATIAL_N_MAX)

paper: install-run
	$(BIN)/spacerobot run --example paper --out results/paper

# Mutation check of the suite (issue 7 §6): every single-point change in tools/mutants.py
# must fail a test.  Rebuilds in temporary copies, so it needs the build tools in the venv.
mutants: install
	$(BIN)/python -m pip install -q 'cython>=3.0' 'setuptools>=77' wheel
	$(BIN)/python tools/mutants.py

bench: venv
	$(BIN)/python -m pip install -q -e '.[bench]'
	$(BIN)/python -m benchmarks

# The built extensions (in place, from an editable install), Cython's C, and what `python -m build` wrote.
clean:
	rm -rf build dist *.egg-info docs/_build docs/_generated $(VENV)/.installed-test $(VENV)/.build-switches
	find spacerobot -name '*.so' -delete
