# vbi_ros: two commands (see README.md)
#   make scan   set up .venv and run the main job
#   make test   set up .venv (with test tools) and run the test suite
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
CONFIG ?= config/paper.yaml
OUT    ?= results

.PHONY: setup setup-test bytecode kernels scan test bench bag clean

$(VENV)/.runtime: requirements.txt setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade "pip>=23.2"
	$(PIP) install --quiet -r requirements.txt
	$(PIP) install --quiet --no-deps -e .
	touch $@

$(VENV)/.test: $(VENV)/.runtime requirements-test.txt
	$(PIP) install --quiet -r requirements-test.txt
	touch $@

setup: $(VENV)/.runtime
setup-test: $(VENV)/.test

# byte-compile the package where the editable install reads it (the source tree), as a
# regular install would: with PYTHONDONTWRITEBYTECODE set, every process (each node,
# each vbi-simulate) would otherwise compile every module it imports again (~40 ms of
# each vbi-simulate start here); only what changed since the last run is compiled again
bytecode: setup
	$(PY) -m compileall -q vbi_ros

# the full scan: simulator, identifier and recorder as separate ROS 2 processes over DDS
# (on this machine only: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST); prints the table of
# true vs identified frequencies; the bag goes to results/scan_bag (replaced each run).
# The kernels first, so that bridge_sim (and every later vbi-simulate) starts without numba
scan: setup bytecode kernels
	mkdir -p $(OUT)
	rm -rf $(OUT)/scan_bag
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	  $(VENV)/bin/vbi-scan $(CONFIG) --record $(OUT)/scan_bag --json $(OUT)/scan.json

# regenerate the shipped bag (bags/paper_crossing): one crossing of the paper case, recorded
bag: setup bytecode
	rm -rf bags/paper_crossing
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	  $(VENV)/bin/vbi-scan config/paper.yaml --record bags/paper_crossing --json bags/paper_crossing.json

# compile the simulator's numba kernels, one process per bridge class (vbi_ros/kernels.py):
# 2-3 min on 2 cores the first time, a few seconds once they are in the cache
kernels: setup bytecode
	$(PY) -m vbi_ros.kernels

# the suite in three parts, each listing its 25 slowest tests (where the suite's time goes):
#   1. the tests that start no ROS 2 processes, on TEST_JOBS workers (pytest-xdist, a
#      module per worker: its fixtures are made once);
#   2. the ROS tests, on ROS_TEST_JOBS workers: each module claims its own ROS_DOMAIN_ID,
#      and they mostly wait on discovery, streams and signals;
#   3. the `realtime` tests (they assert wall-clock rates, spacings or latencies), one at
#      a time: they get the machine to themselves.
# every part runs; the exit status is the first failure's
TEST_JOBS     ?= auto
ROS_TEST_JOBS ?= 2
PYTEST        := $(PY) -m pytest -q --timeout=600 --durations=25
test: setup-test bytecode kernels
	status=0; \
	$(PYTEST) -n $(TEST_JOBS) --dist loadfile -m "not ros and not realtime" || status=$$?; \
	$(PYTEST) -n $(ROS_TEST_JOBS) --dist loadfile -m "ros and not realtime" || { s=$$?; [ $$status -ne 0 ] || status=$$s; }; \
	$(PYTEST) -m realtime || { s=$$?; [ $$status -ne 0 ] || status=$$s; }; \
	exit $$status

bench: setup
	$(PY) bench/speed.py

clean:
	rm -rf $(VENV) build install log $(OUT) *.egg-info
