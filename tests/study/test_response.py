"""Step metrics, error integrals and the frequency response (vsphs.study.response), each on a
signal whose answer is known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from vsphs.study.response import error_integrals, frequency_response, step_metrics

TAU = 0.2
DT = 1e-4


def test_first_order_step():
    """y = 1 - exp(-t/tau): rise time tau ln 9, 2 % settling tau ln 50, no overshoot; the
    crossings are interpolated linearly between samples 1e-4 s apart, an error below
    DT^2/tau = 5e-8 s (the curvature over one sample), 1e-6 s allowed."""
    t = np.arange(0.0, 3.0, DT)
    m = step_metrics(t, 1.0 - np.exp(-t / TAU), y0=0.0, r=1.0)
    assert m.rise_time == pytest.approx(TAU * math.log(9.0), abs=1e-6)
    assert m.settling_time == pytest.approx(TAU * math.log(50.0), abs=DT)   # next sample in
    assert m.overshoot == 0.0
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-6)     # exp(-2.7/0.2) ~ 1e-6


def test_second_order_overshoot_and_a_step_down():
    """Underdamped 2nd order (zeta 0.3, wn 10 rad/s): overshoot exp(-zeta pi / sqrt(1 -
    zeta^2)) = 37.23 %; the sampled peak lies within DT of the true one, where the slope is
    zero: relative error O((wn DT)^2) ~ 1e-6. A step down from 2 to 1 of the mirrored response
    scores the same."""
    zeta, wn = 0.3, 10.0
    t = np.arange(0.0, 5.0, DT)
    _, y = signal.step(signal.lti([wn ** 2], [1.0, 2 * zeta * wn, wn ** 2]), T=t)
    want = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    up = step_metrics(t, y, y0=0.0, r=1.0)
    down = step_metrics(t, 2.0 - y, y0=2.0, r=1.0)
    assert up.overshoot == pytest.approx(want, rel=1e-5)
    assert down.overshoot == pytest.approx(up.overshoot, rel=1e-12)
    assert down.rise_time == pytest.approx(up.rise_time, rel=1e-9)


def test_error_integrals_of_an_exponential():
    """e = exp(-t/tau) on [0, 5]: IAE = tau, ISE = tau/2, ITAE = tau^2 (tails exp(-25) and
    below); the trapezoidal rule's error is DT^2/12 * |e''| integrated, ~4e-8 relative."""
    t = np.arange(0.0, 5.0 + DT / 2, DT)
    got = error_integrals(t + 3.0, np.exp(-t / TAU), (3.0, 8.0))      # window from 3 s
    assert got["IAE"] == pytest.approx(TAU, rel=1e-6)
    assert got["ISE"] == pytest.approx(TAU / 2, rel=1e-6)
    assert got["ITAE"] == pytest.approx(TAU ** 2, rel=1e-6)


def test_frequency_response_of_a_known_closed_loop():
    """A unity-feedback loop with L(s) = K/(s(s + a)), K = 40, a = 6, driven by a linear
    chirp 0.05 -> 5 Hz: T = K/(s^2 + a s + K), S = s(s + a)/(s^2 + a s + K). The estimates
    must match those to 5 % in magnitude (Welch's leakage with 7 half-overlapping 50 s
    segments of a noise-free chirp) where the coherence is >= 0.9 from 0.25 to 4 Hz: the
    lowest bins, a few Hann main-lobe widths (2/50 s = 0.04 Hz) from DC and from the chirp's
    start at 0.05 Hz, were off by up to 6.6 % at 0.1 Hz (measured). The bandwidth and phase
    margin the closed forms: |T(j w_b)| = -3 dB, PM = 180 + angle L(j w_c) at |L| = 1."""
    K, a = 40.0, 6.0
    dt = 1e-3
    t = np.arange(0.0, 200.0, dt)
    r = signal.chirp(t, f0=0.05, t1=t[-1], f1=5.0, method="linear")
    _, y, _ = signal.lsim(signal.lti([K], [1.0, a, K]), r, t)
    fr = frequency_response(t, r, y, f_range=(0.25, 4.0), segment=50.0)
    w = 2 * np.pi * fr.f
    s = 1j * w
    T_true = K / (s ** 2 + a * s + K)
    band = (fr.f >= 0.25) & (fr.f <= 4.0) & (fr.coherence_T >= 0.9)
    assert band.sum() > 50
    np.testing.assert_allclose(np.abs(fr.T[band]), np.abs(T_true[band]), rtol=0.05)
    # closed forms: |T|^2 = K^2 / ((K - w^2)^2 + a^2 w^2) = K^2 / 2 at w_b
    wb = math.sqrt((2 * K - a * a + math.sqrt((2 * K - a * a) ** 2 + 4 * K * K)) / 2)
    assert fr.bandwidth == pytest.approx(wb / (2 * math.pi), rel=0.05)
    wc = math.sqrt((-a * a + math.sqrt(a ** 4 + 4 * K * K)) / 2)       # |L(j wc)| = 1
    pm = 180.0 - 90.0 - math.degrees(math.atan2(wc, a))
    assert fr.crossover == pytest.approx(wc / (2 * math.pi), rel=0.05)
    assert fr.phase_margin == pytest.approx(pm, abs=3.0)
    assert fr.gain_margin is None             # L's phase never reaches -180 deg


