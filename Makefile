# VSC stack: the two commands of the README (make demo, make test) and their helpers.
# Every target that starts ROS 2 processes keeps DDS on this machine and on a domain of its own.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PACKAGES := vsc_plant vsc_controller vsc_allocator vsc_bringup
SETUP_FILES := $(foreach p,$(PACKAGES),src/$(p)/setup.py src/$(p)/setup.cfg src/$(p)/package.xml)

# DDS discovery on loopback only. Every run claims a ROS domain of its own (each test, the
# demo's workers, the benchmark, the soak: vsc_bringup.domains), unless ROS_DOMAIN_ID is set.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: venv test demo bench soak clean help

help:
	@echo "make test   - create .venv from requirements.txt and run the test suite"
	@echo "make demo   - create .venv and run the main job (paper reproduction, FMVSS 126)"
	@echo "make bench  - run the benchmark suite (never part of make test)"
	@echo "make soak   - 10 minutes of simulated time in lockstep with random faults injected"

# The venv is rebuilt only when the pinned requirements change; the packages are (re)installed
# in editable mode only when their setup files change. Both steps are idempotent.
$(VENV)/.requirements: requirements.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $@

$(VENV)/.packages: $(VENV)/.requirements $(SETUP_FILES)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		$(foreach p,$(PACKAGES),-e src/$(p))
	@# setup.cfg sends console scripts to lib/<pkg>/ (the ament layout that `ros2 run` uses);
	@# link them into .venv/bin as well, so they run without a ROS install.
	for f in $(VENV)/lib/vsc_*/*; do ln -sf "$$(realpath $$f)" $(VENV)/bin/; done
	touch $@

venv: $(VENV)/.packages

test: venv
	$(PY) -m pytest -q test

demo: venv
	$(VENV)/bin/vsc_evaluate

bench: venv
	$(PY) bench/run_bench.py

soak: venv
	$(PY) -m vsc_bringup.soak --duration 600

clean:
	rm -rf $(VENV) build install log .pytest_cache
