"""The controller's observer/filter discretization: docs/controller.md's forward Euler kept bit
for bit, the default stable at the friction's steepest point (eigenvalues of the real code's
linearized one-sample map), no chatter on case 1, and every shipped scenario running with every
controller through a strict importer that treats any status but fmi2OK as failure."""
from __future__ import annotations

import gzip
import math
import subprocess
from ctypes import CDLL, POINTER, c_double, c_int

import numpy as np
import pytest
from fmpy.util import read_csv

from fmi_harness import REPO
from fmi_raw import OK, Raw, vr_array
from test_c_cores import FLAGS, fmi2_headers
from vsphs.study.master import System
from vsphs.ci.references import decimate
from vsphs.study.paper import CONTROLLERS, controller_mode
from vsphs.study.scenario import load_scenario
from vsphs.study.enumerations import ObserverDiscretization

SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
SPEC_EULER = REPO / "tests" / "references_spec_euler"
# docs/controller.md's reference algorithm and the first revision's plant: what the old references used
SPEC_SETTINGS = {"controller.discretization": ObserverDiscretization.REFERENCE_EULER, "controller.observer_substeps": 1,
                 "controller.tau1": 2e-3, "controller.tau2": 2e-3, "plant.C_e": 0.0}


# ---------------------------------------------------------------------------------------------
# the reference Euler, bit for bit


@pytest.mark.slow
@pytest.mark.parametrize("case", ["case1_slow", "case2_fast"])
def test_spec_euler_reproduces_the_old_references_bit_for_bit(fmu_dir, case, tmp_path):
    """discretization = 1 with the reference filters and C_e = 0 gives exactly the numbers of
    tests/references_spec_euler (every 100th point): the reference algorithm
    stays reproducible, not merely close."""
    sc = load_scenario(REPO / "scenarios" / f"{case}.toml", fmu_dir=fmu_dir)
    with System(sc) as system:
        for ctrl in CONTROLLERS:
            csv = tmp_path / f"{ctrl}.csv"
            csv.write_bytes(gzip.decompress((SPEC_EULER / case / f"{ctrl}.csv.gz").read_bytes()))
            old = read_csv(str(csv))
            res = system.run(parameters={**SPEC_SETTINGS, "controller.mode": controller_mode(ctrl)},
                             progress=False)
            new = decimate(res, every=100)
            assert len(new) == len(old), (ctrl, len(new), len(old))
            for name in old.dtype.names:
                diff = np.flatnonzero(new[name] != old[name])
                assert diff.size == 0, (f"{case}/{ctrl} {name}: first difference at t = "
                                        f"{old['time'][diff[0]]}: {new[name][diff[0]]!r} != "
                                        f"{old[name][diff[0]]!r}")


# ---------------------------------------------------------------------------------------------
# stability of the linearized one-sample observer map


@pytest.fixture(scope="module")
def observer_map(tmp_path_factory):
    """The real controller sources with tests/c/observer_map.c as a shared library."""
    out = tmp_path_factory.mktemp("observer_map") / "observer_map.so"
    ctl = REPO / "fmu" / "controller"
    sources = [ctl / s for s in ("nominal.c", "eso.c", "dob.c", "observers.c", "dsc.c", "pid.c", "controller.c")]
    flags = [f for f in FLAGS if f != "-g"]
    subprocess.run(["gcc", *flags, "-shared", "-fPIC", f"-I{REPO / 'fmu' / 'common'}", f"-I{ctl}",
                    f"-I{fmi2_headers()}", str(REPO / "tests" / "c" / "observer_map.c"),
                    *map(str, sources), str(REPO / "fmu" / "common" / "vartable.c"),
                    str(REPO / "fmu" / "common" / "checks.c"), "-lm", "-o", str(out)], check=True)
    lib = CDLL(str(out))
    f = lib.observer_map
    f.restype = c_int
    f.argtypes = [c_int, c_int, c_double, c_double, c_double, POINTER(c_double), c_double,
                  c_double, POINTER(c_double)]

    def step(disc: int, substeps: int, v_s: float, omega: float, Ts: float, x: np.ndarray,
             y: float, u: float) -> np.ndarray:
        xi, xo = (c_double * 6)(*x), (c_double * 6)()
        assert f(disc, substeps, v_s, omega, Ts, xi, y, u, xo) == 0
        return np.array(xo[:])
    return step


