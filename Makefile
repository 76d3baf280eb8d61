# wmrgen: every target sets up what it needs (virtualenv, packages, generated C).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
OUT ?= out
# Python's byte-code cache on: with PYTHONDONTWRITEBYTECODE set, every test worker and
# every `python -m wmrgen` a test starts compiles wmrgen and re-rewrites the tests'
# asserts from source (measured: collection 4.8 s against 2.8 s per worker).
unexport PYTHONDONTWRITEBYTECODE

.PHONY: all setup codegen sim verify report gallery docs test test-fast bench sample-times tuning clean

all: sim

# Packages go in with uv where it installs (from PyPI, like pip): it fetches and unpacks
# in parallel (measured on a fresh machine: 16 s with uv itself, against 63 s for pip);
# pip does the same job where uv is not to be had.
TEST_EXTRAS := test,dask,mujoco,pandas
BENCH_EXTRAS := test,dask,pandas,bench
INSTALL = $(PY) -m uv pip install --quiet --python $(PY)
define install
	if $(PY) -m uv --version >/dev/null 2>&1 || $(PY) -m pip install --quiet uv; then \
	  $(INSTALL) $(1); \
	else \
	  $(PY) -m pip install --quiet --upgrade pip && $(PY) -m pip install --quiet $(1); \
	fi
endef

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(call install,-e '.[$(TEST_EXTRAS)]')
	touch $(STAMP)

setup: $(STAMP)

codegen: $(STAMP)
	$(PY) -m wmrgen codegen

# The paper's scenarios, the check of the laws' Lyapunov claims (out/verify.json,
# which the report's claim C8 reads), then figures and the reproduction report.
sim: codegen
	$(PY) -m wmrgen verify --out $(OUT) scenarios
	$(PY) -m wmrgen sim --out $(OUT) scenarios
	$(PY) -m wmrgen real-plants --out $(OUT)
	$(PY) -m wmrgen report --out $(OUT)

# README figures (docs/*.png) and claims table, from the last `make sim`; and the
# README's grid heatmap, a sweep of the proposed law's two gains with and without slip
GRID_SWEEP := --grid gains.kD=1:6:6 --grid gains.kL=0.25,0.5,1,2,4 --grid disturbance.scale=0,1
gallery: sim
	$(PY) -m wmrgen gallery --out $(OUT)
	$(PY) -m wmrgen sweep scenarios/circle_proposed.toml $(GRID_SWEEP) --name gains_grid --force --out $(OUT)
	cp $(OUT)/gains_grid-sweep/sweep.png docs/sweep_grid.png

verify: codegen
	$(PY) -m wmrgen verify --out $(OUT) scenarios

report: $(STAMP)
	$(PY) -m wmrgen report --out $(OUT)

# The largest zoh sample time at which each law still tracks the paper's circle:
# a grid sweep per law, out/sample_times.json and docs/sample_times.png (README)
sample-times: codegen
	$(PY) -m wmrgen sample-times --out $(OUT) --figure docs/sample_times.png

# The report's tuning study: each law's gains tuned under |w|, |v| <= 5 on the paper's
# circle, and the paper's law for the worst of five poses (out/tuning.json, minutes),
# then the report again with its section
tuning: codegen
	$(PY) -m wmrgen tuning-study --out $(OUT)
	$(PY) -m wmrgen report --out $(OUT)

# docs/SCENARIOS.md from the parameters the built-in components declare
docs: $(STAMP)
	$(PY) -m wmrgen keys --builtin --write docs/SCENARIOS.md

# Every test, the slow tier included, on every core (what CI runs); each test file
# runs in one worker, so a module's fixtures (runs, builds, FMUs) are made once. The
# files go out longest first (tests/conftest.py), not in xdist's order by test count.
# One worker more than cores: the kill, install and cluster tests wait on processes
# and would leave a core idle (measured: the suite and the fast tier about 20 % faster).
WORKERS := $(shell $(PYTHON) -c "import os; print((os.cpu_count() or 1) + 1)")
XDIST := -n $(WORKERS) --dist loadfile --no-loadscope-reorder
test: codegen
	$(PY) -m pytest --benchmark-skip -q $(XDIST)

# The edit loop: every test but the slow tier (`pytest -m slow --co` lists it).
test-fast: codegen
	$(PY) -m pytest --benchmark-skip -q $(XDIST) -m "not slow"

BENCH_STAMP := $(VENV)/.bench-stamp
$(BENCH_STAMP): $(STAMP)
	$(call install,-e '.[$(BENCH_EXTRAS)]')
	touch $(BENCH_STAMP)

# Benchmarks apart from the tests: writes out/bench.json and docs/BENCHMARKS.md
bench: codegen $(BENCH_STAMP)
	$(PY) -m pytest benchmarks -q -s --benchmark-columns=min,median,rounds

clean:
	rm -rf $(OUT) generated/*/ generated/.build-*
