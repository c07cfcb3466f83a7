"""Plots, describe and scenario names (issue 12, point 4): labels, plain fmpy CSVs, events,
titles, nothing to plot, the describe listing, the nearest shipped scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy.util import write_csv

from vsphs.cli.main import main
from vsphs.study.plots import Event, plot_results
from vsphs.engine.results import Result
from conftest import CLOSED_LOOP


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

    def keep(fig, path):
        seen[path.name] = fig
        return orig(fig, path)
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
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.setdefault(path.name, fig)
                        and orig(fig, path))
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
    from vsphs.engine.resultfile import load_result
    sc = tmp_path / "short.toml"
    sc.write_text(SHORT, encoding="utf-8")
    assert main(["cases", str(sc), "--out-dir", str(tmp_path / "out"), "--json",
                 "--fmu-dir", str(fmu_dir), "--no-progress"]) == 0
    table = json.loads(capsys.readouterr().out)[0]
    stored = load_result(tmp_path / "out" / "short_cases" / "deso.csv")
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
    assert len(load_result(tmp_path / "all" / "short_cases" / "deso.csv").data) == 2001
