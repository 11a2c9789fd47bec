# One command sets up and runs the main job; one sets up and runs the tests.
#   make demo   # venv + install + plan the default scenario
#   make test   # venv + install + the test suite (what CI runs)
#   make test-fast  # the tests not marked slow: a quick loop while editing (about a minute)
#   make check  # ruff (lint and format), the type checker (mypy), then the fast tests
#   make notebooks  # run notebooks/*.ipynb into HTML under build/notebooks/ (not committed)
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
# The CPU build of torch lies in /opt/wheels on this kind of machine; elsewhere pip's index serves it.
FIND_LINKS = $(if $(wildcard /opt/wheels),--find-links /opt/wheels,)
STAMP   = $(VENV)/.installed

.PHONY: setup sysdeps demo test test-fast check bench lint typecheck notebooks clean

setup: sysdeps $(STAMP)

# open3d's import needs libusb-1.0 (Debian's libusb-1.0-0).
sysdeps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then \
	  echo "installing libusb-1.0-0 (needed by open3d)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; \
	fi

$(STAMP): pyproject.toml
	@[ -x $(BIN)/python ] || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(FIND_LINKS) -e '.[dev]'
	@touch $(STAMP)

demo: setup
	$(BIN)/afford-jax plan

test: setup
	$(BIN)/python -m pytest -q

# Slow tests (@pytest.mark.slow: whole plans, sweeps, notebooks, large batches) run in `make test`.
test-fast: setup
	$(BIN)/python -m pytest -q -m "not slow"

bench: setup
	$(BIN)/afford-jax bench

notebooks: setup
	MPLBACKEND=Agg $(BIN)/python notebooks/render.py build/notebooks

lint: setup
	$(BIN)/ruff check afford_jax tests benchmarks notebooks
	$(BIN)/ruff format --check afford_jax tests benchmarks

# mypy over the package ([tool.mypy] in pyproject.toml).
typecheck: setup
	$(BIN)/mypy

check: lint typecheck test-fast

clean:
	rm -rf $(VENV) .pytest_cache
