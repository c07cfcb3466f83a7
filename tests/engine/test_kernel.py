"""The compiled stepping kernel (kernel/stepper.c through vsphs/engine/kernel.py) against the Python
step loop it replaces (the reference implementation, ``kernel=False``): the same bits in both
couplings on the study's cases and on a generic FMU with Integer and Boolean connections, and
the same failure reports (FMU, time, function, status, the FMU's last log message, the rows
kept) when a step fails or an output goes NaN in the middle of a chunk."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENARIOS, shortened
from probe import build_probe_fmu
from vsphs.engine.execution import SimulationError
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario
from vsphs.engine.kernel import (KernelError, KernelFmu, KernelPort, KernelRecord, Stepper,
                                 find_library, load_library)

CONTROLLERS = ("deso", "seso", "pid")
COUPLINGS = ("gauss-seidel", "jacobi")


def same(a, b) -> None:
    assert a.columns == b.columns
    assert len(a.data) == len(b.data)
    for name in a.columns:
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def test_kernel_is_built_and_used(fmu_dir):
    """`make fmus` builds the kernel beside the FMUs; a System loads it by default."""
    assert find_library() is not None
    sc = load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fmu_dir)
    with System(sc) as system:
        assert system.kernel_library is not None
    with System(sc, kernel=False) as system:
        assert system.kernel_library is None
        with pytest.raises(KernelError, match="steps in Python"):
            system.run(progress=False, kernel=True)


def test_traced_runs_step_in_python(tmp_path, fmu_dir):
    """A traced run (every FMI call logged) goes through the Python path, with the same bits
    as the kernel; kernel=True refuses it, saying why."""
    path = shortened(SCENARIOS / "case2_fast.toml", tmp_path, 0.05, (0.0, 0.05))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    lines: list[str] = []
    with System(sc) as system:
        fast = system.run(progress=False)
        assert system.stepped_in == "kernel"
    with System(sc, trace=lines.append) as system:
        traced = system.run(progress=False)
        assert system.stepped_in == "python"
        with pytest.raises(KernelError, match="traced"):
            system.run(progress=False, kernel=True)
    assert sum("fmi2DoStep" in line for line in lines) >= 3 * sc.n_steps
    same(fast, traced)


@pytest.mark.parametrize("case", ["case1_slow", "case2_fast"])
@pytest.mark.parametrize("coupling", COUPLINGS)
def test_same_bits_as_python_loop(tmp_path, fmu_dir, case, coupling):
    """Every recorded column of every controller's closed loop is bit-identical between the
    kernel and the Python loop (both do the same FMI calls in the same order with the same
    arguments; nothing is computed differently)."""
    path = shortened(SCENARIOS / f"{case}.toml", tmp_path, 3.0, (1.0, 3.0))
    sc = load_scenario(path, fmu_dir=fmu_dir)
    with System(sc) as system:
        for mode, controller in enumerate(CONTROLLERS, start=1):
            p = {"controller.mode": mode}
            py = system.run(progress=False, coupling=coupling, parameters=p, kernel=False)
            k = system.run(progress=False, coupling=coupling, parameters=p)
            assert py.completed and k.completed and len(k.data) == 3001
            same(py, k)


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_event_and_progress_chunks(tmp_path, fmu_dir, coupling, monkeypatch):
    """A timed event ends a chunk; so do progress updates (every n/200 steps with a bar): the
    result is the same bits with and without them, and as the Python loop's."""
    path = shortened(SCENARIOS / "case1_load_step.toml", tmp_path, 2.0, (1.0, 2.0))
    path.write_text(path.read_text().replace("time = 15.0", "time = 0.7005"))
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    with System(sc) as system:
        py = system.run(progress=False, coupling=coupling, kernel=False)
        one = system.run(progress=False, coupling=coupling)
        bars = system.run(progress=True, coupling=coupling)
    same(py, one)
    same(py, bars)
    # and the event did act: without it the plant's pressure differs after t = 0.701
    path.write_text(path.read_text().replace('"plant.tau_ext" = 5.0', '"plant.tau_ext" = 0.0'))
    sc0 = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    with System(sc0) as system:
        without = system.run(progress=False, coupling=coupling)
    k = 701                                             # first t_k >= 0.7005
    assert np.array_equal(one["plant.p1"][:k + 1], without["plant.p1"][:k + 1])
    assert one["plant.p1"][k + 1] != without["plant.p1"][k + 1]


# ---------------------------------------------------------------------------------------------
# a generic FMU: all three types connected, failures on demand


@pytest.fixture(scope="module")
def probe_dir(tmp_path_factory):
    return build_probe_fmu(tmp_path_factory.mktemp("probe")).parent


