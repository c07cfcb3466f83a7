"""The engine's front door: a system built from Python values, and :func:`simulate`.

:func:`build_system` takes the FMUs, connections and start values as Python values, derives
what follows from them (the number of steps, the stepping order, each FMU's variables) and
checks everything a system file is checked for (:mod:`vsphs.engine.systemfile`): the same
rules, the same one-line messages, naming the system and the argument. :func:`simulate` builds
(or takes) a system and runs it once. The keyword names follow FMPy's ``simulate_fmu`` where
the meaning is the same (``start_time``, ``stop_time``, ``start_values``, ``output``,
``debug_logging``, ``fmi_call_logger``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from .description import DescriptionError, SystemDescription, Value
from .execution import Simulator
from .results import Result
from .systemfile import Reader, check_memory, check_signal, read_system

__all__ = ["build_system", "simulate"]


def build_system(fmus: Mapping[str, str | Path], *, stop_time: float | None = None,
                 step: float | None = None, start_time: float = 0.0,
                 connections: Iterable[tuple[str, str]] = (),
                 start_values: Mapping[str, Value] | None = None,
                 output: Iterable[str] | None = None, coupling: str = "gauss-seidel",
                 order: Iterable[str] | None = None,
                 events: Iterable[tuple[float, str, Value]] = (),
                 record_every: int = 1, substeps: Mapping[str, int] | None = None,
                 name: str = "system", description: str = "",
                 input: Any = None, inputs: Mapping[str, Any] | None = None
                 ) -> SystemDescription:
    """A checked system description from Python values.

    Parameters
    ----------
    fmus : mapping of str to path
        Instance name -> FMU file (FMI 2.0 or 3.0 with co-simulation), e.g.
        ``{"m": "VanDerPol.fmu"}``. Relative paths are relative to the working directory.
    stop_time : float, optional
        End of the run in s. Default: the DefaultExperiment stopTime of the FMUs when they all
        give the same one.
    step : float, optional
        The macro (communication) step h in s; ``stop_time - start_time`` must be a whole
        multiple of it. Default: the first FMU's DefaultExperiment stepSize.
    start_time : float, default 0.0
        Start of the run in s.
    connections : iterable of (str, str)
        ``("fmu.output", "fmu.input")`` pairs; outputs and inputs of one kind (real, integer,
        boolean) and, for reals, of the same unit.
    start_values : mapping of str to value, optional
        ``{"fmu.variable": value}`` for parameters and input start values, checked against
        the variable's type, declared range and enumeration items.
    output : iterable of str, optional
        The ``"fmu.variable"`` columns of the result after time. Default: every output of
        every FMU.
    coupling : {"gauss-seidel", "jacobi"}
        How the FMUs exchange values within a macro step.
    order : iterable of str, optional
        The Gauss-Seidel stepping order. Default: implied by the connections' variabilities
        (:mod:`vsphs.engine.ordering`).
    events : iterable of (float, str, value)
        ``(time, "fmu.variable", value)``: set an unconnected input or a tunable parameter at
        the first communication point at or after ``time``.
    record_every : int, default 1
        Keep every n-th communication point in the result (and always the last).
    substeps : mapping of str to int, optional
        Instance name -> n: that FMU makes n equal steps per macro step.
    name, description : str
        The system's name (in messages and results) and a line about it.
    input : numpy structured array, optional
        FMPy's ``input=``: a ``time`` column and one column per driven input, named
        "fmu.variable", interpolated linearly by FMPy's rules (:mod:`vsphs.engine.signals`).
    inputs : mapping of str to source or sequence of sources, optional
        ``{"fmu.variable": Sine(frequency=0.5, gain=5.0)}``: analytic or tabulated sources
        (:mod:`vsphs.engine.signals`), several on one input summed (with ``input``'s too).

    Returns
    -------
    SystemDescription

    Raises
    ------
    DescriptionError
        One line naming the system, the argument and what was expected.
    """
    where = f"system {name!r}"
    r = Reader(where)
    if not isinstance(fmus, Mapping) or not fmus:
        raise r.fail("fmus", f"expected a mapping of instance name -> FMU file, got {fmus!r}")
    values = dict(start_values or {})
    steps = dict(substeps or {})
    table: dict[str, dict[str, Any]] = {}
    for inst, path in fmus.items():
        if not isinstance(path, (str, Path)):
            raise r.fail(f"fmus.{inst}", f"expected a path to an .fmu file, got {path!r}")
        table[inst] = {"fmu": str(Path(path).resolve())}
        if inst in steps:
            table[inst]["substeps"] = steps.pop(inst)
    if steps:
        raise r.fail("substeps", f"unknown FMU {next(iter(steps))!r}; expected names from"
                     f" {', '.join(fmus)}")
    data: dict[str, Any] = {"name": name, "description": description, "start_time": start_time,
                            "coupling": coupling, "fmus": table,
                            "connections": [list(c) if isinstance(c, (tuple, list)) else c
                                            for c in connections],
                            "events": [_event(r, i, e) for i, e in enumerate(events)],
                            "record": {"every": record_every}}
    if step is not None:
        data["step"] = step
    if order is not None:
        data["order"] = list(order)
    if output is not None:
        data["record"]["variables"] = list(output)
    data["stop_time"] = stop_time if stop_time is not None else _default_stop_time(r, table)
    kw = read_system(r, data, Path.cwd(), overrides=values)
    kw["signals"] = _signals(r, kw, input, inputs)
    desc = SystemDescription(**kw)
    check_memory(r, desc)
    return desc


def _signals(r: Reader, kw: Mapping[str, Any], table: Any, sources: Mapping[str, Any] | None
             ) -> list[Any]:
    """InputSignals from FMPy's ``input=`` array and a mapping of sources, checked as
    [[inputs]] are."""
    import numpy as np
    from .signals import InputSignal, Source, Table
    by_var: dict[str, list[Source]] = {}
    if table is not None:
        names = getattr(getattr(table, "dtype", None), "names", None)
        if not names or names[0] != "time" or len(names) < 2:
            raise r.fail("input", "expected a structured array with a time column first and"
                         " one column per input, as FMPy's input=")
        t = np.asarray(table["time"], dtype=np.float64)
        if np.any(np.diff(t) < 0) or not np.all(np.isfinite(t)):
            raise r.fail("input", "time must be finite and non-decreasing")
        for name in names[1:]:
            v = np.asarray(table[name], dtype=np.float64)
            if not np.all(np.isfinite(v)):
                raise r.fail(f"input.{name}", "holds a value that is not a finite number")
            # as FMPy: discrete and tunable inputs are held, continuous ones interpolated
            fmu, _, var = name.partition(".")
            spec = kw["fmus"].get(fmu)
            held = spec is not None and var in spec.variables and \
                spec.variables[var].variability in ("discrete", "tunable")
            by_var.setdefault(name, []).append(Table(time=tuple(t.tolist()),
                                                     data=tuple(v.tolist()), origin="input",
                                                     interpolation="hold" if held else "linear"))
    for name, given in (sources or {}).items():
        items = [given] if isinstance(given, Source) else list(given)
        if not items or not all(isinstance(x, Source) for x in items):
            raise r.fail(f"inputs.{name}", "expected a source (vsphs.engine.signals: Step,"
                         f" Ramp, Sine, Chirp, Noise, Table) or a list of them, got {given!r}")
        by_var.setdefault(name, []).extend(items)
    for name in by_var:
        check_signal(r, name, kw["fmus"], kw["connections"], kw["events"], f"inputs.{name}")
    return [InputSignal(q, tuple(s)) for q, s in by_var.items()]


def _event(r: Reader, i: int, event: Any) -> dict[str, Any]:
    if not (isinstance(event, (tuple, list)) and len(event) == 3):
        raise r.fail(f"events[{i}]", f"expected (time, \"fmu.variable\", value), got {event!r}")
    time, variable, value = event
    return {"time": time, "set": {variable: value}}


def _default_stop_time(r: Reader, table: Mapping[str, Mapping[str, Any]]) -> float:
    from fmpy import read_model_description
    stops = set()
    for inst, spec in table.items():
        try:
            de = read_model_description(spec["fmu"]).defaultExperiment
        except Exception:   # the reader names an unreadable FMU, with its path
            return 0.0
        stops.add(float(de.stopTime) if de is not None and de.stopTime else None)
    if len(stops) == 1 and None not in stops:
        return stops.pop()
    raise r.fail("stop_time", "missing; expected the end of the run in s (the FMUs give no"
                 " common DefaultExperiment stopTime)")


def simulate(system: SystemDescription | Mapping[str, str | Path], *,
             stop_time: float | None = None, step: float | None = None,
             start_time: float = 0.0, connections: Iterable[tuple[str, str]] = (),
             start_values: Mapping[str, Value] | None = None,
             output: Iterable[str] | None = None, coupling: str | None = None,
             debug_logging: bool = False,
             fmi_call_logger: Callable[[str], None] | None = None,
             input: Any = None, inputs: Mapping[str, Any] | None = None,
             progress: bool | None = False, kernel: bool | None = None,
             **build_options: Any) -> Result:
    """Run a system once: FMI 2.0 or 3.0 co-simulation FMUs, alone or connected.

    Parameters
    ----------
    system : SystemDescription or mapping of str to path
        A system description (from :func:`build_system` or a scenario file), or the FMUs
        (instance name -> FMU file) of a system to build with the keyword arguments below,
        which are :func:`build_system`'s (``order``, ``events``, ``record_every``,
        ``substeps``, ``name`` and ``description`` pass through ``build_options``).
    stop_time, step, start_time, connections, start_values, output, input, inputs
        As for :func:`build_system` (``input`` is FMPy's ``input=``); only with a mapping of
        FMUs (a built system carries its own ``signals``).
    coupling : {"gauss-seidel", "jacobi"}, optional
        Default: the system's (Gauss-Seidel for a built one).
    debug_logging : bool, default False
        Pass loggingOn to the FMUs (their debug categories).
    fmi_call_logger : callable, optional
        Called with one line per FMI call, its arguments and status (e.g. ``print``); the run
        then steps in Python.
    progress : bool or None, default False
        A progress bar; None = on long runs in a terminal.
    kernel : bool or None
        Step in the compiled kernel: None = when it is built, True = required, False = never.

    Returns
    -------
    Result
        ``time``, the recorded columns (``result["m.x"]``), ``status`` and ``messages``.

    Raises
    ------
    DescriptionError
        Bad input (one line naming what and what was expected).
    SimulationError
        An FMU failed; its ``result`` holds the rows recorded before.

    Examples
    --------
    >>> simulate({"m": "VanDerPol.fmu"}, stop_time=1, step=0.01)        # doctest: +SKIP
    >>> simulate({"a": "Feedthrough.fmu", "b": "Feedthrough.fmu"},       # doctest: +SKIP
    ...          connections=[("a.Float64_continuous_output", "b.Float64_continuous_input")],
    ...          start_values={"a.Float64_continuous_input": 2.0}, stop_time=1, step=0.1,
    ...          coupling="jacobi")
    """
    if isinstance(system, SystemDescription):
        given = {k: v for k, v in dict(stop_time=stop_time, step=step, connections=connections,
                                       start_values=start_values, output=output,
                                       inputs=inputs).items()
                 if v is not None and not (isinstance(v, tuple) and not v)}
        if input is not None:
            given["input"] = input
        if start_time != 0.0:
            given["start_time"] = start_time
        given.update(build_options)
        if given:
            raise DescriptionError(f"system {system.name!r}: {', '.join(given)}: given with a"
                                   " built system description; expected them only with a"
                                   " mapping of FMUs (or build the system with them)")
        desc = system
    else:
        desc = build_system(system, stop_time=stop_time, step=step, start_time=start_time,
                            connections=connections, start_values=start_values,
                            output=output, coupling=coupling or "gauss-seidel",
                            input=input, inputs=inputs, **build_options)
    with Simulator(desc, logging_on=debug_logging, trace=fmi_call_logger,
                   kernel=kernel) as sim:
        return sim.run(coupling=coupling, progress=progress)
