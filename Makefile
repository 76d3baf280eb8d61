# wmrgen: every target sets up what it needs (virtualenv, packages, generated C).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
OUT ?= out

.PHONY: all setup codegen sim verify gallery test bench clean

all: sim

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

codegen: $(STAMP)
	$(PY) -m wmrgen codegen

# verify first: the report that sim writes takes claim C8 from out/verify.json
sim: codegen
	$(PY) -m wmrgen verify --out $(OUT) scenarios
	$(PY) -m wmrgen sim --out $(OUT) scenarios

# README figures (docs/*.png) and claims table, from the last `make sim`
gallery: sim
	$(PY) -m wmrgen gallery --out $(OUT)

verify: codegen
	$(PY) -m wmrgen verify --report --out $(OUT) scenarios

test: codegen
	$(PY) -m pytest --benchmark-skip -q

BENCH_STAMP := $(VENV)/.bench-stamp
$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

# Benchmarks apart from the tests: writes out/bench.json and docs/BENCHMARKS.md
bench: codegen $(BENCH_STAMP)
	$(PY) -m pytest benchmarks -q -s --benchmark-columns=min,median,rounds

clean:
	rm -rf $(OUT) generated/*/ generated/.build-*
