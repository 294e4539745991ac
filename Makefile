# fleet: `make run` runs paper Test one over Zenoh; `make test` runs the suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test bench lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,report]'
	touch $(STAMP)

run: install
	$(BIN)/fleet run scenarios/paper-test-1.toml

test: install
	$(BIN)/python -m pytest --durations=15

bench: install
	$(BIN)/python benchmarks/decision.py
	$(BIN)/python benchmarks/runtime.py

lint: install
	$(BIN)/ruff check fleet vessel_agent world_sim tests benchmarks

clean:
	rm -rf $(VENV) runs .pytest_cache
