"""A scenario's system for other co-simulation engines: OSP and SSP 1.0 system structures.

OSP (Open Simulation Platform, read by libcosim): ``OspSystemStructure.xml`` names every FMU
instance (``<Simulator name source stepSize>``) with the scenario's parameter values as
``<InitialValues>``, and every connection as a ``<VariableConnection>``; the base step is the
scenario's macro step h and the algorithm libcosim's fixed-step one (Jacobi coupling, docs/cli.md, coupling).
Timed events, which a system structure cannot hold, go into a libcosim scenario file
(``events.json``: "override" actions at the event times, ``end`` = stop time so that libcosim
keeps the overrides to the end) that :mod:`vsphs.export.libcosim` loads beside it.

SSP 1.0 (``SystemStructure.ssd``, or a ``.ssp`` zip holding it and ``resources/*.fmu``): one
``<Component>`` per FMU instance with ``<Connectors>`` for its inputs, outputs and the
parameters the scenario sets (kind input / output / parameter, with type and unit), the
parameter values inline as ``<ParameterBindings><ParameterBinding><ParameterValues>
<ssv:ParameterSet>``, the ``<Connections>``, units, and a ``<DefaultExperiment>``; the
scenario's step, coupling, and events are written as ``<ssc:Annotation>`` of type
``org.vsphs.scenario`` (SSP has no standard element for them).

Values are written with Python's shortest round-trip representation, so an engine that parses
them reads exactly the scenario's doubles.
"""

from __future__ import annotations

import json
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable
from xml.sax.saxutils import escape, quoteattr

from ..engine.description import FmuSpec, Value
from ..study.scenario import Scenario

__all__ = ["OspExport", "OSP_NAMESPACE", "SSP_NAMESPACES", "export_osp", "export_ssp",
           "fmu_file_names", "not_carried", "ssv_document", "ssv_name",
           "libcosim_events", "osp_system_structure", "ssd_document", "step_in_ns"]

OSP_NAMESPACE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
SSP_NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
FMU_MIME = "application/x-fmu-sharedlibrary"
GENERATOR = "vsphs export"


def _literal(var_type: str, value: Value) -> str:
    if var_type == "Real":
        return repr(float(value))
    if var_type == "Integer":
        return str(int(value))
    return "true" if value else "false"


def _attr(value: object) -> str:
    return quoteattr(str(value))


def step_in_ns(step: float) -> int:
    """The macro step in integer nanoseconds, as libcosim holds it; ValueError when h is not a
    whole number of nanoseconds (libcosim would truncate it and step on another grid)."""
    ns = round(step * 1e9)
    if ns < 1 or abs(ns - step * 1e9) > 1e-3:
        raise ValueError(f"step {step!r} s is not a whole number of nanoseconds; libcosim's"
                         " times are integer nanoseconds")
    return ns


def fmu_file_names(scenario: Scenario) -> dict[str, str]:
    """instance -> file name of its FMU in an export. Instances that use the same FMU file
    share it; two different files with one base name (build/vsphs_plant.fmu and
    other/vsphs_plant.fmu) get distinct names (``vsphs_plant.fmu``, ``vsphs_plant_2.fmu``)."""
    names: dict[str, str] = {}
    by_path: dict[Path, str] = {}
    used: set[str] = set()
    for inst, spec in scenario.fmus.items():
        real = spec.path.resolve()
        if real in by_path:
            names[inst] = by_path[real]
            continue
        name, k = spec.path.name, 2
        while name in used:
            name = f"{spec.path.stem}_{k}{spec.path.suffix}"
            k += 1
        used.add(name)
        by_path[real] = names[inst] = name
    return names


