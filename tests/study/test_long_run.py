"""One hour of simulated time of case 2 (fast trajectory, 15 kg) with DESO-OFRBC through the
master, h = Ts = 1 ms (3.6 million steps of all three FMUs, about 35 s of wall time here):
no NaN, no drift of the tracking, pump energy consistent with the pump power.

No drift: the trajectory is periodic with period 5 s (0.4*pi rad/s) once its start transient
exp(-t/1 s) has died out, so the error statistics of docs/metrics.md over whole periods must
not change over the hour. Compared: the second minute [60 s, 120 s) and the last one
[3540 s, 3600 s), 12 periods each. The statistics are not exactly periodic, because the
observer's chatter at the velocity reversals (README, "Modelling assumptions") differs a little
from period to period: over the 59 whole minutes of a run, sigma_e spreads by 0.22 %, M_e (a
maximum of single samples) by 1.3 %, mu_e stays within 0.0008 deg and the pump energy per
minute within 0.03 %; fitted trends are below 0.2 % per hour. The tolerances below are several
times those spreads, so that they fail on a real drift (a trend of the size of the spread over
the hour, or the 1 % effect of a clock error of 1e-6 in the trajectory's phase) and not on the
chatter: M_e 3 %, sigma_e 1 %, mu_e 1 % of sigma_e, energy per minute 0.5 %.

Pump energy: pump_energy is integrated by the plant as a state; it equals the trapezoidal
integral of w_p*D_P*(p1 - p2) sampled every 1 ms to 0.14 % of the work done in the hour (the
trapezoidal rule's own error on pressures that change within a step; its sign is that of the
curvature, always the same here); the test allows 0.5 %.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENARIOS
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario

T_END = 3600.0
PERIOD = 5.0
D_P = 0.1544e-7  # m^3/rad, Table 1 (the plant's default)
RECORD = ["reference.angle_ref", "plant.angle", "plant.pump_energy", "plant.pump_speed",
          "plant.p1", "plant.p2"]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hour(tmp_path_factory, fmu_dir):
    text = (SCENARIOS / "case2_fast.toml").read_text()
    text = re.sub(r"(?m)^stop_time\s*=.*$", f"stop_time = {T_END!r}", text)
    text = re.sub(r"(?m)^metric_window\s*=.*$", f"metric_window = [60.0, {T_END!r}]", text)
    record = ", ".join(f'"{v}"' for v in RECORD)
    text = text.replace("[metrics]", f"[record]\nvariables = [{record}]\n\n[metrics]")
    path = Path(tmp_path_factory.mktemp("long")) / "case2_hour.toml"
    path.write_text(text)
    scenario = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    with System(scenario) as system:
        result = system.run(progress=False)
    assert result.completed
    return result.data


def minute_stats(data, start: float) -> tuple[float, float, float]:
    """M_e, mu_e, sigma_e [deg] of e = x1d - phi over [start, start + 60 s)."""
    t = data["time"]
    sel = (t >= start - 1e-9) & (t < start + 60.0 - 1e-9)
    e = np.degrees(data["reference.angle_ref"][sel] - data["plant.angle"][sel])
    assert len(e) == 60000
    return float(np.abs(e).max()), float(e.mean()), float(e.std())


def energy_in(data, start: float) -> float:
    t, E = data["time"], data["plant.pump_energy"]
    i, j = np.searchsorted(t, [start - 1e-9, start + 60.0 - 1e-9])
    return float(E[j] - E[i])


def test_an_hour_runs_to_the_end_without_nan(hour):
    assert hour["time"][-1] == pytest.approx(T_END, abs=1e-9)
    assert len(hour) == int(round(T_END / 1e-3)) + 1
    assert np.all(np.isfinite(hour.view(np.float64)))


def test_tracking_of_the_last_minute_equals_the_second_minute(hour):
    assert 60.0 % PERIOD == 0.0  # whole periods in each window
    M2, mu2, s2 = minute_stats(hour, 60.0)
    ML, muL, sL = minute_stats(hour, T_END - 60.0)
    # case 2 tracking as in the 20 s run (README: DESO M_e 0.9423, sigma_e 0.2456 over 5-20 s),
    # within about -35 %/+40 % (a minute's window is not the paper's 5-20 s one)
    assert 0.6 < M2 < 1.3 and 0.16 < s2 < 0.35
    assert abs(ML - M2) <= 0.03 * M2, (M2, ML)
    assert abs(sL - s2) <= 0.01 * s2, (s2, sL)
    assert abs(muL - mu2) <= 0.01 * s2, (mu2, muL)


def test_no_trend_over_the_hour(hour):
    """Statistics of every whole minute after the first: a straight-line fit moves by less than
    the tolerances above over the hour."""
    starts = np.arange(60.0, T_END, 60.0)
    stats = np.array([minute_stats(hour, a) for a in starts])
    k = np.arange(len(starts))
    for col, tol in ((0, 0.03), (2, 0.01)):
        slope = np.polyfit(k, stats[:, col], 1)[0]
        assert abs(slope * len(k)) <= tol * stats[:, col].mean(), (col, slope)


def test_pump_energy_per_minute_does_not_drift(hour):
    first, last = energy_in(hour, 60.0), energy_in(hour, T_END - 60.0)
    assert first > 0
    assert abs(last - first) <= 0.005 * first, (first, last)


def test_pump_energy_is_the_integral_of_pump_power(hour):
    """E(3600 s) against the trapezoidal integral of P = w_p*D_P*(p1 - p2) over each step,
    with the command w_p of that step (the pump_speed reported at its end, ideal motor)."""
    dp = hour["plant.p1"] - hour["plant.p2"]
    w_p = hour["plant.pump_speed"][1:]
    dE = w_p * D_P * 0.5 * (dp[:-1] + dp[1:]) * np.diff(hour["time"])
    E = hour["plant.pump_energy"]
    work = np.abs(np.diff(E)).sum()
    assert abs(E[-1] - E[0] - dE.sum()) <= 0.005 * work, (E[-1], dE.sum(), work)
