# Two entry points (README): `make demo` runs every stage on a synthetic session,
# `make test` runs lint, the type checker and the whole test suite. Both set up .venv when it
# is missing.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO ?= demo

.PHONY: setup demo test lint typecheck bench clean

$(BIN)/tacdata: pyproject.toml requirements.lock
	@bash scripts/bootstrap.sh "$(VENV)"

setup: $(BIN)/tacdata

demo: setup
	@bash scripts/demo.sh "$(BIN)" "$(DEMO)"

lint: setup
	$(BIN)/ruff check tacdata tests benchmarks scripts

# mypy --strict on tacdata/ ([tool.mypy] in pyproject.toml); its cache is .mypy_cache/ (git-ignored)
typecheck: setup
	$(BIN)/mypy tacdata

test: setup
	$(BIN)/ruff check tacdata tests benchmarks scripts
	$(BIN)/mypy tacdata
	HF_HUB_OFFLINE=1 $(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(DEMO) .pytest_cache .ruff_cache .mypy_cache
