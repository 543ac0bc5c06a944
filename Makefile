# make run   : create .venv if missing, install tracksim into it, run the main job headless:
#              the paper's Table 3 reproduced, then the 3D demo (curved sand course, three controllers)
# make test  : same set-up (with the optional ray extra, so that the Ray backend is tested), then the test suite
# make readme-reference : rewrite README.md's scenario reference from the schema (tests/test_schema_reference.py)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean readme-reference

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml setup.py Makefile tracksim/physics/_terramechanics_kernel.c tracksim/physics/_terrain_layer_kernel.c | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,ray]"
	touch $(STAMP)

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
	rm -rf $(VENV) runs .pytest_cache build tracksim/physics/_terramechanics_kernel.*.so tracksim/physics/_terrain_layer_kernel.*.so
