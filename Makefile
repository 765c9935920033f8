# Two entry points for a fresh machine: `make demo` and `make test`.
# Both create a venv with plain pip and install what they need.
#
# - `make demo` installs the package alone: no torch (only the `cnn` extra needs it).
# - `make test` runs the checks first (`make lint`: ruff and mypy, configured in
#   pyproject.toml, from the 3.11 venv; mypy checks against Python 3.10), then
#   the whole suite twice: on Python 3.11 in .venv (with the
#   CPU build of torch, pinned first so nothing pulls a CUDA build), then on
#   Python 3.10 (the Stretch 3's Ubuntu 22.04) in .venv-py310, without torch:
#   PyPI has only a multi-GB CUDA build of torch for 3.10, so the CNN's tests
#   skip there. `make test-py311` / `make test-py310` run one of them.
PYTHON    ?= python3
PYTHON310 ?= $(shell p=$$(pyenv prefix 3.10 2>/dev/null) && test -x "$$p/bin/python3.10" && echo "$$p/bin/python3.10" || command -v python3.10)
VENV      ?= .venv
VENV310   ?= .venv-py310
BIN       := $(VENV)/bin
BIN310    := $(VENV310)/bin
TORCH     ?= torch==2.13.0
STAMP     := $(VENV)/.installed
DEMO_STAMP := $(VENV)/.installed-demo
STAMP310  := $(VENV310)/.installed
PYTEST    := -m pytest -q

.PHONY: demo lint test test-py311 test-py310 bench evaluate install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# The package alone (what `make demo` needs): no torch, no test tools.
$(DEMO_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $(DEMO_STAMP)

# Everything for development and the 3.11 suite: CPU torch first, then the dev extra.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP) $(DEMO_STAMP)

$(STAMP310): pyproject.toml
	@test -n "$(PYTHON310)" || { echo "make: no Python 3.10 found (pyenv prefix 3.10, python3.10); set PYTHON310=/path/to/python3.10" >&2; exit 2; }
	test -x $(BIN310)/python || $(PYTHON310) -m venv $(VENV310)
	$(BIN310)/python -m pip install --quiet --upgrade pip
	$(BIN310)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP310)

install: $(STAMP)

demo: $(DEMO_STAMP)
	$(BIN)/tacnav demo --force

evaluate: $(STAMP)
	$(BIN)/tacnav evaluate --quick

test: lint test-py311 test-py310

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

test-py311: $(STAMP)
	$(BIN)/python $(PYTEST)

test-py310: $(STAMP310)
	$(BIN310)/python $(PYTEST)

bench: $(STAMP)
	$(BIN)/tacnav bench --out bench.json

clean:
	rm -rf $(VENV) $(VENV310) build *.egg-info
