"""The benchmarks, side by side in one process run (``make bench``):

1. the closed loop of case 1 (case1_slow, DESO-OFRBC, 40 s at h = 1 ms) in
   - the native loop: the model sources linked into one C program, no FMI layer
     (bench/native_loop.c; bit-identical to the master's Gauss-Seidel run, checked below);
   - the same three FMU binaries driven from C (bench/fmu_loop.c): the time spent inside the
     FMUs, FMI layer included, with no Python around them;
   - the vsphs master (Gauss-Seidel and Jacobi), stepping in its compiled kernel
     (kernel/stepper.c, the default) and in its Python step loop (``kernel=False``: the master
     before the kernel, still its reference implementation and traced path);
   - OSP libcosim (libcosimpy), the same FMUs, parameters, connections and step, built
     programmatically, timing ``simulate_until`` (Jacobi: its coupling): as it comes (its
     worker threads step the FMUs in parallel on all cores), pinned to one core (its best
     figure on this VM), and pinned with a time-series observer of what the master records;
   with wall times (median of --repeat runs, interleaved), the ratios master/native and
   master/libcosim, the master's overhead per macro step and the share of its time inside the
   FMUs;
2. the plant and controller cost per macro step for each controller (bench/fmu_loop.c);
3. the plant integrator's accuracy against cost: the plant alone (bench/plant_replay.c, no FMI
   layer) driven by the recorded case-1 command profile at rtol 1e-4 .. 1e-9 (atol = rtol/10),
   error against the full valve law at rtol 1e-11, which is itself checked against the independent
   scipy solution of tests/plant_reference.py over the first seconds;
4. Monte Carlo sweep throughput (vsphs.study.sweep, scenarios/sweep_case1.toml, full-length runs)
   on 1 and 2 local worker processes, with the kernel and with the Python loop
   (VSPHS_KERNEL=off in the workers);
5. case 1 with the FMI 3.0 builds through the compiled kernel against the FMI 2.0 builds (CPU
   time ratio, bit equality), and Ecos (ecospy, optional extra ``ecos``) running the SSP
   export of case 1 beside the engine (Jacobi: CPU time ratio, plant angle equal at Ecos' six
   decimals, bench/ecos_peer.py);
6. the plant matrix (bench/plant_matrix.py), also with the full valve law (valve_regimes =
   false): case 1 and 2,
   C_e = 0, 0.01*C_t, 0.1*C_t, each
   controller: the plant's CPU time and callgrind instructions per macro step and per
   integrator step, its integrator work (steps, rejections, f and Jacobian evaluations, LU)
   and where the steps go (valve corner, valve open, friction near zero velocity), and its
   error in angle, pressures and pump energy against the same plant at rtol 1e-11.

    .venv/bin/python bench/run_all.py [--repeat 5] [--stop 40] [--sweep-samples 8] [--json]
                                      [--fmu-dir DIR]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
sys.path.insert(0, str(BENCH))

from bench_plant import build_loop  # noqa: E402
from native import build_native_loop, build_plant_replay, run_native_loop, run_plant_replay  # noqa: E402
from plant_matrix import plant_matrix, print_matrix  # noqa: E402
from ecos_peer import ecos_peer, print_ecos  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from vsphs.study.master import System  # noqa: E402
from vsphs.study.paper import CONTROLLERS  # noqa: E402
from vsphs.study.scenario import Scenario, ScenarioError, load_scenario  # noqa: E402
from vsphs.study.enumerations import ControllerMode  # noqa: E402

TOLERANCES = (1e-4, 1e-5, 3e-6, 1e-6, 1e-7, 1e-8, 1e-9)
REFERENCE_RTOL = 1e-11


def shortened(sc: Scenario, stop: float) -> Scenario:
    if stop >= sc.stop_time:
        return sc
    window = (min(sc.metrics.window[0], stop / 2), stop)
    return replace(sc, stop_time=stop, n_steps=round((stop - sc.start_time) / sc.step),
                   metrics=replace(sc.metrics, window=window))


def fmu_binaries(sc: Scenario, work: Path) -> list[str]:
    """bench/fmu_loop.c's arguments: plant, controller, reference as (shared library, GUID)."""
    out = []
    for name in ("plant", "controller", "reference"):
        spec = sc.fmus[name]
        folder = extract(str(spec.path), str(work / f"fmu_{name}"))
        out += [str(Path(folder) / "binaries" / "linux64" / f"{spec.model_identifier}.so"),
                spec.model.guid]
    return out


