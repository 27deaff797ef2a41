# Bootstraps a local virtual environment from nothing and runs the two jobs of the README.
#   make demo   the main job on the bundled default data
#   make test   the test suite (what CI runs, see .ci/run)
#   make bench  the benchmarks: each writes benchmarks/results/<name>.md
#   make docs   copies the results tables into README.md and docs/ (after make demo: its table too)

PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.hillmj-installed
OUT    ?= out/demo
export MUJOCO_GL ?= egl

.PHONY: demo test test-all bench docs docs-check lint clean clean-numba-cache plugin

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# the CPU build of torch first: pinned, so nothing later pulls a CUDA build
	$(PY) -m pip install torch==2.13.0
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

# the MuJoCo engine plugin for the installed MuJoCo, compiled here once (and again when its C
# sources change) rather than by the first process that imports mujoco; prints the library's path
plugin: $(STAMP)
	$(PY) -m hillmj.mujoco.plugin

demo: $(STAMP) plugin
	$(PY) scripts/demo.py --out $(OUT) $(if $(FORCE),--force)

test: $(STAMP) plugin
	$(PY) -m pytest -q -n 2

test-all: $(STAMP) plugin
	$(PY) -m pytest -q -n 2 -m "slow or not slow"

bench: $(STAMP) plugin
	$(PY) benchmarks/run.py

# every <!-- results: PATH --> block of the pages from its file; a demo run's table first, when
# there is one in $(OUT) (docs/results/ keeps the committed copies)
docs: $(STAMP)
	$(PY) scripts/update_docs.py $(if $(wildcard $(OUT)/demo.md),--from $(OUT))

docs-check: $(STAMP)
	$(PY) scripts/update_docs.py --check

lint: $(STAMP)
	$(PY) -m ruff check hillmj models envs scripts tests benchmarks
	$(PY) -m ruff format --check hillmj models envs scripts tests benchmarks

# numba's on-disk cache does not notice changes in functions a cached function calls
clean-numba-cache:
	find . -not -path './$(VENV)/*' \( -name '*.nbi' -o -name '*.nbc' \) -delete

clean: clean-numba-cache
	rm -rf $(VENV) build dist *.egg-info hillmj/mujoco/plugin/lib
