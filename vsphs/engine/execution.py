"""The execution: a system's FMU units, an algorithm, observers and manipulators wired into
one run; and :class:`Simulator`, which extracts and instantiates a system's FMUs once and runs
it repeatedly (fmi2Reset/fmi3Reset between runs).

One run: reset (or instantiate), initialize (:meth:`Algorithm.initialize`), record row 0, then
advance in chunks from t_0 to t_n. A chunk ends at the next timed event, the next progress
update or the end of the run; :meth:`Execution.advance` steps a chunk: by default in the
compiled stepping kernel (:mod:`vsphs.engine.kernel`, kernel/stepper.c), which does the
algorithm's, the finite check's and the recorder's work for the whole chunk in C through the
FMUs' fmi2 and fmi3 function pointers, on the same arrays; else in Python, the reference
implementation (the same calls in the same order: the same bits), which also serves traced
runs, FMI 3.0 FMUs with variables of other types than Float64, Int32 and Boolean on their
connections or records, and ``kernel=False``.

Failures: an FMI call that returns Error or Fatal (or any status above Warning outside doStep),
or a real output that is not finite, stops the run with :class:`SimulationError`, which names
the FMU, the time, the function, the status and the FMU's last log message, and carries the
rows recorded so far. A doStep that returns Discard (FMI: the FMU cannot complete this step)
stops the run cleanly instead: every FMU is terminated, the result holds the rows up to the
last communication point all FMUs reached, ``completed`` is False and ``status`` is
"discarded", with the FMU's last successful time in ``stopped_at``. An FMI 3.0 FMU that asks
to terminate (fmi3DoStep's terminateSimulation) ends the run the same way with status
"terminated".
"""

from __future__ import annotations

import shutil
import time as _time
from ctypes import c_double
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import fmpy

from .errors import VsphsError
from .results import Result, variable_units
from .algorithms import ALGORITHMS, Algorithm
from .description import DescriptionError, SystemDescription, Value, check_value, is_supported
from .fmu import WARNING, Failure, FmuUnit, log_callbacks, status_failure
from .kernel import (FAMILIES, FMI3_FAMILIES, KernelDisabled, KernelError, KernelFmu,
                     KernelPort, KernelRecord, Stepper, function_addresses, load_library)
from .fmucache import extracted
from .manipulators import TimedEvents
from .observers import FiniteCheck, ProgressBar, Recorder

__all__ = ["COUPLINGS", "Execution", "Grid", "Plan", "SimulationError", "Simulator",
           "communication_points"]

COUPLINGS = tuple(ALGORITHMS)


class SimulationError(VsphsError):
    """An FMU failed during a run. ``result`` holds the rows recorded before the failure."""

    def __init__(self, fmu: str, time: float, status: str, function: str,
                 log_message: str | None, result: Result | None = None):
        self.fmu = fmu
        self.time = time
        self.status = status
        self.function = function
        self.log_message = log_message
        self.result = result
        msg = f"FMU '{fmu}': {function} returned {status} at t = {time:.9g} s"
        if log_message:
            msg += f": {log_message}"
        super().__init__(msg)