def explicit_parameters(sc: Scenario) -> dict[str, dict[str, Any]]:
    return {name: dict(spec.parameters) for name, spec in sc.fmus.items()}


# ---------------------------------------------------------------------------------------------
# libcosim


def libcosim_execution(sc: Scenario, observe: list[str] | None):
    """An execution of the scenario's FMUs in libcosim: the scenario's parameters as initial
    values, its connections, step h; optionally a time-series observer of ``observe``."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    execution = CosimExecution.from_step_size(round(sc.step * 1e9))
    index = {}
    for name, spec in sc.fmus.items():
        index[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=str(spec.path),
                                                                instance_name=name))
        for pname, value in spec.parameters.items():
            var = spec.variables[pname]
            setter = {"Real": execution.real_initial_value,
                      "Integer": execution.integer_initial_value,
                      "Boolean": execution.boolean_initial_value}[var.type]
            if not setter(index[name], var.valueReference, value):
                raise RuntimeError(f"libcosim refused {name}.{pname} = {value!r}")
    for c in sc.connections:
        src, dst = sc.variable(c.src), sc.variable(c.dst)
        execution.connect_real_variables(index[c.src_fmu], src.valueReference,
                                         index[c.dst_fmu], dst.valueReference)
    observer = None
    if observe:
        kinds = {"Real": CosimVariableType.REAL, "Integer": CosimVariableType.INTEGER}
        observer = CosimObserver.create_time_series(buffer_size=sc.n_steps + 1)
        execution.add_observer(observer)
        for q in observe:
            var = sc.variable(q)
            observer.start_time_series(index[q.split(".")[0]], var.valueReference,
                                       kinds[var.type])
    return execution, index, observer


def libcosim_run(sc: Scenario, observe: list[str] | None, one_core: bool = False
                 ) -> tuple[float, Any]:
    """Wall time of ``simulate_until(stop)``. ``one_core``: this thread and the threads libcosim
    starts for the execution (its worker pool steps the FMUs in parallel) on one core only; on
    this VM, handing each step across idle cores costs more than the FMUs' work."""
    cpus = os.sched_getaffinity(0)
    if one_core:
        os.sched_setaffinity(0, {min(cpus)})
    try:
        return _timed_libcosim(sc, observe)
    finally:
        os.sched_setaffinity(0, cpus)


def _timed_libcosim(sc: Scenario, observe: list[str] | None) -> tuple[float, Any]:
    execution, index, observer = libcosim_execution(sc, observe)
    t = time.perf_counter()
    if not execution.simulate_until(round(sc.stop_time * 1e9)):
        raise RuntimeError("libcosim stopped early")
    return time.perf_counter() - t, (execution, index, observer)


def libcosim_angle(sc: Scenario) -> np.ndarray:
    """plant.angle at t_0..t_n from libcosim (step 0 read on its own: libcosimpy trims a sample
    list by the number of zero step numbers in it)."""
    _, (execution, index, observer) = libcosim_run(sc, ["plant.angle"])
    si, vr = index["plant"], sc.variable("plant.angle").valueReference
    _, s0, v0 = observer.time_series_real_samples(si, vr, from_step=0, sample_count=2)
    _, s1, v1 = observer.time_series_real_samples(si, vr, from_step=1, sample_count=sc.n_steps)
    assert list(s0) == [0] and len(s1) == sc.n_steps
    return np.array(list(v0) + list(v1))


# ---------------------------------------------------------------------------------------------
# 1. the closed loop


def fmu_loop_cmd(exe: Path, sc: Scenario, mode: int, fmus: list[str]) -> list[str]:
    return [str(exe), repr(sc.stop_time), repr(sc.step), str(mode), *fmus]


