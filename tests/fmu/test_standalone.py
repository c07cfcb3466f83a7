"""Each FMU alone, in fmpy's simulate_fmu, fed with the inputs it received in a closed-loop run
of the master, reproduces its part of the closed-loop recording: the FMUs have no hidden
coupling (no shared state, no dependence on who calls them), and the recording says exactly
what each one saw.

What an FMU saw in the closed loop: before its step from t_k, each input held its producer's
output read at that moment. With Jacobi coupling that is the producer's row k; with
Gauss-Seidel, row k + 1 when the producer steps earlier in the order (the controller's command
for the plant), row k otherwise. In initialization every input held the producer's row 0.
fmpy's Input applies a signal's left value at a repeated time point during initialization and
its right value in the step that starts there, so the signal has t_0 twice.

fmpy steps on its own grid (t_k = t0 + k*h, h_k = t_{k+1} - t_k), which differs from the
master's (the doubles nearest to k ms) by an ulp at some points: the signals are given on
fmpy's grid so that each communication point picks its sample exactly. The controller, whose
outputs depend only on its inputs, is then bit-identical; the reference and the plant, which
see t and h, agree to rounding (measured: reference 7e-16, plant 3e-12 of the largest
magnitude)."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario


def recorded_inputs(result, scenario, fmu: str, coupling: str) -> np.ndarray | None:
    conns = [c for c in scenario.connections if c.dst_fmu == fmu]
    if not conns:
        return None
    n, h, t0 = scenario.n_steps, scenario.step, scenario.start_time
    position = {name: i for i, name in enumerate(scenario.order)}
    grid = t0 + np.arange(n + 1) * h          # fmpy's communication points
    time = np.concatenate(([t0 - h, t0], grid))
    sig = np.zeros(len(time), dtype=[("time", np.float64)]
                   + [(c.dst.split(".", 1)[1], np.float64) for c in conns])
    sig["time"] = time
    for c in conns:
        src = result[c.src]
        later = coupling == "gauss-seidel" and position[c.src_fmu] < position[fmu]
        stepping = src[1:] if later else src[:-1]          # before the step from t_k, k < n
        sig[c.dst.split(".", 1)[1]] = np.concatenate(([src[0], src[0]], stepping, stepping[-1:]))
    return sig


def closed_loop(tmp_path, fmu_dir, controller, coupling):
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 2.0, (1.0, 2.0))
    sc = load_scenario(path, controller=controller, fmu_dir=fmu_dir)
    sc.record = [f"{f}.{v}" for f, spec in sc.fmus.items() for v in spec.outputs()]
    with System(sc) as system:
        return sc, system.run(coupling=coupling, progress=False)


@pytest.mark.parametrize("controller,coupling", [("deso", "gauss-seidel"),
                                                 ("seso", "gauss-seidel"),
                                                 ("pid", "gauss-seidel"),
                                                 ("deso", "jacobi")])
def test_each_fmu_alone_reproduces_the_closed_loop(tmp_path, fmu_dir, controller, coupling):
    sc, loop = closed_loop(tmp_path, fmu_dir, controller, coupling)
    for name, spec in sc.fmus.items():
        outputs = spec.outputs()
        alone = simulate_fmu(str(spec.path), start_time=sc.start_time, stop_time=sc.stop_time,
                             output_interval=sc.step, start_values=dict(spec.parameters),
                             input=recorded_inputs(loop, sc, name, coupling), output=outputs)
        assert len(alone) == len(loop.data)
        assert np.allclose(alone["time"], loop.time, rtol=0, atol=1e-12)
        for out in outputs:
            a, b = alone[out], loop[f"{name}.{out}"]
            where = f"{name}.{out} ({controller}, {coupling})"
            if name == "controller" or out in ("angle_meas", "integrator_steps"):
                assert np.array_equal(a, b), where
            else:
                scale = float(np.max(np.abs(b))) or 1.0
                worst = float(np.max(np.abs(a - b))) / scale
                assert worst <= 1e-9, f"{where}: {worst:.3g} of its largest magnitude"
