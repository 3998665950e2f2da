PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo gallery test test-all bench bytecode clean

# test processes (pytest-xdist); the suite's budget is measured with 2, CI's core count
TEST_JOBS ?= 2

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# Bytecode of the package's own sources.  pip compiles a regular install; an editable one is
# compiled here (also where PYTHONDONTWRITEBYTECODE is set, which otherwise makes every
# ratmotion process -- each command, test subprocess and batch worker -- compile its modules
# again at start-up).  Up-to-date files are skipped.
bytecode: $(STAMP)
	$(PY) -m compileall -q ratmotion motions geometry planning

# the README's first command; then the pictures of docs/gallery.md into out/gallery/
# (`make gallery` copies them into docs/gallery/)
demo: bytecode
	$(VENV)/bin/ratmotion plan scenes/default.toml --out out/default
	@echo "wrote out/default/motion.json, result.json and plan.png"
	@mkdir -p out/gallery
	$(VENV)/bin/ratmotion plan scenes/plan_cluttered.toml --out out/gallery/plan_cluttered --gif out/gallery/plan_cluttered.gif --quiet
	$(VENV)/bin/ratmotion check scenes/thin_wall.toml --png out/gallery/thin_wall_check.png --gif out/gallery/thin_wall_check.gif || [ $$? -eq 1 ]  # (exit 1: the collision it shows)
	$(VENV)/bin/ratmotion plan scenes/plan_spatial_window.toml --out out/gallery/plan_spatial_window --gif out/gallery/plan_spatial_window.gif --html out/gallery/plan_spatial_window.html --quiet
	$(VENV)/bin/ratmotion sweep scenes/spatial_hollow.toml --rel-gap 0.05 --png out/gallery/spatial_hollow_sweep.png
	$(VENV)/bin/ratmotion fourbar scenes/fourbar/paper_like.toml --png out/gallery/fourbar.png --gif out/gallery/fourbar.gif
	@echo "wrote the gallery's pictures and animations into out/gallery/ (docs/gallery.md)"

gallery: demo
	mkdir -p docs/gallery
	cp out/gallery/*.png out/gallery/*.gif docs/gallery/
	cp out/gallery/plan_cluttered/plan.png docs/gallery/plan_cluttered.png

test: bytecode
	$(PY) -m pytest -p no:cacheprovider -n $(TEST_JOBS) --dist worksteal

# the property tests with their full example counts (HYPOTHESIS_PROFILE=full, see tests/conftest.py)
test-all: bytecode
	HYPOTHESIS_PROFILE=full $(PY) -m pytest -p no:cacheprovider -n $(TEST_JOBS) --dist worksteal

$(VENV)/.bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(VENV)/.bench

bench: $(VENV)/.bench bytecode
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) out build *.egg-info
	find ratmotion motions geometry planning -name __pycache__ -prune -exec rm -rf {} +
