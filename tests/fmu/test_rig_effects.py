"""The rig-limiting effects of docs/model.md, each an option that is off by default: seeded
encoder noise (plant: noise_std, noise_seed, noise_period), a computation delay of the command
of one sample (controller: command_delay) and the motor lag (plant: tau_m).

Checked: the noise is a pure function of (seed, sample index) on a fixed time grid, so any
communication step, an FMU state restored and a serialized state read back give the same
sequence; its sample mean, standard deviation and lag-1 correlation lie within bounds set by
the sample size; the delay shifts the command by exactly one sample and nothing else; with the
effects off every result is bit for bit what it is without the options."""
from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import REPO, shortened
from fmi_harness import Instance
from vsphs.study.master import System
from vsphs.study.paper import controller_mode
from vsphs.study.scenario import load_scenario

SIGMA = 1e-3  # rad, a noise std well above the float rounding of phi + noise (1e-16 rad)


def plant_noise(h_steps: list[float], t_end: float, **params) -> tuple[np.ndarray, np.ndarray]:
    """The plant alone, no quantization, pump at rest, stepped by the repeated pattern h_steps
    to t_end: (times, (angle_meas - angle)/SIGMA), i.e. the standard normal noise sequence."""
    p = Instance("vsphs_plant").init(encoder_ppr=0, noise_std=SIGMA, **params)
    t, times, noise = 0.0, [0.0], [(p.get("angle_meas") - p.get("angle")) / SIGMA]
    i = 0
    while t < t_end - 1e-12:
        h = h_steps[i % len(h_steps)]
        p.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        i += 1
        times.append(t)
        noise.append((p.get("angle_meas") - p.get("angle")) / SIGMA)
    p.free()
    return np.array(times), np.array(noise)


def on_grid(times: np.ndarray, noise: np.ndarray, period: float = 1e-3) -> dict[int, float]:
    """The noise at the communication points that fall on the sample grid, by sample index."""
    k = np.rint(times / period)
    hit = np.abs(times - k * period) < 1e-9
    return {int(a): b for a, b in zip(k[hit], noise[hit])}


def test_noise_is_the_same_sequence_for_any_communication_step(fmu_dir):
    """Steps of 1 ms, 0.25 ms and an irregular 0.3/0.7 ms pattern see the same noise value at
    every sample instant (up to the rounding of (phi + n*SIGMA) - phi, 1e-16 rad / SIGMA), and
    between samples the value of the last one is held."""
    t1, n1 = plant_noise([1e-3], 0.2)
    t4, n4 = plant_noise([2.5e-4], 0.2)
    ti, ni = plant_noise([3e-4, 7e-4], 0.2)
    g1, g4, gi = on_grid(t1, n1), on_grid(t4, n4), on_grid(ti, ni)
    assert len(g1) == 201 and len(g4) == 201 and len(gi) >= 100
    assert max(abs(g4[k] - g1[k]) for k in g1) < 1e-9
    assert max(abs(gi[k] - g1[k]) for k in gi) < 1e-9
    # held: at t = k*Ts + 0.25, 0.5, 0.75 ms the value is sample k's
    k = np.floor(t4 / 1e-3 + 1e-6).astype(int)
    assert max(abs(n4[j] - g1[k[j]]) for j in range(len(t4))) < 1e-9
    # and the values do change from sample to sample (the test would pass on a constant)
    assert np.std(np.diff(list(g1.values()))) > 1.0


def test_noise_depends_on_the_seed_and_reproduces_with_it(fmu_dir):
    _, a = plant_noise([1e-3], 0.5, noise_seed=7)
    _, b = plant_noise([1e-3], 0.5, noise_seed=7)
    _, c = plant_noise([1e-3], 0.5, noise_seed=8)
    assert np.array_equal(a, b)
    # two seeds: independent sequences, correlation ~ N(0, 1/n); 4.5 sigma bounds
    n = len(a)
    assert abs(np.corrcoef(a, c)[0, 1]) < 4.5 / math.sqrt(n)


