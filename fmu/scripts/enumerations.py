"""Write vsphs/study/enumerations.py: the enumeration types of the FMUs' variable tables
(fmu/*/variables.def, ENUM_TYPE and ENUM_ITEM) as named constants for Python, the same names
the C code has (vartable.h: <type>_<C_NAME>). tests/fmu/test_enumerations.py fails when the
written file is not what this script writes.

    python fmu/scripts/enumerations.py
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
OUT = REPO / "vsphs" / "study" / "enumerations.py"
MODELS = {"controller": "vsphs_controller", "plant": "vsphs_plant", "reference": "vsphs_reference"}

_TYPE = re.compile(r'^ENUM_TYPE\((\w+), "((?:[^"\\]|\\.)*)"\)', re.M)
_ITEM = re.compile(r'^ENUM_ITEM\((\w+), (-?\d+), (\w+), "((?:[^"\\]|\\.)*)", "((?:[^"\\]|\\.)*)"\)',
                   re.M)


def enumerations() -> list[tuple[str, str, str, list[tuple[int, str, str, str]]]]:
    """(model identifier, type, description, [(value, C name, item name, description)])."""
    out = []
    for folder, model in MODELS.items():
        text = (REPO / "fmu" / folder / "variables.def").read_text(encoding="utf-8")
        items = [(m[1], int(m[2]), m[3], m[4], m[5]) for m in _ITEM.finditer(text)]
        for t in _TYPE.finditer(text):
            own = [(v, c, n, d) for (et, v, c, n, d) in items if et == t[1]]
            out.append((model, t[1], t[2], own))
    return out


def render() -> str:
    lines = ['"""The enumerations of the FMUs\' variable tables as named constants: written by',
             "fmu/scripts/enumerations.py from fmu/*/variables.def (do not edit; the C code has the",
             "same names, vartable.h: <type>_<C_NAME>). ``ITEMS`` maps each value to the item's name",
             'in modelDescription.xml."""', ""]
    for model, etype, desc, items in enumerations():
        lines += ["", f"class {etype}:", f'    """{model}: {desc}"""', ""]
        for value, cname, _name, _d in items:
            lines.append(f"    {cname} = {value}")
        pairs = ", ".join(f"{value}: {name!r}" for value, _c, name, _d in items)
        lines += [f"    ITEMS = {{{pairs}}}", ""]
    return "\n".join(lines).rstrip("\n") + "\n"


if __name__ == "__main__":
    OUT.write_text(render(), encoding="utf-8")
    print(f"wrote {OUT.relative_to(REPO)}")