def not_carried(scenario: Scenario, fmt: str) -> list[str]:
    """What of the scenario the chosen export format does not carry in a standard way, one
    sentence each (``export`` prints them)."""
    sc = scenario
    out = []
    if fmt == "osp":
        if sc.coupling != "jacobi":
            out.append(f"coupling: the scenario uses {sc.coupling}; libcosim's fixed-step"
                       " algorithm couples like coupling = \"jacobi\" (every FMU steps on the"
                       " previous communication point's values), so results differ slightly")
        if sc.order_explicit:
            out.append("order: OspSystemStructure.xml has no stepping order; it is dropped")
        if sc.events:
            out.append(f"events: the {len(sc.events)} timed event(s) are in events.json, a"
                       " libcosim scenario file; load it beside the structure (vsphs libcosim"
                       " does), other OSP tools ignore it")
        if sc.signals:
            out.append(f"inputs: the signals on {', '.join(g.variable for g in sc.signals)} are"
                       " not in the structure; libcosim keeps those inputs at their start"
                       " values")
    else:
        if sc.events:
            out.append(f"events: SSP 1.0 has no timed events; the {len(sc.events)} event(s) are"
                       " only in a vsphs annotation (org.vsphs.scenario) that importers ignore:"
                       " a tool running this .ssp simulates without them")
        if sc.signals:
            out.append(f"inputs: the signals on {', '.join(g.variable for g in sc.signals)} are"
                       " not in the structure; a tool running it keeps those inputs at their"
                       " start values")
        out.append(f"coupling and step: {sc.coupling}, h = {sc.step:g} s and the order"
                   f" {' -> '.join(sc.order)} are only in the vsphs annotation; each importer"
                   " uses its own master algorithm")
    return out


def _variables(spec: FmuSpec, names: Iterable[str]) -> list[tuple[str, str, Value]]:
    """(name, type, value) of the scenario's parameter and input start values of one FMU."""
    out = []
    for name in names:
        var = spec.variables[name]
        out.append((name, var.type, spec.parameters[name]))
    return out


# ---------------------------------------------------------------------------------------------
# OSP


def osp_system_structure(scenario: Scenario, sources: dict[str, str] | None = None) -> str:
    """The text of OspSystemStructure.xml for ``scenario``. ``sources`` maps an instance name
    to the FMU's path or URI as written (default: the FMU's file name, for a folder that holds
    the FMUs beside the XML)."""
    sc = scenario
    step_in_ns(sc.step)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f"<!-- scenario {escape(sc.name)}, written by {GENERATOR}; libcosim's fixed-step"
             " algorithm couples like the master's coupling = \"jacobi\" -->",
             f'<OspSystemStructure xmlns="{OSP_NAMESPACE}" version="0.1">',
             f"  <StartTime>{sc.start_time!r}</StartTime>",
             f"  <EndTime>{sc.stop_time!r}</EndTime>",
             f"  <BaseStepSize>{sc.step!r}</BaseStepSize>",
             "  <Algorithm>fixedStep</Algorithm>",
             "  <Simulators>"]
    for name, spec in sc.fmus.items():
        source = (sources or {}).get(name, spec.path.name)
        lines.append(f"    <Simulator name={_attr(name)} source={_attr(source)}"
                     f" stepSize={_attr(repr(sc.step))}>")
        values = _variables(spec, spec.parameters)
        if values:
            lines.append("      <InitialValues>")
            for vname, vtype, value in values:
                lines.append(f"        <InitialValue variable={_attr(vname)}><{vtype}"
                             f" value={_attr(_literal(vtype, value))}/></InitialValue>")
            lines.append("      </InitialValues>")
        lines.append("    </Simulator>")
    lines.append("  </Simulators>")
    if sc.connections:
        lines.append("  <Connections>")
        for c in sc.connections:
            s_fmu, s_var = c.src.split(".", 1)
            d_fmu, d_var = c.dst.split(".", 1)
            lines += ["    <VariableConnection>",
                      f"      <Variable simulator={_attr(s_fmu)} name={_attr(s_var)}/>",
                      f"      <Variable simulator={_attr(d_fmu)} name={_attr(d_var)}/>",
                      "    </VariableConnection>"]
        lines.append("  </Connections>")
    lines.append("</OspSystemStructure>")
    return "\n".join(lines) + "\n"


