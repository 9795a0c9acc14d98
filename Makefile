# Curved Glass Reflections: one entry point for setup, demo, tests, packaging and bench.
# The main bpy version is 4.5 LTS; the suite also runs under 4.2 LTS and 5.3.

BPY ?= 4.5
PYTHON = .venv/bpy-$(BPY)/bin/python
PYTEST = $(PYTHON) -m pytest -q -p no:cacheprovider

.PHONY: setup demo test test-matrix test-real zip validate bench bench-quick soak clean

setup:
	@tools/setup.sh $(BPY) >/dev/null

demo: setup
	$(PYTHON) tools/demo.py --out out/demo

test: setup
	CGR_OPENJD=$$(tools/setup_openjd.sh) CGR_REQUIRE_OPENJD=1 $(PYTEST) tests

# MATRIX_PRUNE=1 removes each venv the matrix itself created, once its run is
# done, so a clean clone holds at most two bpy venvs at a time (CI's disk).
test-matrix:
	@for v in 4.2 4.5 5.3; do \
	  echo "== bpy $$v"; \
	  made=; [ -x .venv/bpy-$$v/bin/python ] || made=1; \
	  tools/setup.sh $$v >/dev/null || exit 1; \
	  .venv/bpy-$$v/bin/python -m pytest -q -p no:cacheprovider tests --ignore=tests/real_blender || exit 1; \
	  if [ -n "$(MATRIX_PRUNE)" ] && [ -n "$$made" ] && [ "$$v" != "$(BPY)" ]; then rm -rf .venv/bpy-$$v; fi; \
	done

test-real: setup
	CGR_OPENJD=$$(tools/setup_openjd.sh) CGR_REQUIRE_REAL_BLENDER=1 $(PYTEST) tests/real_blender

zip: setup
	tools/blender_ext.sh build dist

validate: setup
	tools/blender_ext.sh validate dist

bench: setup
	$(PYTHON) tools/cgr.py bench --out bench

bench-quick: setup
	$(PYTHON) tools/cgr.py bench --quick --out bench

soak: setup
	$(PYTHON) tools/soak.py --steps 10000

clean:
	rm -rf dist out .pytest_cache
