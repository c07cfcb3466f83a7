"""The actuator's limits, checked for the user: a reference that leaves the vane's stroke
(``phi_min`` .. ``phi_max``) is reported when the scenario is loaded; a run whose vane reached an
end stop or whose pressure reached the relief valve's setting is reported when it ends. Each
finding is one line with the time of its first occurrence, a dict ``{"kind", "time",
"message"}`` kept in ``Scenario.limit_warnings`` and ``Result.warnings`` (and so in ``--json``
and ``.meta.json``).

The plant is any FMU instance with the parameters ``phi_min``, ``phi_max`` and ``p_relief``; the
reference is the first signal of ``[metrics] error``. The load-time check runs the reference's
FMU alone (only when it has no connected inputs) on the scenario's communication points, at
most :data:`LOAD_CHECK_POINTS` of them evenly spaced; the run-end check reads every recorded
row of ``angle``, ``p1`` and ``p2``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["LOAD_CHECK_POINTS", "reference_warnings", "run_warnings"]

LOAD_CHECK_POINTS = 2000
_PLANT_PARAMETERS = ("phi_min", "phi_max", "p_relief")


def _value(spec: Any, name: str) -> float:
    v = spec.parameters.get(name)
    return float(v if v is not None else spec.variables[name].start)


def _plants(fmus: dict[str, Any]) -> list[Any]:
    return [s for s in fmus.values() if all(p in s.variables for p in _PLANT_PARAMETERS)]


def _deg(x: float) -> str:
    return f"{math.degrees(x):.4g} deg"


def reference_warnings(scenario: Any) -> list[dict[str, Any]]:
    """Where the reference leaves a plant's stroke (load time)."""
    metrics = getattr(scenario, "metrics", None)
    if metrics is None or not metrics.error:
        return []
    plants = _plants(scenario.fmus)
    ref_name = metrics.error[0]
    ref_fmu, ref_var = ref_name.split(".", 1)
    spec = scenario.fmus.get(ref_fmu)
    if not plants or spec is None or spec in plants:
        return []
    if any(c.dst_fmu == ref_fmu for c in scenario.connections):
        return []
    if ref_var not in spec.variables or spec.variables[ref_var].causality != "output":
        return []
    from fmpy import simulate_fmu
    n = scenario.n_steps
    every = max(1, math.ceil(n / LOAD_CHECK_POINTS))
    interval = every * scenario.step
    try:
        res = simulate_fmu(str(spec.path), start_time=scenario.start_time,
                           stop_time=scenario.start_time + (n // every) * interval,
                           step_size=interval, output_interval=interval,
                           start_values=dict(spec.parameters), output=[ref_var],
                           fmi_type="CoSimulation")
    except Exception:   # an FMU without a binary for this platform: the run itself will say so
        return []
    t, x = res["time"], res[ref_var]
    out = []
    for plant in plants:
        lo, hi = _value(plant, "phi_min"), _value(plant, "phi_max")
        outside = np.flatnonzero((x < lo) | (x > hi))
        if len(outside):
            i = int(outside[0])
            out.append({"kind": "stroke", "time": float(t[i]), "message":
                        f"{ref_name} leaves the stroke of {plant.name} ({_deg(lo)} .. {_deg(hi)},"
                        f" phi_min .. phi_max) first at t = {t[i]:.6g} s ({_deg(x[i])}; range"
                        f" {_deg(float(x.min()))} .. {_deg(float(x.max()))}; degrees typed as"
                        " radians? write \"20 deg\")"})
    return out


def run_warnings(result: Any, scenario: Any) -> list[dict[str, Any]]:
    """End-stop contacts and relief-valve openings of a finished run (from its rows)."""
    data = result.data
    out = []
    if data is None or not len(data):
        return out
    t = data["time"]
    names = data.dtype.names
    for plant in _plants(scenario.fmus):
        values = result.parameters.get(plant.name, {})

        def par(name: str) -> float:
            v = values.get(name)
            return float(v) if v is not None else _value(plant, name)
        angle = f"{plant.name}.angle"
        if angle in names:
            lo, hi = par("phi_min"), par("phi_max")
            for side, hit in (("lower", data[angle] <= lo), ("upper", data[angle] >= hi)):
                idx = np.flatnonzero(hit)
                if len(idx):
                    i = int(idx[0])
                    out.append({"kind": "end_stop", "time": float(t[i]), "message":
                                f"{plant.name} reached its {side} end stop"
                                f" ({'phi_min' if side == 'lower' else 'phi_max'} ="
                                f" {_deg(lo if side == 'lower' else hi)}) first at"
                                f" t = {t[i]:.6g} s, {len(idx)} of {len(t)} rows in contact"})
        p_relief = par("p_relief")
        for p in ("p1", "p2"):
            col = f"{plant.name}.{p}"
            if col in names:
                idx = np.flatnonzero(data[col] >= p_relief)
                if len(idx):
                    i = int(idx[0])
                    out.append({"kind": "relief", "time": float(t[i]), "message":
                                f"{col} reached the relief valve's setting (p_relief ="
                                f" {p_relief / 1e5:.4g} bar) first at t = {t[i]:.6g} s,"
                                f" {len(idx)} of {len(t)} rows; peak {data[col].max() / 1e5:.4g}"
                                " bar"})
    return sorted(out, key=lambda w: w["time"])