def test_bode_command_on_the_shipped_chirp(tmp_path, fmu_dir):
    """`vsphs bode sine_sweep`: the -3 dB bandwidth lies inside the chirp's band (0.05 to
    1 Hz) and the figure is written."""
    import json
    import subprocess
    import sys
    from conftest import REPO
    p = subprocess.run([sys.executable, "-m", "vsphs", "bode", "sine_sweep", "--controller",
                        "deso", "--fmu-dir", str(fmu_dir), "--json", "-q", "--out-dir",
                        str(tmp_path)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["trusted_band_Hz"] == pytest.approx([0.05, 1.0], rel=1e-12)
    assert 0.05 < out["bandwidth_Hz"] < 1.0 and (tmp_path / "sine_sweep_deso_bode.png").is_file()


def test_run_json_reports_error_integrals_and_peak_pressures(tmp_path, fmu_dir):
    """The mean absolute error IAE/(t_b - t_a) lies between |mu_e| and M_e (both from the
    same samples); the peak pressures are the CSV's maxima."""
    import json
    import subprocess
    import sys
    from conftest import REPO, SCENARIOS, shortened
    from fmpy.util import read_csv
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 3.0, (1.0, 3.0))
    out = tmp_path / "r.csv"
    p = subprocess.run([sys.executable, "-m", "vsphs", "run", str(path), "--controller", "deso",
                        "--fmu-dir", str(fmu_dir), "--json", "-q", "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    mean_abs = d["error_integrals"]["IAE"] / 2.0
    data = read_csv(str(out))
    # IAE is the trapezoidal rule over the window's n + 1 samples, mu_e their plain mean: the two
    # quadratures differ by at most M_e/n (the trapezoid's halved end points), which matters when
    # the error keeps one sign and |mu_e| equals the mean absolute error
    n = round((3.0 - 1.0) / 1e-3)  # intervals of the 1 ms step in the window [1, 3] s
    assert abs(d["mu_e"]) - d["M_e"] / n <= mean_abs <= d["M_e"]
    assert d["plant"]["peak_p1_bar"] == data["plant.p1"].max() / 1e5
    assert d["plant"]["relief_share"] == 0.0


def test_the_metrics_window_may_sit_in_the_metrics_table(tmp_path, fake_fmu_dir):
    from conftest import SCENARIOS
    from vsphs.study.scenario import ScenarioError, load_scenario
    text = (SCENARIOS / "case1_slow.toml").read_text()
    moved = text.replace("metric_window = [10.0, 40.0]\n", "").replace(
        "[metrics]\n", "[metrics]\nwindow = [12.0, 30.0]\n")
    (tmp_path / "m.toml").write_text(moved)
    assert load_scenario(tmp_path / "m.toml", fmu_dir=fake_fmu_dir).metrics.window == (12.0, 30.0)
    (tmp_path / "both.toml").write_text(text.replace("[metrics]\n",
                                                     "[metrics]\nwindow = [12.0, 30.0]\n"))
    with pytest.raises(ScenarioError, match="given twice"):
        load_scenario(tmp_path / "both.toml", fmu_dir=fake_fmu_dir)
