"""Each FMU is a source FMU: with its binaries removed, ``fmpy compile`` builds it again from
its own sources/ (fmpy's CMake project, reading <SourceFiles>), and the rebuilt FMUs give the
same closed-loop results as the originals, bit for bit (same compiler; IEEE arithmetic on
x86-64 SSE2 without contraction does not depend on the optimization level: an -O0 build was
measured bit-identical too)."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from conftest import FMU_NAMES, SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario


def without_binaries(src, dst) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))


@pytest.fixture(scope="module")
def rebuilt(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("rebuilt")
    for name in FMU_NAMES:
        fmu = out / name
        without_binaries(fmu_dir / name, fmu)
        p = subprocess.run([sys.executable, "-m", "fmpy.cli", "compile", str(fmu)],
                           capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, f"fmpy compile {name}:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
    return out


@pytest.mark.parametrize("name", FMU_NAMES)
def test_rebuilt_fmu_is_valid_and_has_a_fresh_binary(rebuilt, name):
    with zipfile.ZipFile(rebuilt / name) as zf:
        binaries = [n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/")]
    stem = name.removesuffix(".fmu")
    assert binaries == [f"binaries/linux64/{stem}.so"]
    assert validate_fmu(str(rebuilt / name)) == []


@pytest.mark.parametrize("case", ["case1_slow", "case2_fast"])
def test_rebuilt_fmus_give_the_original_results(tmp_path, fmu_dir, rebuilt, case):
    path = shortened(SCENARIOS / f"{case}.toml", tmp_path, 4.0, (1.0, 4.0))
    for controller in ("deso", "seso", "pid"):
        runs = []
        for directory in (fmu_dir, rebuilt):
            sc = load_scenario(path, controller=controller, fmu_dir=directory)
            with System(sc) as system:
                runs.append(system.run(progress=False))
        original, again = runs
        for column in original.columns:
            assert np.array_equal(original[column], again[column]), f"{controller}: {column}"