def spectral_radius(step, disc: int, substeps: int = 1, v_s: float = 0.01, omega: float = 50.0,
                    Ts: float = 1e-3) -> float:
    """Largest |eigenvalue| of the Jacobian of one sample's observer map at its equilibrium with
    x2h = 0 (y = x1h = 5 deg, u = 0, every other state 0: there every derivative of docs/controller.md
    and 2.2 vanishes), by central differences.  The steps are far inside the linear range of
    each state (x2h: 1e-4*v_s against the friction's tanh(x2h/v_s)), and the map is smooth
    there, so the differences are exact to about 1e-8 relative."""
    y = math.radians(5.0)
    x0 = np.array([y, 0.0, 0.0, 0.0, 0.0, 0.0])
    d = np.array([1e-9, 1e-4 * v_s, 1e-6, 1e-4, 1e-6, 1e-6])
    jac = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = d[j]
        jac[:, j] = (step(disc, substeps, v_s, omega, Ts, x0 + e, y, 0.0)
                     - step(disc, substeps, v_s, omega, Ts, x0 - e, y, 0.0)) / (2 * d[j])
    return float(np.abs(np.linalg.eigvals(jac)).max())


def test_spec_euler_is_unstable_at_the_steepest_friction(observer_map):
    """The counter-check: the reference forward Euler at Ts = 1 ms has an eigenvalue far outside the
    unit circle at x2 = 0 (1 - Ts*(B + A_f/v_s)/J ~ -29: the command chatters there)."""
    rho = spectral_radius(observer_map, 1)
    assert rho > 1.0
    assert 25.0 < rho < 35.0, rho  # the friction's slope, 1 - 30.3 and the hydraulic coupling


@pytest.mark.parametrize("disc, substeps", [(4, 0), (3, 1)])
def test_default_observer_is_stable_at_the_steepest_friction(observer_map, disc, substeps):
    """The default discrete observer (discretization 4, automatic sub-steps) and the single
    linearly implicit step (3) have every eigenvalue of their linearization at x2 = 0 inside
    the unit circle."""
    rho = spectral_radius(observer_map, disc, substeps)
    assert rho < 1.0, rho


@pytest.mark.parametrize("v_s, omega, Ts", [
    (1e-9, 50.0, 1e-3),     # the steepest friction the range allows
    (1e3, 50.0, 1e-3),      # nearly no Coulomb slope
    (0.01, 1e4, 1e-3),      # omega*Ts = 10, far beyond forward Euler's bound 2
    (0.01, 50.0, 1.0),      # the longest sample period allowed
    (0.01, 50.0, 1e-6),     # the shortest
])
@pytest.mark.parametrize("disc, substeps", [(4, 0), (4, 1), (3, 1)])
def test_linearly_implicit_observer_is_stable_across_the_ranges(observer_map, v_s, omega, Ts,
                                                                disc, substeps):
    """The claim behind the default: no parameter set in the declared ranges makes the
    A-stable steps unstable: the linearly implicit step (amplification 1/(1 - h*lambda)) and
    ROS2, one step or the automatic number (L-stable), for every stable lambda of the
    continuous observer.  One exception to the strict bound: at v_s = 1e-9 the continuous
    observer itself has a mode near -1e-10 1/s (omega1^4 over the friction slope, 3e11 1/s,
    times the other modes; docs/controller.md, "The observer's real dynamics"), which the
    converged ROS2 (1024 sub-steps there) reproduces as |mu| = 1 - 1e-13, below what central
    differences resolve (about 1e-9): there the check is that nothing grows beyond that."""
    rho = spectral_radius(observer_map, disc, substeps, v_s=v_s, omega=omega, Ts=Ts)
    if disc == 4 and substeps == 0 and v_s == 1e-9:
        assert rho < 1.0 + 1e-9, rho
    else:
        assert rho < 1.0, rho


