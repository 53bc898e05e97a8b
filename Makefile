# The two commands of the README: `make demo` (main job on its defaults) and `make test`.
# Both create the virtual environment on first use, so a fresh clone needs nothing else.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint setup clean

$(STAMP): pyproject.toml $(wildcard plugins/*/pyproject.toml)
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@# An unpinned torch pulls a multi-GB CUDA build: take the CPU pin when no torch is present.
	@$(BIN)/python -c "import torch" 2>/dev/null || $(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@# pyrvo (the RVO2 reference used by tests and benchmarks) declares heavy unused deps.
	$(BIN)/python -m pip install --quiet --no-deps pyrvo
	@for p in plugins/*/; do $(BIN)/python -m pip install --quiet -e "$$p" || exit 1; done
	@touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/pedsimkit demo

test: $(STAMP)
	$(BIN)/ruff check pedsimkit tests benchmarks plugins
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2 -q --durations=15

clean:
	rm -rf $(VENV) build *.egg-info
