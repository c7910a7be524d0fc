# famcli — set-up, tests, the thesis's validation end to end, benchmarks.
# Everything a fresh machine needs is installed here into .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
FAMCLI := $(VENV)/bin/famcli
STAMP := $(VENV)/.famcli-installed
RESULTS ?= results
QUICK ?=
DATA ?=

.PHONY: install test reproduce bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider

reproduce: $(STAMP)
	$(PY) -m famcli.reproduce --out $(RESULTS) $(if $(QUICK),--quick,) $(if $(DATA),--data $(DATA),)

bench: $(STAMP)
	$(PY) -m famcli.bench --out $(RESULTS)/bench.md $(if $(DATA),--data $(DATA),$(if $(wildcard ../shared/datasets),--data ../shared/datasets,))

clean:
	rm -rf $(RESULTS) .pytest_cache
