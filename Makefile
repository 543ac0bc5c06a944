# make run   : create .venv if missing, install tracksim into it, run the main job headless:
#              the paper's Table 3 reproduced, then the 3D demo (curved sand course, three controllers)
# make test  : same set-up (with the optional ray extra, so that the Ray backend is tested), then the test suite
# make readme-reference : rewrite README.md's scenario reference from the schema (tests/test_schema_reference.py)
# make lock  : rewrite requirements.lock (exact versions with hashes of the dependencies and the dev and ray extras)
#              from pyproject.toml's ranges, keeping the versions it already pins; LOCK_FLAGS=--upgrade moves them all
#              to the newest allowed. The venv installs the lock (--require-hashes), then tracksim without deps:
#              results are bit-identical only on the versions they were made with (tracksim/output/provenance.py).
# make field-check : regenerate results/field-check (MuJoCo) and results/field-check-kinematic (the baseline),
#              N = 30 replications each (FIELD_CHECK_N=…), and print the score tables (docs/results/scores.md)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean readme-reference lock field-check

LOCK := requirements.lock
FIELD_CHECK_N ?= 30

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml setup.py Makefile $(LOCK) tracksim/physics/_terramechanics_kernel.c | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

lock: | $(BIN)/python
	$(BIN)/python -m pip install --quiet uv
	$(BIN)/uv pip compile pyproject.toml --extra dev --extra ray --generate-hashes --python-version 3.11 \
		--output-file $(LOCK) $(LOCK_FLAGS)

field-check: $(STAMP)
	MUJOCO_GL=disable $(BIN)/tracksim field-check --replications $(FIELD_CHECK_N) --out results/field-check
	MUJOCO_GL=disable $(BIN)/tracksim field-check --plant kinematic --replications $(FIELD_CHECK_N) \
		--out results/field-check-kinematic
	$(BIN)/python tools/field_report.py results/field-check --baseline results/field-check-kinematic

run: $(STAMP)
	MUJOCO_GL=disable $(BIN)/tracksim reproduce table3
	MUJOCO_GL=disable $(BIN)/tracksim run sand-curved --out runs/demo --overwrite

test: $(STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pytest -n auto

lint: $(STAMP)
	$(BIN)/ruff check .

readme-reference: $(STAMP)
	$(BIN)/tracksim schema --markdown --readme README.md

bench: $(STAMP)
	$(BIN)/python bench/realtime.py

clean:
	rm -rf $(VENV) runs .pytest_cache build tracksim/physics/_terramechanics_kernel.*.so
