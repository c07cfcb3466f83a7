"""SSP export: parameter values also as .ssv files referenced from
the bindings, a system-level .ssv that fmpy applies, what does not travel is printed, and two
FMUs with one base name get distinct names."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from vsphs.cli.main import main
from vsphs.export.structures import export_osp, export_ssp, fmu_file_names
from vsphs.study.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def test_ssv_files_referenced_from_the_bindings(tmp_path, fmu_dir, capsys):
    out = tmp_path / "x.ssp"
    assert main(["export", "case1_load_step", "--format", "ssp", "--out", str(out),
                 "--set", "plant.load_mass=20", "--fmu-dir", str(fmu_dir)]) == 0
    err = capsys.readouterr().err
    assert "not carried: events" in err and "not carried: coupling" in err
    ssd = read_ssd(str(out), validate=True)
    plant = next(c for c in ssd.system.elements if c.name == "plant")
    sources = [b.source for b in plant.parameterBindings if b.source]
    assert sources == ["resources/plant.ssv"]
    values = {p.name: p.value for p in read_ssv(str(out), resource=sources[0]).parameters}
    assert float(values["load_mass"]) == 20.0


def test_fmpy_applies_the_system_ssv(tmp_path, fmu_dir):
    """With the system-level parameter set fmpy runs the exported load, not the default."""
    sc = load_scenario(REPO / "scenarios" / "case1_slow.toml", fmu_dir=fmu_dir,
                       parameters={"plant.load_mass": 60.0})
    out = export_ssp(sc, tmp_path / "heavy.ssp")
    pset = read_ssv(str(out), resource="resources/system.ssv")
    assert float({p.name: p.value for p in pset.parameters}["plant.load_mass"]) == 60.0
    heavy = simulate_ssp(str(out), stop_time=0.2, step_size=1e-3, parameter_set=pset)
    light = simulate_ssp(str(out), stop_time=0.2, step_size=1e-3)
    p1 = [n for n in heavy.dtype.names if n.endswith("p1")][0]
    # the plant starts holding its load: p1 = 0.1 MPa + m*g*r_d/D_A, 5.1 MPa for 60 kg against
    # 0.94 MPa for the default 10 kg; fmpy's first recorded point follows its first step, in
    # which the loop has already moved p1 (measured: 3.4 and 0.65 MPa), so 2 MPa parts them
    assert heavy[p1][0] > 2e6 > light[p1][0]


def test_two_fmus_with_one_base_name_get_distinct_names(tmp_path, fmu_dir):
    other = tmp_path / "other"
    other.mkdir()
    shutil.copyfile(Path(fmu_dir) / "vsphs_plant.fmu", other / "vsphs_plant.fmu")
    text = (REPO / "scenarios" / "case1_slow.toml").read_text()
    sc_file = tmp_path / "two.toml"
    sc_file.write_text(text.replace('fmu = "vsphs_plant.fmu"',
                                    f'fmu = "{(other / "vsphs_plant.fmu").as_posix()}"'))
    sc = load_scenario(sc_file, fmu_dir=fmu_dir)
    sc.fmus["reference"].path = Path(fmu_dir) / "vsphs_reference.fmu"
    # the plant comes from other/, the others from build/: make one more clash
    sc.fmus["controller"].path, saved = other / "vsphs_plant.fmu", sc.fmus["controller"].path
    names = fmu_file_names(sc)
    assert names["plant"] == names["controller"] == "vsphs_plant.fmu"   # the same file: shared
    sc.fmus["controller"].path = saved
    (other / "vsphs_controller.fmu").write_bytes(saved.read_bytes())
    sc.fmus["reference"].path = other / "vsphs_controller.fmu"
    names = fmu_file_names(sc)
    assert len({names["reference"], names["controller"]}) == 2
    out = export_ssp(sc, tmp_path / "two.ssp")
    with zipfile.ZipFile(out) as zf:
        listed = set(zf.namelist())
    assert {f"resources/{n}" for n in names.values()} <= listed
    osp = export_osp(sc, tmp_path / "osp")
    assert len({p.name for p in osp.fmus}) == 3
