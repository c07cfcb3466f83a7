#!/usr/bin/env python3
"""Write docs/interface.md from the FMUs' modelDescription.xml, so the page cannot drift.

    python docs/scripts/interface.py [--fmu-dir build] [--out docs/interface.md] [--check]

Everything on the page comes from the XML files inside the built FMUs: the variables (name,
causality, variability, type, unit and display unit, min/max, start, description), the
enumerations and the unit definitions. Nothing is typed here per variable, so attributes added
to the variable tables later (ranges, enumerations, nominal values) show up by themselves.
FMI 2.0 (``<ScalarVariable>`` with a type element) and FMI 3.0 (``<Float64>``, ``<Int32>``, ...
directly under ``<ModelVariables>``) model descriptions are both read.

``--check`` exits 1 when the committed page differs from what the FMUs give (the test suite runs
this, see tests/project/test_docs.py).
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FMUS = ("vsphs_plant", "vsphs_reference", "vsphs_controller")
ROLE = {
    "vsphs_plant": "the pump, the rotary actuator, the valves, the load and the encoder"
                   " ([model](model.md))",
    "vsphs_reference": "the reference angle and its derivatives",
    "vsphs_controller": "DESO-OFRBC, SESO-OFRBC and VF-PID ([controller](controller.md))",
}
CAUSALITY_ORDER = ("input", "output", "parameter", "calculatedParameter", "structuralParameter",
                   "independent", "local")
FMI2_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
FMI3_TYPES = ("Float64", "Float32", "Int64", "Int32", "Int16", "Int8", "UInt64", "UInt32",
              "UInt16", "UInt8", "Boolean", "String", "Enumeration", "Binary", "Clock")


@dataclass
class Variable:
    name: str
    vr: str
    causality: str
    variability: str
    type: str
    attrs: dict[str, str]
    description: str


@dataclass
class Model:
    file: str
    fmi_version: str
    name: str
    identifier: str
    description: str
    guid: str
    variables: list[Variable] = field(default_factory=list)
    types: dict[str, dict[str, str]] = field(default_factory=dict)        # declaredType -> attrs
    enumerations: dict[str, list[tuple[str, str, str]]] = field(default_factory=dict)
    units: dict[str, list[tuple[str, str, str]]] = field(default_factory=dict)  # unit -> display


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def read_model(fmu: Path) -> Model:
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    version = root.get("fmiVersion", "")
    ident = ""
    for tag in ("CoSimulation", "ModelExchange"):
        el = root.find(tag)
        if el is not None:
            ident = el.get("modelIdentifier", "")
            break
    m = Model(file=fmu.name, fmi_version=version, name=root.get("modelName", ""),
              identifier=ident, description=root.get("description", ""),
              guid=root.get("guid") or root.get("instantiationToken") or "")
    for unit in root.iterfind("UnitDefinitions/Unit"):
        m.units[unit.get("name", "")] = [(d.get("name", ""), d.get("factor", "1"),
                                          d.get("offset", "0"))
                                         for d in unit.iterfind("DisplayUnit")]
    for td in root.find("TypeDefinitions") if root.find("TypeDefinitions") is not None else ():
        if _local(td.tag) == "SimpleType":        # FMI 2.0: <SimpleType name><Real .../>
            inner = next(iter(td), None)
            name, attrs, items_el = td.get("name", ""), dict(inner.attrib) if inner is not None \
                else {}, inner
        else:                                     # FMI 3.0: <Float64Type name ...>
            name, attrs, items_el = td.get("name", ""), dict(td.attrib), td
        attrs.pop("name", None)
        m.types[name] = attrs
        items = [(it.get("name", ""), it.get("value", ""), it.get("description", ""))
                 for it in (items_el if items_el is not None else ()) if _local(it.tag) == "Item"]
        if items:
            m.enumerations[name] = items
    mv = root.find("ModelVariables")
    for el in (mv if mv is not None else ()):
        tag = _local(el.tag)
        if tag == "ScalarVariable":
            typed = next((c for c in el if _local(c.tag) in FMI2_TYPES), None)
            vtype = _local(typed.tag) if typed is not None else "?"
            attrs = dict(typed.attrib) if typed is not None else {}
        elif tag in FMI3_TYPES:
            vtype = tag
            attrs = {k: v for k, v in el.attrib.items()
                     if k not in ("name", "valueReference", "causality", "variability",
                                  "description", "initial")}
        else:
            continue
        m.variables.append(Variable(
            name=el.get("name", ""), vr=el.get("valueReference", ""),
            causality=el.get("causality", "local"), variability=el.get("variability", ""),
            type=vtype, attrs=attrs, description=el.get("description", "")))
    return m


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ").strip()


def _attr(v: Variable, m: Model, key: str) -> str:
    """An attribute of the variable, else of its declared type."""
    if key in v.attrs:
        return v.attrs[key]
    return m.types.get(v.attrs.get("declaredType", ""), {}).get(key, "")


def _range(v: Variable, m: Model) -> str:
    lo, hi = _number(_attr(v, m, "min")), _number(_attr(v, m, "max"))
    if v.type == "Enumeration" or v.attrs.get("declaredType") in m.enumerations:
        items = m.enumerations.get(v.attrs.get("declaredType", ""), [])
        if items:
            return ", ".join(f"{val} = {name}" for name, val, _ in items)
    if not lo and not hi:
        return ""
    return f"[{lo or '-inf'}, {hi or 'inf'}]"


def _number(text: str) -> str:
    """A start value as its shortest round-trip form (0.14999999999999999 -> 0.15)."""
    try:
        return repr(float(text)) if any(c in text for c in ".eE") else text
    except ValueError:
        return text


def _unit(v: Variable, m: Model) -> str:
    unit = _attr(v, m, "unit")
    if not unit:
        return ""
    display = _attr(v, m, "displayUnit")
    return f"{unit} (shown in {display})" if display and display != unit else unit


def render(models: list[Model]) -> str:
    out = ["# FMU interface",
           "",
           "<!-- Generated by docs/scripts/interface.py from the FMUs' modelDescription.xml;"
           " do not edit by hand. tests/project/test_docs.py fails when this page is stale. -->",
           "",
           "This page lists every variable each FMU declares, as its `modelDescription.xml`"
           " has it. Regenerate it after a change of a variable table (`fmu/<model>/"
           "variables.def`) with `make docs`.",
           "Units are SI; a display unit is what a tool may show instead (angle in degrees).",
           "Causality `parameter` with variability `tunable` may be changed during a run"
           " (between steps); `fixed` ones only before initialization.",
           "",
           "Connections of the closed loop (what `scenarios/case1_slow.toml` wires):",
           "",
           "| from | to |",
           "|---|---|",
           "| `reference.angle_ref` | `controller.angle_ref` |",
           "| `reference.angle_ref_der` | `controller.angle_ref_der` |",
           "| `plant.angle_meas` | `controller.angle_meas` |",
           "| `controller.pump_speed_cmd` | `plant.pump_speed_cmd` |",
           ""]
    for m in models:
        out += [f"## {m.identifier or m.name}", "",
                f"`build/{m.file}`: {ROLE.get(m.identifier, m.description)}. FMI"
                f" {m.fmi_version}; {_cell(m.description)}.", ""]
        order = {c: i for i, c in enumerate(CAUSALITY_ORDER)}
        groups: dict[str, list[Variable]] = {}
        for v in m.variables:
            groups.setdefault(v.causality, []).append(v)
        for causality in sorted(groups, key=lambda c: order.get(c, len(order))):
            out += [f"### {causality}s" if not causality.endswith("s") else f"### {causality}",
                    "",
                    "| name | vr | variability | type | unit | range | start | description |",
                    "|---|---:|---|---|---|---|---:|---|"]
            for v in groups[causality]:
                start = _number(_attr(v, m, "start"))
                out.append(f"| `{v.name}` | {v.vr} | {v.variability} | {v.type} |"
                           f" {_cell(_unit(v, m))} | {_cell(_range(v, m))} | {_cell(start)} |"
                           f" {_cell(v.description)} |")
            out.append("")
        if m.enumerations:
            out += ["### enumerations", ""]
            for tname, items in m.enumerations.items():
                out.append(f"`{tname}`: " + "; ".join(
                    f"{val} = `{name}`" + (f" ({desc})" if desc else "")
                    for name, val, desc in items))
                out.append("")
        shown = [(u, d) for u, d in m.units.items() if d]
        if shown:
            out += ["### display units", "", "| unit | display unit | factor | offset |",
                    "|---|---|---:|---:|"]
            for unit, displays in shown:
                for name, factor, offset in displays:
                    out.append(f"| {unit} | {name} | {factor} | {offset} |")
            out.append("")
    return "\n".join(out).rstrip() + "\n"


def build_page(fmu_dir: Path) -> str:
    missing = [f for f in FMUS if not (fmu_dir / f"{f}.fmu").is_file()]
    if missing:
        raise FileNotFoundError(f"{fmu_dir}: no {', '.join(m + '.fmu' for m in missing)};"
                                " build them with `make fmus`")
    return render([read_model(fmu_dir / f"{f}.fmu") for f in FMUS])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", default=str(REPO / "build"), help="where the FMUs are")
    ap.add_argument("--out", default=str(REPO / "docs" / "interface.md"))
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if --out differs from what the FMUs give")
    args = ap.parse_args(argv)
    try:
        text = build_page(Path(args.fmu_dir))
    except (OSError, zipfile.BadZipFile, ET.ParseError) as exc:
        print(f"interface.py: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.check:
        old = out.read_text(encoding="utf-8") if out.is_file() else ""
        if old != text:
            print(f"{out} is stale: regenerate it with `make docs`",
                  file=sys.stderr)
            return 1
        return 0
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
