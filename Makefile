# squirm: `make run` and `make test` set themselves up (a .venv in the project).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	mkdir -p outputs
	$(BIN)/squirm run single --grid 100 --radius 0.05 --steps 20 --save-fields 10 --out outputs/single.h5 --overwrite
	$(BIN)/squirm plot outputs/single.h5 --out outputs

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/step.py

clean:
	rm -rf $(VENV) outputs .pytest_cache