def test_noise_statistics_within_the_bounds_of_the_sample_size(fmu_dir):
    """n = 5001 samples of a standard normal: the sample mean has std 1/sqrt(n), the sample
    std a relative std of 1/sqrt(2n), the lag-1 autocorrelation std 1/sqrt(n). Bounds at 4.5
    of those (a false failure with probability below 1e-5 each, for a correct generator)."""
    _, x = plant_noise([1e-3], 5.0, noise_seed=3)
    n = len(x)
    assert n == 5001
    assert abs(x.mean()) < 4.5 / math.sqrt(n), x.mean()
    assert abs(x.std(ddof=1) - 1.0) < 4.5 / math.sqrt(2 * n), x.std(ddof=1)
    r1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert abs(r1) < 4.5 / math.sqrt(n), r1
    # Gaussian tails: the fraction beyond 2 sigma is 4.55 %, binomial std sqrt(p(1-p)/n)
    p = 0.0455
    assert abs(np.mean(np.abs(x) > 2.0) - p) < 4.5 * math.sqrt(p * (1 - p) / n)


def test_noise_carried_by_fmu_state_and_serialization(fmu_dir):
    """A serialized state read back in another instance continues the same sequence bit for
    bit, including a restart inside a sample (communication step 0.5 ms)."""
    a = Instance("vsphs_plant").init(noise_std=SIGMA, noise_seed=11)
    t, h = 0.0, 5e-4
    for _ in range(101):
        a.slave.doStep(t, h)
        t += h
    blob = a.slave.serializeFMUstate(a.slave.getFMUstate())
    t_cut = t
    ref = []
    for _ in range(50):
        a.slave.doStep(t, h)
        t += h
        ref.append(a.get("angle_meas"))
    b = Instance("vsphs_plant", instance_name="b").init()
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    t, got = t_cut, []
    for _ in range(50):
        b.slave.doStep(t, h)
        t += h
        got.append(b.get("angle_meas"))
    a.free()
    b.free()
    assert got == ref
    assert len(set(ref)) > 10  # the encoder reading moves with the noise


def test_noise_is_quantized_by_the_encoder(fmu_dir):
    """With quantization on, the noisy reading stays on the encoder's grid q = 2*pi/20000."""
    p = Instance("vsphs_plant").init(noise_std=SIGMA, noise_seed=5)
    q = 2 * math.pi / (4 * 5000)
    vals, t = [], 0.0
    for _ in range(200):
        p.slave.doStep(t, 1e-3)
        t += 1e-3
        vals.append(p.get("angle_meas"))
    p.free()
    counts = np.array(vals) / q
    assert np.abs(counts - np.rint(counts)).max() < 1e-6
    assert len(set(np.rint(counts))) > 5  # SIGMA = 3.2 counts: the reading spreads


