# fleet: `make run` runs paper Test one over Zenoh; `make test` runs the suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test bench lint clean images

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --disable-pip-version-check --upgrade pip
	# setuptools' editable build prints a UserWarning banner about same-named folders
	# shadowing the package (a flat layout always does: that is the point here); the
	# license one is fixed in pyproject.toml. Only this install ignores UserWarnings.
	PYTHONWARNINGS=ignore::UserWarning $(BIN)/pip install -q -e '.[test,report,cluster]'
	touch $(STAMP)

run: install
	$(BIN)/fleet run scenarios/paper-test-1.toml

# Everything `docker compose up` needs with no container registry (scripts/make-images):
# debootstrap, the Compose v2 plugin, fleet-base:local, ./wheelhouse, fleet-node:local.
# Idempotent: a step whose inputs did not change is skipped. VIEWER=1 adds fleet-viz:local.
images: install
	scripts/make-images

# Two passes: the tests that are not paced by the wall clock (the in-memory bus, lockstep
# runs, units, properties) on one pytest-xdist worker per core, then tests/integration
# (realtime pacing, cuts timed in seconds, containers, viewers) alone, so that load from
# the first never shifts the second. Both passes always run; either failing fails the target.
TEST_WORKERS ?= auto
test: install
	@status=0; \
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=10 $(PYTEST_ARGS) \
	    --ignore=tests/integration tests || status=1; \
	$(BIN)/python -m pytest --durations=15 $(PYTEST_ARGS) tests/integration || status=1; \
	exit $$status

bench: install
	$(BIN)/python benchmarks/decision.py
	$(BIN)/python benchmarks/codec.py
	$(BIN)/python benchmarks/runtime.py
	$(BIN)/python benchmarks/scale.py
	$(BIN)/python benchmarks/formation.py
	$(BIN)/python benchmarks/secure.py --repeat 3
	$(BIN)/python benchmarks/imazu.py --weight 12 --out $$(mktemp -d)

lint: install
	$(BIN)/ruff check fleet vessel_agent world_sim tests benchmarks

clean:
	rm -rf $(VENV) runs .pytest_cache