def closed_loop(sc: Scenario, repeat: int, work: Path) -> dict[str, Any]:
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    native = build_native_loop(work / "native")
    loop = build_loop(work)
    fmus = fmu_binaries(sc, work)
    params = explicit_parameters(sc)
    mode = int(sc.fmus["controller"].parameters.get("mode", ControllerMode.DESO_OFRBC))
    observed = [q for q in sc.record if sc.variable(q).type in ("Real", "Integer")]
    times: dict[str, list[float]] = {k: [] for k in (
        "native", "fmus_from_c", "master_gs", "master_jacobi", "python_gs", "python_jacobi",
        "libcosim", "libcosim_one_core", "libcosim_observed")}
    cpu: dict[str, list[float]] = {k: [] for k in (
        "fmus_from_c", "master_gs", "master_jacobi", "python_gs", "python_jacobi")}
    with System(sc) as system:
        def master(key: str, **options: Any) -> None:
            c = time.thread_time()
            res = system.run(progress=False, **options)
            cpu[key].append(time.thread_time() - c)
            times[key].append(res.wall_time)

        system.run(progress=False)                       # warm up (first-touch, caches)
        for _ in range(repeat):
            report, _ = run_native_loop(native, sc.start_time, sc.stop_time, sc.step,
                                        "gauss-seidel", params)
            times["native"].append(report["wall_s"][0])
            out = subprocess.run(fmu_loop_cmd(loop, sc, mode, fmus), check=True,
                                 capture_output=True, text=True).stdout
            times["fmus_from_c"].append(json.loads(out)["wall_s"])
            cpu["fmus_from_c"].append(json.loads(out)["cpu_s"])
            master("master_gs")
            master("master_jacobi", coupling="jacobi")
            master("python_gs", kernel=False)
            master("python_jacobi", coupling="jacobi", kernel=False)
            times["libcosim"].append(libcosim_run(sc, None)[0])
            times["libcosim_one_core"].append(libcosim_run(sc, None, one_core=True)[0])
            times["libcosim_observed"].append(libcosim_run(sc, observed, one_core=True)[0])
        gs = system.run(progress=False)
        ja = system.run(progress=False, coupling="jacobi")
        same_python = all(
            np.array_equal(system.run(progress=False, coupling=c, kernel=False)[q], r[q])
            for c, r in (("gauss-seidel", gs), ("jacobi", ja)) for q in r.columns)
    _, rows = run_native_loop(native, sc.start_time, sc.stop_time, sc.step, "gauss-seidel",
                              params, rows=True)
    cosim_angle = libcosim_angle(sc)
    med = {k: statistics.median(v) for k, v in times.items()}
    # the overhead is a small difference of two large times on shared cores: it is taken from
    # CPU times (median; what waiting for a core adds to wall time is not in them), and shown
    # from the least disturbed (fastest) wall times too
    best = {k: min(v) for k, v in times.items()}
    cpu_med = {k: statistics.median(v) for k, v in cpu.items()}
    best_cosim = min(med["libcosim"], med["libcosim_one_core"])
    n = sc.n_steps
    return {
        "scenario": sc.name, "controller": CONTROLLERS[sc.controller][1], "steps": n,
        "step": sc.step, "repeat": repeat, "wall_s": med, "best_wall_s": best,
        "all_wall_s": times, "cpu_s": cpu_med, "all_cpu_s": cpu,
        "recorded_variables": len(observed),
        "ratio_master_gs_native": med["master_gs"] / med["native"],
        "ratio_master_jacobi_native": med["master_jacobi"] / med["native"],
        # against libcosim's best figure here (one core, no observer)
        "ratio_master_jacobi_libcosim": med["master_jacobi"] / best_cosim,
        "ratio_master_gs_libcosim": med["master_gs"] / best_cosim,
        "ratio_master_jacobi_libcosim_observed": med["master_jacobi"] / med["libcosim_observed"],
        "overhead_us_per_step_gs": 1e6 * (best["master_gs"] - best["fmus_from_c"]) / n,
        "overhead_us_per_step_jacobi": 1e6 * (best["master_jacobi"] - best["fmus_from_c"]) / n,
        "overhead_us_per_step_python_gs": 1e6 * (best["python_gs"] - best["fmus_from_c"]) / n,
        "overhead_us_per_step_python_jacobi": 1e6 * (best["python_jacobi"]
                                                     - best["fmus_from_c"]) / n,
        "ratio_master_gs_fmus_from_c": best["master_gs"] / best["fmus_from_c"],
        "ratio_master_jacobi_fmus_from_c": best["master_jacobi"] / best["fmus_from_c"],
        "ratio_python_gs_fmus_from_c": best["python_gs"] / best["fmus_from_c"],
        "ratio_python_jacobi_fmus_from_c": best["python_jacobi"] / best["fmus_from_c"],
        "cpu_overhead_us_per_step_gs": 1e6 * (cpu_med["master_gs"] - cpu_med["fmus_from_c"]) / n,
        "cpu_overhead_us_per_step_jacobi": 1e6 * (cpu_med["master_jacobi"] - cpu_med["fmus_from_c"]) / n,
        "cpu_overhead_us_per_step_python_gs": 1e6 * (cpu_med["python_gs"] - cpu_med["fmus_from_c"]) / n,
        "cpu_overhead_us_per_step_python_jacobi": 1e6 * (cpu_med["python_jacobi"]
                                                     - cpu_med["fmus_from_c"]) / n,
        "cpu_ratio_master_gs_fmus_from_c": cpu_med["master_gs"] / cpu_med["fmus_from_c"],
        "cpu_ratio_master_jacobi_fmus_from_c": cpu_med["master_jacobi"] / cpu_med["fmus_from_c"],
        "cpu_ratio_python_gs_fmus_from_c": cpu_med["python_gs"] / cpu_med["fmus_from_c"],
        "cpu_ratio_python_jacobi_fmus_from_c": cpu_med["python_jacobi"] / cpu_med["fmus_from_c"],
        "kernel_equals_python_loop": bool(same_python),
        "share_in_fmus_gs": best["fmus_from_c"] / best["master_gs"],
        "share_in_fmus_jacobi": best["fmus_from_c"] / best["master_jacobi"],
        "native_equals_master_gs": bool(np.array_equal(rows[:, 0], gs["plant.angle"])
                                        and np.array_equal(rows[:, 1],
                                                           gs["controller.pump_speed_cmd"])),
        "libcosim_max_angle_diff_vs_master_jacobi": float(np.max(np.abs(
            cosim_angle - ja["plant.angle"]))),
        "libcosim_equals_master_jacobi": bool(np.array_equal(cosim_angle, ja["plant.angle"])),
        "command_profile": rows[1:, 1].copy(),   # u over [t_k, t_k+1], k = 0..n-1
        "angle_closed_loop": rows[:, 0].copy(),
    }


