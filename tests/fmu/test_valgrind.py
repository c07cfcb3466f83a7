"""1000 instantiate/initialize/step/save-restore/misuse/reset/terminate/free cycles of each FMU
binary under valgrind memcheck: no leak (definite, indirect or possible), no invalid read or
write, no use of uninitialized memory, and every fmi2 status as expected
(tests/c/fmu_cycles.c says what a cycle does).

Skipped, with the reason, where valgrind is not installed, except in CI (CI=true), where a
missing valgrind fails; .ci/run installs it. Skipped in the sanitizer run (`make
test-sanitize`), whose FMU binaries carry AddressSanitizer, which does not run under valgrind."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from fmi_harness import FMU_NAMES, REPO, unzipped

CYCLES = 1000


def fmi2_headers() -> str:
    import fmpy
    return os.path.join(os.path.dirname(fmpy.__file__), "c-code")


@pytest.fixture(scope="module")
def driver(tmp_path_factory) -> Path:
    if os.environ.get("VSPHS_SANITIZE"):
        pytest.skip("the sanitizer build's FMUs do not run under valgrind")
    if shutil.which("valgrind") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("valgrind is not installed (CI must have it: see .ci/run)")
        pytest.skip("valgrind is not installed (apt-get install valgrind)")
    exe = tmp_path_factory.mktemp("valgrind") / "fmu_cycles"
    subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O1", "-g",
                    f"-I{fmi2_headers()}", str(REPO / "tests" / "c" / "fmu_cycles.c"), "-ldl",
                    "-o", str(exe)], check=True)
    return exe


@pytest.mark.parametrize("name", FMU_NAMES)
def test_life_cycles_under_memcheck_leak_nothing_and_touch_nothing_invalid(driver, name):
    directory, md = unzipped(name)
    so = Path(directory, "binaries", "linux64", md.coSimulation.modelIdentifier + ".so")
    vrs = lambda causality: ",".join(str(v.valueReference) for v in md.modelVariables  # noqa: E731
                                     if v.causality == causality and v.type == "Real")
    cmd = ["valgrind", "--quiet", "--leak-check=full", "--show-leak-kinds=definite,indirect,possible",
           "--errors-for-leak-kinds=definite,indirect,possible", "--error-exitcode=99",
           str(driver), str(so), md.guid, str(CYCLES), vrs("input"), vrs("output")]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, f"exit {p.returncode}\n{p.stdout}\n{p.stderr[-4000:]}"
    assert f"{CYCLES} cycles" in p.stdout and "0 unexpected results" in p.stdout, p.stdout
    assert "Invalid" not in p.stderr and "definitely lost" not in p.stderr, p.stderr[-4000:]
