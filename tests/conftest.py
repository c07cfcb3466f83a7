"""Shared fixtures. Tests that need the real FMUs use ``fmu_dir`` ($VSPHS_FMU_DIR, default build/)
and are skipped, with the reason, only when the .fmu files are missing there (`make fmus` builds
them; CI always has them)."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest

from fakefmu import write_fake_fmus

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent


def _sanitizer_subprocesses() -> None:
    """`make test-sanitize` runs this process with the ASan runtime in LD_PRELOAD, which the
    sanitized FMUs need. Tools the tests start (cmake, gcc, nm) must not inherit it (`cmake -E
    tar` hangs under it); Python subprocesses, which may load the FMUs, get it back through a
    wrapper that sys.executable (and multiprocessing) now name."""
    preload = os.environ.get("LD_PRELOAD")
    if not (os.environ.get("VSPHS_SANITIZE") and preload):
        return
    import multiprocessing
    import shlex
    import tempfile
    del os.environ["LD_PRELOAD"]
    wrapper = Path(tempfile.mkdtemp(prefix="vsphs_sanitize_")) / "python"
    wrapper.write_text(f"#!/bin/sh\nLD_PRELOAD={shlex.quote(preload)} exec "
                       f"{shlex.quote(sys.executable)} \"$@\"\n")
    wrapper.chmod(0o755)
    sys.executable = str(wrapper)
    multiprocessing.set_executable(str(wrapper))


_sanitizer_subprocesses()


def _private_fmu_cache() -> None:
    """The FMUs the tests build and rebuild are extracted into a cache of this session
    (vsphs.engine.fmucache), not the user's, and the subprocesses the tests start share it."""
    if os.environ.get("VSPHS_FMU_CACHE"):
        return
    import atexit
    import shutil
    import tempfile
    folder = tempfile.mkdtemp(prefix="vsphs_test_fmu_cache_")
    os.environ["VSPHS_FMU_CACHE"] = folder
    atexit.register(shutil.rmtree, folder, True)


_private_fmu_cache()

BUILD = Path(os.environ.get("VSPHS_FMU_DIR") or REPO / "build")
SCENARIOS = REPO / "scenarios"
FMU_NAMES = ("vsphs_plant.fmu", "vsphs_controller.fmu", "vsphs_reference.fmu")


@pytest.fixture(scope="session")
def fmu_dir() -> Path:
    missing = [n for n in FMU_NAMES if not (BUILD / n).is_file()]
    if missing:
        pytest.skip(f"FMUs not built: {', '.join(missing)} missing in {BUILD} (run `make fmus`)")
    return BUILD


@pytest.fixture(scope="session")
def fake_fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Interface-only FMUs made from fmu/*/variables.def (no binaries)."""
    return write_fake_fmus(tmp_path_factory.mktemp("fake_fmus"))


# The paper's closed loop as a scenario fragment: the connections of the reference, controller
# and plant FMUs and their [fmus.*] tables (the plant's table last, so a test may add its
# `parameters` line right after it).
CLOSED_LOOP = """connections = [
  ["reference.angle_ref", "controller.angle_ref"],
  ["reference.angle_ref_der", "controller.angle_ref_der"],
  ["plant.angle_meas", "controller.angle_meas"],
  ["controller.pump_speed_cmd", "plant.pump_speed_cmd"],
]
[fmus.reference]
fmu = "vsphs_reference.fmu"
[fmus.controller]
fmu = "vsphs_controller.fmu"
[fmus.plant]
fmu = "vsphs_plant.fmu"
"""


def shortened(src: Path, dst_dir: Path, stop_time: float, window: tuple[float, float]) -> Path:
    """A copy of a scenario file with another stop_time and metric_window."""
    text = src.read_text()
    text, n1 = re.subn(r"(?m)^stop_time\s*=.*$", f"stop_time = {stop_time!r}", text)
    text, n2 = re.subn(r"(?m)^metric_window\s*=.*$",
                       f"metric_window = [{window[0]!r}, {window[1]!r}]", text)
    assert n1 == 1 and n2 == 1, f"{src} lacks stop_time or metric_window"
    dst = dst_dir / src.name
    dst.write_text(text)
    return dst