def per_mode(sc: Scenario, repeat: int, work: Path) -> list[dict[str, Any]]:
    loop = build_loop(work)
    fmus = fmu_binaries(sc, work / "per_mode")
    out = []
    for mode, (short, long_name) in ((m, (s, ln)) for s, (m, ln) in CONTROLLERS.items()):
        runs = [json.loads(subprocess.run(fmu_loop_cmd(loop, sc, mode, fmus), check=True,
                                          capture_output=True, text=True).stdout)
                for _ in range(repeat)]
        out.append({"controller": long_name, **{k: statistics.median(r[k] for r in runs)
                                                for k in runs[0]}})
    return out


# ---------------------------------------------------------------------------------------------
# 3. accuracy against cost


def accuracy(sc: Scenario, profile: np.ndarray, closed_loop_angle: np.ndarray, repeat: int,
             check_span: float, work: Path) -> dict[str, Any]:
    exe = build_plant_replay(work / "native")
    plant = dict(sc.fmus["plant"].parameters)
    default_rtol = next(float(v.start) for v in
                        read_model_description(str(sc.fmus["plant"].path)).modelVariables
                        if v.name == "rtol")
    # the reference is the full model (the valve law of docs/model.md, valve_regimes off) at a
    # tight tolerance: the errors below include the held regime's own difference from it
    ref_report, ref = run_plant_replay(exe, profile, sc.step,
                                       {**plant, "rtol": REFERENCE_RTOL,
                                        "atol": REFERENCE_RTOL / 10, "valve_regimes": 0})
    rows = []
    for rtol in TOLERANCES:
        report, x = run_plant_replay(exe, profile, sc.step, {**plant, "rtol": rtol,
                                                             "atol": rtol / 10}, repeat)
        wall = statistics.median(report["wall_s"])
        rows.append({"rtol": rtol, "atol": rtol / 10,
                     "max_angle_error_rad": float(np.max(np.abs(x[:, 0] - ref[:, 0]))),
                     "max_p1_error_pa": float(np.max(np.abs(x[:, 2] - ref[:, 2]))),
                     "internal_steps_per_step": report["internal_steps"] / len(profile),
                     "us_per_step": 1e6 * wall / len(profile),
                     "equals_closed_loop": bool(np.array_equal(x[:, 0], closed_loop_angle))})
    # the reference against the independent scipy solution, over the first check_span seconds
    sys.path.insert(0, str(REPO / "tests"))
    from plant_reference import simulate_reference
    m = min(len(profile), round(check_span / sc.step))
    grid = (round(sc.start_time * 1e9) + np.arange(m + 1, dtype=np.int64)
            * round(sc.step * 1e9)) / 1e9
    t = time.perf_counter()
    indep = simulate_reference(plant, grid, profile[:m])
    scipy_s = time.perf_counter() - t
    return {"reference_rtol": REFERENCE_RTOL, "default_rtol": default_rtol,
            "reference_us_per_step": 1e6 * ref_report["wall_s"][0] / len(profile),
            "reference_vs_scipy_span_s": m * sc.step,
            "reference_vs_scipy_max_angle_rad": float(np.max(np.abs(indep["angle"]
                                                                    - ref[:m + 1, 0]))),
            "reference_vs_scipy_max_p1_pa": float(np.max(np.abs(indep["p1"] - ref[:m + 1, 2]))),
            "scipy_wall_s": scipy_s, "rows": rows}