RING = """
name = "probe_ring"
stop_time = 1.0
step = 1e-3
connections = [
  ["a.x", "b.x_in"], ["a.i", "b.i_in"], ["a.b", "b.b_in"],
  ["b.x", "a.x_in"], ["b.i", "a.i_in"], ["b.b", "a.b_in"],
]
order = ["a", "b"]

[fmus.a]
fmu = "probe.fmu"
parameters = {A}

[fmus.b]
fmu = "probe.fmu"
parameters = {B}

[record]
variables = ["a.x", "a.i", "a.b", "b.x", "b.i", "b.b"]
"""


def ring(tmp_path, probe_dir, a="{}", b="{ gain = 0.25 }"):
    path = tmp_path / "ring.toml"
    path.write_text(RING.replace("{A}", a).replace("{B}", b))
    return load_scenario(path, fmu_dir=probe_dir)


def probe_gauss_seidel(row0: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The probe ring stepped by hand (probe.c's equations, a then b, each on the latest
    outputs), from the master's row 0 on."""
    ax, ai, ab, bx, bi, bb = row0[1:]
    rows = [row0[1:].copy()]
    for k in range(1, len(times)):
        t = times[k]
        ax, ai, ab = 0.5 * bx + bi + bb + t, int(bi) + 1 + k % 3, float(not bb)
        bx, bi, bb = 0.25 * ax + ai + ab + t, int(ai) + 1 + k % 3, float(not ab)
        rows.append(np.array([ax, ai, ab, bx, bi, bb]))
    return np.array(rows)


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_generic_fmu_all_types(tmp_path, probe_dir, coupling):
    """Real, Integer and Boolean connections between two instances of a non-study FMU: the
    kernel gives the Python loop's bits, and Gauss-Seidel matches the equations by hand."""
    sc = ring(tmp_path, probe_dir)
    with System(sc) as system:
        py = system.run(progress=False, coupling=coupling, kernel=False)
        k = system.run(progress=False, coupling=coupling)
    same(py, k)
    assert len(set(k["a.i"])) > 100
    assert np.array_equal(k["a.b"][1:], 1.0 - k["b.b"][1:] if coupling == "gauss-seidel"
                          else 1.0 - k["b.b"][:-1])         # b_in reached a, as probe.c says
    if coupling == "gauss-seidel":
        flat = k.data.view(np.float64).reshape(len(k.data), -1)
        assert np.array_equal(flat[:, 1:], probe_gauss_seidel(flat[0], k.time))


@pytest.mark.parametrize("coupling", COUPLINGS)
@pytest.mark.parametrize("fail_status, label", [(3, "error"), (4, "fatal")])
def test_failing_step_inside_a_chunk(tmp_path, probe_dir, coupling, fail_status, label):
    """b's fmi2DoStep fails from t = 0.457 on (step 457 of one 1000-step chunk): the error names
    b, fmi2DoStep, the status, the time and b's log message, keeps rows 0..457, the same as the
    Python loop's; the System runs again afterwards (a fatal instance is instantiated anew)."""
    sc = ring(tmp_path, probe_dir,
              b=f"{{ gain = 0.25, fail_time = 0.4565, fail_status = {fail_status} }}")
    errors = {}
    with System(sc) as system:
        for use in (False, None, None):
            with pytest.raises(SimulationError) as info:
                system.run(progress=False, coupling=coupling, kernel=use)
            assert system.stepped_in == ("python" if use is False else "kernel")
            errors.setdefault(use, []).append(info.value)
        ok = system.run(progress=False, coupling=coupling, parameters={"b.fail_time": -1.0})
    assert ok.completed and len(ok.data) == 1001
    py, k = errors[False][0], errors[None][0]
    for err in (py, *errors[None]):
        assert (err.fmu, err.function, err.status, err.time) == ("b", "fmi2DoStep", label, 0.457)
        assert "probe: fmi2DoStep fails as asked at t = 0.457" in err.log_message
        assert len(err.result.data) == 458 and not err.result.completed
    assert str(py) == str(k)
    same(py.result, k.result)


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_discarded_step_inside_a_chunk(tmp_path, probe_dir, coupling):
    """A step that b discards (fmi2Discard) at t = 0.457 stops the run cleanly (FMI: the FMU
    cannot go on) with the rows up to 0.457 and the reason, the same with and without the
    kernel."""
    sc = ring(tmp_path, probe_dir, b="{ gain = 0.25, fail_time = 0.4565, fail_status = 2 }")
    with System(sc) as system:
        py = system.run(progress=False, coupling=coupling, kernel=False)
        k = system.run(progress=False, coupling=coupling)
        assert system.stepped_in == "kernel"
    for res in (py, k):
        assert not res.completed and res.status == "discarded" and res.stopped_at == 0.457
        assert len(res.data) == 458 and res.time[-1] == 0.457
        assert "'b'" in res.error and "fmi2DoStep" in res.error
        assert "fails as asked" in res.error
    assert py.error == k.error
    same(py, k)


def test_non_finite_output_inside_a_chunk(tmp_path, probe_dir):
    """a.x turns NaN after the step ending at 0.301: the run stops there with the output check
    naming a and x, the offending row kept, as in the Python loop."""
    sc = ring(tmp_path, probe_dir, a="{ nan_time = 0.3 }")
    with System(sc) as system:
        with pytest.raises(SimulationError) as py:
            system.run(progress=False, kernel=False)
        with pytest.raises(SimulationError) as k:
            system.run(progress=False)
        done = system.run(progress=False, check_finite=False)
    for err in (py.value, k.value):
        assert (err.fmu, err.function, err.time) == ("a", "output check", 0.301)
        assert "x = nan" in str(err)
        assert len(err.result.data) == 302 and np.isnan(err.result["a.x"][-1])
    same(py.value.result, k.value.result)
    assert done.completed and np.isnan(done["a.x"][-1])


def test_kernel_refuses_inconsistent_arrays():
    """The binding checks positions and shapes before the kernel sees them, and the kernel
    checks again on entry (a position past a bus or a row past the result is refused before
    any FMU is called: the function addresses here are never called)."""
    real, ints = (ctypes.c_double * 3)(), (ctypes.c_int * 2)()
    vr, vals = (ctypes.c_uint * 1)(1), (ctypes.c_double * 1)()
    fake = dict.fromkeys(["fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
                          "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean"], 16)

    def stepper(source=2, column=1, **kw):
        fmu = KernelFmu("f", 16, fake, inputs={"Real": KernelPort(vr, vals, 1, real, [source])})
        return Stepper([fmu], real, [KernelRecord(ints, [1], [column])], n_columns=2,
                       n_rows=3, n_steps=2, jacobi=False, check_finite=True, **kw)

    with pytest.raises(KernelError, match="bus positions"):
        stepper(source=3)
    with pytest.raises(KernelError, match="out of range"):
        stepper(column=2)
    s = stepper()
    times, rows = np.array([0.0, 0.5, 1.0]), np.zeros((3, 2))
    assert s.run(times, rows, 0, 0, 1).ok                     # nothing to do, nothing done
    with pytest.raises(KernelError, match="refused"):
        s.run(times, rows, 0, 2, 2)                           # rows 2, 3 of 3
    with pytest.raises(KernelError, match="outside"):
        s.run(times, rows, 0, 3, 1)
    with pytest.raises(KernelError, match="C-contiguous"):
        s.run(times, np.zeros((3, 3)), 0, 1, 1)
    s._records[0].bus_size = 1                                # the kernel's own check
    with pytest.raises(KernelError, match="refused"):
        s.run(times, rows, 0, 0, 1)
    assert not rows.any()


def test_library_checks(tmp_path, probe_dir):
    """A missing file or a library that is not the kernel is refused with what to do."""
    with pytest.raises(KernelError, match="cannot load"):
        load_library(tmp_path / "missing.so")
    with pytest.raises(KernelError, match="not the vsphs stepping kernel"):
        load_library(probe_dir / "probe.so")


def test_kernel_off_by_environment(fmu_dir, monkeypatch):
    """VSPHS_KERNEL=off: Systems step in Python without a warning; kernel=True then fails."""
    monkeypatch.setenv("VSPHS_KERNEL", "off")
    sc = load_scenario(SCENARIOS / "case1_slow.toml", fmu_dir=fmu_dir)
    with System(sc) as system:
        assert system.kernel_library is None
    with pytest.raises(KernelError, match="off"):
        System(sc, kernel=True)


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_substeps_and_sparse_recording(tmp_path, fmu_dir, coupling):
    """The plant at 4 substeps per macro step and every 7th communication point recorded (and
    the last): the kernel's substep times and recording grid are the Python path's, bit for
    bit; and the plant does run its substeps (its result differs from one step per macro
    step)."""
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 1.0, (0.5, 1.0))
    text = path.read_text().replace('fmu = "vsphs_plant.fmu"',
                                    'fmu = "vsphs_plant.fmu"\nsubsteps = 4')
    assert "substeps = 4" in text
    path.write_text(text + "\n[record]\nevery = 7\n")
    sc = load_scenario(path, controller="seso", fmu_dir=fmu_dir)
    assert sc.record_every == 7
    with System(sc) as system:
        py = system.run(progress=False, coupling=coupling, kernel=False)
        k = system.run(progress=False, coupling=coupling)
        assert system.stepped_in == "kernel"
        bars = system.run(progress=True, coupling=coupling)   # chunks end every 5 steps
    assert len(k.data) == 1000 // 7 + 2 and k.time[-1] == 1.0 and k.time[1] == 0.007
    same(py, k)
    same(py, bars)
    plain = path.with_name("plain.toml")
    plain.write_text(path.read_text().replace("substeps = 4", ""))
    with System(load_scenario(plain, controller="seso", fmu_dir=fmu_dir)) as system:
        one = system.run(progress=False, coupling=coupling)
    assert not np.array_equal(one["plant.angle"], k["plant.angle"])


