"""A second, independent checker besides fmpy's validation: the FMU Manipulation Toolbox's
``fmutool -check`` (the FMI 2.0 XSD schema, plus the standard's rules the schema cannot say:
causality/variability/initial combinations, start values, unique names, ModelStructure entries
that are outputs and every output listed). It must find nothing in any of the FMUs; and it must
find what it is meant to find, shown on a copy with a broken modelDescription."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from conftest import FMU_NAMES

FMUTOOL = shutil.which("fmutool", path=str(Path(__file__).resolve().parents[2] / ".venv"
                                           / "bin")) or shutil.which("fmutool")


def fmutool_check(fmu: Path) -> subprocess.CompletedProcess:
    if FMUTOOL is None:
        pytest.skip("fmutool (fmu-manipulation-toolbox) not installed")
    return subprocess.run([FMUTOOL, "-input", str(fmu), "-check"], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("name", FMU_NAMES)
def test_fmutool_finds_nothing(fmu_dir, name):
    p = fmutool_check(fmu_dir / name)
    log = p.stdout + p.stderr
    assert p.returncode == 0, log
    assert "ERROR" not in log, log
    assert "compliant with FMI-2.0" in log and "No semantic error" in log, log


def test_fmutool_reports_a_broken_model_description(fmu_dir, tmp_path):
    """Control: an output dropped from ModelStructure/Outputs and a start value given to a
    calculated output are reported, and the exit code says so."""
    src = fmu_dir / "vsphs_reference.fmu"
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                outputs = text.split("<Outputs>", 1)[1].split("</Outputs>", 1)[0]
                first = outputs.strip().splitlines()[0]
                text = text.replace(first, "", 1)
                text = text.replace('initial="calculated" description="Reference angle x1d">\n'
                                    '      <Real', 'initial="calculated" description="Reference'
                                    ' angle x1d">\n      <Real start="0"', 1)
                data = text.encode()
            zout.writestr(item, data)
    p = fmutool_check(broken)
    log = p.stdout + p.stderr
    assert p.returncode != 0, log
    assert "is not listed in <Outputs>" in log and "start value is not allowed" in log, log
