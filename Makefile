# aoa-vs: two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out
JOBS   ?= 2

.PHONY: venv demo test lint docs wheel-check bench paper paper-aircraft clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $@

venv: $(BIN)/.installed

## demo: set up, then generate -> fit -> validate on scenarios/demo.toml
demo: venv
	$(BIN)/aoa-vs generate scenarios/demo.toml --out $(OUT)/demo/data --jobs $(JOBS)
	$(BIN)/aoa-vs fit $(OUT)/demo/data --out $(OUT)/demo/models
	$(BIN)/aoa-vs validate $(OUT)/demo/models/*.json $(OUT)/demo/data --out $(OUT)/demo/report
	@echo "demo report: $(OUT)/demo/report/report.html"

## test: the test suite (CI runs exactly this)
test: venv
	$(BIN)/ruff check .
	$(BIN)/pytest -q

lint: venv
	$(BIN)/ruff check .

## docs: the documentation site (docs/ + API reference from the docstrings), offline and strict
## (a warning fails the build) -> out/site/index.html
$(BIN)/.docs: pyproject.toml | venv
	$(BIN)/pip install --quiet -e ".[test,docs]"
	touch $@

docs: $(BIN)/.docs
	$(BIN)/python docs/stage.py out/docs-src
	$(BIN)/mkdocs build --strict --quiet
	@echo "documentation: out/site/index.html"

## wheel-check: build the wheel, install it in a fresh venv, run the demo from a temporary folder
wheel-check:
	bash .ci/wheel-check

clean:
	rm -rf $(OUT) .pytest_cache

## bench: every bench/bench_*.py, each writing bench/results/<name>.json
bench: venv
	@# SysIdentPy 0.9.0 pins numpy<=2.3.5 but runs on ours: install it without its pins.
	$(BIN)/pip install --quiet --no-deps "sysidentpy==0.9.0"
	$(BIN)/pip install --quiet "fastcan>=0.4"
	@set -e; for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b; done

## paper: the paper's experiment (3 regimes, paper flight counts, light/moderate/severe
## turbulence) -> $(OUT)/paper/report/report.html and bench/results/paper.md
SEEDS ?= 5
paper: venv
	$(BIN)/python -m aoa_vs.assess.paper --out $(OUT)/paper --jobs $(JOBS) --seeds $(SEEDS) \
		--fit-config scenarios/fit-paper.toml

## paper-aircraft: the same experiment on another aircraft (AIRCRAFT=fokker100|737), scenarios
## scenarios/$(AIRCRAFT)-<regime>.toml, fit config scenarios/fit-paper-$(AIRCRAFT).toml if it
## exists (else scenarios/fit-paper.toml) -> bench/results/paper-$(AIRCRAFT).md/.json
AIRCRAFT ?= 737
AIRCRAFT_FIT ?= $(firstword $(wildcard scenarios/fit-paper-$(AIRCRAFT).toml) scenarios/fit-paper.toml)
paper-aircraft: venv
	$(BIN)/python -m aoa_vs.assess.paper --aircraft $(AIRCRAFT) --out $(OUT)/paper-$(AIRCRAFT) \
		--jobs $(JOBS) --seeds $(SEEDS) --fit-config $(AIRCRAFT_FIT)
