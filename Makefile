# famcli — set-up, tests, the thesis's validation end to end, benchmarks.
# Everything a fresh machine needs is installed here into .venv.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
FAMCLI := $(VENV)/bin/famcli
STAMP := $(VENV)/.famcli-installed
RESULTS ?= results
QUICK ?=
# TEST_JOBS: pytest workers of make test and make test-fast (1: one process)
TEST_JOBS ?= 2
# SCALE: sizes of the benchmark's scaling section (small | default | large), e.g. make bench SCALE=small
SCALE ?=
# DATA: a folder holding the catalogue's panoramas, e.g. famcli's dataset cache after `make fetch-data`
DATA ?=
# FROM: fetch-data imports from this local copy instead of downloading
FROM ?=

.PHONY: install cross-tools test test-fast reproduce fetch-data docs-timings bench clean mutants

install: $(STAMP)

# constraints.txt pins every package to the versions CI last passed with (docs/developing.md).
$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	$(PY) -m compileall -q famcli
	touch $(STAMP)

# The whole suite on two workers (pytest-xdist; --dist loadfile keeps a file's module fixtures to one
# worker, so each expensive recording is made once; tests/conftest.py starts the longest files first).
# TEST_JOBS=1 runs it (and test-fast) in one process.
# This machine sets PYTHONDONTWRITEBYTECODE, so every famcli a test starts (about 200) would compile famcli's
# modules again and each worker would rewrite every test file's asserts (7 s of its 9 s collection): the tests
# write bytecode (__pycache__/, ignored by git), as Python does by default.
TEST_ENV := PYTHONDONTWRITEBYTECODE=

# The cross compilers and user-mode emulators tests/test_export_builds.py builds and runs the exported C with
# (aarch64 and armhf, Debian's packages), installed with apt-get when a tool is missing: a no-op when all four
# are on PATH. apt-get update runs only if the install fails without it (stale or absent package lists).
# Where nothing can be installed (no apt-get, not root and no password-less sudo) it warns and goes on: the
# tests then skip the cross builds with the reason (under CI=true they fail). Measured in docs/developing.md.
CROSS_TOOLS := aarch64-linux-gnu-gcc arm-linux-gnueabihf-gcc qemu-aarch64 qemu-arm
CROSS_PACKAGES := gcc-aarch64-linux-gnu gcc-arm-linux-gnueabihf libc6-dev-arm64-cross libc6-dev-armhf-cross qemu-user
APT_GET := $(if $(filter 0,$(shell id -u)),,sudo -n )apt-get -o DPkg::Lock::Timeout=300
cross-tools:
	@missing=; for t in $(CROSS_TOOLS); do command -v $$t >/dev/null 2>&1 || missing="$$missing $$t"; done; \
	[ -z "$$missing" ] && exit 0; \
	echo "cross-tools: missing$$missing: apt-get install $(CROSS_PACKAGES)"; \
	if ! command -v apt-get >/dev/null 2>&1; then \
		echo "cross-tools: warning: no apt-get here; install$$missing by hand (the cross builds are skipped without them)"; \
		exit 0; \
	fi; \
	DEBIAN_FRONTEND=noninteractive $(APT_GET) install -y -q --no-install-recommends $(CROSS_PACKAGES) \
		|| { $(APT_GET) update -q && DEBIAN_FRONTEND=noninteractive $(APT_GET) install -y -q --no-install-recommends $(CROSS_PACKAGES); } \
		|| echo "cross-tools: warning: apt-get could not install $(CROSS_PACKAGES)"; \
	for t in $(CROSS_TOOLS); do command -v $$t >/dev/null 2>&1 \
		|| echo "cross-tools: warning: $$t is still not on PATH (its builds in tests/test_export_builds.py are skipped)"; done

test: $(STAMP) cross-tools
	$(TEST_ENV) $(PY) -m pytest -q -p no:cacheprovider $(if $(filter-out 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadfile --no-loadscope-reorder,)

# The fast loop (docs/developing.md): every test file, without the whole-pipeline tests and the tests
# tests/heavy-tests.txt lists; under a minute on 2 idle cores.
test-fast: $(STAMP) cross-tools
	$(TEST_ENV) $(PY) -m pytest -q -p no:cacheprovider -m "not slow" --fast $(if $(filter-out 1,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadfile --no-loadscope-reorder,)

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
	$(PY) -m famcli.bench --out $(RESULTS)/bench.md $(if $(DATA),--data $(DATA),) $(if $(SCALE),--scale $(SCALE),)

# Mutation testing of the science core, homing/ and export/ (docs/testing.md; not in CI). mutmut mutates the files listed in
# pyproject.toml [tool.mutmut] and runs only the tests that reach each mutant. MUTANTS narrows the run
# to some modules (mutant-name globs, e.g. MUTANTS='famcli.analysis.*'); real data must be present
# (CI=true turns a missing dataset into a failure, never a skip that would let mutants survive).
# OMP_NUM_THREADS=1: mutmut forks each mutant from a process that has run the tests, and a forked child
# waits forever on the parent's OpenMP threads (scikit-learn's k-means): a false "timeout" counted as killed.
MUTANTS ?=
MUTANT_JOBS ?= 2
SHARED_DATASETS ?= $(abspath $(CURDIR)/../shared/datasets)
# mutants/ is made afresh: mutmut re-copies changed Python files only, so a kept copy would test the old C
# templates (famcli/export/templates) against new code.
mutants: $(STAMP)
	rm -rf mutants
	OMP_NUM_THREADS=1 CI=true FAMCLI_MUTANTS=1 FAMCLI_SHARED_DATASETS=$(SHARED_DATASETS) $(VENV)/bin/mutmut run --max-children $(MUTANT_JOBS) $(MUTANTS) \
		> mutants.log 2>&1 || (tail -n 20 mutants.log; exit 1)
	@printf "%-28s %7s %7s %8s %7s\n" module killed timeout survived score
	@$(VENV)/bin/mutmut results --all true 2>/dev/null | awk -F': ' \
		'{ gsub(/^ +/, "", $$1); split($$1, p, "."); m = p[1] "." p[2] "." p[3]; sub(/\.x.*/, "", m); \
		   n[m, $$2]++; mods[m] = 1 } \
		 END { for (m in mods) { k = n[m, "killed"]; t = n[m, "timeout"]; s = n[m, "survived"] + n[m, "no tests"]; \
		   if (k + t + s) printf "%-28s %7d %7d %8d %6.1f%%\n", m, k, t, s, 100 * (k + t) / (k + t + s) } }' | sort
	@echo "survivors: $(VENV)/bin/mutmut results; one mutant's diff: $(VENV)/bin/mutmut show NAME"

clean:
	rm -rf $(RESULTS) .pytest_cache mutants mutants.log