def libcosim_events(scenario: Scenario) -> dict | None:
    """The scenario's timed events as a libcosim scenario (JSON-compatible dict), or None.

    Each event becomes an "override" of the variable from the event time on; libcosim runs an
    event at the first step that starts at or after its time, before that step, as the master
    does. ``end`` keeps the overrides active to the stop time (libcosim removes the overrides of
    a finished scenario)."""
    sc = scenario
    if not sc.events:
        return None
    events = []
    for ev in sc.events:
        fmu, name = ev.variable.split(".", 1)
        var = sc.fmus[fmu].variables[name]
        value: Value = float(ev.value) if var.type == "Real" else (
            int(ev.value) if var.type == "Integer" else bool(ev.value))
        events.append({"time": ev.time - sc.start_time, "model": fmu, "variable": name,
                       "action": "override", "value": value})
    return {"description": f"timed events of scenario {sc.name} (written by {GENERATOR})",
            "events": events, "end": sc.stop_time - sc.start_time}


@dataclass
class OspExport:
    """What :func:`export_osp` wrote."""

    directory: Path
    structure: Path            # OspSystemStructure.xml
    fmus: list[Path]           # the FMU files it refers to
    events: Path | None        # libcosim scenario file with the timed events, if any


def export_osp(scenario: Scenario, out_dir: str | Path, *, copy_fmus: bool = True) -> OspExport:
    """Write ``out_dir/OspSystemStructure.xml`` (and ``events.json`` for timed events).

    With ``copy_fmus`` the FMUs are copied beside it and referred to by file name, so that the
    folder is self-contained; otherwise the XML refers to the FMUs where they are, by URI."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sources: dict[str, str] = {}
    fmus: list[Path] = []
    file_names = fmu_file_names(scenario)
    for name, spec in scenario.fmus.items():
        if copy_fmus:
            target = out / file_names[name]
            if spec.path.resolve() != target.resolve():
                shutil.copyfile(spec.path, target)
            sources[name] = file_names[name]
            if target not in fmus:
                fmus.append(target)
        else:
            sources[name] = spec.path.resolve().as_uri()
            if spec.path not in fmus:
                fmus.append(spec.path)
    structure = out / "OspSystemStructure.xml"
    structure.write_text(osp_system_structure(scenario, sources), encoding="utf-8")
    events_path = None
    ev = libcosim_events(scenario)
    if ev is not None:
        events_path = out / "events.json"
        events_path.write_text(json.dumps(ev, indent=2) + "\n", encoding="utf-8")
    return OspExport(directory=out, structure=structure, fmus=fmus, events=events_path)


# ---------------------------------------------------------------------------------------------
# SSP 1.0


def _connectors(scenario: Scenario, spec: FmuSpec) -> list[tuple[str, str, str, str | None]]:
    """(name, kind, type, unit) of the connectors of one component: its connected inputs and
    the inputs the scenario sets, every output, and the parameters the scenario sets."""
    connected = {c.dst.split(".", 1)[1] for c in scenario.connections if c.dst_fmu == spec.name}
    out = []
    for var in spec.model.modelVariables:
        if var.type not in ("Real", "Integer", "Boolean"):
            continue
        if var.causality == "output":
            kind = "output"
        elif var.causality == "input" and (var.name in connected or var.name in spec.parameters):
            kind = "input"
        elif var.causality == "parameter" and var.name in spec.parameters:
            kind = "parameter"
        else:
            continue
        out.append((var.name, kind, var.type, var.unit if var.type == "Real" else None))
    return out


def _units_used(scenario: Scenario) -> dict[str, dict[str, int]]:
    """unit name -> SI base-unit exponents, from the FMUs' UnitDefinitions."""
    units: dict[str, dict[str, int]] = {}
    for spec in scenario.fmus.values():
        used = {u for _, _, _, u in _connectors(scenario, spec) if u}
        for unit in spec.model.unitDefinitions:
            if unit.name in used and unit.name not in units:
                bu = unit.baseUnit
                exps = {}
                if bu is not None:
                    for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                        e = getattr(bu, k, 0)
                        if e:
                            exps[k] = int(e)
                    for k in ("factor", "offset"):
                        x = getattr(bu, k, None)
                        if x not in (None, 0.0 if k == "offset" else 1.0):
                            exps[k] = x
                units[unit.name] = exps
    return units


