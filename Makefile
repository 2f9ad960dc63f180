# Two commands set everything up on a fresh machine: `make run` and `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
ARGS   ?=

.PHONY: run test bench soak kill9 install kernels clean

$(PY):
	python3 -m venv $(VENV)

# Re-install when the project's metadata changes.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	# MAVProxy without its GUI dependencies (wxPython, opencv): the tests drive its console.
	$(PY) -m pip install -q --no-deps 'MAVProxy==1.8.75'
	touch $(STAMP)

# rov-vehicle's numba kernels compiled ahead of time (numba.pycc; gcc and Python's headers): the vehicle then starts
# without importing numba (compiled/__init__.py). Rebuilt when a source changes; until then the vehicle uses the JIT
# and says so. Written last: the manifest. A failed build (no C compiler) does not stop run or test, which then use
# the JIT: the manifest is not written, so every later make tries again (a second when there is no compiler).
AOT := compiled/_aot.json
$(AOT): $(STAMP) compiled/__init__.py $(wildcard sim/*.py sim/*/*.py autopilot/*.py autopilot/*/*.py)
	$(PY) -m sim.sitl.aot || echo "make: the kernels were not compiled ahead of time; rov-vehicle will use numba's JIT"

kernels: $(AOT)

install: $(STAMP) $(AOT)

run: $(STAMP) $(AOT)
	$(VENV)/bin/rov-vehicle $(ARGS)

# The suite spends most of its time waiting on protocols paced in wall time (lossy links, GCS timeouts, vehicles
# at 1x): one process used about one core of two (16 min). Three pytest-xdist workers, each running whole files
# (module fixtures stay on one worker), take the files longest first (tests/suite_order.py; --no-loadscope-reorder
# keeps that order, where xdist would sort by number of tests): 7 min 20 s in a fresh clone's CI run at 4074861,
# 2026-12-17, 1221 passed, 6 skipped, where xdist's own order took 9 min 13 s that day (README). PYTEST_ARGS= runs
# it in one process.
PYTEST_ARGS ?= -n 3 --dist loadfile --no-loadscope-reorder
test: $(STAMP) $(AOT)
	$(PY) -m pytest -q $(PYTEST_ARGS)

# soak.py (24 simulated hours, ~40 min) and kill9.py (100 kill -9s) are long runs of their own: make soak, make kill9
bench: $(STAMP)
	@for f in $(filter-out bench/soak.py bench/kill9.py,$(wildcard bench/*.py)); do echo "== $$f"; $(PY) $$f || exit 1; done

soak: $(STAMP)
	$(PY) bench/soak.py

kill9: $(STAMP)
	$(PY) bench/kill9.py

clean:
	rm -rf $(VENV) build *.egg-info compiled/_aot.*

# the paper's helix (paper eq. 16 shape, a tenth of its size) flown with rov-gcs, recorded and plotted, on a
# vehicle of the demo's own: free ports (or DEMO_PORT, DEMO_ZENOH), its own store; see gcs_tools/demo.py.
DEMO_DIR   ?= demo-out
DEMO_PORT  ?=
DEMO_ZENOH ?=
DEMO_ARGS  ?=
.PHONY: demo
demo: $(STAMP)
	$(PY) -m gcs_tools.demo --out $(DEMO_DIR) $(if $(DEMO_PORT),--port $(DEMO_PORT)) \
	  $(if $(DEMO_ZENOH),--zenoh $(DEMO_ZENOH)) $(DEMO_ARGS)

# the README's commands top to bottom on a fresh clone of this checkout (free ports, a scratch HOME), make demo
# beside the running vehicle included; each step works or fails with its one-line reason (tests/walkthrough.py).
# WALK_ARGS=--suite runs the whole test suite too; --only SECTION the steps under one heading.
.PHONY: walkthrough
walkthrough: $(STAMP)
	$(PY) tests/walkthrough.py $(WALK_ARGS)
