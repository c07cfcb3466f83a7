"""A generic FMI co-simulation engine (FMI 2.0 and 3.0 co-simulation FMUs through fmpy).

It imports nothing else of vsphs. The front door is :func:`simulate` (and :func:`build_system`),
keyword names as in FMPy's ``simulate_fmu``::

    from vsphs.engine import simulate
    res = simulate({"m": "VanDerPol.fmu"}, stop_time=1, step=0.01)

Its concepts follow OSP libcosim's split:

- :mod:`.description`  the system: FMUs, parameter values, connections, order, events, record,
  step (:class:`SystemDescription`, :class:`FmuSpec`), value checks against the
  modelDescription (type, finite, min/max, enumeration items)
- :mod:`.ordering`     the Gauss-Seidel stepping order implied by the connections
- :mod:`.fmu`          the FMU unit: loading via fmpy, raw fast calls and a traced path, a log
  book of the FMU's messages
- :mod:`.algorithms`   :class:`GaussSeidel` and :class:`Jacobi`, with ``initialize()`` and
  ``step(k)``
- :mod:`.observers`    recorder, non-finite check, progress bar
- :mod:`.manipulators` timed events
- :mod:`.execution`    :class:`Execution` (one run wired together) and :class:`Simulator`
  (extract once, run repeatedly), :class:`SimulationError`
- :mod:`.systemfile`   the generic keys of a system (scenario) file, read and checked
- :mod:`.builder`      :func:`build_system` and :func:`simulate`
- :mod:`.results`      :class:`Result` and its CSV + metadata files
"""

from .algorithms import ALGORITHMS, Algorithm, GaussSeidel, Jacobi
from .description import (Connection, DescriptionError, Event, FmuSpec, SystemDescription,
                          Value, check_value)
from .builder import build_system, simulate
from .execution import COUPLINGS, Execution, Plan, SimulationError, Simulator, communication_points
from .fmu import FmuUnit, LogBook, log_callbacks
from .manipulators import TimedEvents
from .observers import FiniteCheck, ProgressBar, Recorder
from .ordering import implied_order, order_constraints

__all__ = ["ALGORITHMS", "Algorithm", "COUPLINGS", "Connection", "DescriptionError", "Event",
           "Execution", "FiniteCheck", "FmuSpec", "FmuUnit", "GaussSeidel", "Jacobi", "LogBook",
           "Plan", "ProgressBar", "Recorder", "SimulationError", "Simulator",
           "SystemDescription", "TimedEvents", "Value", "build_system", "check_value",
           "communication_points",
           "implied_order", "log_callbacks", "order_constraints", "simulate"]
