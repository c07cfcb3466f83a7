"""The documentation: the interface page matches the FMUs, the figures' scripts run, the
README and docs links resolve, and nothing cites a specification that is not in the repository."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "docs" / "scripts"))
import interface  # noqa: E402


def test_interface_page_is_generated_from_the_fmus(fmu_dir):
    """docs/interface.md is what docs/scripts/interface.py makes of the built FMUs' XML; a change
    of a variable table without regenerating the page fails here."""
    expected = interface.build_page(Path(fmu_dir))
    committed = (REPO / "docs" / "interface.md").read_text(encoding="utf-8")
    assert committed == expected, ("docs/interface.md is stale: run"
                                   " `.venv/bin/python docs/scripts/interface.py`")


def test_interface_page_lists_every_variable_with_its_unit(fmu_dir):
    page = (REPO / "docs" / "interface.md").read_text(encoding="utf-8")
    for name in interface.FMUS:
        md = read_model_description(str(Path(fmu_dir) / f"{name}.fmu"))
        section = page.split(f"## {name}\n", 1)[1].split("\n## ", 1)[0]
        for v in md.modelVariables:
            row = next((line for line in section.splitlines()
                        if line.startswith(f"| `{v.name}` |")), None)
            assert row is not None, f"{name}.{v.name} missing from docs/interface.md"
            if v.unit:
                assert f"| {v.unit}" in row, (name, v.name, row)


def test_interface_generator_reads_ranges_and_enumerations(tmp_path):
    """Attributes the variable tables may gain (min/max, enumerations) reach the page: the
    generator is generic over the XML, checked on a hand-made FMI 2.0 description."""
    import zipfile
    xml = """<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{x}" description="d">
  <CoSimulation modelIdentifier="vsphs_plant"/>
  <UnitDefinitions><Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="57.29"/></Unit></UnitDefinitions>
  <TypeDefinitions><SimpleType name="Mode"><Enumeration><Item name="deso" value="1" description="DESO"/><Item name="pid" value="3"/></Enumeration></SimpleType></TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="a" valueReference="7" causality="parameter" variability="fixed" description="angle"><Real start="0.5" min="-1.6" max="2.9" unit="rad" displayUnit="deg"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="8" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"""
    fmu = tmp_path / "vsphs_plant.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
    text = interface.render([interface.read_model(fmu)])
    assert "| `a` | 7 | fixed | Real | rad (shown in deg) | [-1.6, 2.9] | 0.5 | angle |" in text
    assert "1 = deso, 3 = pid" in text
    assert "1 = `deso` (DESO)" in text


def test_angles_display_in_degrees(fmu_dir):
    """Every variable in rad declares the display unit deg (factor 180/pi); rad/s offers rpm."""
    for name in interface.FMUS:
        md = read_model_description(str(Path(fmu_dir) / f"{name}.fmu"), validate=True)
        units = {u.name: u for u in md.unitDefinitions}
        rad = {d.name: d.factor for d in units["rad"].displayUnits}
        assert rad["deg"] == pytest.approx(180 / math.pi, rel=1e-15)
        if "rad/s" in units:
            rpm = {d.name: d.factor for d in units["rad/s"].displayUnits}["rpm"]
            assert rpm == pytest.approx(60 / (2 * math.pi), rel=1e-15)
        for v in md.modelVariables:
            if v.unit == "rad":
                assert v.displayUnit == "deg", (name, v.name)


def test_schematic_script_draws_the_circuit(tmp_path):
    out = tmp_path / "circuit.png"
    subprocess.run([sys.executable, str(REPO / "docs" / "scripts" / "schematic.py"), "--out",
                    str(out)], check=True, capture_output=True)
    assert out.stat().st_size > 20_000
    assert (REPO / "docs" / "figures" / "circuit.png").is_file()


def _markdown_files() -> list[Path]:
    return [REPO / "README.md", REPO / "scenarios" / "README.md",
            *sorted((REPO / "docs").glob("*.md"))]


def test_links_in_readme_and_docs_resolve():
    bad = []
    for md in _markdown_files():
        text = md.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+://", target) or target.startswith("#"):
                continue
            if not (md.parent / target.split("#", 1)[0]).exists():
                bad.append(f"{md.relative_to(REPO)}: {target}")
    assert not bad, bad


def test_nothing_cites_the_absent_specification():
    """The project's specification is not in the repository: README, docs, code and scenarios cite
    docs/ (docs/model.md, docs/controller.md, ...) instead."""
    pattern = re.compile(r"\bSPEC\b")
    hits = []
    for sub in ("README.md", "docs", "vsphs", "fmu", "scenarios", "tests", "bench"):
        root = REPO / sub
        files = [root] if root.is_file() else [p for p in root.rglob("*")
                                               if p.is_file() and p.suffix in
                                               (".md", ".py", ".c", ".h", ".def", ".toml")]
        for p in files:
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
                if pattern.search(line) and p.name != "test_docs.py":
                    hits.append(f"{p.relative_to(REPO)}:{i}")
    assert not hits, hits


def test_readme_points_to_the_paper_by_doi():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert "https://doi.org/10.3390/math11081783" in text
    assert "Output Feedback Robust Tracking Control" in text


def test_leakage_figures_of_the_docs(fmu_dir):
    """docs/model.md and the README: with Table 1 as printed, holding 10 kg takes
    C_t*(m*g*r_d/D_A)/D_P = 232 rad/s of pump speed, moving against load plus Coulomb friction
    2360 rad/s, and below that the actuator only creeps. The plant FMU alone (encoder off),
    started holding its load, at constant pump speeds, against the steady state solved here
    from the torque and flow balances (q_p = D_A*w, D_A*(p1 - p2) = tau_l + B*w +
    A_f*tanh(w/v_s)). Tolerance 1e-4 relative: a steady velocity the integrator (rtol 3e-6)
    reaches to far better than that after 8 s; the slowest settling is the creep at 1000 rad/s,
    whose time constant (J/B-scale plus the leakage's) is well below a second. The figures are those
    of the pump's own leakage C_t (Table 1), so the external leakage C_e is set to 0 here."""
    from fmpy import simulate_fmu
    from scipy.optimize import brentq
    D_A, B, A_f, C_t, D_P, v_s = 5.8442e-6, 50.0, 45.0, 4.267e-12, 0.1544e-7, 0.01
    tau_l = 10.0 * 9.81 * 0.05
    hold = C_t * (tau_l / D_A) / D_P
    move = C_t * ((tau_l + A_f) / D_A) / D_P
    assert round(hold) == 232 and round(move, -1) == 2360
    for w_p in (hold, 1000.0, 3000.0):
        w = brentq(lambda w: D_P * w_p - C_t * (tau_l + B * w + A_f * math.tanh(w / v_s)) / D_A
                   - D_A * w, -1.0, 10.0)
        r = simulate_fmu(str(Path(fmu_dir) / "vsphs_plant.fmu"), stop_time=8.0,
                         output_interval=1e-2, output=["angle", "velocity"],
                         start_values={"pump_speed_cmd": w_p, "encoder_ppr": 0, "C_e": 0.0})
        if w_p == hold:
            assert abs(w) < 1e-12 and abs(r["angle"][-1] - r["angle"][0]) < 1e-9
        else:
            assert r["velocity"][-1] == pytest.approx(w, rel=1e-4)
    # below 2360 rad/s a creep (1000 rad/s: 0.0037 rad/s), above it real motion (3000: 0.23)


def test_docs_figures_of_the_paper_cases_are_current():
    """The case figures in docs/figures (case1_tracking.png, ...) are written by
    `vsphs cases --figures-dir docs/figures` (make
    cases), each stamped with figures_stamp(): the plotting code and the scenario it shows.
    A change of either without regenerating the figures fails here."""
    from PIL import Image
    from vsphs.cli.main import DOCS_FIGURES
    from vsphs.study.plots import FIGURES_STAMP_KEY, figures_stamp
    cases = {1: REPO / "scenarios" / "case1_slow.toml", 2: REPO / "scenarios" / "case2_fast.toml"}
    for case, names in DOCS_FIGURES.items():
        want = figures_stamp(cases[case])
        for name in names:
            png = REPO / "docs" / "figures" / ("case%d_%s.png" % (case, name))
            assert png.is_file(), f"{png} missing: run make cases"
            got = Image.open(png).text.get(FIGURES_STAMP_KEY)
            assert got == want, f"{png} is stale (stamp {got}, code and scenario {want}):" \
                " run make cases"


#: a number as the docs print it; its last printed digit sets how closely it must match
DOC_NUMBER = re.compile(r"^-?\d+(?:\.(\d+))?(?:e([+-]?\d+))?$")


def _printed_half_unit(text: str) -> float:
    """Half a unit of the last digit printed: "0.0873" -> 5e-5, "1.25e-5" -> 5e-8, "5000" -> 0.5."""
    m = DOC_NUMBER.match(text)
    assert m, f"not a number as printed: {text!r}"
    decimals = len(m.group(1) or "")
    exponent = int(m.group(2) or 0)
    return 0.5 * 10.0 ** (exponent - decimals)


def model_parameter_rows() -> list[tuple[list[str], list[str]]]:
    """docs/model.md's parameter table: per row its parameter names and their printed defaults
    (the leading number of each comma-separated entry; "true"/"false" as such)."""
    page = (REPO / "docs" / "model.md").read_text(encoding="utf-8")
    table = page.split("| name | meaning | default | unit | source |\n", 1)[1].split("\n\n", 1)[0]
    rows = []
    for line in table.splitlines()[1:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        names = re.findall(r"`(\w+)`", cells[0])
        defaults = [d.strip().split(" ", 1)[0] for d in cells[2].split(",")]
        rows.append((names, defaults))
    return rows


def test_model_parameter_table_matches_the_plant(fmu_dir):
    """Every default in docs/model.md's parameter table is the plant FMU's start value to the
    digits printed (a hand-written table goes stale silently otherwise)."""
    md = read_model_description(str(Path(fmu_dir) / "vsphs_plant.fmu"))
    start = {v.name: v.start for v in md.modelVariables}
    rows = model_parameter_rows()
    assert len(rows) >= 20, "docs/model.md's parameter table not found"
    checked = 0
    for names, defaults in rows:
        assert len(names) == len(defaults), f"docs/model.md: {names} against defaults {defaults}"
        for name, text in zip(names, defaults):
            assert name in start, f"docs/model.md names {name}, which the plant does not have"
            if text in ("true", "false"):
                assert start[name] == text, (name, text, start[name])
            else:
                value = float(start[name])
                assert abs(value - float(text)) <= _printed_half_unit(text) * (1 + 1e-12), (
                    f"docs/model.md: {name} = {text}, the plant's start value is {value!r}")
            checked += 1
    assert checked >= 30


def test_printed_half_unit():
    assert _printed_half_unit("0.0873") == pytest.approx(5e-5)
    assert _printed_half_unit("1.25e-5") == pytest.approx(5e-8)
    assert _printed_half_unit("5000") == 0.5
    assert _printed_half_unit("-1e5") == pytest.approx(5e4)


def test_fair_comparison_quotes_its_committed_report():
    """docs/fair-comparison.md's result tables are the committed output of the command it names
    (docs/fair/fair.md, docs/fair/paired.md): every row of a table of controllers, tunings or
    paired differences appears there verbatim, so the verdict cannot drift from its run."""
    page = (REPO / "docs" / "fair-comparison.md").read_text(encoding="utf-8")
    report = (REPO / "docs" / "fair" / "fair.md").read_text(encoding="utf-8")
    rows = [line for line in page.splitlines()
            if re.match(r"\| (DESO-OFRBC|SESO-OFRBC|VF-PID|sweep_case\d) \|", line)]
    assert len(rows) >= 9, "docs/fair-comparison.md has no result tables"
    missing = [r for r in rows if r not in report.splitlines()]
    assert not missing, f"rows of docs/fair-comparison.md not in docs/fair/fair.md: {missing[:3]}"
    paired = (REPO / "docs" / "fair" / "paired.md").read_text(encoding="utf-8").splitlines()
    diffs = [line for line in page.splitlines()
             if re.match(r"\| (DESO-OFRBC|SESO-OFRBC|VF-PID) - ", line)]
    assert len(diffs) == 3, "docs/fair-comparison.md has no table of paired differences"
    assert all(d in paired for d in diffs), "paired differences not from docs/fair/paired.md"
