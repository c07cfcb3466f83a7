"""Interface-only FMUs for tests that need no binaries: a zip holding just the
modelDescription.xml written from an FMU's fmu/<name>/variables.def, so that scenario loading
and validation are tested even before (or without) `make fmus`."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

REPO = Path(__file__).resolve().parent.parent
_VAR = re.compile(r'^\s*VAR\(\s*(\w+)\s*,\s*(\w+)\s*,\s*(\d+)\s*,\s*(\w+)\s*,\s*(\w+)\s*,\s*(\w+)\s*,'
                  r'\s*([^,]+?)\s*,\s*"([^"]*)"\s*,\s*"([^"]*)"\s*\)', re.M)


def read_variables(def_file: Path) -> list[dict[str, str]]:
    keys = ("type", "name", "vr", "causality", "variability", "initial", "start", "unit",
            "description")
    return [dict(zip(keys, m.groups())) for m in _VAR.finditer(def_file.read_text())]


def model_description(identifier: str, variables: list[dict[str, str]]) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}"'
             f' guid="{{00000000-0000-0000-0000-{abs(hash(identifier)) % 10**12:012d}}}"'
             ' variableNamingConvention="flat" numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{identifier}"'
             ' canHandleVariableCommunicationStepSize="true"/>',
             ]
    units = sorted({v["unit"] for v in variables if v["type"] == "Real" and v["unit"]})
    if units:
        lines.append('  <UnitDefinitions>' + "".join(f'<Unit name="{u}"/>' for u in units)
                     + '</UnitDefinitions>')
    lines += ['  <DefaultExperiment startTime="0" stepSize="0.001"/>', '  <ModelVariables>']
    outputs = []
    for i, v in enumerate(variables, start=1):
        attrs = (f'name="{v["name"]}" valueReference="{v["vr"]}" causality="{v["causality"]}"'
                 f' variability="{v["variability"]}"')
        if v["initial"] != "none":
            attrs += f' initial="{v["initial"]}"'
        attrs += f' description={quoteattr(v["description"])}'
        inner = ""
        if v["type"] == "Real" and v["unit"]:
            inner += f' unit="{v["unit"]}"'
        if v["initial"] != "calculated":
            start = v["start"]
            if v["type"] == "Boolean":
                start = "true" if float(start) else "false"
            inner += f' start="{start}"'
        lines.append(f'    <ScalarVariable {attrs}><{v["type"]}{inner}/></ScalarVariable>')
        if v["causality"] == "output":
            outputs.append(i)
    lines.append('  </ModelVariables>')
    lines.append('  <ModelStructure>')
    if outputs:
        lines.append('    <Outputs>' + "".join(f'<Unknown index="{i}"/>' for i in outputs)
                     + '</Outputs>')
        lines.append('    <InitialUnknowns>' + "".join(f'<Unknown index="{i}"/>' for i in outputs)
                     + '</InitialUnknowns>')
    lines.append('  </ModelStructure>')
    lines.append('</fmiModelDescription>')
    return "\n".join(lines) + "\n"


def write_fake_fmus(directory: Path, overrides: dict[str, dict[str, str]] | None = None) -> Path:
    """vsphs_{plant,controller,reference}.fmu (interface only) in ``directory``.
    ``overrides`` = {"plant.angle_meas": {"variability": "discrete"}} edits variables."""
    directory.mkdir(parents=True, exist_ok=True)
    for part in ("plant", "controller", "reference"):
        variables = read_variables(REPO / "fmu" / part / "variables.def")
        for v in variables:
            v.update((overrides or {}).get(f"{part}.{v['name']}", {}))
        with zipfile.ZipFile(directory / f"vsphs_{part}.fmu", "w") as z:
            z.writestr("modelDescription.xml", model_description(f"vsphs_{part}", variables))
    return directory
