"""The enumerations' named constants: vsphs/study/enumerations.py is what
fmu/scripts/enumerations.py writes from the variable tables, its values and item names are
those of the built FMUs' modelDescription.xml, and the C constants of vartable.h
(<type>_<C_NAME>) have the same values."""

from __future__ import annotations

import importlib.util
import subprocess

import pytest
from fmpy import read_model_description

from conftest import REPO
from vsphs.study import enumerations

SCRIPT = REPO / "fmu" / "scripts" / "enumerations.py"


def _script():
    spec = importlib.util.spec_from_file_location("enumerations_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_python_constants_are_current():
    written = (REPO / "vsphs" / "study" / "enumerations.py").read_text(encoding="utf-8")
    assert written == _script().render(), "run `python fmu/scripts/enumerations.py`"


def test_the_constants_are_the_fmus_enumerations(fmu_dir):
    found = 0
    for model, etype, _desc, items in _script().enumerations():
        md = read_model_description(str(fmu_dir / f"{model}.fmu"))
        declared = {t.name: {int(i.value): i.name for i in t.items}
                    for t in md.typeDefinitions if t.type == "Enumeration"}
        cls = getattr(enumerations, etype)
        assert cls.ITEMS == declared[etype], etype
        for value, cname, name, _d in items:
            assert getattr(cls, cname) == value and declared[etype][value] == name
            found += 1
    assert found == 12      # 3 controller modes, 4 discretizations, 5 trajectory shapes


@pytest.mark.parametrize("folder", ["controller", "reference"])
def test_the_c_constants_have_the_same_values(tmp_path, folder):
    script = _script()
    names = [(f"{etype}_{cname}", value) for model, etype, _d, items in script.enumerations()
             if model == script.MODELS[folder] for value, cname, _n, _d2 in items]
    assert names
    src = tmp_path / "enums.c"
    src.write_text('#include <stdio.h>\n#include "vartable.h"\nint main(void) {\n'
                   + "".join(f'    printf("%d\\n", (int){n});\n' for n, _ in names)
                   + "    return 0;\n}\n")
    exe = tmp_path / "enums"
    subprocess.run(["gcc", "-std=c11", "-Wall", "-Wextra", "-Werror", f"-I{REPO / 'fmu' / folder}",
                    f"-I{REPO / 'fmu' / 'common'}", str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert [int(x) for x in out] == [v for _, v in names]
