PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(VENV)/bin/ratmotion interpolate scenes/default.toml -o out/default/motion.json --png out/default/motion.png
	$(VENV)/bin/ratmotion check scenes/default.toml --json > out/default/check.json; test $$? -le 1
	$(VENV)/bin/ratmotion sweep scenes/default.toml --png out/default/sweep.png > out/default/sweep.txt

test: $(STAMP)
	$(PY) -m pytest -p no:cacheprovider

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) out build *.egg-info
