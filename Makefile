# Shading Models: build, test and lint against the PyPI bpy module.
#
#   make test                 build the zip, run unit + integration tests (Blender 5.0)
#   make test BLENDER=4.5     the same against Blender 4.5 LTS (venv .venv-4.5)
#   make test-all             5.0, 4.5 and 5.3 (5.3 skipped when there is no python3.13)
#   make validator            install Khronos' glTF-Validator (npm, tools/node) for the glTF tests
#   make lint | build | venv | demo | bench | docs | fuzz | clean | distclean
#   make lesson               the classroom scene of docs/theory.md: out/lesson.blend

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := test
MAKEFLAGS += --no-print-directory

BLENDER ?= 5.0
ifeq ($(BLENDER),5.0)
VENV := .venv
else
VENV := .venv-$(BLENDER)
endif
PY := $(VENV)/bin/python

EXTENSION_ID := shading_models
VERSION := $(shell sed -n 's/^version *= *"\([^"]*\)".*/\1/p' blender_manifest.toml)
ZIP := dist/$(EXTENSION_ID)-$(VERSION).zip

# setup_venv.sh exits with this when the series' Python is not installed.
EXIT_NO_PYTHON := 3

# $(call run_script,PATH): run a repo script with the venv's Python.
run_script = if [[ ! -f $(1) ]]; then echo "make: $(1) does not exist yet" >&2; exit 1; fi; \
	echo "== $(PY) $(1)"; $(PY) $(1)

# Khronos' glTF-Validator, pinned in tools/node/package-lock.json (tests/integration/test_gltf.py).
VALIDATOR := tools/node/node_modules/gltf-validator/package.json

.PHONY: venv validator build test test-all lint demo bench docs fuzz clean distclean help

help:
	@sed -n 's/^#   //p' $(firstword $(MAKEFILE_LIST))

venv:
	@tools/setup_venv.sh $(BLENDER) $(VENV)

validator: $(VALIDATOR)

$(VALIDATOR): tools/node/package.json tools/node/package-lock.json
	@echo "== npm ci in tools/node (glTF-Validator)"
	@tools/setup_venv.sh --npm
	@cd tools/node && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

build: venv
	@echo "== build $(ZIP) with Blender $(BLENDER)"
	@$(PY) tools/build_extension.py

# pytest exits with 5 when it collected no tests: that is a failure here.
test: build validator
	@echo "== test with Blender $(BLENDER) ($(VENV))"
	@rc=0; $(PY) -m pytest tests -q || rc=$$?; \
	if [[ $$rc -eq 5 ]]; then echo "make test: pytest collected no tests: failing" >&2; exit 1; fi; \
	exit $$rc

# Runs every series even when one fails, then reports; fails if any failed.
test-all:
	@failed=(); \
	for series in 5.0 4.5 5.3; do \
		venv=.venv-$$series; [[ $$series == 5.0 ]] && venv=.venv; \
		rc=0; tools/setup_venv.sh $$series $$venv || rc=$$?; \
		if [[ $$rc -eq $(EXIT_NO_PYTHON) ]]; then \
			echo "== SKIPPED: Blender $$series tests (its Python is not on this machine)"; continue; \
		fi; \
		if [[ $$rc -ne 0 ]] || ! $(MAKE) test BLENDER=$$series; then failed+=($$series); fi; \
	done; \
	if [[ $${#failed[@]} -gt 0 ]]; then echo "== test-all FAILED for Blender: $${failed[*]}" >&2; exit 1; fi; \
	echo "== test-all passed"

lint: venv
	@echo "== lint (ruff $$($(VENV)/bin/ruff --version | cut -d' ' -f2))"
	@$(VENV)/bin/ruff check --extend-exclude '.venv*,dist,out' .

demo: build
	@$(call run_script,tools/demo.py)

bench: build
	@$(call run_script,bench/bench.py)

# The property tests with hypothesis's larger profile (20x the examples of make test; see tests/unit/strategies.py).
fuzz: venv
	@echo "== property tests, HYPOTHESIS_PROFILE=nightly"
	@HYPOTHESIS_PROFILE=nightly $(PY) -m pytest tests/unit/test_properties.py -q

docs: build
	@$(call run_script,docs/make_pictures.py)

# The classroom scene (docs/theory.md, "The classroom scene").
.PHONY: lesson
lesson: build
	@$(call run_script,tools/lesson.py)

clean:
	rm -rf dist out .pytest_cache .ruff_cache .hypothesis
	find . \( -path './.venv*' -o -path ./.git \) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf .venv .venv-* tools/node/node_modules