# ---------------------------------------------------------------------------------------------
# 5. FMI 3.0 through the kernel


def fmi3_kernel(sc: Scenario, repeat: int, fmu_dir: str | None) -> dict[str, Any]:
    """Case 1 with the FMI 3.0 builds of the three FMUs (build/fmi3/) against the FMI 2.0 ones,
    both stepped by the compiled kernel: CPU time of System.run (the fastest of ``repeat``,
    interleaved) and whether every recorded column is bit-identical (the same C code)."""
    d2 = Path(fmu_dir) if fmu_dir else REPO / "build"
    d3 = d2 / "fmi3"
    if not (d3 / "vsphs_plant.fmu").is_file():
        return {"skipped": f"no FMI 3.0 FMUs in {d3} (make fmus)"}
    sc3 = shortened(load_scenario(REPO / "scenarios" / f"{sc.name}.toml", controller="deso",
                                  fmu_dir=d3), sc.stop_time)
    cpu: dict[int, list[float]] = {2: [], 3: []}
    with System(sc) as s2, System(sc3) as s3:
        runs = {2: s2, 3: s3}
        results = {}
        for v, system in runs.items():
            results[v] = system.run(progress=False)      # warm up, and the result
            if system.stepped_in != "kernel":
                return {"skipped": f"FMI {v}.0 run stepped in {system.stepped_in}"}
        for _ in range(repeat):
            for v, system in runs.items():
                c = time.thread_time()
                system.run(progress=False)
                cpu[v].append(time.thread_time() - c)
    same = all(np.array_equal(results[2][q], results[3][q]) for q in results[2].columns)
    n = sc.n_steps
    return {"cpu_us_per_step": {v: 1e6 * min(c) / n for v, c in cpu.items()},
            "all_cpu_s": cpu, "ratio_fmi3_fmi2": min(cpu[3]) / min(cpu[2]),
            "bit_identical": bool(same), "steps": n}


def print_fmi3(r: dict[str, Any], repeat: int) -> None:
    if "skipped" in r:
        print(f"FMI 3.0 through the kernel: skipped ({r['skipped']})")
        return
    c = r["cpu_us_per_step"]
    print(f"FMI 3.0 through the compiled kernel (case 1, DESO-OFRBC, {r['steps']} steps, CPU"
          f" time of System.run, fastest of {repeat}): FMI 2.0 {c[2]:.2f} us/step, FMI 3.0"
          f" {c[3]:.2f} us/step, ratio {r['ratio_fmi3_fmi2']:.3f} (goal <= 1.1); results"
          f" {'bit-identical' if r['bit_identical'] else 'DIFFERENT'}")


# ---------------------------------------------------------------------------------------------
# 4. sweep throughput


def cpu_pressure() -> float:
    """The share of the last 10 s in which some runnable task waited for a CPU (Linux PSI,
    /proc/pressure/cpu "some avg10", in %); NaN where the kernel does not report it."""
    try:
        line = Path("/proc/pressure/cpu").read_text().splitlines()[0]
        return float(line.split("avg10=")[1].split()[0])
    except (OSError, IndexError, ValueError):
        return float("nan")


def sweep_throughput(samples: int, stop: float, fmu_dir: str | None) -> list[dict[str, Any]]:
    from vsphs.study.sweep import run_sweep, same_rows
    sc = shortened(load_scenario(REPO / "scenarios" / "sweep_case1.toml", fmu_dir=fmu_dir), stop)
    out, first = [], None
    for stepping, workers in (("kernel", 1), ("python", 1), ("kernel", 2), ("python", 2)):
        load, pressure = os.getloadavg()[0], cpu_pressure()
        cpu = os.times()
        saved = os.environ.get("VSPHS_KERNEL")
        if stepping == "python":
            os.environ["VSPHS_KERNEL"] = "off"      # inherited by the pool's workers
        try:
            res = run_sweep(sc, samples=samples, workers=workers, progress=False)
        finally:
            if saved is None:
                os.environ.pop("VSPHS_KERNEL", None)
            else:
                os.environ["VSPHS_KERNEL"] = saved
        cpu_s = os.times().children_user - cpu.children_user \
            + os.times().children_system - cpu.children_system   # the (joined) pool workers
        first = first or res
        out.append({"stepping": stepping, "workers": workers, "samples": res.samples, "runs": res.runs,
                    "wall_s": res.wall_time, "samples_per_s": res.samples_per_second,
                    "runs_per_s": res.runs / res.wall_time, "worker_cpu_s": cpu_s,
                    "cores_busy": cpu_s / res.wall_time, "load_average_before": load,
                    "cpu_pressure_before_pct": pressure,
                    "equal_to_1_worker": not list(same_rows(first.rows, res.rows))})
    return out


