"""Signals on inputs (vsphs.engine.signals): tables interpolated by FMPy's own rules, the
analytic sources against their formulas, several sources summed, and runs that step the same,
bit for bit, in the compiled kernel and in Python, and the same as timed events where both can
express a signal."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.simulation import Input

from vsphs.engine.signals import (Chirp, InputSignal, Noise, Ramp, Sine, Step, Table,
                                  source_from_table)

T = (0.0, 0.5, 1.0, 1.0, 2.0, 2.0, 3.5)
V = (1.0, 2.0, 4.0, -1.0, 0.5, 3.0, 3.0)
H = 1e-3


def _probe_times() -> np.ndarray:
    """Before, at and between the samples, at both sides of each jump, after the end."""
    grid = np.arange(-0.5, 4.0, 0.001)
    return np.unique(np.concatenate([grid, np.asarray(T), np.nextafter(np.asarray(T), 9),
                                     np.nextafter(np.asarray(T), -9)]))


@pytest.mark.parametrize("interpolation, discrete", [("linear", False), ("hold", True)])
def test_a_table_interpolates_as_fmpy_input_does(interpolation, discrete):
    """fmpy.simulation.Input.interpolate with after_event=True (what fmpy's co-simulation
    loop applies before each doStep) is the reference, point by point; the vectorized
    evaluation must give the same doubles or differ by the rounding of the interpolation
    weights (4 ulp of the values' magnitude)."""
    table = Table(time=T, data=V, interpolation=interpolation)
    times = _probe_times()
    got = table.values(times, H)
    ref = np.array([Input.interpolate(t, np.asarray(T), np.asarray([V]), discrete=discrete,
                                      after_event=True)[0][0] for t in times])
    np.testing.assert_allclose(got, ref, rtol=0, atol=4 * np.finfo(float).eps * max(map(abs, V)))


def test_analytic_sources_follow_their_formulas():
    t = np.arange(0.0, 10.0, H)
    np.testing.assert_array_equal(Step(time=2.0, offset=1.0, gain=3.0).values(t, H),
                                  np.where(t >= 2.0 - 1e-9 * H, 4.0, 1.0))
    np.testing.assert_array_equal(Ramp(start=1.0, stop=4.0, gain=2.0).values(t, H),
                                  2.0 * np.clip(t - 1.0, 0.0, 3.0))
    s = Sine(frequency=0.5, phase=0.25, start=1.0, gain=5.0).values(t, H)
    np.testing.assert_array_equal(s, np.where(t >= 1.0, 5.0 * np.sin(math.pi * (t - 1.0)
                                                                      + 0.25), 0.0))
    # linear chirp: phase 2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)); 1e-9 absolute covers the
    # difference between scipy's cos(phase - pi/2) and sin(phase) (a few ulp of a phase < 100)
    c = Chirp(f0=0.1, f1=2.0, start=1.0, stop=9.0).values(t, H)
    tau = t - 1.0
    want = np.sin(2 * math.pi * (0.1 * tau + (2.0 - 0.1) * tau ** 2 / (2 * 8.0)))
    np.testing.assert_allclose(c, np.where((tau >= 0) & (t <= 9.0), want, 0.0), atol=1e-9)


def test_seeded_noise_is_the_same_in_any_chunking_and_held_per_sample():
    t = np.arange(0.0, 2.0, H)
    n = Noise(seed=3, sample_time=0.01, gain=2.0)
    whole = n.values(t, H)
    parts = np.concatenate([n.values(t[:777], H), n.values(t[777:], H)])
    np.testing.assert_array_equal(whole, parts)
    assert len(np.unique(whole)) == 200                      # one value per 10 ms sample
    draws = np.random.default_rng(3).standard_normal(200)
    np.testing.assert_array_equal(whole[::10], 2.0 * draws)
    assert not np.array_equal(whole, Noise(seed=4, sample_time=0.01, gain=2.0).values(t, H))


def test_sources_on_one_input_add_up():
    t = np.arange(0.0, 3.0, H)
    a, b = Step(time=1.0, gain=2.0), Sine(frequency=1.0, offset=0.5)
    np.testing.assert_array_equal(InputSignal("f.u", (a, b)).values(t, H),
                                  a.values(t, H) + b.values(t, H))


def test_inputs_tables_refuse_what_they_cannot_mean(tmp_path):
    def number(key, value):
        return float(value)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,u\n0,1\n2,2\n1,3\n")
    cases = [({"type": "sine"}, "frequency"), ({"type": "wave"}, "type"),
             ({"type": "step", "tme": 1.0}, "tme"), ({"file": "missing.csv"}, "no such file"),
             ({"file": "bad.csv"}, "time decreases at line 4"),
             ({"type": "chirp", "f0": 0.1, "f1": 1.0, "start": 2.0, "stop": 1.0}, "stop"),
             ({"type": "noise", "seed": -1}, "seed")]
    for table, words in cases:
        with pytest.raises(ValueError, match=words):
            source_from_table(table, base_dir=tmp_path, number=number)


def test_a_signal_run_is_the_same_in_the_kernel_and_in_python(fmu_dir):
    """The shipped plant_pump_profile (a CSV in rpm, linear, plus seeded noise): every column
    bit for bit in both step loops, and the pump follows the profile (its first-order lag
    settles within the 1.5 s hold at 24000 rpm: at 2.9 s it is within 1 % of the command plus
    noise of 20 rpm standard deviation, i.e. well within 5 %)."""
    from conftest import SCENARIOS
    from vsphs.study.master import System
    from vsphs.study.scenario import load_scenario
    sc = load_scenario(SCENARIOS / "plant_pump_profile.toml", fmu_dir=fmu_dir)
    with System(sc) as s:
        rk = s.run(progress=False, kernel=True)
        assert s.stepped_in == "kernel"
        rp = s.run(progress=False, kernel=False)
        assert s.stepped_in == "python"
    for c in rk.columns:
        np.testing.assert_array_equal(rk[c], rp[c], err_msg=c)
    k = int(round(2.9 / sc.step))
    rpm = rk["plant.pump_speed"][k] * 60 / (2 * math.pi)
    assert abs(rpm - 24000.0) < 0.05 * 24000.0, rpm


def test_a_step_source_does_what_a_timed_event_does(tmp_path, fmu_dir):
    """case1_load_step sets tau_ext = 5 N*m by an event at 15 s; the same as a step source
    (gain "5 N*m", time 15) must give the same run, bit for bit (same rule for the first
    communication point: t_k >= 15 - 1e-9 h)."""
    from conftest import SCENARIOS
    from vsphs.study.master import simulate
    from vsphs.study.scenario import load_scenario
    text = (SCENARIOS / "case1_load_step.toml").read_text()
    text = text.replace("stop_time = 40.0", "stop_time = 16.0").replace(
        "metric_window = [10.0, 40.0]", "metric_window = [10.0, 16.0]")
    (tmp_path / "event.toml").write_text(text)
    head, sep, tail = text.partition("[[events]]")
    assert sep and 'set = { "plant.tau_ext" = 5.0 }' in tail
    signal = head + ('[[inputs]]\nvariable = "plant.tau_ext"\ntype = "step"\ntime = 15.0\n'
                     'gain = "5 N*m"\n\n' + tail[tail.index("[metrics]"):])
    (tmp_path / "signal.toml").write_text(signal)
    a = simulate(load_scenario(tmp_path / "event.toml", fmu_dir=fmu_dir), progress=False)
    b = simulate(load_scenario(tmp_path / "signal.toml", fmu_dir=fmu_dir), progress=False)
    for c in a.columns:
        np.testing.assert_array_equal(a[c], b[c], err_msg=c)


def test_signal_scenarios_refuse_a_connected_or_evented_input(tmp_path, fake_fmu_dir):
    from conftest import SCENARIOS
    from vsphs.study.scenario import ScenarioError, load_scenario
    text = (SCENARIOS / "case1_load_step.toml").read_text()
    for variable, words in (("controller.angle_meas", "connected input"),
                            ("plant.tau_ext", "also set by [[events]]"),
                            ("plant.load_mass", "expected a Real input"),
                            ("plant.tau_extra", "did you mean tau_ext")):
        (tmp_path / "s.toml").write_text(text + f'\n[[inputs]]\nvariable = "{variable}"\n'
                                         'type = "sine"\nfrequency = 1.0\n')
        with pytest.raises(ScenarioError) as exc:
            load_scenario(tmp_path / "s.toml", fmu_dir=fake_fmu_dir)
        assert words in str(exc.value) and "inputs[0]" in str(exc.value), str(exc.value)
        assert "\n" not in str(exc.value)


def test_the_front_door_takes_fmpys_input_array_and_runs_as_fmpy_does(fmu_dir):
    """vsphs.engine.simulate(..., input=signals) with FMPy's input= array (a pump speed
    profile with a jump) against fmpy.simulate_fmu(input=signals) of the same plant FMU on the
    same 1 ms grid: both set the interpolated value before each doStep. Same FMU, same calls:
    the angle agrees to 1e-12 rad (fmpy steps from t = n*h, the engine from t_k = k*h_ns/1e9:
    the step starts may differ by an ulp)."""
    from fmpy import simulate_fmu
    from vsphs.engine import simulate
    sig = np.array([(0.0, 0.0), (0.2, 2500.0), (0.4, 2500.0), (0.4, -1500.0), (1.0, 0.0)],
                   dtype=[("time", np.float64), ("plant.pump_speed_cmd", np.float64)])
    plant = str(fmu_dir / "vsphs_plant.fmu")
    ours = simulate({"plant": plant}, stop_time=1.0, step=1e-3, input=sig,
                    output=["plant.angle", "plant.pump_speed"])
    theirs_in = np.array(sig.tolist(), dtype=[("time", np.float64), ("pump_speed_cmd", np.float64)])
    theirs = simulate_fmu(plant, stop_time=1.0, output_interval=1e-3, step_size=1e-3,
                          input=theirs_in, output=["angle", "pump_speed"],
                          fmi_type="CoSimulation")
    assert len(theirs) == len(ours.data)
    np.testing.assert_allclose(ours["plant.pump_speed"], theirs["pump_speed"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours["plant.angle"], theirs["angle"], rtol=0, atol=1e-12)
    # a source mapping on the same input adds to the array
    both = simulate({"plant": plant}, stop_time=1.0, step=1e-3, input=sig,
                    inputs={"plant.pump_speed_cmd": Step(time=0.5, gain=100.0)},
                    output=["plant.pump_speed"])
    assert both["plant.pump_speed"][-1] > ours["plant.pump_speed"][-1] + 50.0
