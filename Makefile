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

.PHONY: demo test test-ros lint format bench install install-test clean

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "softwrist needs Python >= 3.11")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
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
$(ROSVENV)/.installed: pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "softwrist needs Python >= 3.11")'
	$(PYTHON) -m venv $(ROSVENV)
	$(ROSVENV)/bin/python -m pip install --quiet --upgrade pip
	$(ROSVENV)/bin/python -m pip install --quiet -e '.[ros]' pytest
	@touch $@

test-ros: $(ROSVENV)/.installed
	unshare -n sh -c 'ip link set lo up && ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(ROSVENV)/bin/python -m pytest -p no:cacheprovider tests/hardware/test_ros_bridge.py'

bench: $(VENV)/.installed-test
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	$(BIN)/python benchmarks/bench_controller.py

clean:
	rm -rf $(VENV) $(ROSVENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
