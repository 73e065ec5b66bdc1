# The two README commands: `make demo` (rig the procedural sample) and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (Python 3.11)"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m lazyrig.cli sample -o demo_out/sample
	$(PY) -m lazyrig.cli rig demo_out/sample/mannequin.obj demo_out/sample/walk.bvh \
		-o demo_out/mannequin.glb -o demo_out/mannequin.fbx \
		--report demo_out/report.json --png demo_out/rig.png
	@echo "demo outputs in demo_out/"

test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

bench: $(STAMP)
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf demo_out .pytest_cache
