# downhole-dynamics: every target sets up .venv (python3.12) itself.
#   make demo   Campbell diagram of the built-in thesis BHA -> out/campbell
#   make test   the whole test suite (notebooks included)
#   make fuzz   every property test with many fresh random examples
#   make bench  benchmarks -> bench/results.json
#   make docs   API reference from the docstrings + figure gallery -> docs/_build/html (Sphinx, offline)
#   make gallery  re-run the CLIs that draw docs/gallery/*.png (slow; commit the PNGs)

SHELL := /bin/bash
VENV  := .venv
PY    := $(VENV)/bin/python

# drake 1.58 needs Python 3.12. Find a working interpreter: python3.12 on PATH
# (a pyenv shim on PATH may exist without the version being active), then
# pyenv's install folders, then the usual system locations.
PYTHON312 ?= $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12*/bin/python3.12 \
	/root/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12; do \
	if $$p -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; then echo $$p; break; fi; done)

.PHONY: demo test fuzz bench docs gallery venv clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	@if [ -z "$(PYTHON312)" ]; then echo "error: python3.12 not found (drake 1.58 needs Python 3.12)"; exit 2; fi
	@if [ ! -x $(PY) ]; then $(PYTHON312) -m venv $(VENV); fi
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

demo: $(VENV)/.installed
	$(PY) analysis/campbell.py --out out/campbell --overwrite

test: $(VENV)/.installed
	MPLBACKEND=Agg $(PY) -m pytest -n 2 --dist loadfile -q

# Every property test with FUZZ_FACTOR (20) times its examples, freshly random; the seed is
# printed first and on failure (replay: make fuzz SEED=N).
fuzz: $(VENV)/.installed
	@seed=$${SEED:-$$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}; echo "fuzz seed: $$seed"; \
	HYPOTHESIS_PROFILE=fuzz MPLBACKEND=Agg $(PY) -m pytest -n 2 -q -m property -p no:randomly \
		--hypothesis-seed=$$seed --hypothesis-show-statistics || \
		{ echo "fuzz FAILED with seed $$seed (replay: make fuzz SEED=$$seed)"; exit 1; }

bench: $(VENV)/.installed
	MPLBACKEND=Agg $(PY) bench/run.py --out bench/results.json

$(VENV)/.docs-installed: $(VENV)/.installed pyproject.toml
	$(PY) -m pip install --quiet -e '.[docs]'
	@touch $@

docs: $(VENV)/.docs-installed
	MPLBACKEND=Agg $(PY) -m sphinx -q -b html docs docs/_build/html
	@echo "open docs/_build/html/index.html"

gallery: $(VENV)/.installed
	MPLBACKEND=Agg $(PY) docs/make_gallery.py

clean:
	rm -rf $(VENV) out .pytest_cache docs/_build docs/generated docs/api.rst
