# The README's two commands: `make demo` (main job) and `make test` (tests), each from a fresh
# machine: they create .venv, install every dependency from the registries, then run.
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed

# DDS stays on this machine, whatever the caller's shell says. ROS_DOMAIN_ID is the caller's
# (the ROS convention): `make demo` runs on it when it is set, and reserves a free domain (and
# prints it) when it is not; the tests reserve their own domains either way.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp

.PHONY: setup demo test bench bench-speed clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -r requirements-test.txt
	$(PIP) install -q --no-deps -e .
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/reentry-id demo

# Two workers (the machines have two cores); one test file per worker at a time, so a module's
# fixtures are computed once.
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile test

bench: $(STAMP)
	$(VENV)/bin/reentry-id bench --out results

# The README's performance figures on this machine, each beside its reference (2-4 minutes).
bench-speed: $(STAMP)
	$(PY) benchmarks/speed.py

clean:
	rm -rf $(VENV) build install log results *.egg-info