class Grid:
    """The communication points t_0 .. t_n, the doubles nearest to the exact times
    ``t0 + k*h``, computed where they are needed (``grid[k]``, ``grid.at(ks)``,
    ``grid.chunk(k0, k1)``) instead of held: a run's memory does not grow with its steps.

    When t0 and h are whole numbers of nanoseconds (1e-3 s is), t_k = (t0_ns + k*h_ns)/1e9,
    one correctly rounded division of exact integers: the grid OSP libcosim steps on (its
    times are integer nanoseconds), so that the same FMUs give bit-identical results in both.
    Otherwise t_k = t0 + k*h. Either way the engine steps ``doStep(t_k, t_{k+1} - t_k)``,
    whose end is exactly the next communication point; ``t_k + h`` with a constant h would
    drift from ``t0 + (k+1)*h`` by an ulp, which a closed loop amplifies. Every way of asking
    gives the same doubles (an integer below 2^53 converts to a double exactly, in Python as
    in numpy)."""

    def __init__(self, t0: float, h: float, n: int):
        self.t0, self.h, self.n = float(t0), float(h), int(n)
        t0_ns, h_ns = round(t0 * 1e9), round(h * 1e9)
        self.whole = (h_ns > 0 and abs(h_ns - h * 1e9) <= 1e-3 and abs(t0_ns - t0 * 1e9) <= 1e-3
                      and abs(t0_ns) + n * h_ns < 2**53)
        self.t0_ns, self.h_ns = t0_ns, h_ns

    def __len__(self) -> int:
        return self.n + 1

    def __getitem__(self, k: int) -> float:
        if not 0 <= k <= self.n:
            raise IndexError(f"communication point {k} outside 0..{self.n}")
        if self.whole:
            return (self.t0_ns + k * self.h_ns) / 1e9
        return self.t0 + float(k) * self.h

    def at(self, ks: np.ndarray) -> np.ndarray:
        """t_k for an array of indices."""
        ks = np.asarray(ks, dtype=np.int64)
        if self.whole:
            return (self.t0_ns + ks * self.h_ns) / 1e9
        return self.t0 + ks.astype(np.float64) * self.h

    def chunk(self, k0: int, k1: int) -> np.ndarray:
        """t_{k0} .. t_{k1} (k1 - k0 + 1 doubles)."""
        return self.at(np.arange(k0, k1 + 1, dtype=np.int64))


#: steps per chunk of the grid handed to the compiled kernel: 8 * 65536 bytes of times
KERNEL_CHUNK = 65536


def communication_points(t0: float, h: float, n: int) -> np.ndarray:
    """t_0 .. t_n as one array (see :class:`Grid`, which the engine uses so as not to hold
    them all)."""
    return Grid(t0, h, n).chunk(0, n)


# ---------------------------------------------------------------------------------------------
# the plan: buses, links, what is recorded


class Plan:
    """Which outputs are read (one bus per ctype, FMU after FMU), which inputs are set from
    where, and which bus positions make which result columns."""

    def __init__(self, desc: SystemDescription, units: Mapping[str, FmuUnit]):
        fetch: dict[str, list[str]] = {n: [] for n in desc.fmus}
        inputs: dict[str, list[str]] = {n: [] for n in desc.fmus}
        for c in desc.connections:
            sv = c.src.split(".", 1)[1]
            dv = c.dst.split(".", 1)[1]
            if sv not in fetch[c.src_fmu]:
                fetch[c.src_fmu].append(sv)
            inputs[c.dst_fmu].append(dv)
        for q in desc.record:
            f, v = q.split(".", 1)
            if v not in fetch[f]:
                fetch[f].append(v)
        sizes: dict[type, int] = {c_double: 0}
        for name, unit in units.items():
            for _, ctype, sel in unit.by_family(fetch[name]):
                sizes[ctype] = sizes.get(ctype, 0) + len(sel)
        # signal-driven inputs read from slots after the fetched outputs on the Real bus,
        # which the execution fills with the signal's value before each step
        self.signals = list(desc.signals)
        signal_slot = {}
        for j, sig in enumerate(self.signals):
            fmu, var = sig.variable.split(".", 1)
            inputs[fmu].append(var)
            signal_slot[sig.variable] = sizes[c_double] + j
        self.signal_positions = np.array(list(signal_slot.values()), np.intp)
        sizes[c_double] += len(self.signals)
        self.buses = {t: (t * max(n, 1))() for t, n in sizes.items()}
        self.bus_arrays = {t: np.ctypeslib.as_array(b)[:sizes[t]] for t, b in self.buses.items()}
        offsets = {t: 0 for t in sizes}
        for name, unit in units.items():
            unit.build_fetch(fetch[name], self.buses, offsets)
            unit.build_inputs(inputs[name])
            unit.bind()

        def bus_position(qualified: str) -> tuple[type, int]:
            if qualified in signal_slot:
                return c_double, signal_slot[qualified]
            fmu, var = qualified.split(".", 1)
            buf = units[fmu].buffer_of(var)
            return buf.ctype, buf.offset + buf.index[var]

        sources = {c.dst: c.src for c in desc.connections}
        sources.update({q: q for q in signal_slot})
        for name, unit in units.items():
            unit.links = []
            for buf in unit.inputs.values():
                pos = [bus_position(sources[f"{name}.{v}"]) for v in buf.names]
                # one link per source bus (an input family may be fed from several ctypes)
                by_bus: dict[type, tuple[list[int], list[int]]] = {}
                for i, (ctype, p) in enumerate(pos):
                    by_bus.setdefault(ctype, ([], []))[0].append(i)
                    by_bus[ctype][1].append(p)
                if len(by_bus) == 1:
                    ctype = next(iter(by_bus))
                    unit.links.append((buf.array, self.bus_arrays[ctype],
                                       np.array(by_bus[ctype][1], np.intp)))
                else:
                    for ctype, (idx, p) in by_bus.items():
                        unit.links.append((_View(buf.array, np.array(idx, np.intp)),
                                           self.bus_arrays[ctype], np.array(p, np.intp)))
        self.record = list(desc.record)
        recorded: dict[type, tuple[list[int], list[int]]] = {}
        for col, q in enumerate(desc.record, start=1):
            ctype, pos = bus_position(q)
            recorded.setdefault(ctype, ([], []))[0].append(pos)
            recorded[ctype][1].append(col)
        self.record_map = [(self.bus_arrays[t], np.array(pos, np.intp), np.array(cols, np.intp))
                           for t, (pos, cols) in recorded.items()]
        self.real_bus = self.bus_arrays[c_double]
        self.ordered_units = [units[n] for n in desc.order]


