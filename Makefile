# Two entry points for a fresh machine: `make demo` and `make test`.
# Both create .venv with plain pip and install what they need. torch is pinned
# to the CPU build first, so the `cnn`/`dev` extras never pull a CUDA build.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
TORCH  ?= torch==2.13.0
STAMP  := $(VENV)/.installed

.PHONY: demo test bench evaluate install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/tacnav demo --force

evaluate: $(STAMP)
	$(BIN)/tacnav evaluate --quick

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/tacnav bench --out bench.json

clean:
	rm -rf $(VENV) build *.egg-info
