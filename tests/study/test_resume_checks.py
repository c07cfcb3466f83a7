"""--resume reads back a sweep's rows: each must pass what a computed row satisfies
(vsphs.sweep.row_problem), the file must be a bounded UTF-8 text with this sweep's header, and
the summary never prints nan as a statistic."""
from __future__ import annotations

import math

import pytest

from conftest import SCENARIOS, shortened
from vsphs.study import sweep as sweep_mod
from vsphs.study.scenario import load_scenario


@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory, fmu_dir):
    path = shortened(SCENARIOS / "sweep_case1.toml", tmp_path_factory.mktemp("sw"), 0.5,
                     (0.25, 0.5))
    return load_scenario(path, fmu_dir=fmu_dir)


@pytest.fixture(scope="module")
def written(short_sweep, tmp_path_factory):
    """A complete two-sample sweep's samples.csv text."""
    out = tmp_path_factory.mktemp("done") / "samples.csv"
    res = sweep_mod.run_sweep(short_sweep, samples=2, controllers=["deso"], workers=0,
                              progress=False, out_csv=out)
    assert all(r["completed"] for r in res.rows)
    return out.read_text(encoding="utf-8")


def resume(short_sweep, out):
    return sweep_mod.run_sweep(short_sweep, samples=2, controllers=["deso"], workers=0,
                               progress=False, out_csv=out, resume=True)


def edit(text: str, line: int, column: str, value: str) -> str:
    lines = text.splitlines()
    header = lines[0].split(",")
    cells = lines[line - 1].split(",")
    cells[header.index(column)] = value
    lines[line - 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("column, value, fragment", [
    ("M_e", "nan", "M_e = nan on a completed run: expected a finite number >= 0"),
    ("sigma_e", "-1.0", "sigma_e = -1.0 on a completed run: expected a finite number >= 0"),
    ("mu_e", "inf", "mu_e = inf on a completed run: expected a finite number"),
    ("energy", "nan", "energy = nan on a completed run: expected a finite number"),
    ("completed", "yes", "not a sweep row"),
    ("controller", "lqr", "controller 'lqr': expected one of"),
])
def test_an_edited_row_is_refused_naming_the_line_and_field(
        short_sweep, written, tmp_path, column, value, fragment):
    """A completed row with M_e = nan (the issue's example: samples.csv kept it and the summary
    printed nan nan nan), a negative deviation, an infinite mean, no energy, a garbled flag or
    an unknown controller: refused before anything runs, in one line naming the file, the line
    and the field; the file is left as it was."""
    out = tmp_path / "samples.csv"
    edited = edit(written, 2, column, value)
    out.write_text(edited, encoding="utf-8")
    with pytest.raises(ValueError) as info:
        resume(short_sweep, out)
    msg = str(info.value)
    assert "\n" not in msg and f"{out}, line 2" in msg and fragment in msg, msg
    assert out.read_text(encoding="utf-8") == edited


def test_an_unedited_file_resumes_with_nothing_to_run(short_sweep, written, tmp_path):
    out = tmp_path / "samples.csv"
    out.write_text(written, encoding="utf-8")
    res = resume(short_sweep, out)
    assert res.backend == "nothing left to run" and len(res.rows) == 2
    assert "nan" not in res.format_text()


@pytest.mark.parametrize("content, fragment", [
    (b"", "empty (no header line); expected a sweep's samples.csv with the columns sample,"),
    (b"sample,controller\xff\xfe\n", "is not UTF-8 text (byte 0xff at offset 17"),
    (b"a,b,c\n", "its columns a, b, c are not this sweep's sample, controller"),
])
def test_an_empty_foreign_or_binary_file_is_refused_in_one_line(
        short_sweep, tmp_path, content, fragment):
    out = tmp_path / "samples.csv"
    out.write_bytes(content)
    with pytest.raises(ValueError) as info:
        resume(short_sweep, out)
    assert "\n" not in str(info.value) and fragment in str(info.value), str(info.value)
    assert "None" not in str(info.value)


def test_the_summary_prints_no_nan_for_a_controller_without_completed_runs():
    """Every run of PID failed: its line says so instead of printing nan percentiles, and the
    JSON gives null (JSON has no nan)."""
    failed = {"M_e": math.nan, "sigma_e": math.nan, "mu_e": math.nan, "energy": math.nan,
              "completed": False, "error": "FMU 'plant' failed"}
    ok = {"M_e": 1.0, "sigma_e": 0.5, "mu_e": 0.1, "energy": 3.0, "completed": True,
          "error": ""}
    rows = [{"sample": i, "controller": c, "x": 1.0, **(ok if c == "deso" else failed)}
            for i in range(3) for c in ("deso", "pid")]
    res = sweep_mod.SweepResult(scenario="s", names=("x",), controllers=("deso", "pid"),
                                samples=3, seed=1, rows=rows, wall_time=1.0)
    text = res.format_text()
    assert "nan" not in text.lower(), text
    assert "0/3   | no completed run: no statistics" in text, text
    assert res.to_json()["percentiles_deg"]["pid"]["M_e"] == {"p5": None, "p50": None,
                                                               "p95": None}
