"""Plots, describe and scenario names: labels, plain fmpy CSVs, events,
titles, nothing to plot, the describe listing, the nearest shipped scenario."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from fmpy.util import write_csv

from vsphs.cli.main import main
from vsphs.study.plots import Event, plot_results
from vsphs.engine.results import Result
from conftest import CLOSED_LOOP, REPO, SCENARIOS


def _result(controller: str | None, n: int = 200) -> Result:
    t = np.linspace(0, 2, n)
    data = np.zeros(n, dtype=[("time", float), ("plant.angle", float),
                              ("reference.angle_ref", float)])
    data["time"], data["plant.angle"], data["reference.angle_ref"] = t, np.sin(t), np.sin(t)
    return Result(scenario="s", data=data, controller=controller, description="A described run",
                  metric_window=(0.5, 2.0))


def _legend_texts(fig_axes) -> list[str]:
    return [t.get_text() for t in fig_axes.get_legend().get_texts()]


def test_two_runs_of_one_controller_get_distinct_labels_and_colours(tmp_path, monkeypatch):
    seen = {}
    import vsphs.study.plots as plots
    orig = plots._save

    def keep(fig, path, stamp=None):
        seen[path.name] = fig
        return orig(fig, path, stamp)
    monkeypatch.setattr(plots, "_save", keep)
    a, b = _result("deso"), _result("deso")
    plot_results([a, b], tmp_path, names=["run_a", "run_b"], events=[Event(1.0, "x = 1")])
    ax = seen["tracking.png"].axes[0]
    labels = _legend_texts(ax)
    assert "run_a (DESO-OFRBC)" in labels and "run_b (DESO-OFRBC)" in labels
    assert "event: x = 1" in labels                         # the event is marked
    colours = {line.get_color() for line in ax.lines if line.get_label().startswith("run_")}
    assert len(colours) == 2
    assert ax.get_title().startswith("A described run")     # title from the description
    legend = ax.get_legend()
    assert legend.get_bbox_to_anchor().x0 >= ax.get_window_extent().x1   # right of the axes
    plot_results([a, b], tmp_path, labels=["first", "second"])
    assert _legend_texts(seen["tracking.png"].axes[0])[1:3] == ["first", "second"]


def test_plot_cli_labels_plain_csv_and_nothing_to_plot(tmp_path, capsys):
    plain = np.zeros(50, dtype=[("time", float), ("angle", float), ("p1", float)])
    plain["time"] = np.linspace(0, 1, 50)
    write_csv(str(tmp_path / "plain.csv"), plain)
    assert main(["plot", str(tmp_path / "plain.csv"), "--out-dir", str(tmp_path / "f")]) == 0
    assert (tmp_path / "f" / "signals.png").stat().st_size > 5000
    only_time = np.zeros(5, dtype=[("time", float)])
    write_csv(str(tmp_path / "t.csv"), only_time)
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "t.csv"), "--out-dir", str(tmp_path / "g")]) == 2
    assert "nothing to plot" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "plain.csv"), "--label", "a", "--label", "b",
                 "--out-dir", str(tmp_path / "h")]) == 2


def test_plot_marks_the_events_of_a_given_scenario(tmp_path, monkeypatch, fmu_dir):
    import vsphs.study.plots as plots
    seen = {}
    orig = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path, stamp=None:
                        seen.setdefault(path.name, fig) and orig(fig, path, stamp))
    res = _result("deso")
    res.write(tmp_path / "r.csv")
    assert main(["plot", str(tmp_path / "r.csv"), "--scenario", "case1_load_step",
                 "--fmu-dir", str(fmu_dir), "--out-dir", str(tmp_path / "f")]) == 0
    labels = _legend_texts(seen["errors.png"].axes[0])
    assert "event: plant.tau_ext = 5.0" in labels


def test_describe_lists_values_and_their_sources(capsys, fmu_dir):
    assert main(["describe", "sweep_case1", "--fmu-dir", str(fmu_dir), "--set",
                 "plant.B=55"]) == 0
    out = capsys.readouterr().out
    assert "MetricsSpec(" not in out and "{" not in out.split("GUID")[0]
    lines = [line.split() for line in out.splitlines()]
    row = {ln[0]: ln for ln in lines if len(ln) > 3 and ln[1] == "="}
    assert row["B"][2] == "55" and row["B"][-1] == "--set"
    assert row["load_mass"][-1] == "scenario"
    assert row["K_cav"][-2:] == ["FMU", "default"]
    assert "sweep     64 samples, seed 1" in out
    assert "plant.C_t: scale(0.5, 1.5)" in out


def test_unknown_scenario_name_suggests_the_nearest(capsys):
    assert main(["run", "case3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "did you mean case2_fast" in err and "case1_slow" in err and "shipped:" in err


SHORT = ("""
name = "short_cases"
description = "Two seconds of case 1"
stop_time = 2.0
step = 1e-3
metric_window = [0.5, 2.0]
""" + CLOSED_LOOP + """[metrics]
error = ["reference.angle_ref", "plant.angle"]
""")


def test_cases_store_every_tenth_point_and_score_every_point(tmp_path, capsys, fmu_dir):
    """`cases` thins the stored CSVs (default every 10th point) but its metrics are those of the
    full-resolution run, as `run` reports them."""
    import json
    from vsphs.engine.results import read_result
    sc = tmp_path / "short.toml"
    sc.write_text(SHORT, encoding="utf-8")
    assert main(["cases", str(sc), "--out-dir", str(tmp_path / "out"), "--json",
                 "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    table = json.loads(capsys.readouterr().out)[0]
    stored = read_result(tmp_path / "out" / "short_cases" / "deso.csv")
    assert len(stored.data) == 201                       # rows 0, 10, ..., 2000 of 2001
    assert np.allclose(np.diff(stored.time), 0.01)
    meta = json.loads((tmp_path / "out" / "short_cases" / "deso.meta.json").read_text())
    assert meta["record_every"] == 10 and meta["rows"] == 201
    assert main(["run", str(sc), "--controller", "deso", "--json", "--fmu-dir", str(fmu_dir),
                 "--no-progress"]) == 0
    full = json.loads(capsys.readouterr().out)
    row = next(r for r in table["rows"] if r["controller"] == "deso")
    # the same run, scored on all 1501 window points in both: equal to the last bit
    assert (row["M_e"], row["sigma_e"], row["mu_e"]) == (full["M_e"], full["sigma_e"],
                                                         full["mu_e"])
    assert main(["cases", str(sc), "--out-dir", str(tmp_path / "all"), "--every", "1",
                 "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    assert len(read_result(tmp_path / "all" / "short_cases" / "deso.csv").data) == 2001


def test_describe_prints_each_double_as_its_shortest_exact_text(capsys, fmu_dir):
    """J_A's start value is 0.15 in variables.def; modelDescription.xml holds it as
    0.14999999999999999 (17 significant digits). The listing shows the shortest text that reads
    back as the same double: 0.15, and case 1's offset 5 deg in full (0.08726646259971647)."""
    assert main(["describe", "case1_slow", "--fmu-dir", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert "0.14999999999999999" not in out
    rows = [ln.split() for ln in out.splitlines()]
    values = {r[0]: r[2] for r in rows if len(r) > 3 and r[1] == "="}
    assert values["J_A"] == "0.15" and float(values["J_A"]) == 0.15
    assert values["offset"] == "0.08726646259971647"


def test_hydraulic_figures_in_display_units_with_the_runs_load(tmp_path, fmu_dir):
    """compare --set plant.load_mass=25 --plot-dir: the titles say 25 kg; pressures.png is in
    bar (the plant's DisplayUnit of Pa), pump speed in rpm, flow in L/min, with the relief
    setting drawn at 160 bar; and the rig figures get their caveat."""
    import json
    from conftest import shortened
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 1.0, (0.5, 1.0))
    out = tmp_path / "figs"
    p = subprocess.run([sys.executable, "-m", "vsphs", "compare", str(path), "--fmu-dir",
                        str(fmu_dir), "--set", "plant.load_mass=25", "-q", "--json",
                        "--plot-dir", str(out)], cwd=REPO, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert "plant.load_mass = 25" in json.loads(p.stdout)["rig_caveat"]
    for name in ("pressures", "flow", "pump", "tracking"):
        assert (out / f"{name}.png").is_file(), name
        from vsphs.engine.results import read_result
    from vsphs.study.plots import _shown, _title
    from vsphs.study.master import simulate
    from vsphs.study.scenario import load_scenario
    res = simulate(load_scenario(path, fmu_dir=fmu_dir, controller="deso",
                                 parameters={"plant.load_mass": 25.0}), progress=False)
    assert _title(res) == "case1_slow, load 25 kg"
    bar, unit = _shown(res, "plant.p1", ("bar",))
    assert unit == "bar" and np.allclose(bar, res["plant.p1"] / 1e5, rtol=1e-15, atol=0)
    rpm, unit = _shown(res, "plant.pump_speed", ("rpm",))
    assert unit == "rpm" and np.allclose(rpm, res["plant.pump_speed"] * 60 / (2 * np.pi),
                                         rtol=1e-15, atol=0)
    _, unit = _shown(res, "plant.q_pump", ("L/min",))
    assert unit == "L/min"
    res.write(tmp_path / "r.csv")                  # the display units travel in .meta.json
    assert _shown(read_result(tmp_path / "r.csv"), "plant.p1", ("bar",))[1] == "bar"


def test_plot_takes_the_units_of_a_plain_csv_from_an_fmu(tmp_path, monkeypatch, capsys, fmu_dir):
    """A plain fmpy CSV of the plant (no .meta.json) gets its columns' units from the plant
    FMU's modelDescription (--units-from, by path or by name in the FMU directory); a column
    the FMU does not declare keeps none; a file that is not an FMU is a one-line usage error."""
    import vsphs.study.plots as plots
    seen = {}
    orig = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path, stamp=None:
                        seen.setdefault(path.name, fig) and orig(fig, path, stamp))
    plain = np.zeros(50, dtype=[("time", float), ("angle", float), ("p1", float),
                                ("other", float)])
    plain["time"] = np.linspace(0, 1, 50)
    write_csv(str(tmp_path / "plain.csv"), plain)
    for how in (str(Path(fmu_dir) / "vsphs_plant.fmu"), "vsphs_plant"):
        seen.clear()
        assert main(["plot", str(tmp_path / "plain.csv"), "--units-from", how, "--fmu-dir",
                     str(fmu_dir), "--out-dir", str(tmp_path / "f")]) == 0
        labels = [ax.get_ylabel() for ax in seen["signals.png"].axes]
        assert labels == ["angle [rad]", "p1 [Pa]", "other"], labels
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "plain.csv"), "--units-from",
                 str(tmp_path / "plain.csv"), "--out-dir", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert "--units-from" in err and "is not an FMU" in err and "Traceback" not in err
