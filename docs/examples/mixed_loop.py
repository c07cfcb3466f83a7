"""Mixed closed loop: the plant as a Model Exchange FMU whose states are integrated here (scipy's
LSODA), against the controller and the reference as co-simulation FMUs, all FMI 2.0 through
fmpy.  Gauss-Seidel (docs/engine.md): at t_k read the measured angle, step the controller,
hold its command over [t_k, t_k + h] while the host integrates the plant's derivatives.

    python docs/examples/mixed_loop.py [build-folder] [stop-time]

The host restarts its solver at every communication point (the command jumps there) and stops
at a sign change of any of the plant's event indicators (valve openings, end stops), so that no
solver step straddles a kink of the right-hand side.
"""
from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from scipy.integrate import solve_ivp


def _open(path: Path, model_exchange: bool):
    md = read_model_description(str(path))
    iface = md.modelExchange if model_exchange else md.coSimulation
    cls = FMU2Model if model_exchange else FMU2Slave
    fmu = cls(guid=md.guid, unzipDirectory=extract(str(path)),
              modelIdentifier=iface.modelIdentifier, instanceName=path.stem)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, md, {v.name: v.valueReference for v in md.modelVariables}


class MePlant:
    """The plant FMU in Model Exchange, integrated by scipy between communication points."""

    def __init__(self, path: Path, rtol: float = 1e-8, **params: float):
        self.fmu, md, self.vr = _open(path, model_exchange=True)
        for name, value in params.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        self.x = self._read(self.fmu.getContinuousStates, self.nx)
        nominal = self._read(self.fmu.getNominalsOfContinuousStates, self.nx)
        self.rtol, self.atol = rtol, rtol * nominal  # as fmpy's CVode does

    @staticmethod
    def _read(fn, n: int) -> np.ndarray:
        buf = (ctypes.c_double * n)()
        fn(buf, n)
        return np.array(buf)

    def _at(self, t: float, x: np.ndarray) -> None:
        self.fmu.setTime(t)
        self.fmu.setContinuousStates((ctypes.c_double * self.nx)(*x), self.nx)

    def _f(self, t: float, x: np.ndarray) -> np.ndarray:
        self._at(t, x)
        return self._read(self.fmu.getDerivatives, self.nx)

    def _z(self, t: float, x: np.ndarray, i: int) -> float:
        self._at(t, x)
        return self._read(self.fmu.getEventIndicators, self.nz)[i]

    def advance(self, t0: float, t1: float, pump_speed_cmd: float) -> None:
        self.fmu.setReal([self.vr["pump_speed_cmd"]], [pump_speed_cmd])
        events = [lambda t, x, i=i: self._z(t, x, i) for i in range(self.nz)]
        t = t0
        while t < t1:  # restart at each state event
            sol = solve_ivp(self._f, (t, t1), self.x, method="LSODA", rtol=self.rtol,
                            atol=self.atol, events=events)
            if not sol.success:
                raise RuntimeError(f"plant integration failed at t = {sol.t[-1]}: {sol.message}")
            t_hit = [te[0] for te in sol.t_events if len(te) and te[0] > t]
            self.x = sol.y[:, -1]
            t = min(t_hit) if sol.status == 1 and t_hit else t1
            if sol.status == 1 and t_hit:
                self.x = next(ye[0] for te, ye in zip(sol.t_events, sol.y_events) if len(te) and te[0] == t)
                self.fmu.enterEventMode()
                self._at(t, self.x)
                self.fmu.newDiscreteStates()
                self.fmu.enterContinuousTimeMode()
        self._at(t1, self.x)

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])


def run(build: Path, stop_time: float, h: float = 1e-3, **plant_params: float) -> np.ndarray:
    plant = MePlant(build / "vsphs_plant.fmu", **plant_params)
    (ref, _, rv), (ctrl, _, cv) = (_open(build / f"vsphs_{n}.fmu", False) for n in ("reference", "controller"))
    for fmu in (ref, ctrl):
        fmu.exitInitializationMode()
    rows = []
    for k in range(int(round(stop_time / h))):
        t = k * h
        x1d, dx1d = ref.getReal([rv["angle_ref"], rv["angle_ref_der"]])
        ctrl.setReal([cv["angle_meas"], cv["angle_ref"], cv["angle_ref_der"]],
                     [plant.get("angle_meas")[0], x1d, dx1d])
        ctrl.doStep(t, h)
        u = ctrl.getReal([cv["pump_speed_cmd"]])[0]
        plant.advance(t, t + h, u)
        ref.doStep(t, h)
        rows.append((t + h, x1d, u, *plant.get("angle", "p1", "p2")))
    return np.array(rows, dtype=[("time", float), ("angle_ref", float), ("pump_speed_cmd", float),
                                 ("angle", float), ("p1", float), ("p2", float)])


if __name__ == "__main__":
    build = Path(sys.argv[1] if len(sys.argv) > 1 else "build")
    r = run(build, float(sys.argv[2]) if len(sys.argv) > 2 else 2.0)
    e = np.rad2deg(r["angle_ref"] - r["angle"])
    print(f"t = {r['time'][-1]:g} s: angle {np.rad2deg(r['angle'][-1]):.4f} deg, "
          f"max |x1d - phi| {np.abs(e).max():.4f} deg")
