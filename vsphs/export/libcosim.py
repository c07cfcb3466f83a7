"""Run a scenario's system in OSP libcosim (PyPI ``libcosimpy``), the fixed-step engine of the
Open Simulation Platform, from the structure that :mod:`vsphs.export.structures` writes.

libcosim's fixed-step algorithm is a Jacobi scheme: every FMU steps from t_k on the values its
inputs received at the end of the previous step, so its results are compared with the master's
``coupling = "jacobi"`` run. Its times are integer nanoseconds: the step is h_ns =
round(h * 1e9), t_k = k*h_ns/1e9 and each fmi2DoStep is t_{k+1} - t_k long, the communication
points of :func:`vsphs.engine.execution.communication_points`. Initialization: start values and the
structure's initial values are set, every connection is propagated once per FMU in
initialization mode, fmi2ExitInitializationMode, and the outputs then feed the first step,
as in the master.

Values are read through a time-series observer (one sample per step and per variable, step 0
being the state after initialization); timed events are loaded from the exported libcosim
scenario file into a scenario manager.

libcosim runs in a child process: an FMU that fails during libcosim's initialization (say, a
parameter it refuses) makes libcosim 0.11 throw from a worker thread, which aborts the whole
process; the child's death is then reported as a LibcosimError with libcosim's message.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import tempfile
import time as _time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Sequence

import numpy as np

from .structures import export_osp, export_ssp, step_in_ns
from ..engine.errors import VsphsError
from ..engine.results import Result
from ..study.scenario import Scenario

__all__ = ["LibcosimError", "run_libcosim"]


class LibcosimError(VsphsError, RuntimeError):
    """libcosim refused the structure or a step failed; the message carries its last error."""


def _libcosim():
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy._internal import get_last_error_message
    except ImportError as exc:
        raise LibcosimError(f"libcosimpy is not installed ({exc}); it comes with the OSP extra:"
                            " pip install 'vsphs[osp]'") from None
    return (CosimExecution, CosimObserver, CosimManipulator, CosimVariableType, CosimLogLevel,
            log_output_level, get_last_error_message)


def run_libcosim(scenario: Scenario, *, via: str = "osp", work_dir: str | Path | None = None,
                 record: Sequence[str] | None = None, log_level: str = "ERROR",
                 isolate: bool = True) -> Result:
    """Export ``scenario`` (``via`` = "osp": OspSystemStructure.xml; "ssp": a .ssp archive) and
    run it in libcosim from start to stop time; returns a :class:`Result` with the recorded
    variables (default: the scenario's record list, Real and Integer variables), row k after
    the step that ends at t_k, row 0 after initialization.

    ``work_dir`` keeps the exported files (default: a temporary folder, removed afterwards).
    ``log_level`` is libcosim's console log level (TRACE .. FATAL). ``isolate`` runs libcosim in
    a child process (see the module docstring).
    Raises LibcosimError naming the failure and libcosim's last error message."""
    if not isolate:
        return _run(scenario, via, work_dir, record, log_level)
    with tempfile.TemporaryDirectory(prefix="vsphs_libcosim_log_") as tmp:
        log = Path(tmp) / "stderr.txt"
        context = multiprocessing.get_context("spawn")
        try:
            with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
                return pool.submit(_child, scenario, via, work_dir, record, log_level,
                                   str(log)).result()
        except BrokenProcessPool:
            text = log.read_text(errors="replace") if log.is_file() else ""
            lines = [x.strip() for x in text.splitlines() if x.strip()]
            what = [x for x in lines if "what():" in x]
            detail = (what or lines or ["no message"])[-1]
            raise LibcosimError(f"{scenario.name}: libcosim aborted its process: {detail}"
                                ) from None


def _child(scenario: Scenario, via: str, work_dir, record, log_level: str, log: str) -> Result:
    """In the child process, whose standard error (libcosim's last words) goes to ``log``."""
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    sys.stderr.flush()
    os.dup2(fd, 2)
    return _run(scenario, via, work_dir, record, log_level)


def _run(scenario: Scenario, via: str, work_dir, record, log_level: str) -> Result:
    (CosimExecution, CosimObserver, CosimManipulator, CosimVariableType, CosimLogLevel,
     log_output_level, last_error) = _libcosim()
    sc = scenario
    h_ns = step_in_ns(sc.step)
    n = sc.n_steps
    log_output_level(CosimLogLevel[log_level.upper()])
    names = list(record if record is not None else sc.record)
    kinds = {"Real": CosimVariableType.REAL, "Integer": CosimVariableType.INTEGER}
    for q in names:
        var = sc.variable(q)
        if var.type not in kinds:
            raise LibcosimError(f"{q}: libcosim's time-series observer records Real and Integer"
                                f" variables, not {var.type}")
    tmp = None
    if work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="vsphs_libcosim_")
        work_dir = tmp.name
    work = Path(work_dir)
    try:
        wall = _time.perf_counter()
        exported = export_osp(sc, work / "osp")
        if via == "osp":
            execution = CosimExecution.from_osp_config_file(str(exported.structure))
            what = exported.structure
        elif via == "ssp":
            what = export_ssp(sc, work / f"{sc.name}.ssp")
            execution = CosimExecution.from_ssp_file(str(what), step_size=h_ns)
        else:
            raise ValueError(f"via must be 'osp' or 'ssp', not {via!r}")
        index = {info.name.decode(): info.index for info in execution.slave_infos()}
        missing = [f for f in sc.fmus if f not in index]
        if missing:
            raise LibcosimError(f"{what}: libcosim has no simulator {', '.join(missing)}")
        observer = CosimObserver.create_time_series(buffer_size=n + 1)
        execution.add_observer(observer)
        series = []
        for q in names:
            fmu, var_name = q.split(".", 1)
            var = sc.fmus[fmu].variables[var_name]
            observer.start_time_series(index[fmu], var.valueReference, kinds[var.type])
            series.append((q, index[fmu], var.valueReference, var.type))
        if exported.events is not None:
            manager = CosimManipulator.create_scenario_manager()
            execution.add_manipulator(manager)
            if not execution.load_scenario(manager, str(exported.events)):
                raise LibcosimError(f"{exported.events}: libcosim refused the events:"
                                    f" {last_error()}")
        if not execution.step(n):
            raise LibcosimError(f"{what}: libcosim stopped before {sc.stop_time:g} s:"
                                f" {last_error()}")
        status = execution.status()
        if status.current_time != round(sc.start_time * 1e9) + n * h_ns:
            raise LibcosimError(f"{what}: libcosim is at {status.current_time} ns after {n}"
                                f" steps of {h_ns} ns")
        data = np.zeros(n + 1, dtype=[("time", np.float64)] + [(q, np.float64) for q in names])
        for j, (q, si, vr, type_) in enumerate(series):
            data[q] = _samples(observer, si, vr, type_, n, q)
            if j == 0:
                data["time"] = _times(observer, si, vr, type_, n)
        wall = _time.perf_counter() - wall
    finally:
        if tmp is not None:
            tmp.cleanup()
    return Result(scenario=sc.name, data=data, description=f"{sc.description} (libcosim, {via})",
                  controller=sc.controller,
                  coupling="jacobi", step=sc.step, start_time=sc.start_time,
                  stop_time=sc.stop_time, metric_window=sc.metrics.window,
                  metric_error=sc.metrics.error, metric_energy=sc.metrics.energy,
                  paper_case=sc.metrics.paper_case,
                  parameters={name: dict(spec.parameters) for name, spec in sc.fmus.items()},
                  wall_time=wall)