def ssd_document(scenario: Scenario, sources: dict[str, str] | None = None) -> str:
    """The text of SystemStructure.ssd (SSP 1.0) for ``scenario``. ``sources`` maps an instance
    name to the FMU's URI as written (default ``resources/<file name>``, as in a .ssp)."""
    sc = scenario
    ssd, ssc, ssv = (SSP_NAMESPACES[k] for k in ("ssd", "ssc", "ssv"))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription xmlns:ssd="{ssd}" xmlns:ssc="{ssc}"'
             f' xmlns:ssv="{ssv}" version="1.0" name={_attr(sc.name)}'
             f' generationTool={_attr(GENERATOR)}'
             + (f" description={_attr(sc.description)}" if sc.description else "") + ">",
             f"  <ssd:System name={_attr(sc.name)}>",
             "    <ssd:Elements>"]
    file_names = fmu_file_names(sc)
    for name, spec in sc.fmus.items():
        source = (sources or {}).get(name, f"resources/{file_names[name]}")
        lines.append(f"      <ssd:Component name={_attr(name)} type={_attr(FMU_MIME)}"
                     f" source={_attr(source)}>")
        lines.append("        <ssd:Connectors>")
        for cname, kind, ctype, unit in _connectors(sc, spec):
            unit_attr = f" unit={_attr(unit)}" if unit else ""
            lines.append(f"          <ssd:Connector name={_attr(cname)} kind={_attr(kind)}>"
                         f"<ssc:{ctype}{unit_attr}/></ssd:Connector>")
        lines.append("        </ssd:Connectors>")
        values = _variables(spec, spec.parameters)
        if values:
            lines += ["        <ssd:ParameterBindings>",
                      f"          <ssd:ParameterBinding type=\"application/x-ssp-parameter-set\""
                      f" source={_attr(ssv_name(name))}/>",
                      "          <ssd:ParameterBinding>",
                      "            <ssd:ParameterValues>",
                      f"              <ssv:ParameterSet version=\"1.0\""
                      f" name={_attr(name + '_parameters')}>",
                      "                <ssv:Parameters>"]
            for vname, vtype, value in values:
                # in the connector's unit (the FMU variable's): no unit attribute, whose name
                # would have to resolve in the parameter set's own Units
                lines.append(f"                  <ssv:Parameter name={_attr(vname)}><ssv:{vtype}"
                             f" value={_attr(_literal(vtype, value))}/></ssv:Parameter>")
            lines += ["                </ssv:Parameters>",
                      "              </ssv:ParameterSet>",
                      "            </ssd:ParameterValues>",
                      "          </ssd:ParameterBinding>",
                      "        </ssd:ParameterBindings>"]
        lines.append("      </ssd:Component>")
    lines.append("    </ssd:Elements>")
    if sc.connections:
        lines.append("    <ssd:Connections>")
        for c in sc.connections:
            s_fmu, s_var = c.src.split(".", 1)
            d_fmu, d_var = c.dst.split(".", 1)
            lines.append(f"      <ssd:Connection startElement={_attr(s_fmu)}"
                         f" startConnector={_attr(s_var)} endElement={_attr(d_fmu)}"
                         f" endConnector={_attr(d_var)}/>")
        lines.append("    </ssd:Connections>")
    lines.append("  </ssd:System>")
    units = _units_used(sc)
    if units:
        lines.append("  <ssd:Units>")
        for uname, exps in units.items():
            attrs = "".join(f" {k}={_attr(v)}" for k, v in exps.items())
            lines.append(f"    <ssc:Unit name={_attr(uname)}><ssc:BaseUnit{attrs}/></ssc:Unit>")
        lines.append("  </ssd:Units>")
    lines.append(f"  <ssd:DefaultExperiment startTime={_attr(repr(sc.start_time))}"
                 f" stopTime={_attr(repr(sc.stop_time))}>")
    lines += ["    <ssd:Annotations>",
              '      <ssc:Annotation type="org.vsphs.scenario">',
              f"        <vsphs:Scenario xmlns:vsphs=\"urn:vsphs:scenario\" step={_attr(repr(sc.step))}"
              f" coupling={_attr(sc.coupling)} order={_attr(' '.join(sc.order))}>"]
    for ev in sc.events:
        var = sc.variable(ev.variable)
        lines.append(f"          <vsphs:Event time={_attr(repr(ev.time))}"
                     f" variable={_attr(ev.variable)} value={_attr(_literal(var.type, ev.value))}/>")
    lines += ["        </vsphs:Scenario>",
              "      </ssc:Annotation>",
              "    </ssd:Annotations>",
              "  </ssd:DefaultExperiment>",
              "</ssd:SystemStructureDescription>"]
    return "\n".join(lines) + "\n"


