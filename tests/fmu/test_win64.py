"""The win64 binaries that every FMU carries beside its linux64 one (cross-compiled with
mingw-w64): a 64-bit DLL named after the modelIdentifier that exports exactly the FMI 2.0
co-simulation functions (and, for the FMUs with Model Exchange, the ME ones) and imports only from Windows' own DLLs, so that a Windows importer can
load it. Read from the DLL's PE tables (tests/pe_image.py), checked against binutils' objdump
when it is installed."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest

from fmi_harness import FMU_NAMES, unzipped
from pe_image import IMAGE_FILE_MACHINE_AMD64, read_pe

# Model Exchange only: not part of a co-simulation-only FMU's interface (FMI 2.0 sections 3.2, 4.2)
_ME_ONLY = {"fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
            "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates",
            "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
            "fmi2GetNominalsOfContinuousStates"}
# Windows' own DLLs (msvcrt.dll is the C runtime every Windows has)
_SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll"}


def _cs_functions() -> set[str]:
    """The FMI 2.0 functions a co-simulation FMU exports, from the standard's header."""
    header = Path(fmpy.__file__).parent / "c-code" / "fmi2Functions.h"
    declared = set(re.findall(r"FMI2_Export\s+\w+TYPE\s+(fmi2\w+)\s*;", header.read_text()))
    assert len(declared) == 44, f"{header}: expected the 44 FMI 2.0 functions"
    return declared - _ME_ONLY


@pytest.fixture(scope="module", autouse=True)
def built_with_mingw(fmu_dir):
    """`make fmus` builds the DLLs when mingw-w64 is installed; CI installs it and requires them,
    elsewhere FMUs built without it skip these tests (and say why)."""
    with zipfile.ZipFile(fmu_dir / "vsphs_plant.fmu") as zf:
        has_dll = any(n.startswith("binaries/win64/") for n in zf.namelist())
    if not has_dll and not os.environ.get("CI"):
        pytest.skip("FMUs built without mingw-w64 (no binaries/win64): "
                    "apt-get install gcc-mingw-w64-x86-64, then make fmus")


@pytest.fixture(scope="module")
def dlls(fmu_dir):
    out = {}
    for name in FMU_NAMES:
        directory, md = unzipped(name)
        out[name] = Path(directory) / "binaries" / "win64" / f"{md.coSimulation.modelIdentifier}.dll"
    return out


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmu_carries_win64_dll_beside_linux64(fmu_dir, name):
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as zf:
        binaries = sorted(n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/"))
    assert binaries == [f"binaries/linux64/{name}.so", f"binaries/win64/{name}.dll"]


@pytest.mark.parametrize("name", FMU_NAMES)
def test_dll_is_x64_and_exports_exactly_the_fmi2_functions(dlls, name):
    image = read_pe(dlls[name])
    assert image.machine == IMAGE_FILE_MACHINE_AMD64 and image.is_dll
    assert image.dll_name == f"{name}.dll"
    expected = _cs_functions()
    assert len(expected) == 34
    if unzipped(name)[1].modelExchange is not None:
        expected |= _ME_ONLY
    assert set(image.exports) == expected, (
        f"missing {sorted(expected - set(image.exports))},"
        f" extra {sorted(set(image.exports) - expected)}")
    assert len(image.exports) == len(expected)
    # the loader looks names up by binary search: the name table must be sorted
    assert image.exports == sorted(image.exports, key=lambda s: s.encode())
    assert image.forwarded == []


@pytest.mark.parametrize("name", FMU_NAMES)
def test_dll_imports_only_from_windows_dlls(dlls, name):
    """No mingw runtime DLL (libgcc_s_seh-1.dll, libwinpthread-1.dll) is needed beside it."""
    image = read_pe(dlls[name])
    assert {d.lower() for d in image.imports} <= _SYSTEM_DLLS, sorted(image.imports)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_objdump_agrees_on_the_exports(dlls, name):
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    if objdump is None:
        pytest.skip("no objdump (binutils-mingw-w64-x86-64) installed")
    out = subprocess.run([objdump, "-p", os.fspath(dlls[name])], capture_output=True, text=True,
                         check=True).stdout
    table = out.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    names = re.findall(r"\]\s+(fmi2\w+)", table)
    assert sorted(names) == sorted(read_pe(dlls[name]).exports)
