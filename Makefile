# Set-up and everyday commands. `make demo` and `make test` work on a fresh machine:
# they create .venv and install the project (pinned in pyproject.toml) themselves.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
MODEL  ?= models/4t50mex_pack4.toml
SCENARIO ?= models/scenario_default.toml

.PHONY: venv demo demo-solver test soak fmus fmus-standalone check bench bench-twin clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (Python 3.11 is required)"; exit 1; }
	@echo "== setting up $(VENV): Python 3.11 virtual environment with the pinned dependencies of pyproject.toml"
	@echo "   (pip, quiet: usually 30 s to 1 min; once, and again only when pyproject.toml changes)"
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	@echo "== compiling the solver's numba kernels into ~/.cache/ringpack/numba"
	@echo "   (the first time: measured 205-296 s on a 2-core machine shared with other jobs, 167 s of CPU time;"
	@echo "   a few seconds when the cache is there)"
	$(PY) -m ringpack.warmup
	touch $(STAMP)

venv: $(STAMP)

# build the three FMUs, run the default twin scenario (-> runs/default.mcap), replay it as PNGs and CSV
demo: $(STAMP)
	@echo "== 1/3 building Engine.fmu, Lubricator.fmu, RingPack.fmu into build/fmus (usually 10-20 s)"
	$(PY) -m twin build --model $(MODEL)
	@echo "== 2/3 running the default scenario, 8 engine cycles recorded to runs/default.mcap (usually 20-40 s;"
	@echo "   --force: the demo replaces the recording of an earlier demo)"
	$(PY) -m twin run $(SCENARIO) --force
	@echo "== 3/3 replaying it: summary, PNG plots, CSV files and a Foxglove layout (usually 15-30 s)"
	$(PY) -m twin replay runs/default.mcap --plot runs/default_plots --csv runs/default_csv --foxglove-layout

# the solver alone: a few cycles of the 4-ring pack, summary and build/demo/ringpack_demo.png
demo-solver: $(STAMP)
	$(PY) -m ringpack.demo

# the suite in TEST_WORKERS pytest-xdist workers, each test file in one worker (tests/conftest.py:
# the expensive session fixtures are built once for all of them); TEST_WORKERS=0 runs it in one process
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# long runs (2,000 cycles of the default scenario at its 0.125 deg sub-steps, 300 at 0.5 deg) and the step study: about 25 minutes (17 + 7 measured 2026-12-24 beside other jobs)
soak: $(STAMP)
	$(PY) -m pytest -q -m soak tests/soak

fmus: $(STAMP)
	$(PY) -m twin build --model $(MODEL)

# the same FMUs with their own CPython 3.11 and packages: they run where no Python is installed
fmus-standalone: $(STAMP)
	$(PY) -m twin build --standalone --model $(MODEL) --out build/fmus-standalone

check: fmus
	$(PY) -m twin check

bench: $(STAMP)
	$(PY) -m ringpack.bench

bench-twin: fmus
	$(PY) -m twin bench

clean:
	rm -rf build runs .pytest_cache