REFERENCE_FMUS = Path(__file__).resolve().parents[1] / "reference_fmus"


@pytest.mark.parametrize("version", [2, 3])
def test_reference_fmus_with_and_without_the_kernel(tmp_path, version):
    """FMUs written by someone else (the Modelica Reference-FMUs), alone and Feedthrough wired
    to VanDerPol: FMI 2.0 and FMI 3.0 ones step in the kernel (except with FMI 3.0
    Feedthrough, whose Float32, Int8 .. UInt64 outputs are recorded), with the Python loop's bits and the same
    way of stopping (Stair ends with a discard in FMI 2.0 and a request to terminate
    in FMI 3.0: a clean stop at the same row)."""
    d = REFERENCE_FMUS / f"fmi{version}"
    systems = [f'stop_time = {stop}\nstep = {step}\n[fmus.m]\nfmu = "{d / f"{m}.fmu"}"\n'
               for m, (step, stop) in {"VanDerPol": (0.01, 20.0), "BouncingBall": (0.01, 3.0),
                                       "Stair": (0.2, 10.0), "Feedthrough": (0.1, 2.0)}.items()]
    systems.append(f'stop_time = 2.0\nstep = 0.01\n'
                   'connections = [["vdp.x0", "ft.Float64_continuous_input"]]\n'
                   f'[fmus.vdp]\nfmu = "{d / "VanDerPol.fmu"}"\n'
                   f'[fmus.ft]\nfmu = "{d / "Feedthrough.fmu"}"\n')
    for i, body in enumerate(systems):
        path = tmp_path / f"s{i}.toml"
        path.write_text(f'name = "s{i}"\n' + body)
        sc = load_scenario(path)
        # one System per run: after Stair's discard a re-run of the same instances stops at
        # its first step, with the Python loop as with the kernel (not the stepping's doing)
        with System(sc) as system:
            py = system.run(progress=False, kernel=False)
        with System(sc) as system:
            k = system.run(progress=False)
            # FMI 3.0 Feedthrough's Float32, Int8 .. UInt64 outputs are recorded (every output
            # is, by default): types the kernel lacks, so those runs step in Python
            other_types = version == 3 and "Feedthrough" in body
            assert system.stepped_in == ("python" if other_types else "kernel"), body
        same(py, k)
        assert (py.status, py.error) == (k.status, k.error)


