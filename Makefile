# The two front-door commands:
#   make cases   build the FMUs and run the paper's case studies (tables + plots in results/)
#   make test    build the FMUs and run the test suite
# Both set up their own virtual environment in .venv from requirements.txt.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CMAKE_BUILD := build/cmake
JOBS ?= 2

.PHONY: all venv fmus test test-fast cases bench clean

all: fmus

$(VENV)/.installed: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $@

venv: $(VENV)/.installed

fmus: venv
	cmake -S . -B $(CMAKE_BUILD) -DVSPHS_PYTHON=$(abspath $(PY)) > /dev/null
	cmake --build $(CMAKE_BUILD) -j $(JOBS)

test: fmus
	$(PY) -m pytest

test-fast: fmus
	$(PY) -m pytest -m "not slow"

cases: fmus
	$(PY) -m vsphs cases

bench: fmus
	$(PY) bench/bench_plant.py

clean:
	rm -rf build results