def controller_run(delay: int, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """The controller alone (DESO-OFRBC) on a prescribed measurement and reference, one
    sample per step: (pump_speed_cmd, x2_hat) after each step."""
    c = Instance("vsphs_controller").init(command_delay=delay)
    cmd, x2 = [], []
    for k in range(n):
        t = k * 1e-3
        c.set(angle_meas=0.1 + 0.05 * math.sin(3 * t) + 1e-4 * math.sin(40 * t),
              angle_ref=0.1 + 0.05 * math.sin(3 * t + 0.2), angle_ref_der=0.15 * math.cos(3 * t + 0.2))
        c.slave.doStep(t, 1e-3)
        cmd.append(c.get("pump_speed_cmd"))
        x2.append(c.get("x2_hat"))
    c.free()
    return np.array(cmd), np.array(x2)


def test_command_delay_is_exactly_one_sample(fmu_dir):
    """With command_delay = 1 the command output at sample k + 1 is, bit for bit, the one
    computed at sample k without delay; the first output is 0; the observers are not told
    (their estimates are unchanged)."""
    c0, x0 = controller_run(0)
    c1, x1 = controller_run(1)
    assert c1[0] == 0.0 and c0[0] != 0.0
    assert np.array_equal(c1[1:], c0[:-1])
    assert np.array_equal(x1, x0)
    assert np.std(np.diff(c0)) > 0.0


def test_command_delay_with_a_finer_communication_step(fmu_dir):
    """Steps of Ts/4: the delayed command changes only at sample instants, one sample late."""
    c = Instance("vsphs_controller").init(command_delay=1)
    d = Instance("vsphs_controller", instance_name="d").init()
    out_c, out_d, t = [], [], 0.0
    for k in range(400):
        for inst in (c, d):
            inst.set(angle_meas=0.1 + 0.01 * math.sin(5 * t), angle_ref=0.12, angle_ref_der=0.0)
            inst.slave.doStep(t, 2.5e-4)
        t += 2.5e-4
        out_c.append(c.get("pump_speed_cmd"))
        out_d.append(d.get("pump_speed_cmd"))
    c.free()
    d.free()
    # the inputs are sampled at k*Ts, the step ending at k*Ts + Ts/4 holds sample k's output
    out_c, out_d = np.array(out_c), np.array(out_d)
    assert np.array_equal(out_c[4:], out_d[:-4])


@pytest.mark.parametrize("params", [
    {"plant.noise_seed": 9, "plant.noise_period": 5e-4},   # seed and grid do nothing at std 0
    {"plant.noise_std": 0.0, "controller.command_delay": 0, "plant.tau_m": 0.0},
])
def test_effects_off_leave_the_closed_loop_bit_for_bit(tmp_path, fmu_dir, params):
    sc = load_scenario(shortened(REPO / "scenarios" / "case2_fast.toml", tmp_path, 2.0,
                                 (0.5, 2.0)), fmu_dir=fmu_dir)
    base = {"controller.mode": controller_mode("deso")}
    with System(sc) as system:
        ref = system.run(parameters=base, progress=False)
        got = system.run(parameters={**base, **params}, progress=False)
    for name in ("plant.angle", "plant.angle_meas", "controller.pump_speed_cmd"):
        assert np.array_equal(ref[name], got[name]), name


def test_effects_on_change_the_closed_loop(tmp_path, fmu_dir):
    """Each effect, switched on alone, moves the closed loop (else the bit-for-bit test above
    could not tell an option that does nothing)."""
    sc = load_scenario(shortened(REPO / "scenarios" / "case2_fast.toml", tmp_path, 1.0,
                                 (0.5, 1.0)), fmu_dir=fmu_dir)
    base = {"controller.mode": controller_mode("deso")}
    with System(sc) as system:
        ref = system.run(parameters=base, progress=False)["plant.angle"]
        for on in ({"plant.noise_std": 3.1e-4}, {"controller.command_delay": 1},
                   {"plant.tau_m": 5e-3}):
            got = system.run(parameters={**base, **on}, progress=False)["plant.angle"]
            assert np.abs(got - ref).max() > 1e-6, on


@pytest.mark.parametrize("fmu, name, value, expected", [
    ("vsphs_plant", "noise_std", -1e-3, "noise_std"),
    ("vsphs_plant", "noise_period", 0.0, "noise_period"),
    ("vsphs_controller", "command_delay", 2, "command_delay"),
])
def test_bad_effect_parameters_are_refused_by_name(fmu_dir, fmu, name, value, expected):
    inst = Instance(fmu, logging_on=True)
    inst.slave.setupExperiment(startTime=0.0)
    with pytest.raises(Exception):  # refused by the setter or at initialization
        inst.set(**{name: value})
        inst.slave.enterInitializationMode()
        inst.slave.exitInitializationMode()
    msg = inst.last_error()
    assert expected in msg and "expected" in msg, msg
    assert "\n" not in msg


def test_noise_in_model_exchange_is_the_co_simulation_sequence(fmu_dir):
    """Model Exchange (fmpy's CVode integrates the plant) reads the same noise at the same
    times: sample k = floor(t/noise_period), a function of the time alone."""
    from fmpy import simulate_fmu
    start = {"encoder_ppr": 0, "noise_std": SIGMA, "noise_seed": 4}
    r = simulate_fmu(str(fmu_dir / "vsphs_plant.fmu"), fmi_type="ModelExchange",
                     solver="CVode", stop_time=0.05, output_interval=5e-4,
                     start_values=start, output=["angle", "angle_meas"])
    t_cs, n_cs = plant_noise([5e-4], 0.05, noise_seed=4)
    me = {round(float(t), 9): (a - b) / SIGMA
          for t, a, b in zip(r["time"], r["angle_meas"], r["angle"])}
    common = [(me[round(float(t), 9)], n) for t, n in zip(t_cs, n_cs) if round(float(t), 9) in me]
    assert len(common) >= 90
    assert max(abs(a - b) for a, b in common) < 1e-9