# ---------------------------------------------------------------------------------------------
# FMI 3.0 and mixed FMI 2.0 / 3.0 systems


def fmi3_scenario(tmp_path, fmu_dir, case, stop, versions):
    """A shortened case with each FMU taken from build/ (FMI 2.0) or build/fmi3/ (3.0), as
    ``versions`` (reference, controller, plant) says."""
    path = shortened(SCENARIOS / f"{case}.toml", tmp_path, stop, (0.0, stop))
    text = path.read_text()
    for name, version in zip(("reference", "controller", "plant"), versions):
        d = fmu_dir / "fmi3" if version == 3 else fmu_dir
        text = text.replace(f'fmu = "vsphs_{name}.fmu"', f'fmu = "{d / f"vsphs_{name}.fmu"}"')
    out = tmp_path / f"{case}_{''.join(map(str, versions))}.toml"
    out.write_text(text)
    return load_scenario(out)


@pytest.mark.parametrize("case", ["case1_slow", "case2_fast"])
@pytest.mark.parametrize("coupling", COUPLINGS)
def test_fmi3_same_bits_as_python_loop_and_fmi2(tmp_path, fmu_dir, case, coupling):
    """The FMI 3.0 builds step in the kernel (fmi3DoStep, fmi3Set/GetFloat64, Int32) with the
    Python loop's bits, for every controller in both couplings; and since both builds run the
    same C code, their results equal the FMI 2.0 builds' to the bit, as does a mixed system
    (plant FMI 3.0, controller FMI 2.0, reference FMI 3.0)."""
    if not (fmu_dir / "fmi3" / "vsphs_plant.fmu").is_file():
        pytest.skip("FMI 3.0 FMUs not built")
    systems = {v: fmi3_scenario(tmp_path, fmu_dir, case, 1.5, v)
               for v in ((2, 2, 2), (3, 3, 3), (3, 2, 3))}
    results: dict = {}
    for versions, sc in systems.items():
        with System(sc) as system:
            for mode in (1, 2, 3):
                p = {"controller.mode": mode}
                k = system.run(progress=False, coupling=coupling, parameters=p)
                assert system.stepped_in == "kernel"
                assert k.completed and len(k.data) == 1501
                if versions != (2, 2, 2):
                    py = system.run(progress=False, coupling=coupling, parameters=p,
                                    kernel=False)
                    assert system.stepped_in == "python"
                    same(py, k)
                results[versions, mode] = k
    for mode in (1, 2, 3):
        assert np.abs(results[(2, 2, 2), mode]["plant.angle"] - 0.0873).max() > 1e-3
        same(results[(2, 2, 2), mode], results[(3, 3, 3), mode])
        same(results[(2, 2, 2), mode], results[(3, 2, 3), mode])


