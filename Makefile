# Two commands do everything on a fresh machine (Python 3.11 and the package registries):
#   make train   create .venv if missing, train on the default config, evaluate, print the outputs
#   make test    create .venv if missing, lint, check formatting, run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# pytest-xdist workers: one per core (tests run one torch thread each)
TEST_WORKERS ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: train test lint clean-venv

# Installed without byte-compiling (~35 s of a ~70 s install here): each module is compiled when a
# process first imports it and its .pyc kept, so only what runs is compiled, once. Where the
# environment sets PYTHONDONTWRITEBYTECODE no .pyc would ever be kept and every process would compile
# every module it imports again, so the targets below clear it for the venv's processes.
$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q --no-compile torch==2.13.0
	$(PY) -m pip install -q --no-compile -e ".[test]"
	touch $(STAMP)

train: $(STAMP)
	PYTHONDONTWRITEBYTECODE= $(PY) pipelines/train.py

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint
	PYTHONDONTWRITEBYTECODE= $(PY) -m pytest -n $(TEST_WORKERS) --dist worksteal; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests: failing"; exit 1; fi; exit $$rc

clean-venv:
	rm -rf $(VENV)