# ---------------------------------------------------------------------------------------------
# chatter

# The pump's motor cannot follow a command faster than its peak acceleration: a servo motor
# for a pump of this size (about 1 kW) has a peak torque of some 5-10 N*m on a rotor (with the
# pump's gears) of 1e-4 kg*m^2 or more, i.e. at most about 1e5 rad/s^2, or 100 rad/s from one
# 1 ms sample to the next.  A command jumping by more is chatter no real drive reproduces.
MAX_JUMP = 1e5 * 1e-3   # rad/s per sample


@pytest.mark.slow
@pytest.mark.parametrize("ctrl", ["deso", "seso"])
def test_default_command_does_not_chatter_on_case1(fmu_dir, ctrl):
    sc = load_scenario(REPO / "scenarios" / "case1_slow.toml", fmu_dir=fmu_dir)
    with System(sc) as system:
        u = system.run(parameters={"controller.mode": controller_mode(ctrl)},
                       progress=False)["controller.pump_speed_cmd"]
        jump = np.abs(np.diff(u)).max()
        assert jump < MAX_JUMP, jump
        # the counter-check: the reference Euler chatters beyond the bound by more than 10 times
        u_spec = system.run(parameters={**SPEC_SETTINGS, "controller.mode": controller_mode(ctrl)},
                            progress=False)["controller.pump_speed_cmd"]
        assert np.abs(np.diff(u_spec)).max() > 10 * MAX_JUMP


# ---------------------------------------------------------------------------------------------
# strict importer


class StrictUnit:
    """One FMU through raw ctypes calls; every call must return fmi2OK."""

    def __init__(self, spec, name: str):
        self.raw = Raw(spec.model_identifier, instance_name=name.encode(), logging_on=True)
        assert self.raw.c, f"{name}: fmi2Instantiate returned NULL"
        self.name, self.spec, self.c, lib = name, spec, self.raw.c, self.raw.lib
        self.do_step, self.get_real, self.set_real = lib.fmi2DoStep, lib.fmi2GetReal, lib.fmi2SetReal
        self.reals = [o for o in spec.outputs() if self.raw.vars[o].type == "Real"]
        self.out_vr = vr_array(*[self.raw.vr(o) for o in self.reals])
        self.out = (c_double * len(self.reals))()
        self.index = {o: i for i, o in enumerate(self.reals)}
        self.inputs: list[tuple[str, int]] = []   # (input name, (source unit, output index))

    def ok(self, what: str, status: int, t: float) -> None:
        if status != OK:
            msgs = [m for _s, _c, m in list(self.raw.log.messages)[-3:]]
            raise AssertionError(f"{self.name}.{what} at t = {t}: status {status}, log {msgs}")

    def set(self, name: str, value, t: float) -> None:
        v = self.raw.vars[name]
        vr = vr_array(v.valueReference)
        if v.type == "Real":
            st = self.raw.SetReal(vr, 1, (c_double * 1)(float(value)))
        elif v.type == "Integer":
            st = self.raw.SetInteger(vr, 1, (c_int * 1)(int(value)))
        else:
            st = self.raw.SetBoolean(vr, 1, (c_int * 1)(int(bool(value))))
        self.ok(f"set {name}", st, t)

    def fetch(self, t: float) -> None:
        self.ok("fmi2GetReal", self.get_real(self.c, self.out_vr, len(self.reals), self.out), t)

    def wire(self, sources) -> None:
        """sources: [(input name, source unit, source output)]: one fmi2SetReal for all."""
        self.src = [(u, u.index[o]) for _n, u, o in sources]
        self.in_vr = vr_array(*[self.raw.vr(n) for n, _u, _o in sources])
        self.in_buf = (c_double * max(len(sources), 1))()

    def push(self, t: float) -> None:
        if not self.src:
            return
        for i, (u, j) in enumerate(self.src):
            self.in_buf[i] = u.out[j]
        self.ok("fmi2SetReal", self.set_real(self.c, self.in_vr, len(self.src), self.in_buf), t)


