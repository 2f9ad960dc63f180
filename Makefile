# Two commands set everything up on a fresh machine: `make run` and `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
ARGS   ?=

.PHONY: run test bench install clean

$(PY):
	python3 -m venv $(VENV)

# Re-install when the project's metadata changes.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	# MAVProxy without its GUI dependencies (wxPython, opencv): the tests drive its console.
	$(PY) -m pip install -q --no-deps 'MAVProxy==1.8.75'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/rov-vehicle $(ARGS)

test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: $(STAMP)
	@for f in bench/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info

# the paper's helix (paper eq. 16 shape, a tenth of its size) flown with rov-gcs, recorded and plotted.
# Ports: MAVLink commands on DEMO_PORT, the recorder's tlog on DEMO_PORT+1, zenoh on DEMO_ZENOH.
DEMO_DIR   ?= demo-out
DEMO_PORT  ?= 14550
DEMO_ZENOH ?= tcp/127.0.0.1:7447
.PHONY: demo
demo: $(STAMP)
	@set -e; rm -rf $(DEMO_DIR); mkdir -p $(DEMO_DIR); \
	G="$(VENV)/bin/rov-gcs --connect udpin:127.0.0.1:$(DEMO_PORT) --timeout 30"; \
	$(VENV)/bin/rov-vehicle --speedup 10 --store $(DEMO_DIR)/store --zenoh-listen $(DEMO_ZENOH) \
	  --mavlink udpout:127.0.0.1:$(DEMO_PORT) --mavlink udpout:127.0.0.1:$$(($(DEMO_PORT) + 1)) \
	  > $(DEMO_DIR)/vehicle.log 2>&1 & vpid=$$!; rpid=; \
	trap 'kill $$rpid $$vpid 2>/dev/null || true' EXIT; \
	$$G wait ready --timeout 60; \
	$$G param set FS_GCS_TIMEOUT 60; \
	$(VENV)/bin/rov-gcs --connect udpin:127.0.0.1:$$(($(DEMO_PORT) + 1)) record $(DEMO_DIR)/helix.npz \
	  --zenoh $(DEMO_ZENOH) --tlog $(DEMO_DIR)/helix.tlog > $(DEMO_DIR)/record.json & rpid=$$!; \
	sleep 2; $$G mode GUIDED; $$G arm; $$G depth 2; $$G wait depth 2 --tol 0.1 --timeout 60; \
	$$G helix --radius 10 --depth-per-turn 1.2566 --turns 1 --speed 0.5; \
	$$G wait mission-complete --timeout 600; $$G disarm; \
	kill -TERM $$rpid; wait $$rpid; rpid=; \
	$(VENV)/bin/rov-gcs plot $(DEMO_DIR)/helix.npz --out $(DEMO_DIR)/plots; \
	echo "figures in $(DEMO_DIR)/plots, telemetry $(DEMO_DIR)/helix.npz, MAVLink $(DEMO_DIR)/helix.tlog"
