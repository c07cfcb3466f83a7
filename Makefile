# The two front-door commands:
#   make cases   build the FMUs and run the paper's case studies (tables + plots in results/)
#   make test    build the FMUs and run the test suite
# Both set up their own virtual environment in .venv from requirements.txt.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
CMAKE_BUILD := build/cmake
CMAKE_WIN64 := build/cmake-win64
CMAKE_AARCH64 := build/cmake-aarch64
CMAKE_SANITIZE := build/cmake-sanitize
SANITIZE_FMUS := build/sanitize
SANITIZERS ?= address,undefined,float-cast-overflow
MINGW_CC := x86_64-w64-mingw32-gcc
AARCH64_CC := aarch64-linux-gnu-gcc
JOBS ?= 2

.PHONY: all venv win64 aarch64 fmus test test-fast test-sanitize cases fair bench bench-realtime docs clean fidelity

all: fmus

# vsphs itself is installed editable (its sources stay in vsphs/; the FMUs and the stepping
# kernel are found in build/), without CMake and without build isolation: the build backend
# is in requirements.txt
$(VENV)/.installed: requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
	  -C wheel.cmake=false -e .
	touch $@

venv: $(VENV)/.installed

# The win64 DLLs (cross-compiled with mingw-w64), which the host build packages into each FMU.
# Without mingw-w64 the FMUs carry the linux64 binary and their sources only (with a note);
# CI (.ci/run) installs mingw-w64, and there the DLLs are required.
win64: venv
	@command -v $(MINGW_CC) >/dev/null 2>&1 || { echo "make: $(MINGW_CC) not found. The FMUs carry"\
	  "binaries/win64/*.dll cross-compiled with mingw-w64; install it (Debian/Ubuntu, as root):"\
	  "apt-get install gcc-mingw-w64-x86-64" >&2; exit 1; }
	cmake -S . -B $(CMAKE_WIN64) -DCMAKE_TOOLCHAIN_FILE=cmake/mingw-w64.cmake -DVSPHS_PYTHON=$(abspath $(PY)) > /dev/null
	cmake --build $(CMAKE_WIN64) -j $(JOBS)

# The aarch64-linux libraries of the FMI 3.0 FMUs (cross-compiled with Debian's
# gcc-aarch64-linux-gnu), which the host build packages into binaries/aarch64-linux/.
# Without the cross-compiler the FMI 3.0 FMUs carry no aarch64 binary (with a note); CI
# (.ci/run) installs it, and there the binaries are required.
aarch64: venv
	@command -v $(AARCH64_CC) >/dev/null 2>&1 || { echo "make: $(AARCH64_CC) not found. The FMI 3.0"\
	  "FMUs carry binaries/aarch64-linux/*.so cross-compiled with it; install it (Debian/Ubuntu,"\
	  "as root): apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross" >&2; exit 1; }
	cmake -S . -B $(CMAKE_AARCH64) -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux.cmake -DVSPHS_FMI3_ONLY=ON \
	  -DVSPHS_PYTHON=$(abspath $(PY)) > /dev/null
	cmake --build $(CMAKE_AARCH64) -j $(JOBS)

fmus: venv
	@if command -v $(MINGW_CC) >/dev/null 2>&1; then \
	  $(MAKE) --no-print-directory win64 && win64_dir=$(abspath $(CMAKE_WIN64)); \
	else \
	  echo "note: $(MINGW_CC) not found: building the FMUs without binaries/win64" \
	    "(apt-get install gcc-mingw-w64-x86-64 adds them)"; win64_dir=; \
	fi; \
	if command -v $(AARCH64_CC) >/dev/null 2>&1; then \
	  $(MAKE) --no-print-directory aarch64 && aarch64_dir=$(abspath $(CMAKE_AARCH64)); \
	else \
	  echo "note: $(AARCH64_CC) not found: building the FMI 3.0 FMUs without binaries/aarch64-linux" \
	    "(apt-get install gcc-aarch64-linux-gnu libc6-dev-arm64-cross adds them)"; aarch64_dir=; \
	fi; \
	cmake -S . -B $(CMAKE_BUILD) -DVSPHS_PYTHON=$(abspath $(PY)) -DVSPHS_WIN64_DIR=$$win64_dir \
	  -DVSPHS_AARCH64_DIR=$$aarch64_dir > /dev/null && \
	cmake --build $(CMAKE_BUILD) -j $(JOBS)

test: fmus
	$(PY) -m pytest

# docs/interface.md from the FMUs' modelDescription.xml and the circuit schematic
# (tests/project/test_docs.py fails when the interface page is stale)
docs: fmus
	$(PY) docs/scripts/interface.py
	$(PY) docs/scripts/schematic.py

test-fast: fmus
	$(PY) -m pytest -m "not slow"

# The whole test suite against FMUs built with AddressSanitizer and UndefinedBehaviorSanitizer
# into build/sanitize (the tests read $$VSPHS_FMU_DIR). The Python process gets gcc's ASan
# runtime preloaded (with libstdc++, so that ASan can intercept C++ exceptions of extension
# modules) and ignores its own leaks; any ASan or UBSan report aborts the run. tests/conftest.py
# passes the preload on to Python subprocesses only.
test-sanitize: fmus
	cmake -S . -B $(CMAKE_SANITIZE) -DVSPHS_PYTHON=$(abspath $(PY)) -DVSPHS_SANITIZE=$(SANITIZERS) \
	  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFMU_OUTPUT_DIR=$(abspath $(SANITIZE_FMUS)) \
	  -DVSPHS_WIN64_DIR=$(abspath $(CMAKE_WIN64)) -DVSPHS_AARCH64_DIR=$(if $(wildcard $(CMAKE_AARCH64)/fmi3),$(abspath $(CMAKE_AARCH64))) > /dev/null
	cmake --build $(CMAKE_SANITIZE) -j $(JOBS)
	VSPHS_SANITIZE=$(SANITIZERS) VSPHS_FMU_DIR=$(abspath $(SANITIZE_FMUS)) \
	  LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libstdc++.so.6)" \
	  ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:halt_on_error=1 \
	  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  $(PY) -m pytest -p no:cacheprovider

cases: fmus
	$(PY) -m vsphs cases --figures-dir docs/figures

# all three controllers tuned with the same objective, budget, seeds and plant samples (with
# the rig-limiting effects), then compared on wider held-out plants with bootstrap intervals
# (docs/fair-comparison.md: the run committed in docs/fair/, about 40 min on 2 shared cores under load 12)
FAIR_ARGS ?= --cases sweep_case2 --budget 480 --robust 2 --seeds 3 --rig --holdout-samples 12 \
	--holdout-widen 1.5 --workers 2
fair: fmus
	$(PY) -m vsphs fair $(FAIR_ARGS)

# native loop, FMUs from C, master, libcosim; plant cost per controller; accuracy vs cost; sweep
# Ecos (ecospy, PyPI) is the benchmark's peer engine, installed into .venv here only (its
# binary needs Debian's libtbb12; without it the benchmark says so and goes on)
bench: fmus
	$(PY) -m pip install --quiet --disable-pip-version-check ecospy==0.7.2 || \
	  echo "note: ecospy not installed: the benchmark skips Ecos"
	$(PY) bench/run_all.py

# per-sample execution time of the controller and reference FMUs (docs/realtime.md)
bench-realtime: fmus
	$(PY) bench/realtime.py

clean:
	rm -rf build results

# The fidelity study of docs/fidelity.md: tables and figures into docs/fidelity/
fidelity: fmus
	nice $(PY) -m vsphs.study.fidelity --out-dir docs/fidelity
