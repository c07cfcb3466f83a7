"""Every FMU, FMI 2.0 and 3.0, is a source FMU: from nothing but its own sources/ and the list
of them it declares (FMI 2.0: <SourceFiles> in modelDescription.xml; FMI 3.0:
sources/buildDescription.xml, with its preprocessor definitions), a plain compiler call builds
a binary, and so does `fmpy compile` (fmpy's CMake project reads both lists); the rebuilt
binaries run case 1 (40 s, h = 1 ms, tests/c/fmu_driver.c) to exactly the bits of the shipped
ones.

Why bit for bit: the same gcc, and IEEE double arithmetic on x86-64 (SSE2, no FMA without
-march, no fast-math) gives the same result at any optimization level; -O2 here, -O3 (CMake's
Release) in the shipped build and in fmpy's. Contraction into fused multiply-adds, which would
change bits, does not exist on this target (docs/platforms.md)."""
from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

import c_driver
from c_driver import C_CODE, NAMES

PLATFORM = {2: "linux64", 3: "x86_64-linux"}
CASE1_T, H = 40.0, 1e-3


def declared_sources(folder: Path, fmi: int) -> tuple[list[str], list[str]]:
    """The source files the FMU declares, and the -D definitions its build needs."""
    if fmi == 2:
        md = ET.parse(folder / "modelDescription.xml").getroot()
        files = [f.get("name") for f in md.findall("CoSimulation/SourceFiles/File")]
        return files, []
    bd = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    assert bd.get("fmiVersion") == "3.0"
    (config,) = bd.findall("BuildConfiguration")
    assert config.get("modelIdentifier") == folder.name
    (fileset,) = config.findall("SourceFileSet")
    files = [f.get("name") for f in fileset.findall("SourceFile")]
    defs = [f"-D{d.get('name')}={d.get('value')}" for d in fileset.findall("PreprocessorDefinition")]
    return files, defs


def without_binaries(src: Path, dst: Path) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))


@pytest.fixture(scope="module")
def driver(tmp_path_factory) -> list[str]:
    return c_driver.build_native(tmp_path_factory.mktemp("driver"))


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def built(request, fmu_dir, tmp_path_factory):
    """Per FMI version: the shipped FMUs extracted, each rebuilt from its sources by a plain gcc
    call and by `fmpy compile`; the binaries of each way."""
    fmi = request.param
    root = tmp_path_factory.mktemp(f"src{fmi}")
    folder = fmu_dir if fmi == 2 else fmu_dir / "fmi3"
    fmus, ways = {}, {"shipped": {}, "gcc": {}, "fmpy compile": {}}
    for name in NAMES:
        fmu = c_driver.extract(folder / f"{name}.fmu", root / "shipped" / name)
        fmus[name] = fmu
        ways["shipped"][name] = fmu.binary(PLATFORM[fmi])

        files, defs = declared_sources(fmu.folder, fmi)
        src = fmu.folder / "sources"
        # the list is the whole of the C sources shipped, and each one exists
        assert sorted(files) == sorted(p.name for p in src.glob("*.c")), name
        out = root / "gcc" / f"{name}.so"
        out.parent.mkdir(exist_ok=True)
        subprocess.run(["gcc", "-std=c11", "-O2", "-fPIC", "-shared", "-I", str(src), "-isystem",
                        str(C_CODE), *defs, *[str(src / f) for f in files], "-o", str(out), "-lm"],
                       check=True)
        ways["gcc"][name] = out

        bare = root / "fmpy" / f"{name}.fmu"
        bare.parent.mkdir(exist_ok=True)
        without_binaries(folder / f"{name}.fmu", bare)
        p = subprocess.run([sys.executable, "-m", "fmpy.cli", "compile", str(bare)],
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, f"fmpy compile {bare}:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}"
        with zipfile.ZipFile(bare) as zf:
            names = [n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/")]
            assert names == [f"binaries/{PLATFORM[fmi]}/{name}.so"], names
        assert validate_fmu(str(bare)) == [], name
        rebuilt = c_driver.extract(bare, root / "fmpy" / name)
        ways["fmpy compile"][name] = rebuilt.binary(PLATFORM[fmi])
    yield fmi, fmus, ways
    shutil.rmtree(root, ignore_errors=True)


def test_fmi3_fmus_carry_a_valid_build_description(fmu_dir):
    """fmpy reads and validates sources/buildDescription.xml against the FMI 3.0 schema."""
    from fmpy.model_description import read_build_description
    for name in NAMES:
        (config,) = read_build_description(str(fmu_dir / "fmi3" / f"{name}.fmu"), validate=True)
        assert config.modelIdentifier == name
        (fileset,) = config.sourceFileSets
        assert "fmi3_functions.c" in fileset.sourceFiles and "fmi2_functions.c" not in fileset.sourceFiles
        assert [(d.name, d.value) for d in fileset.preprocessorDefinitions] == [("VSPHS_FMI_VERSION", "3")]


@pytest.mark.parametrize("way", ["gcc", "fmpy compile"])
def test_rebuilt_binaries_run_case1_to_the_shipped_bits(driver, built, way):
    """Case 1 with all three FMUs rebuilt one way equals the shipped binaries' run exactly (every
    0.1 s: command, angle, velocity, p1, p2); the run tracked the 5..65 deg trajectory."""
    fmi, fmus, ways = built
    assert all(ways[way][n] != ways["shipped"][n] and ways[way][n].is_file() for n in NAMES)
    shipped = c_driver.loop(driver, fmus, ways["shipped"], CASE1_T, H)
    again = c_driver.loop(driver, fmus, ways[way], CASE1_T, H)
    assert shipped.shape == (400, 6)
    assert np.rad2deg(shipped[:, 2]).max() > 60.0
    assert np.array_equal(shipped, again), np.abs(shipped - again).max(axis=0)