# ---------------------------------------------------------------------------------------------
# printing


def print_closed_loop(c: dict[str, Any]) -> None:
    w, n = c["wall_s"], c["steps"]
    print(f"Closed loop of case 1 ({c['scenario']}, {c['controller']}, {n * c['step']:g} s at"
          f" h = {c['step'] * 1e3:g} ms = {n} macro steps); wall time per run, median of"
          f" {c['repeat']} interleaved runs")
    print(f"{'#':<2} {'engine':<66} {'wall [s]':>9} {'us/step':>8} {'x native':>9}"
          f" {'best us/step':>13}")
    lines = [
        ("1", "native loop: model sources linked into one C program, no FMI", "native"),
        ("", "the FMU binaries driven from C (bench/fmu_loop.c): inside the FMUs", "fmus_from_c"),
        ("2", "vsphs master, compiled kernel (default), Gauss-Seidel", "master_gs"),
        ("2", "vsphs master, compiled kernel, Jacobi (libcosim's coupling)", "master_jacobi"),
        ("2'", "vsphs master, Python step loop (before the kernel), Gauss-Seidel", "python_gs"),
        ("2'", "vsphs master, Python step loop, Jacobi", "python_jacobi"),
        ("3", "OSP libcosim (libcosimpy 0.0.6), Jacobi, no observer", "libcosim"),
        ("3", "OSP libcosim, no observer, pinned to one core", "libcosim_one_core"),
        ("3", f"OSP libcosim, one core, observing the master's {c['recorded_variables']}"
              " variables", "libcosim_observed"),
    ]
    for num, label, key in lines:
        print(f"{num:<2} {label:<66} {w[key]:>9.3f} {1e6 * w[key] / n:>8.2f}"
              f" {w[key] / w['native']:>9.2f} {1e6 * c['best_wall_s'][key] / n:>13.2f}")
    print(f"ratio 2/1 (master / native): {c['ratio_master_gs_native']:.2f} Gauss-Seidel,"
          f" {c['ratio_master_jacobi_native']:.2f} Jacobi   [target < 4]")
    print(f"ratio 2/3 (master Jacobi / libcosim at its best, no observer):"
          f" {c['ratio_master_jacobi_libcosim']:.2f}; against libcosim observing:"
          f" {c['ratio_master_jacobi_libcosim_observed']:.2f}; Gauss-Seidel / libcosim"
          f" {c['ratio_master_gs_libcosim']:.2f}   [target < 1]")
    cm = c["cpu_s"]
    print(f"CPU time per macro step (median): FMUs from C {1e6 * cm['fmus_from_c'] / n:.2f} us;"
          f" master with the kernel {1e6 * cm['master_gs'] / n:.2f} us GS,"
          f" {1e6 * cm['master_jacobi'] / n:.2f} us Jacobi; Python loop"
          f" {1e6 * cm['python_gs'] / n:.2f} / {1e6 * cm['python_jacobi'] / n:.2f} us")
    print(f"master overhead per macro step in CPU time (master - FMUs from C), kernel: "
          f"{c['cpu_overhead_us_per_step_gs']:.2f} us Gauss-Seidel,"
          f" {c['cpu_overhead_us_per_step_jacobi']:.2f} us Jacobi   [target < 1 us]; Python"
          f" loop: {c['cpu_overhead_us_per_step_python_gs']:.2f} us /"
          f" {c['cpu_overhead_us_per_step_python_jacobi']:.2f} us")
    print(f"master / FMUs from C in CPU time, kernel: {c['cpu_ratio_master_gs_fmus_from_c']:.3f}"
          f" Gauss-Seidel, {c['cpu_ratio_master_jacobi_fmus_from_c']:.3f} Jacobi"
          f"   [target < 1.2]; Python loop: {c['cpu_ratio_python_gs_fmus_from_c']:.3f} /"
          f" {c['cpu_ratio_python_jacobi_fmus_from_c']:.3f}")
    print("the same from the fastest of the interleaved wall times of each (best us/step):")
    print(f"master overhead per macro step (master - FMUs from C), kernel: "
          f"{c['overhead_us_per_step_gs']:.2f} us Gauss-Seidel,"
          f" {c['overhead_us_per_step_jacobi']:.2f} us Jacobi; Python loop:"
          f" {c['overhead_us_per_step_python_gs']:.2f} us / "
          f"{c['overhead_us_per_step_python_jacobi']:.2f} us")
    print(f"master / FMUs from C, kernel: {c['ratio_master_gs_fmus_from_c']:.3f} Gauss-Seidel,"
          f" {c['ratio_master_jacobi_fmus_from_c']:.3f} Jacobi; Python loop:"
          f" {c['ratio_python_gs_fmus_from_c']:.3f} / {c['ratio_python_jacobi_fmus_from_c']:.3f};"
          f" share of the master's time inside the FMUs (kernel):"
          f" {100 * c['share_in_fmus_gs']:.0f} % / {100 * c['share_in_fmus_jacobi']:.0f} %")
    print(f"kernel == Python loop bit for bit, both couplings, every recorded column:"
          f" {'yes' if c['kernel_equals_python_loop'] else 'NO'}")
    print(f"same results: native loop == master Gauss-Seidel bit for bit:"
          f" {'yes' if c['native_equals_master_gs'] else 'NO'}; libcosim == master Jacobi:"
          f" {'bit for bit' if c['libcosim_equals_master_jacobi'] else 'no'} (max |angle"
          f" difference| {c['libcosim_max_angle_diff_vs_master_jacobi']:.3g} rad)")


