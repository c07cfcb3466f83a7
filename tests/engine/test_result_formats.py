"""Result formats chosen by the file name: fmpy's CSV, or a MATLAB .mat (scipy.io) with the
units and descriptions of every column, read back to the same doubles."""

from __future__ import annotations

import json

import numpy as np
from scipy.io import loadmat

from conftest import SCENARIOS, shortened
from vsphs.engine.results import read_result
from vsphs.study.master import simulate
from vsphs.study.scenario import load_scenario


def test_a_mat_result_carries_units_descriptions_and_reads_back(tmp_path, fmu_dir):
    sc = load_scenario(shortened(SCENARIOS / "case1_slow.toml", tmp_path, 0.5, (0.1, 0.5)),
                       fmu_dir=fmu_dir, controller="deso")
    res = simulate(sc, progress=False, csv=tmp_path / "run.mat")
    m = loadmat(str(tmp_path / "run.mat"))
    names = [str(np.squeeze(c)) for c in np.ravel(m["columns"])]
    units = [str(np.squeeze(u)) if np.size(u) else "" for u in np.ravel(m["units"])]
    descr = [str(np.squeeze(d)) if np.size(d) else "" for d in np.ravel(m["descriptions"])]
    assert names == list(res.columns)
    col = names.index("plant.p1")
    assert units[col] == "Pa" and "Chamber 1 pressure" in descr[col]
    assert units[names.index("plant.angle")] == "rad" and units[0] == "s"
    np.testing.assert_array_equal(m["data"][:, col], res["plant.p1"])    # doubles, exactly
    np.testing.assert_array_equal(np.ravel(m["signals"]["plant"][0, 0]["angle"][0, 0]),
                                  res["plant.angle"])
    assert json.loads(str(np.squeeze(m["meta"])))["scenario"] == sc.name
    back = read_result(tmp_path / "run.mat")
    assert back.controller == "deso" and back.columns == res.columns
    for c in res.columns:
        np.testing.assert_array_equal(back[c], res[c])
    assert (tmp_path / "run.meta.json").is_file()
