# The README's two commands: `make demo` and `make test`. Both set up .venv first.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_OUT ?= demo_out

.PHONY: setup demo test lint clean clean-demo

$(STAMP): requirements.txt requirements-ros.txt requirements-dev.txt setup.py
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -r requirements-dev.txt
	$(VENV)/bin/pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(VENV)/bin/xirvio demo --out $(DEMO_OUT)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy xirvio_ros/ros/node.py xirvio_ros/ros/vio_node.py xirvio_ros/ros/play.py xirvio_ros/ros/recorder.py xirvio_ros/ros/live.py

test: lint
	$(PY) -m pytest -n 2 --dist loadgroup -q

clean-demo:
	rm -rf $(DEMO_OUT) bags/demo_test bags/demo_test_vio_node bags/demo_test_xirvio models/demo_tiny.ts

clean:
	rm -rf $(VENV) $(DEMO_OUT) .mypy_cache .pytest_cache .ruff_cache .hypothesis