def print_per_mode(rows: list[dict[str, Any]], repeat: int) -> None:
    print(f"Cost inside the FMUs per macro step (bench/fmu_loop.c, median of {repeat} runs)")
    print(f"{'controller':<12} {'plant us/step':>14} {'internal steps/step':>20}"
          f" {'controller us/sample':>21} {'loop wall s':>12}")
    for r in rows:
        print(f"{r['controller']:<12} {r['plant_us_per_step']:>14.3f}"
              f" {r['internal_steps_per_macro_step']:>20.3f} {r['controller_us_per_step']:>21.3f}"
              f" {r['wall_s']:>12.3f}")


def print_accuracy(a: dict[str, Any], repeat: int) -> None:
    print("Plant integrator (RODAS4) accuracy against cost: the plant alone, driven by the"
          " recorded case-1 command profile (DESO-OFRBC), atol = rtol/10")
    print(f"  error: max over all 1 ms points against the full valve law at rtol"
          f" {a['reference_rtol']:g} ({a['reference_us_per_step']:.0f} us/step), which agrees"
          f" with the independent scipy solution (tests/plant_reference.py, LSODA rtol 1e-10)"
          f" to {a['reference_vs_scipy_max_angle_rad']:.1e} rad and"
          f" {a['reference_vs_scipy_max_p1_pa']:.1e} Pa over the first"
          f" {a['reference_vs_scipy_span_s']:g} s")
    print(f"  cost: wall time per 1 ms step measured in C (bench/plant_replay.c, no FMI layer),"
          f" median of {repeat} runs")
    print(f"{'rtol':>8} {'atol':>8} {'max |phi err| rad':>18} {'max |p1 err| Pa':>16}"
          f" {'int. steps/step':>16} {'us/step':>8}")
    for r in a["rows"]:
        mark = "  <- FMU default" if r["rtol"] == a["default_rtol"] else ""
        print(f"{r['rtol']:>8.0e} {r['atol']:>8.0e} {r['max_angle_error_rad']:>18.2e}"
              f" {r['max_p1_error_pa']:>16.3g} {r['internal_steps_per_step']:>16.2f}"
              f" {r['us_per_step']:>8.2f}{mark}")


