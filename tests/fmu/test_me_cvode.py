"""The plant's Model Exchange interface under a second CVode build: the system's SUNDIALS
(Debian's libsundials-dev, 6.4), driven by tests/c/me_cvode.c with fmusim's and fmpy's solver
settings (BDF, dense Newton, atol = rtol * nominal, 500 steps per output interval), the input
the recorded case-1 command of the co-simulation loop (held over each 1 ms, the solver
restarted at each change, as a co-simulation master holds it).

- At rtol 1e-8 the plant runs and agrees with the co-simulation plant within 1e-8 rad over the
  first 2 s (measured 8.2e-10 rad; over all 40 s 2.8e-9 rad, docs/platforms.md): the
  co-simulation plant's own tolerance (rtol 1e-8 of its integrator, docs/model.md) bounds it.
- At every event CVode locates, the event indicators the FMU returns equal their formulas
  (variables.def) evaluated from its states and parameters, exactly.
- A host that does not restart its solver when the input changes (fmusim restarts only when
  the FMU reports changed state values), or that sets an interpolated input only in its root
  function, makes CVode stop at tight tolerances (held, rtol 1e-9: at 0.082 s; rtol 1e-8: at
  6.5 s, beyond this test's 2 s; fmusim was reported to stop at 0.082 s and 0.826 s), with the
  FMU's indicators still equal to their formulas at the failing time: the fmusim failure,
  reproduced without fmusim.

Skipped where SUNDIALS' headers are not installed (CI does not install them: the package
pulls in MPI and HDF5, minutes of download for a finding about another tool)."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import c_driver
from c_driver import C_CODE, REPO
from conftest import SCENARIOS, shortened
from vsphs.study.master import System
from vsphs.study.scenario import load_scenario

SOURCE = REPO / "tests" / "c" / "me_cvode.c"
T_END, H = 2.0, 1e-3


@pytest.fixture(scope="module")
def me_cvode(tmp_path_factory) -> Path:
    if not Path("/usr/include/cvode/cvode.h").is_file():
        pytest.skip("SUNDIALS headers not installed (apt-get install libsundials-dev)")
    exe = tmp_path_factory.mktemp("me") / "me_cvode"
    # `make test-sanitize`: the plant is sanitized, the driver carries the runtime (c_driver.py)
    sanitize = [f"-fsanitize={os.environ['VSPHS_SANITIZE']}"] if os.environ.get("VSPHS_SANITIZE") else []
    subprocess.run(["gcc", "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", *sanitize, "-isystem", str(C_CODE),
                    str(SOURCE), "-o", str(exe), "-lsundials_cvode", "-lsundials_nvecserial",
                    "-lsundials_sunmatrixdense", "-lsundials_sunlinsoldense", "-ldl", "-lm"], check=True)
    return exe


@pytest.fixture(scope="module")
def case1(fmu_dir, tmp_path_factory):
    """The co-simulation loop's first 2 s of case 1: the command each interval held, and the
    plant's angle at the communication points."""
    path = shortened(SCENARIOS / "case1_slow.toml", tmp_path_factory.mktemp("sc"), T_END, (0.5, T_END))
    with System(load_scenario(path, controller="deso", fmu_dir=fmu_dir)) as system:
        r = system.run(progress=False)
    u = np.asarray(r["controller.pump_speed_cmd"])[1:]  # the command acting over [t_k, t_k + h]
    out = tmp_path_factory.mktemp("u") / "u.txt"
    np.savetxt(out, u, fmt="%.17g")
    return out, np.asarray(r["plant.angle"])[1:]


def _run(me_cvode, fmu_dir, tmp_path, rtol, how, u_file):
    plant = c_driver.extract(fmu_dir / "vsphs_plant.fmu", tmp_path / "plant")
    p = subprocess.run([str(me_cvode), str(plant.binary("linux64")), plant.token, repr(T_END), repr(H),
                        repr(rtol), "500", how, str(u_file)], capture_output=True, text=True, timeout=300)
    rows = [line.split() for line in p.stdout.splitlines()]
    data = np.array([[float.fromhex(x) for x in r] for r in rows if r[0] not in ("event", "fail")])
    checks = [r for r in rows if r[0] in ("event", "fail")]
    return p, data, checks


def test_plant_runs_under_a_second_cvode_at_tight_tolerance(me_cvode, fmu_dir, case1, tmp_path):
    u_file, angle = case1
    p, data, checks = _run(me_cvode, fmu_dir, tmp_path, 1e-8, "file", u_file)
    assert p.returncode == 0, p.stderr[-2000:]
    assert data.shape == (round(T_END / H), 5)
    assert np.abs(data[:, 1] - angle).max() < 1e-8
    events = [c for c in checks if c[0] == "event"]
    assert events, "the check valves open in the first 2 s of case 1: CVode must find events"
    assert all(float(c[2]) == 0.0 for c in events), events


@pytest.mark.parametrize("how,rtol,flag", [("hold", 1e-9, -3), ("lazy", 1e-8, -1), ("lazy", 1e-9, -1)])
def test_a_host_that_does_not_restart_at_input_changes_fails_as_fmusim_does(me_cvode, fmu_dir, case1,
                                                                           tmp_path, how, rtol, flag):
    """hold: the command held but the solver not restarted when it changes (fmusim restarts
    only when the FMU reports changed state values); lazy: interpolated and set only in the root
    function. Both stop CVode within 2 s at tight tolerances, with the FMU's indicators equal to
    their formulas at the failing time and no end stop near."""
    u_file, _ = case1
    p, data, checks = _run(me_cvode, fmu_dir, tmp_path, rtol, how, u_file)
    assert p.returncode == 3, p.stderr[-2000:]
    assert f"CVode flag {flag} " in p.stderr, p.stderr  # -1 too much work, -3 error test failures
    (fail,) = [c for c in checks if c[0] == "fail"]
    t_fail, diff, z = float(fail[1]), float(fail[2]), [float(v) for v in fail[3:11]]
    assert t_fail < T_END and diff == 0.0
    assert min(abs(v) for v in z[6:]) > 1.0, z  # more than 1 rad from either end stop
