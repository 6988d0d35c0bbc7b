# One virtual environment for everything; `make demo` runs the main job, `make check` the tests.
VENV ?= .venv
PYTHON ?= python3
BIN := $(VENV)/bin

.PHONY: demo check bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/swarm-ca demo

check: $(VENV)/.installed
	PATH="$(abspath $(BIN)):$$PATH" scripts/check

bench: $(VENV)/.installed
	$(BIN)/pip install --quiet -e '.[bench]'
	PATH="$(abspath $(BIN)):$$PATH" scripts/bench

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