def strict_run(sc, mode: int) -> int:
    """Instantiate, set up, initialize, step to stop_time (Gauss-Seidel in the scenario's order,
    events applied), terminate, free: the number of steps made."""
    units = {n: StrictUnit(spec, n) for n, spec in sc.fmus.items()}
    t0, h = sc.start_time, sc.step
    try:
        for n, u in units.items():
            u.ok("fmi2SetupExperiment", u.raw.SetupExperiment(0, 0.0, t0, 1, sc.stop_time), t0)
            params = dict(u.spec.parameters)
            if n == "controller":
                params["mode"] = mode
            for k, val in params.items():
                u.set(k, val, t0)
            u.ok("fmi2EnterInitializationMode", u.raw.EnterInitializationMode(), t0)
            u.wire([(c.dst.split(".", 1)[1], units[c.src_fmu], c.src.split(".", 1)[1])
                    for c in sc.connections if c.dst_fmu == n])
        for n in sc.order:
            for src in {u for u, _j in units[n].src}:
                src.fetch(t0)
            units[n].push(t0)
        for u in units.values():
            u.ok("fmi2ExitInitializationMode", u.raw.ExitInitializationMode(), t0)
            u.fetch(t0)
        events = sorted(sc.events, key=lambda e: e.time)
        ordered = [units[n] for n in sc.order]
        for k in range(sc.n_steps):
            t = t0 + k * h
            while events and events[0].time <= t + 1e-9 * h:
                e = events.pop(0)
                fmu, var = e.variable.split(".", 1)
                units[fmu].set(var, e.value, t)
            for sig in sc.signals:      # [[inputs]]: the signal's value at t, held over the step
                fmu, var = sig.variable.split(".", 1)
                units[fmu].set(var, float(sig.values(np.array([t]), h)[0]), t)
            for u in ordered:
                u.push(t)
                st = u.do_step(u.c, c_double(t), c_double(h), 1)
                if st != OK:
                    u.ok("fmi2DoStep", st, t)
                u.fetch(t + h)
        for u in units.values():
            assert all(math.isfinite(x) for x in u.out), (u.name, list(u.out))
            u.ok("fmi2Terminate", u.raw.Terminate(), sc.stop_time)
            warnings = [m for s, _c, m in u.raw.log.messages if s != OK]
            assert not warnings, f"{u.name} logged above OK: {warnings[:2]}"
        return sc.n_steps
    finally:
        for u in units.values():
            u.raw.free()


@pytest.mark.slow
@pytest.mark.parametrize("ctrl", sorted(CONTROLLERS))
@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_with_status_ok_only(fmu_dir, scenario, ctrl):
    """A master that treats fmi2Warning as failure (FMI4j's usual style) runs every shipped
    scenario with every controller at the defaults (a plant-only one as it stands), from
    instantiation to termination."""
    sc = load_scenario(scenario, fmu_dir=fmu_dir)
    assert set(sc.fmus) in ({"reference", "controller", "plant"}, {"plant"}), sc.fmus
    assert strict_run(sc, controller_mode(ctrl)) == sc.n_steps


def test_strict_importer_fails_on_a_warning(fmu_dir):
    """The counter-check: the reference Euler at the defaults warns, and the strict loop refuses it."""
    sc = load_scenario(REPO / "scenarios" / "case2_fast.toml", fmu_dir=fmu_dir)
    sc.fmus["controller"].parameters.update({"discretization": ObserverDiscretization.REFERENCE_EULER, "tau1": 2e-3, "tau2": 2e-3})
    with pytest.raises(AssertionError, match="status 1"):
        strict_run(sc, 1)
