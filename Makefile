# make run        : create .venv if missing, install tracksim into it (only what the main job needs), run the main
#                   job headless: the paper's Table 3 reproduced, then the 3D demo (curved sand course, three
#                   controllers)
# make test       : the same venv plus the dev tools and the optional ray extra (its backend is tested), the suite
# make lint       : ruff, then the type check (mypy over tracksim/ and tracksim_controllers/, [tool.mypy])
# make docs       : the documentation site (mkdocs build --strict into site/); make docs-serve to view it
# make docs-check : build, serve on localhost, load every page in headless Chromium (screenshots in
#                   docs/screenshots/), and the demo recording's first view in the Rerun viewer
# make figures    : the pictures of the README and the docs (tracksim render, the demo run's plots)
# make docs-reference : regenerate the scenario and CLI reference pages (tests/test_schema_reference.py,
#                   tests/test_docs.py); make readme-reference does the scenario page only
# make lock       : rewrite requirements-dev.lock (exact versions with hashes: the dependencies and every extra)
#                   from pyproject.toml's ranges, keeping what it pins (LOCK_FLAGS=--upgrade moves all to the newest
#                   allowed), and requirements.lock, the subset make run installs, at the same versions. Every venv
#                   installs a lock (--require-hashes), then tracksim without dependencies: results are bit-identical
#                   only on the versions they were made with (tracksim/output/provenance.py records them).
# make field-check : regenerate results/field-check (MuJoCo) and results/field-check-kinematic (the baseline),
#                   N = 30 replications each (FIELD_CHECK_N=…), and print the score tables (docs/results/scores.md)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean readme-reference docs-reference docs docs-serve docs-check figures \
	system-render system-browser lock field-check

LOCK     := requirements.lock
DEV_LOCK := requirements-dev.lock
FIELD_CHECK_N ?= 30

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

DEV_STAMP  := $(VENV)/.installed-dev
DOCS_STAMP := $(DEV_STAMP)
# setuptools' editable installs always end with an information-only notice ("Editable installation. Please be
# careful with folders in your working directory..."); it is not about this project, so it is not shown.
PIP := PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet --disable-pip-version-check
# mkdocs-material prints a banner about its successor on every build
export NO_MKDOCS_2_WARNING := 1

$(STAMP): pyproject.toml setup.py Makefile $(LOCK) $(wildcard tracksim/physics/*.c) | $(BIN)/python
	$(PIP) --upgrade pip
	$(PIP) --require-hashes -r $(LOCK)
	$(PIP) --no-deps -e .
	touch $(STAMP)

# the dev tools, the ray, render and docs extras, at the versions of the dev lock
$(DEV_STAMP): $(STAMP) $(DEV_LOCK)
	$(PIP) --require-hashes -r $(DEV_LOCK)
	touch $(DEV_STAMP)

lock: | $(BIN)/python
	$(PIP) uv
	$(BIN)/uv pip compile pyproject.toml --all-extras --generate-hashes --python-version 3.11 --quiet \
		--output-file $(DEV_LOCK) $(LOCK_FLAGS)
	$(BIN)/uv pip compile pyproject.toml --generate-hashes --python-version 3.11 --quiet --constraint $(DEV_LOCK) \
		--output-file $(LOCK)

field-check: $(STAMP)
	MUJOCO_GL=disable $(BIN)/tracksim field-check --replications $(FIELD_CHECK_N) --out results/field-check
	MUJOCO_GL=disable $(BIN)/tracksim field-check --plant kinematic --replications $(FIELD_CHECK_N) \
		--out results/field-check-kinematic
	$(BIN)/python tools/field_report.py results/field-check --baseline results/field-check-kinematic

run: $(STAMP)
	MUJOCO_GL=disable $(BIN)/tracksim reproduce table3
	MUJOCO_GL=disable $(BIN)/tracksim run sand-curved --out runs/demo --overwrite

test: $(DEV_STAMP)
	MUJOCO_GL=disable $(BIN)/python -m pytest -n auto

lint: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

readme-reference: $(STAMP)
	$(BIN)/tracksim schema --markdown --readme docs/reference/scenario.md

docs-reference: readme-reference
	$(BIN)/python docs/cli_reference.py

# Debian packages, installed where missing (root, as on CI): headless OpenGL for MuJoCo (EGL with Mesa's llvmpipe),
# and Chromium with its WebDriver, Xvfb and Mesa's Vulkan driver (the Rerun viewer) for the browser check.
RENDER_DEBS  := libegl1 libegl-mesa0 libgl1-mesa-dri
BROWSER_DEBS := chromium chromium-driver xvfb xauth mesa-vulkan-drivers fonts-dejavu-core
system-render:
	@dpkg -s $(RENDER_DEBS) >/dev/null 2>&1 || { apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(RENDER_DEBS); }

system-browser:
	@dpkg -s $(BROWSER_DEBS) >/dev/null 2>&1 || { apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(BROWSER_DEBS); }

docs: $(DOCS_STAMP)
	$(BIN)/mkdocs build --strict --quiet

docs-serve: $(DOCS_STAMP)
	$(BIN)/mkdocs serve --dev-addr 127.0.0.1:8000

# The demo's recording, as make run writes it (the Rerun screenshot of docs-check).
runs/demo/recording.rrd: | $(STAMP)
	MUJOCO_GL=disable $(BIN)/tracksim run sand-curved --out runs/demo --overwrite

docs-check: docs system-render system-browser runs/demo/recording.rrd
	MUJOCO_GL=disable $(BIN)/python docs/check_site.py --site site --recording runs/demo/recording.rrd \
		--screenshots docs/screenshots

figures: $(DOCS_STAMP) system-render runs/demo/recording.rrd
	$(BIN)/tracksim render sand-curved --time 20 --size 960x540 --multisamples 4 --out docs/figures/vehicle-sand.png
	$(BIN)/tracksim render loose-sand-deformable --time 14 --size 960x540 --multisamples 4 --out docs/figures/ruts.png
	$(BIN)/tracksim render sand-curved --controllers morin,adrc,hbz --time 40 --size 420x315 --multisamples 4 \
		--out docs/figures/side-by-side.png
	cp runs/demo/cross_track.png docs/figures/

bench: $(STAMP)
	$(BIN)/python bench/realtime.py

clean:
	rm -rf $(VENV) runs site .pytest_cache build tracksim/physics/_terramechanics_kernel.*.so \
		tracksim/physics/_terrain_layer_kernel.*.so