class _View:
    """``view[:] = x`` writes x into ``array[index]`` (an input buffer fed from two buses)."""

    def __init__(self, array: np.ndarray, index: np.ndarray):
        self.array, self.index = array, index

    def __setitem__(self, key: Any, value: Any) -> None:
        self.array[self.index] = value


# ---------------------------------------------------------------------------------------------
# one run


class Execution:
    """One run of a planned system: algorithm + recorder + finite check + progress + events."""

    def __init__(self, desc: SystemDescription, units: Mapping[str, FmuUnit], plan: Plan,
                 coupling: str, *, progress: bool | None = None, check_finite: bool = True,
                 kernel: Any = None):
        """``kernel``: the loaded kernel library (:func:`vsphs.engine.kernel.load_library`)
        to step with where the system allows it (see :meth:`kernel_obstacle`), None: Python."""
        self.desc = desc
        self.units = units
        self.plan = plan
        self.jacobi = coupling == "jacobi"
        self.kernel_library = kernel
        self.stepper: Stepper | None = None
        self.times = Grid(desc.start_time, desc.step, desc.n_steps)
        algorithm = ALGORITHMS[coupling]
        self.algorithm: Algorithm = algorithm(plan.ordered_units, self.times)
        self.algorithm._by_definition = list(units.values())
        self.recorder = Recorder(plan, self.times, desc.record_every)
        self.step_observers: list[Any] = []
        self.finite = FiniteCheck(plan, self.times, self.recorder) if check_finite else None
        if self.finite is not None:
            self.step_observers.append(self.finite)
        self.step_observers.append(self.recorder)
        self.progress = ProgressBar(desc.n_steps, desc.name, progress)
        self.events = TimedEvents(desc.events, units, desc.start_time, desc.step)
        self.k = 0          # the last communication point reached
        self.fmi3_units = [u for u in plan.ordered_units if u.version == 3]

    def signal_values(self, k0: int, k1: int) -> np.ndarray | None:
        """The input signals at t_{k0} .. t_{k1 - 1}: a C-contiguous (k1 - k0) x n array, row
        k - k0 = the values set before the step from t_k (None without signals)."""
        plan = self.plan
        if not plan.signals:
            return None
        t = self.times.chunk(k0, k1)[:-1] if k1 > k0 else self.times.chunk(k0, k0)
        return np.ascontiguousarray(np.stack([sig.values(t, self.desc.step)
                                              for sig in plan.signals], axis=1))

    def initialize(self, values: Mapping[str, Mapping[str, Value]]) -> None:
        first = self.signal_values(0, 0)
        if first is not None:
            self.plan.real_bus[self.plan.signal_positions] = first[0]
        self.algorithm.initialize(values, self.desc.start_time, self.desc.stop_time)
        for obs in self.step_observers:
            obs.observe(0)
        if self.kernel_library is not None and self.kernel_obstacle() is None:
            self.stepper = self._stepper()   # the units are bound to their instances by now

    def kernel_obstacle(self) -> str | None:
        """Why this run cannot step in the compiled kernel, or None if it can."""
        for unit in self.plan.ordered_units:
            if unit.version not in (2, 3):
                return f"FMU '{unit.name}' is an FMI {unit.version}.0 FMU (the kernel: 2.0, 3.0)"
            families = FMI3_FAMILIES if unit.version == 3 else FAMILIES
            other = sorted((set(unit.inputs) | set(unit.fetch)) - set(families))
            if other:
                return (f"FMU '{unit.name}' has {', '.join(other)} variables connected or"
                        f" recorded (the kernel: {', '.join(families)})")
            if unit.trace is not None:
                return "the run is traced (traced calls go through Python)"
            if len(unit.links) != len(unit.inputs) or any(
                    link[0] is not buf.array for link, buf in zip(unit.links,
                                                                 unit.inputs.values())):
                return f"FMU '{unit.name}' has an input family fed from several buses"
        return None

    def _stepper(self) -> Stepper:
        plan = self.plan
        ctypes_bus = {id(plan.bus_arrays[t]): plan.buses[t] for t in plan.buses}
        fmus = []
        for unit in plan.ordered_units:
            inputs = {family: KernelPort(buf.vr, buf.values, buf.n, ctypes_bus[id(src)], si)
                      for (family, buf), (_, src, si) in zip(unit.inputs.items(), unit.links)}
            outputs = {family: KernelPort(buf.vr, buf.values, buf.n)
                       for family, buf in unit.fetch.items()}
            fmus.append(KernelFmu(unit.name, unit.c.value,
                                  function_addresses(unit.slave.dll, unit.version),
                                  unit.substeps, inputs, outputs, unit.version,
                                  unit.step_outputs if unit.version == 3 else None))
        records = [KernelRecord(ctypes_bus[id(src)], si, cols)
                   for src, si, cols in plan.record_map]
        rec = self.recorder
        return Stepper(fmus, plan.buses[c_double], records, n_columns=rec.flat.shape[1],
                       n_rows=rec.flat.shape[0], n_steps=self.desc.n_steps,
                       record_every=rec.every, jacobi=self.jacobi,
                       check_finite=self.finite is not None,
                       real_bus_size=len(plan.real_bus), library=self.kernel_library,
                       source_positions=plan.signal_positions)

    def run(self) -> None:
        n = self.desc.n_steps
        k = 0
        try:
            while k < n:
                self.events.apply(k, self.times[k])
                stops = [n] + [s for s in (self.events.next_stop(k), self.progress.next_stop(k))
                               if s is not None]
                k1 = min(stops)
                self.advance(k, k1)
                k = k1
                self.progress.update(k)
        finally:
            self.progress.close()

    def advance(self, k0: int, k1: int) -> None:
        """Step from t_{k0} to t_{k1} (no event inside): the per-step work, in the kernel or
        in Python."""
        if self.stepper is not None:
            self._advance_in_kernel(k0, k1)
            return
        step = self.algorithm.step
        observers = self.step_observers
        fmi3 = self.fmi3_units
        signals = self.signal_values(k0, k1)
        bus, slots = self.plan.real_bus, self.plan.signal_positions
        for k in range(k0, k1):
            if signals is not None:
                bus[slots] = signals[k - k0]
            step(k)
            self.k = k + 1
            for obs in observers:
                obs.observe(k + 1)
            if fmi3:
                for unit in fmi3:
                    if unit.terminate_requested:
                        raise Failure(unit, "fmi3DoStep", "terminated", float(self.times[k]))

    def _advance_in_kernel(self, k0: int, k1: int) -> None:
        """What :meth:`advance` does in Python, in one call of the kernel; a failure is
        reported as the Python path reports it (the FMU's log message is in its log book)."""
        rec = self.recorder
        for c0 in range(k0, k1, KERNEL_CHUNK):
            c1 = min(c0 + KERNEL_CHUNK, k1)
            out = self.stepper.run(self.times.chunk(c0, c1), rec.flat, c0, c1, rec.rows,
                                   sources=self.signal_values(c0, c1))
            self.k = c0 + out.steps_done
            rec.rows += out.rows_done
            if not out.ok:
                break
        else:
            return
        if out.function == "output check":
            self.k += 1
            self.finite.observe(self.k)      # records the offending row and raises
            raise Failure(self.plan.ordered_units[0], "output check", "a non-finite value",
                          float(self.times[self.k]), f"Real bus position {out.index}")
        unit = self.algorithm.units[out.fmu]
        if out.terminated:
            raise Failure(unit, "fmi3DoStep", "terminated", out.time)
        raise status_failure(unit, out.function, out.status, out.time)