def ssv_name(instance: str) -> str:
    """Where the parameter-values file of one component goes in the archive."""
    return f"resources/{instance}.ssv"


def ssv_document(scenario: Scenario, instance: str) -> str:
    """The SSP 1.0 parameter-values file (.ssv) of one component: the scenario's parameter and
    input start values for it, in the FMU variables' units."""
    spec = scenario.fmus[instance]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{SSP_NAMESPACES["ssv"]}"'
             f' xmlns:ssc="{SSP_NAMESPACES["ssc"]}" version="1.0"'
             f" name={_attr(instance + '_parameters')} generationTool={_attr(GENERATOR)}>",
             "  <ssv:Parameters>"]
    for vname, vtype, value in _variables(spec, spec.parameters):
        lines.append(f"    <ssv:Parameter name={_attr(vname)}><ssv:{vtype}"
                     f" value={_attr(_literal(vtype, value))}/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>"]
    return "\n".join(lines) + "\n"


SYSTEM_SSV = "resources/system.ssv"


def system_ssv_document(scenario: Scenario) -> str:
    """Every component's values in one parameter set with qualified names ("plant.load_mass"),
    the form fmpy's ``simulate_ssp(..., parameter_set=read_ssv(ssp, "resources/system.ssv"))``
    applies (fmpy does not apply the bindings itself)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{SSP_NAMESPACES["ssv"]}" version="1.0"'
             f" name={_attr(scenario.name + '_parameters')} generationTool={_attr(GENERATOR)}>",
             "  <ssv:Parameters>"]
    for inst, spec in scenario.fmus.items():
        for vname, vtype, value in _variables(spec, spec.parameters):
            lines.append(f"    <ssv:Parameter name={_attr(inst + '.' + vname)}><ssv:{vtype}"
                         f" value={_attr(_literal(vtype, value))}/></ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>"]
    return "\n".join(lines) + "\n"


def export_ssp(scenario: Scenario, out: str | Path) -> Path:
    """Write an SSP 1.0 system structure.

    ``out`` ending in ``.ssp``: a zip archive with ``SystemStructure.ssd`` and
    ``resources/<fmu>``; otherwise a folder with the same two entries. Returns ``out``."""
    out = Path(out)
    names = fmu_file_names(scenario)
    files = {names[i]: spec.path for i, spec in scenario.fmus.items()}
    text = ssd_document(scenario)
    ssvs = {ssv_name(i): ssv_document(scenario, i) for i, spec in scenario.fmus.items()
            if spec.parameters}
    ssvs[SYSTEM_SSV] = system_ssv_document(scenario)
    if out.suffix.lower() == ".ssp":
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", text)
            for fname, path in files.items():
                zf.write(path, f"resources/{fname}")
            for arcname, doc in ssvs.items():
                zf.writestr(arcname, doc)
    else:
        (out / "resources").mkdir(parents=True, exist_ok=True)
        (out / "SystemStructure.ssd").write_text(text, encoding="utf-8")
        for fname, path in files.items():
            shutil.copyfile(path, out / "resources" / fname)
        for arcname, doc in ssvs.items():
            (out / arcname).write_text(doc, encoding="utf-8")
    return out
