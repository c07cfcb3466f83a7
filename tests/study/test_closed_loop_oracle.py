"""A shortened closed loop against the oracle: case 2 with DESO-OFRBC and SESO-OFRBC at the
default settings, once through the FMUs and the project's master, once by a loop written here
from the documentation alone: the paper's continuous observers integrated by scipy between
samples (tests/observer_oracle.py: DOP853, y and u held), the dynamic-surface law with
exact zero-order-hold filters (docs/controller.md), and the plant integrated by scipy
(tests/plant_reference.py, docs/model.md).

The figure compared is the tracking error e = x1d - phi in degrees over the first T_END
seconds (the start, the first acceleration and the pressure build-up), sample by sample."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

import observer_oracle as O
from fmi_harness import REPO
from plant_reference import DEFAULT_PARAMS, encoder, initial_state, simulate_reference
from vsphs.study.master import System
from vsphs.study.paper import controller_mode
from vsphs.study.scenario import load_scenario

T_END = 0.4
# case2_fast.toml: reference and load
OFFSET, AMP, OMEGA, T_RISE, MASS = math.radians(5.0), math.radians(20.0), 0.4 * math.pi, 1.0, 15.0
# the defaults of the filters (fmu/controller/variables.def, docs/controller.md)
TAU = 1.75e-3


def reference(t: float) -> tuple[float, float]:
    c, s, ex = math.cos(OMEGA * t), math.sin(OMEGA * t), math.exp(-t / T_RISE)
    return (OFFSET + AMP * (1 - c) * (1 - ex),
            AMP * (OMEGA * s * (1 - ex) + (1 - c) * ex / T_RISE))


def oracle_loop(deso: bool) -> np.ndarray:
    params = {**DEFAULT_PARAMS, "load_mass": MASS, "phi0": OFFSET}
    X = np.zeros(8)  # x1h, x2h, x3h, xe1h, z2, xe2h, a1f, a2f
    u_prev = 0.0
    x = initial_state(params, 0.0)
    e_out = [0.0]
    for k in range(int(round(T_END / O.TS))):
        t = k * O.TS
        y = float(encoder(np.array([x[0]]), 5000)[0])
        x1d, dx1d = reference(t)
        if k == 0:
            X[0] = y
        Xn = O.integrate_observers(X, y, u_prev, deso, 0.01, "DOP853")
        if k == 0:  # the filters start at their inputs
            Xn[6] = dx1d - O.K1 * (y - x1d)
            # a2 at the first sample with da1f = 0: the law's a2 with a2f = a2
            x2h, xe2h = Xn[1], (Xn[5] if deso else 0.0)
            Xn[7] = -O.f2(x2h, 0.01) - xe2h - O.K2 * (x2h - Xn[6]) - (y - x1d)
        u, a1f, a2f = O.law(Xn, y, x1d, dx1d, deso, 0.01, True, TAU, TAU)
        X = Xn.copy()
        X[6], X[7] = a1f, a2f
        u_prev = u
        res = simulate_reference(params, [t, t + O.TS], [u], x0=x, rtol=1e-9)
        x = np.array([res[s][-1] for s in ("phi", "w", "p1", "p2", "wp", "E")])
        e_out.append(math.degrees(reference(t + O.TS)[0] - x[0]))
    return np.array(e_out)


def fmu_loop(fmu_dir, tmp_path, ctrl: str, substeps: int = 0) -> np.ndarray:
    text = (REPO / "scenarios" / "case2_fast.toml").read_text()
    text = re.sub(r"(?m)^stop_time\s*=.*$", f"stop_time = {T_END!r}", text)
    text = re.sub(r"(?m)^metric_window\s*=.*$", f"metric_window = [0.0, {T_END!r}]", text)
    path = tmp_path / "case2_short.toml"
    path.write_text(text)
    sc = load_scenario(path, fmu_dir=fmu_dir)
    with System(sc) as system:
        res = system.run(parameters={"controller.mode": controller_mode(ctrl),
                                     "controller.observer_substeps": substeps}, progress=False)
    return np.degrees(res["reference.angle_ref"] - res["plant.angle"])


@pytest.mark.parametrize("ctrl", ["deso", "seso"])
def test_closed_loop_agrees_with_the_oracle(fmu_dir, tmp_path, ctrl):
    """The FMU loop converges to the oracle loop, and the default is within 1 % of it.

    - With 512 observer sub-steps the FMU loop matches the oracle to 3e-5 deg: the plant FMU's
      tolerance (rtol 3e-6, atol 3e-7 rad: about 1.7e-5 deg in the angle) carried through the
      loop, plus ROS2's error at 512 sub-steps, (32/512)^2 = 1/256 of the default's (below,
      about 5e-6 deg); measured 6e-6 deg.  (A difference that moved the angle across an
      encoder step at one sample would part the loops by a count, 0.018 deg: not seen.)
    - The default (32 sub-steps) differs from the oracle by its own discretization error: the
      difference lies within 20 % (plus the bound above) of its distance from the 512-sub-step
      loop, and is below 1 % of the largest error of the run (measured 0.2 %)."""
    e_py = oracle_loop(ctrl == "deso")
    e_fmu = fmu_loop(fmu_dir, tmp_path, ctrl)
    e_fine = fmu_loop(fmu_dir, tmp_path, ctrl, 512)
    assert len(e_fmu) == len(e_py) == len(e_fine)
    peak = np.abs(e_py).max()
    assert peak > 0.3  # the error is not trivially small: the start-up transient
    d_fine = np.abs(e_fine - e_py).max()
    assert d_fine < 3e-5, d_fine
    d_def = np.abs(e_fmu - e_py).max()
    own = np.abs(e_fmu - e_fine).max()
    assert 0.8 * own - 3e-5 <= d_def <= 1.2 * own + 3e-5, (d_def, own)
    assert d_def < 0.01 * peak, (d_def, peak)