def _read(observer, si: int, vr: int, type_: str, from_step: int, count: int):
    get = (observer.time_series_real_samples if type_ == "Real"
           else observer.time_series_integer_samples)
    return get(si, vr, from_step=from_step, sample_count=count)


def _samples(observer, si: int, vr: int, type_: str, n: int, name: str) -> np.ndarray:
    # libcosimpy trims a sample list by the number of zero step numbers it holds, so that step
    # 0 is read on its own (a list [0, 1] keeps one sample) and steps 1..n in one call.
    t0, s0, v0 = _read(observer, si, vr, type_, 0, 2)
    t1, s1, v1 = _read(observer, si, vr, type_, 1, n)
    if list(s0) != [0] or list(s1) != list(range(1, n + 1)):
        raise LibcosimError(f"{name}: the time-series observer returned steps"
                            f" {list(s0)[:3]}, {list(s1)[:3]}...{list(s1)[-3:]}; expected 0..{n}")
    return np.asarray(list(v0) + list(v1), dtype=np.float64)


def _times(observer, si: int, vr: int, type_: str, n: int) -> np.ndarray:
    t0, _, _ = _read(observer, si, vr, type_, 0, 2)
    t1, _, _ = _read(observer, si, vr, type_, 1, n)
    return np.asarray(list(t0) + list(t1), dtype=np.int64) / 1e9