MIXED = """
name = "mixed_ring"
stop_time = 0.5
step = 1e-3
connections = [
  ["a.x", "ft.Float64_continuous_input"], ["a.i", "ft.Int32_input"],
  ["a.b", "ft.Boolean_input"],
  ["ft.Float64_continuous_output", "b.x_in"], ["ft.Int32_output", "b.i_in"],
  ["ft.Boolean_output", "b.b_in"],
  ["b.x", "a.x_in"], ["b.i", "a.i_in"], ["b.b", "a.b_in"],
]
order = ["a", "ft", "b"]

[fmus.a]
fmu = "{PROBE}"

[fmus.ft]
fmu = "{FT}"

[fmus.b]
fmu = "{PROBE}"
parameters = { gain = 0.25 }

[record]
variables = ["a.x", "a.i", "a.b", "ft.Float64_continuous_output", "ft.Int32_output",
             "ft.Boolean_output", "b.x", "b.i", "b.b"]
"""


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_mixed_fmi2_fmi3_all_types(tmp_path, probe_dir, coupling):
    """Real, Integer and Boolean values passed from an FMI 2.0 FMU through an FMI 3.0 one
    (Reference-FMUs Feedthrough: Float64, Int32, Boolean; fmi2Boolean int -> fmi3Boolean bool
    and back) to another FMI 2.0 FMU: the kernel gives the Python loop's bits, the values do
    travel (Feedthrough's outputs equal its inputs, b negates the Boolean it gets), and a
    system with an FMI 3.0 type the kernel lacks (Int64) steps in Python, saying why."""
    text = MIXED.replace("{PROBE}", str(probe_dir / "probe.fmu")).replace(
        "{FT}", str(REFERENCE_FMUS / "fmi3" / "Feedthrough.fmu"))
    path = tmp_path / "mixed.toml"
    path.write_text(text)
    sc = load_scenario(path)
    with System(sc) as system:
        py = system.run(progress=False, coupling=coupling, kernel=False)
        k = system.run(progress=False, coupling=coupling)
        assert system.stepped_in == "kernel"
    same(py, k)
    assert len(set(k["b.i"])) > 100 and len(set(k["b.x"])) > 100
    if coupling == "gauss-seidel":
        for src, dst in (("a.x", "Float64_continuous_output"), ("a.i", "Int32_output"),
                         ("a.b", "Boolean_output")):
            assert np.array_equal(k[src][1:], k[f"ft.{dst}"][1:]), dst
        # probe.c: b = not b_in, so the Boolean went int -> bool -> int and arrived
        assert np.array_equal(k["b.b"][1:], 1.0 - k["ft.Boolean_output"][1:])
        assert set(k["a.b"][1:]) | set(k["b.b"][1:]) == {0.0, 1.0}
    path.write_text(text.replace('"ft.Boolean_output", "b.x", "b.i", "b.b"]',
                                 '"ft.Boolean_output", "ft.Int64_output", "b.x", "b.i", "b.b"]'))
    with System(load_scenario(path)) as system:
        system.run(progress=False, coupling=coupling)
        assert system.stepped_in == "python"
        with pytest.raises(KernelError, match="Int64"):
            system.run(progress=False, coupling=coupling, kernel=True)
