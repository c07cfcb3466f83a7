"""Export of a scenario's system as OSP system structure and as SSP 1.0: what the files say
(FMUs, parameter values exactly, connections, events), that fmpy reads the SSP against the SSP
1.0 schema, and that fmpy's own SSP runner runs the archive."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

from conftest import REPO, SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario
from vsphs.export.structures import OSP_NAMESPACE, SSP_NAMESPACES, export_osp, export_ssp, step_in_ns

OSP = {"osp": OSP_NAMESPACE}


@pytest.fixture
def case1(fmu_dir):
    return load_scenario(SCENARIOS / "case1_slow.toml", controller="seso", fmu_dir=fmu_dir,
                         parameters={"plant.load_mass": 12.25})


def test_osp_structure_holds_fmus_values_and_connections(tmp_path, case1):
    out = export_osp(case1, tmp_path / "osp")
    root = ET.parse(out.structure).getroot()
    assert root.tag == f"{{{OSP_NAMESPACE}}}OspSystemStructure" and root.get("version") == "0.1"
    assert float(root.findtext("osp:BaseStepSize", namespaces=OSP)) == case1.step
    assert root.findtext("osp:Algorithm", namespaces=OSP) == "fixedStep"
    sims = {s.get("name"): s for s in root.iterfind("osp:Simulators/osp:Simulator", OSP)}
    assert set(sims) == set(case1.fmus)
    for name, spec in case1.fmus.items():
        assert (tmp_path / "osp" / sims[name].get("source")).read_bytes() == spec.path.read_bytes()
        values = {}
        for iv in sims[name].iterfind("osp:InitialValues/osp:InitialValue", OSP):
            (typed,) = list(iv)
            values[iv.get("variable")] = (typed.tag.split("}")[1], typed.get("value"))
        assert set(values) == set(spec.parameters)
        for var, (type_, text) in values.items():
            assert type_ == spec.variables[var].type
            parsed = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}[type_](text)
            assert parsed == spec.parameters[var], var   # exact: shortest round-trip repr
    assert values_of(sims["controller"])["mode"] == ("Integer", "2")
    assert values_of(sims["plant"])["load_mass"] == ("Real", "12.25")
    pairs = [tuple(f"{v.get('simulator')}.{v.get('name')}" for v in vc)
             for vc in root.iterfind("osp:Connections/osp:VariableConnection", OSP)]
    assert pairs == [(c.src, c.dst) for c in case1.connections]
    assert out.events is None


def values_of(sim):
    return {iv.get("variable"): (list(iv)[0].tag.split("}")[1], list(iv)[0].get("value"))
            for iv in sim.iterfind("osp:InitialValues/osp:InitialValue", OSP)}


def test_timed_events_become_a_libcosim_scenario(tmp_path, fmu_dir):
    sc = load_scenario(SCENARIOS / "case1_load_step.toml", fmu_dir=fmu_dir)
    out = export_osp(sc, tmp_path)
    events = json.loads(out.events.read_text())
    assert events["events"] == [{"time": 15.0, "model": "plant", "variable": "tau_ext",
                                 "action": "override", "value": 5.0}]
    assert events["end"] == sc.stop_time   # overrides stay on to the end


def test_step_must_be_whole_nanoseconds():
    assert step_in_ns(1e-3) == 1_000_000 and step_in_ns(2.5e-4) == 250_000
    with pytest.raises(ValueError, match="nanoseconds"):
        step_in_ns(1e-3 / 3)


def test_ssp_archive_is_valid_ssp_1_0_for_fmpy(tmp_path, case1):
    ssp = export_ssp(case1, tmp_path / "case1.ssp")
    with zipfile.ZipFile(ssp) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd"] + sorted(
            [f"resources/{s.path.name}" for s in case1.fmus.values()]
            + [f"resources/{n}.ssv" for n, s in case1.fmus.items() if s.parameters]
            + ["resources/system.ssv"])
    ssd = read_ssd(str(ssp), validate=True)   # validates against fmpy's SSP 1.0 XSD
    assert ssd.version == "1.0" and ssd.name == case1.name
    comps = {c.name: c for c in ssd.system.elements}
    assert set(comps) == set(case1.fmus)
    for name, spec in case1.fmus.items():
        c = comps[name]
        assert c.source == f"resources/{spec.path.name}"
        assert c.type == "application/x-fmu-sharedlibrary"
        kinds = {k.name: k.kind for k in c.connectors}
        for out in spec.outputs():
            assert kinds[out] == "output"
        for conn in case1.connections:
            if conn.dst_fmu == name:
                assert kinds[conn.dst.split(".", 1)[1]] == "input"
        params = {p.name: (p.type, p.value) for pb in c.parameterBindings
                  for ps in pb.parameterValues for p in ps.parameters}
        assert set(params) == set(spec.parameters)
        for var, (type_, text) in params.items():
            assert type_ == spec.variables[var].type
            assert {"Real": float, "Integer": int}.get(type_, str)(text) == spec.parameters[var]
            assert kinds[var] == ("input" if spec.variables[var].causality == "input"
                                  else "parameter")
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in ssd.system.connections] == [
        (*c.src.split(".", 1), *c.dst.split(".", 1)) for c in case1.connections]


def test_ssd_declares_units_and_default_experiment(tmp_path, case1):
    folder = export_ssp(case1, tmp_path / "ssd")
    root = ET.parse(folder / "SystemStructure.ssd").getroot()
    ns = SSP_NAMESPACES
    units = {u.get("name") for u in root.iterfind("ssd:Units/ssc:Unit", ns)}
    used = {r.get("unit") for r in root.iter(f"{{{ns['ssc']}}}Real")}
    assert used <= units and "Pa" in units
    de = root.find("ssd:DefaultExperiment", ns)
    assert float(de.get("startTime")) == 0.0 and float(de.get("stopTime")) == 40.0
    assert sorted(p.name for p in (folder / "resources").iterdir() if p.suffix == ".fmu") == \
        sorted(s.path.name for s in case1.fmus.values())


def test_fmpy_runs_the_ssp_archive(tmp_path, fmu_dir):
    """fmpy's minimal SSP runner finds the FMUs and applies the bound parameter values (passed
    as its parameter_set: it ignores ParameterBindings): the reference component, which has no
    inputs, reproduces the master's trajectory. The closed loop does not: fmpy steps first with
    zero-valued connections (the controller sees angle_meas = 0 and saturates), see ECOSYSTEM."""
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 0.2, (0.0, 0.2))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    ssp = export_ssp(sc, tmp_path / "c2.ssp")
    ssd = read_ssd(str(ssp))
    parameters = ParameterSet(name="bindings")
    for comp in ssd.system.elements:
        for p in (p for pb in comp.parameterBindings for ps in pb.parameterValues
                  for p in ps.parameters):
            q = Parameter(name=f"{comp.name}.{p.name}")
            q.type, q.value = p.type, p.value
            parameters.parameters.append(q)
    res = simulate_ssp(str(ssp), stop_time=0.2, step_size=sc.step, parameter_set=parameters)
    with System(sc) as system:
        ref = system.run(progress=False)
    assert len(res) == sc.n_steps
    # fmpy labels a row with the step's start time; its values are those after the step
    for q in ("reference.angle_ref", "reference.angle_ref_der"):
        assert np.allclose(res[q], ref[q][1:], rtol=0, atol=1e-15), q


def test_export_cli(tmp_path, fmu_dir):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "vsphs", *args, "--fmu-dir", str(fmu_dir)],
                              cwd=REPO, capture_output=True, text=True, timeout=120)
    p = cli("export", "case1_load_step", "--format", "osp", "--out", str(tmp_path / "osp"))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "osp" / "OspSystemStructure.xml").is_file()
    assert (tmp_path / "osp" / "events.json").is_file()
    p = cli("export", "case2_fast", "--format", "ssp", "--controller", "pid",
            "--out", str(tmp_path / "c2.ssp"))
    assert p.returncode == 0, p.stderr
    text = zipfile.ZipFile(tmp_path / "c2.ssp").read("SystemStructure.ssd").decode()
    assert re.search(r'<ssv:Parameter name="mode"><ssv:Integer value="3"/>', text)
    p = cli("export", "case2_fast", "--format", "ssp", "--out", str(tmp_path / "c2.zip"))
    assert p.returncode == 2 and ".ssp" in p.stderr


@pytest.mark.parametrize("command", ["check", "references", "export", "libcosim"])
def test_new_commands_have_help(command):
    p = subprocess.run([sys.executable, "-m", "vsphs", command, "--help"], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "usage:" in p.stdout, p.stderr


def test_every_shipped_scenario_exports_and_loads(tmp_path, fmu_dir):
    """Each scenarios/*.toml exports to OSP and SSP; fmpy validates every SSD against the SSP
    1.0 schema and libcosim (in a child process) builds an execution from every structure."""
    folders = []
    for toml in sorted(SCENARIOS.glob("*.toml")):
        sc = load_scenario(toml, fmu_dir=fmu_dir)
        out = export_osp(sc, tmp_path / sc.name / "osp")
        ssp = export_ssp(sc, tmp_path / sc.name / f"{sc.name}.ssp")
        read_ssd(str(ssp), validate=True)
        folders.append((str(out.structure), str(ssp), len(sc.fmus)))
    code = (
        "import json, sys\n"
        "from libcosimpy.CosimExecution import CosimExecution\n"
        "from libcosimpy.CosimLogging import log_output_level, CosimLogLevel\n"
        "log_output_level(CosimLogLevel.ERROR)\n"
        "out = []\n"
        "for osp, ssp, n in json.loads(sys.argv[1]):\n"
        "    a = CosimExecution.from_osp_config_file(osp)\n"
        "    b = CosimExecution.from_ssp_file(ssp, step_size=1000000)\n"
        "    out.append([a.num_slaves(), b.num_slaves(), n])\n"
        "print(json.dumps(out))\n")
    p = subprocess.run([sys.executable, "-c", code, json.dumps(folders)], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    for a, b, n in json.loads(p.stdout.strip().splitlines()[-1]):
        assert a == b == n
