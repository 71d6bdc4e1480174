# softwrist: the two commands a newcomer needs are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
# a venv keeps its programs in bin/ (Linux, macOS) or Scripts\ (Windows)
ifeq ($(OS),Windows_NT)
BIN    := $(VENV)/Scripts
else
BIN    := $(VENV)/bin
endif
OUT    ?= out

.PHONY: demo test test-ros lint format bench install install-test lock clean

# The library's own ranges stay loose in pyproject.toml; what the demo, the tests and the lint run
# with is pinned, with hashes, in requirements/*.txt (`make lock` refreshes them). Each venv gets
# exactly its locked set, then softwrist itself without dependencies.
PIP_VERSION := 26.3.1
PIN := --require-hashes --no-deps
$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "softwrist needs Python >= 3.11")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet 'pip==$(PIP_VERSION)'

$(VENV)/.installed: pyproject.toml requirements/base.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet $(PIN) -r requirements/base.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml requirements/test.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet $(PIN) -r requirements/test.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	@touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

demo: $(VENV)/.installed
	$(BIN)/softwrist reproduce --out $(OUT)/reproduce

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

format: $(VENV)/.installed-test
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

test: lint
	$(BIN)/python -m pytest

# The optional ROS 2 bridge, in a venv of its own (ros-rclpy's .pth re-launches Python), its
# DDS traffic confined to loopback in a network namespace of its own.
ROSVENV := .venv-ros
$(ROSVENV)/.installed: pyproject.toml requirements/ros.txt
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "softwrist needs Python >= 3.11")'
	$(PYTHON) -m venv $(ROSVENV)
	$(ROSVENV)/bin/python -m pip install --quiet 'pip==$(PIP_VERSION)'
	$(ROSVENV)/bin/python -m pip install --quiet $(PIN) -r requirements/ros.txt
	$(ROSVENV)/bin/python -m pip install --quiet --no-deps -e .
	@touch $@

test-ros: $(ROSVENV)/.installed
	unshare -n sh -c 'ip link set lo up && ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(ROSVENV)/bin/python -m pytest -p no:cacheprovider tests/hardware/test_ros_bridge.py'

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_controller.py

# Refresh the pinned sets from pyproject.toml's ranges with uv (itself pinned, in a venv of its own),
# for CPython 3.11 on x86-64 Linux, the machine the suite is run on. tests/test_locks.py fails when
# a lock and pyproject.toml disagree.
UV_VERSION := 0.13.15
LOCKVENV := .venv-lock
LOCK := $(LOCKVENV)/bin/uv pip compile pyproject.toml --quiet --generate-hashes --custom-compile-command 'make lock' \
        --python-version 3.11 --python-platform x86_64-manylinux_2_28
lock:
	test -x $(LOCKVENV)/bin/uv || { $(PYTHON) -m venv $(LOCKVENV) && \
	    $(LOCKVENV)/bin/python -m pip install --quiet 'uv==$(UV_VERSION)'; }
	$(LOCK) -o requirements/base.txt
	$(LOCK) --extra test -o requirements/test.txt
	$(LOCK) requirements/ros-test.in --extra ros -o requirements/ros.txt

clean:
	rm -rf $(VENV) $(ROSVENV) $(LOCKVENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