def print_sweep(rows: list[dict[str, Any]], stop: float) -> None:
    print(f"Monte Carlo sweep throughput (sweep_case1, {stop:g}-s runs, 3 controllers per sample,"
          " local worker processes, pool start-up included)")
    print(f"{'stepping':>8} {'workers':>7} {'samples':>8} {'runs':>5} {'wall s':>8} {'samples/s':>10}"
          f" {'runs/s':>8} {'x row 1':>9} {'worker CPU s':>13} {'samples/CPU s':>14}"
          f" {'cores busy':>11}"
          f" {'load before':>12} {'same rows':>10}")
    for r in rows:
        print(f"{r['stepping']:>8} {r['workers']:>7} {r['samples']:>8} {r['runs']:>5} {r['wall_s']:>8.2f}"
              f" {r['samples_per_s']:>10.3f} {r['runs_per_s']:>8.2f}"
              f" {r['samples_per_s'] / rows[0]['samples_per_s']:>9.2f}"
              f" {r['worker_cpu_s']:>13.2f} {r['samples'] / r['worker_cpu_s']:>14.3f}"
              f" {r['cores_busy']:>11.2f}"
              f" {r['load_average_before']:>12.2f} {'yes' if r['equal_to_1_worker'] else 'NO':>10}")
    by = {(r["stepping"], r["workers"]): r for r in rows}
    pairs = [w for w in (1, 2) if ("kernel", w) in by and ("python", w) in by]
    print("  kernel / Python loop, samples/s: " + ", ".join(
        f"{by['kernel', w]['samples_per_s'] / by['python', w]['samples_per_s']:.2f}x on {w}"
        f" worker{'s' if w > 1 else ''}" for w in pairs) + "; samples per worker CPU second: "
        + ", ".join(f"{by['python', w]['worker_cpu_s'] / by['kernel', w]['worker_cpu_s']:.2f}x"
                    f" on {w}" for w in pairs)
          + "; same rows = bit-identical metrics to the first sweep")
    print("  cores busy = the workers' CPU time / wall time; below the number of workers when"
          " other processes share the cores. Before each sweep: 1-minute load average, and CPU"
          " pressure " + ", ".join(f"{r['cpu_pressure_before_pct']:.0f} %" for r in rows)
          + " (share of time something waited for a CPU)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="runs per engine (median reported)")
    ap.add_argument("--stop", type=float, default=40.0, help="simulated time of case 1 [s]")
    ap.add_argument("--sweep-samples", type=int, default=8,
                    help="samples of the throughput sweep (0: skip it)")
    ap.add_argument("--check-span", type=float, default=2.0,
                    help="seconds over which the tight reference is checked against scipy")
    ap.add_argument("--fmu-dir", metavar="DIR",
                    help="directory of the FMUs (default $VSPHS_FMU_DIR or <repo>/build)")
    ap.add_argument("--no-matrix", dest="matrix", action="store_false",
                    help="skip the plant matrix (bench/plant_matrix.py)")
    ap.add_argument("--matrix-stop", type=float,
                    help="simulated time of each plant matrix cell [s] (default: the case's)")
    ap.add_argument("--callgrind-span", type=float, default=1.0,
                    help="seconds of each matrix cell counted by callgrind (0: skip)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    args = ap.parse_args()
    try:
        sc = shortened(load_scenario(REPO / "scenarios" / "case1_slow.toml", controller="deso",
                                     fmu_dir=args.fmu_dir), args.stop)
    except ScenarioError as exc:
        sys.exit(f"{exc}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        loop = closed_loop(sc, args.repeat, work)
        modes = per_mode(sc, min(args.repeat, 3), work)
        acc = accuracy(sc, loop["command_profile"], loop["angle_closed_loop"],
                       min(args.repeat, 3), args.check_span, work)
        fmi3 = fmi3_kernel(sc, min(args.repeat, 3), args.fmu_dir)
        ecos = ecos_peer(sc, min(args.repeat, 3))
    matrix = (plant_matrix(args.matrix_stop, min(args.repeat, 3), args.callgrind_span,
                           args.fmu_dir) if args.matrix else [])
    # the same with the full valve law (no chamber held quasi-steady; docs/model.md)
    full_law = (plant_matrix(args.matrix_stop, min(args.repeat, 3), args.callgrind_span,
                             args.fmu_dir, valve_regimes=False) if args.matrix else [])
    sweep = (sweep_throughput(args.sweep_samples, args.stop, args.fmu_dir)
             if args.sweep_samples > 0 else [])
    if args.json:
        loop = {k: v for k, v in loop.items() if not isinstance(v, np.ndarray)}
        print(json.dumps({"closed_loop": loop, "per_controller": modes, "accuracy": acc,
                          "fmi3_kernel": fmi3, "ecos": ecos, "plant_matrix": matrix,
                          "plant_matrix_full_valve_law": full_law,
                          "sweep": sweep},
                         indent=2))
        return 0
    print_closed_loop(loop)
    print()
    print_per_mode(modes, min(args.repeat, 3))
    print()
    print_accuracy(acc, min(args.repeat, 3))
    print()
    print_fmi3(fmi3, min(args.repeat, 3))
    print()
    print_ecos(ecos, min(args.repeat, 3))
    if matrix:
        print()
        print_matrix(matrix, min(args.repeat, 3))
    if full_law:
        print()
        print("With the full valve law (valve_regimes = false):")
        print_matrix(full_law, min(args.repeat, 3))
    if sweep:
        print()
        print_sweep(sweep, args.stop)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