# ---------------------------------------------------------------------------------------------
# the simulator


class Simulator:
    """The FMUs of a system, extracted and instantiated once, ready to run repeatedly.

    Use as a context manager so that instances are always freed::

        with Simulator(description) as sim:
            result = sim.run()
            other = sim.run(parameters={"m.mu": 1.5})

    ``logging_on`` passes loggingOn to the FMUs (their debug categories), ``echo_log`` prints
    every FMU message as it arrives, ``trace`` (a callable taking a line, e.g. ``print``) logs
    every FMI call with its arguments and status (slower: the traced path). Each result's
    ``messages`` lists the FMU messages at or above ``message_level`` (an FMI status; default
    Warning), one per kind with its count. ``kernel``: step in the compiled kernel
    (:mod:`vsphs.engine.kernel`) where the system allows it; None = if it is built (else in
    Python, with a warning), True = required (KernelError if missing), False = never (the
    Python reference loop). Traced runs always step in Python."""

    def __init__(self, desc: SystemDescription, *, logging_on: bool = False,
                 echo_log: bool = False, trace: Callable[[str], None] | None = None,
                 message_level: int = WARNING, kernel: bool | None = None):
        self.description = desc
        self.message_level = message_level
        self.kernel_library = None
        self.stepped_in: str | None = None   # "kernel" or "python": how the last run stepped
        if kernel or kernel is None:
            try:
                self.kernel_library = load_library()
            except KernelError as exc:
                if kernel:
                    raise
                if not isinstance(exc, KernelDisabled):
                    import warnings
                    warnings.warn(f"{exc}; stepping in Python instead", RuntimeWarning,
                                  stacklevel=2)
        self._dirs: dict[Path, str] = {}
        self._own_dirs: list[str] = []    # extracted outside the cache: removed on close
        self.units: dict[str, FmuUnit] = {}
        try:
            for spec in desc.fmus.values():
                if spec.path not in self._dirs:
                    folder = extracted(spec.path)
                    if folder is None:
                        folder = fmpy.extract(spec.path)
                        self._own_dirs.append(folder)
                    self._dirs[spec.path] = folder
                unit = FmuUnit(spec, self._dirs[spec.path], logging_on=logging_on,
                               echo_log=echo_log, trace=trace)
                self.units[spec.name] = unit
                unit.instantiate()
            self.plan = Plan(desc, self.units)
        except Failure as f:
            self.close()
            raise SimulationError(f.unit.name, desc.start_time, f.status, f.function,
                                  f.detail) from None
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> "Simulator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        for unit in self.units.values():
            unit.free()
        self.units = {}
        for d in self._own_dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._own_dirs = []
        self._dirs = {}

    def __del__(self) -> None:  # last resort; close() is the way
        try:
            self.close()
        except Exception:
            pass

    def log_summary(self, min_status: int | None = None) -> list[dict[str, Any]]:
        """The FMU messages of the last run at or above ``min_status`` (default: the
        simulator's message_level), one per kind."""
        level = self.message_level if min_status is None else min_status
        return [e for u in self.units.values() for e in u.log.summary(level)]

    # --- running
    def run(self, *, parameters: Mapping[str, Any] | None = None, coupling: str | None = None,
            progress: bool | None = None, csv: str | Path | None = None,
            check_finite: bool = True, kernel: bool | None = None) -> Result:
        """One run from start_time to stop_time.

        ``parameters`` ({"m.mu": 1.5}) override the system's for this run only;
        ``coupling`` overrides the system's; ``progress`` None = a bar on long runs in a
        terminal; ``csv`` writes the result (also a partial one on failure); ``check_finite``
        stops the run when a real variable read from an FMU is NaN or infinite; ``kernel``
        None = the Simulator's choice, False = the Python loop for this run, True = the
        compiled kernel (KernelError when the Simulator has none or the system cannot use it).
        Raises SimulationError, whose ``result`` holds the rows recorded before the failure."""
        desc = self.description
        if kernel and self.kernel_library is None:
            raise KernelError("this Simulator steps in Python: the compiled kernel was not"
                              " loaded")
        coupling = (coupling or desc.coupling).lower()
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling must be one of {', '.join(COUPLINGS)}, not {coupling!r}")
        explicit, values = self._parameters(parameters or {})
        ex = Execution(desc, self.units, self.plan, coupling, progress=progress,
                       check_finite=check_finite,
                       kernel=None if kernel is False else self.kernel_library)
        if kernel and (why := ex.kernel_obstacle()) is not None:
            raise KernelError(f"this run cannot step in the compiled kernel: {why}")
        result = self.new_result(ex, coupling, values)
        wall = _time.perf_counter()
        log_callbacks(None)  # reclaim fmpy's logger proxy for this run
        try:
            self._reset_units()
            ex.initialize(explicit)
            self.stepped_in = "kernel" if ex.stepper is not None else "python"
            try:
                ex.run()
            except Failure as f:
                if f.status not in ("discard", "terminated") or not f.function.endswith("DoStep"):
                    raise
                self._stop_cleanly(ex, f, result)
            else:
                for unit in self.units.values():
                    unit.terminate(desc.stop_time)
        except Failure as f:
            err = self._fail(f, ex, result, wall)
            if err.result is not None:
                self.finish_result(err.result)
            if csv is not None:
                err.result.write(csv)
            raise err from None
        result.data = ex.recorder.result_data()
        result.wall_time = _time.perf_counter() - wall
        result.messages = self.log_summary()
        self.finish_result(result)
        if csv is not None:
            result.write(csv)
        return result

    def finish_result(self, result: Result) -> None:
        """Called with the recorded data in place, before the result is written: a layer above
        adds its findings (``result.warnings``) in a subclass."""

    def new_result(self, ex: Execution, coupling: str, values: dict[str, dict[str, Value]]
                   ) -> Result:
        """The result's metadata (a study layer adds its own in a subclass)."""
        desc = self.description
        units, descriptions, display = {}, {}, {}
        for q in desc.record:
            var = desc.variable(q)
            units[q], shown = variable_units(desc.fmus[q.split(".", 1)[0]].model, var)
            descriptions[q] = var.description or ""
            if shown:
                display[q] = shown
        return Result(scenario=desc.name, data=ex.recorder.data, description=desc.description,
                      coupling=coupling, step=desc.step, start_time=desc.start_time,
                      stop_time=desc.stop_time, parameters=values,
                      record_every=desc.record_every, units=units, descriptions=descriptions,
                      display_units=display)

    def _reset_units(self) -> None:
        t0 = self.description.start_time
        for unit in self.units.values():
            unit.log.clear()
            if unit.state == "fatal" or unit.slave is None:
                unit.free()
                try:
                    unit.instantiate()
                except Failure as f:
                    f.time = t0
                    raise
            elif unit.used:
                unit.reset(t0)
            unit.used = True
            unit.bind()

    def _stop_cleanly(self, ex: Execution, f: Failure, result: Result) -> None:
        """A discarded step (or an FMI 3.0 FMU's request to terminate): read every FMU's
        outputs once more and record them as the last row, at the discarding FMU's last
        successful time; then terminate every FMU."""
        unit = f.unit
        k = ex.k
        t_k, t_next = float(ex.times[k]), float(ex.times[min(k + 1, len(ex.times) - 1)])
        if f.status == "terminated":
            last = t_k           # the step completed; k was advanced past it
        else:
            last = unit.last_successful_time(t_next, t_k)
        if last > t_k:
            for u in self.units.values():
                for fn, name, args in u.get_calls:
                    fn(u.c, *args)       # best effort: a refusal keeps the previous values
            ex.recorder.force(k + 1, last)
        else:
            ex.recorder.force(k, t_k)
        for u in self.units.values():
            try:
                u.terminate(last)
            except Failure:
                u.state = "error"
        result.completed = False
        result.stopped_at = last
        msg = unit.log.last(1)
        if f.status == "terminated":
            result.status = "terminated"
            result.error = (f"FMU '{unit.name}' asked to terminate the simulation at"
                            f" t = {last:.9g} s" + (f": {msg}" if msg else ""))
        else:
            result.status = "discarded"
            result.error = (f"FMU '{unit.name}': {f.function} returned discard at"
                            f" t = {f.time:.9g} s; the run stopped at its last successful time"
                            f" t = {last:.9g} s" + (f": {msg}" if msg else ""))

    def _fail(self, f: Failure, ex: Execution, result: Result, wall: float) -> SimulationError:
        unit = f.unit
        if unit.state != "fatal":
            unit.state = "error"
        log = f.detail or unit.log.last(min_status=1)
        result.data = ex.recorder.result_data()
        result.completed = False
        result.status = "failed"
        result.wall_time = _time.perf_counter() - wall
        result.messages = self.log_summary()
        err = SimulationError(unit.name, f.time, f.status, f.function, log, result)
        result.error = str(err)
        return err

    def _parameters(self, overrides: Mapping[str, Any]
                    ) -> tuple[dict[str, dict[str, Value]], dict[str, dict[str, Value]]]:
        """(the values to set per FMU: the system's, then ``overrides``; every parameter's
        value for this run, for the result's metadata)."""
        desc = self.description
        explicit = {name: dict(spec.parameters) for name, spec in desc.fmus.items()}
        where = desc.path or desc.name
        for qualified, value in overrides.items():
            if not isinstance(qualified, str) or "." not in qualified:
                raise DescriptionError(f"{where}: run parameter {qualified!r}: expected"
                                       " \"fmu.variable\"")
            fmu, name = qualified.split(".", 1)
            spec = desc.fmus.get(fmu)
            var = spec.variables.get(name) if spec else None
            if var is None or var.causality not in ("parameter", "input"):
                raise DescriptionError(f"{where}: run parameter {qualified}: expected a"
                                       " parameter or input of one of the system's FMUs")
            try:
                explicit[fmu][name] = check_value(var, value)
            except ValueError as exc:
                raise DescriptionError(f"{where}: run parameter {qualified}: {exc}") from None
        values: dict[str, dict[str, Value]] = {}
        for name, spec in desc.fmus.items():
            full: dict[str, Value] = {}
            for var in spec.model.modelVariables:
                if var.causality == "parameter" and var.start is not None and is_supported(var):
                    full[var.name] = spec.start_value(var.name)
            full.update(explicit[name])
            values[name] = full
        return explicit, values
