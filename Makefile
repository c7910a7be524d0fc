# famcli — set-up, tests, the thesis's validation end to end, benchmarks.
# Everything a fresh machine needs is installed here into .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
FAMCLI := $(VENV)/bin/famcli
STAMP := $(VENV)/.famcli-installed
RESULTS ?= results
QUICK ?=
# DATA: a folder holding the catalogue's panoramas, e.g. famcli's dataset cache after `make fetch-data`
DATA ?=
# FROM: fetch-data imports from this local copy instead of downloading
FROM ?=

.PHONY: install test reproduce fetch-data docs-timings bench clean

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

# Every catalogue dataset (about 24 MB, SHA-256 verified) into famcli's cache, or into DATA if given.
fetch-data: $(STAMP)
	$(FAMCLI) datasets fetch --all $(if $(DATA),--cache $(DATA),) $(if $(FROM),--from $(FROM),)
	@echo "fetched into: $(if $(DATA),$(DATA),$$($(FAMCLI) datasets list | sed -n 's/^cache: //p'))  (make reproduce DATA=that folder)"

# Run make reproduce, then rewrite the timings and results tree in the guide from its results.
docs-timings: reproduce
	$(PY) docs/tools/generated.py --results $(RESULTS) docs/getting-started.md docs/index.md

bench: $(STAMP)
	$(PY) -m famcli.bench --out $(RESULTS)/bench.md $(if $(DATA),--data $(DATA),)

clean:
	rm -rf $(RESULTS) .pytest_cache
