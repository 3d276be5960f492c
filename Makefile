# aco_crawl: `make test` runs the test suite, `make demo` the main demo.
# Both build the venv first (pinned wheels from requirements.txt, the package
# installed editable, and tf2_msgs built from interfaces/tf2_msgs where the wheels
# lack it), so a fresh clone needs nothing else but cmake and a C/C++ compiler.

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Every test, demo and benchmark stays on loopback with a private DDS domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 77

.PHONY: venv test check demo bench bench-crossing docs clean foxglove-client

venv: $(STAMP)

# tools/build_tf2_msgs.sh: the PyPI Jazzy wheels have no tf2_msgs, so it builds the interface package
# interfaces/tf2_msgs with cmake into the venv (half a minute or so on 2 cores; skipped where tf2_msgs
# is importable already, e.g. with a real ROS 2 install sourced).
TF2_MSGS := tools/build_tf2_msgs.sh requirements-tf2-build.txt $(wildcard interfaces/tf2_msgs/*.txt \
            interfaces/tf2_msgs/*.xml interfaces/tf2_msgs/msg/*.msg)

$(STAMP): requirements.txt setup.py setup.cfg $(TF2_MSGS)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements.txt
	$(BIN)/pip install -q --no-deps -e .
	bash tools/build_tf2_msgs.sh $(VENV)
	touch $@

# On two pytest-xdist workers, each with a ROS domain of its own (test/conftest.py): about two thirds
# of the one-process time on 2 cores. TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= 2
test: venv foxglove-client
	$(BIN)/python -m pytest -q $(if $(filter-out 0,$(TEST_WORKERS)),-n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder) test

# The Foxglove client of test/test_foxglove_server.py (npm's @foxglove/ws-protocol and the ros2msg/CDR
# decoders, versions pinned in its package-lock.json), installed from the npm registry with npm ci.
FOXGLOVE_CLIENT := test/foxglove_client
foxglove-client: $(FOXGLOVE_CLIENT)/node_modules/.package-lock.json

$(FOXGLOVE_CLIENT)/node_modules/.package-lock.json: $(FOXGLOVE_CLIENT)/package-lock.json
	cd $(FOXGLOVE_CLIENT) && npm ci --no-audit --no-fund

# Lint and every test that starts no process (no node, no subprocess, no rclpy context): about a
# minute on 2 cores. Tests are marked integration or crossing as they are collected (test/conftest.py);
# ACO_CRAWL_NO_PROCESSES=1 fails any test left that starts a process anyway.
check: venv
	ACO_CRAWL_NO_PROCESSES=1 $(BIN)/python -m pytest -q test -m "not integration and not crossing"

# The planner on the thesis's 8x8 board and on environment 3, then the iCub
# crossing board8 from S to G, headless (all six nodes over DDS; about a minute).
# The demo's exit status is make's: 0 only when the goal was reached without a
# collision. The bag, summary.json and the node logs go to a new folder in out/.
demo: venv
	$(BIN)/aco-crawl plan config/boards/board8.txt
	$(BIN)/aco-crawl plan config/boards/env3.txt
	$(BIN)/aco-crawl demo --board config/boards/board8.txt

bench: venv
	$(BIN)/python bench/bench_planner.py
	$(BIN)/python bench/bench_plan_service.py
	$(BIN)/python bench/bench_crawl.py
	$(BIN)/python bench/bench_fuzz.py
	$(BIN)/python bench/bench_load.py
	$(BIN)/python bench/bench_faults.py
	$(BIN)/python bench/bench_stack.py

# Whole crossings (random boards, board8, scenarios, env1-3): tens of minutes.
bench-crossing: venv
	$(BIN)/python bench/bench_crossing.py

# docs/nodes.md from the nodes themselves (each started alone on a domain of its own, four at once, and asked for
# its parameters and interfaces over ROS; about 10 s) and docs/development.md's code layout from the docstrings.
docs: venv
	$(BIN)/python -m aco_crawl.docgen

clean:
	rm -rf $(VENV) build install log *.egg-info
