"""Eight instances of each FMU stepped in eight threads give bit for bit what the same eight
runs give one after another: the FMUs keep no global or static mutable state (CONVENTIONS,
"C"), and one loaded library serves many instances at once (ctypes releases the GIL around
every fmi2 call, so the threads really run inside the FMUs at the same time)."""
from __future__ import annotations

import math
import threading

import numpy as np

from fmi_harness import Instance
from vsphs.study.enumerations import ControllerMode

N_THREADS = 8
T_END, H = 1.0, 1e-3


def closed_loop(k: int) -> np.ndarray:
    """Reference, controller and plant of case 1 in a plain Gauss-Seidel loop, the k-th run
    with its own load, controller mode and trajectory, so that runs differ from each other."""
    ref = Instance("vsphs_reference", instance_name=f"ref{k}").init(
        amplitude=0.3 + 0.02 * k, omega=0.6 + 0.1 * k)
    ctl = Instance("vsphs_controller", instance_name=f"ctl{k}").init(mode=ControllerMode.DESO_OFRBC + k % 3)
    plant = Instance("vsphs_plant", instance_name=f"plant{k}").init(load_mass=8.0 + k)
    rows = []
    for i in range(int(round(T_END / H))):
        t = i * H
        x1d, dx1d = ref.get_reals(["angle_ref", "angle_ref_der"])
        ctl.set(angle_meas=plant.get("angle_meas"), angle_ref=x1d, angle_ref_der=dx1d)
        ctl.slave.doStep(t, H)
        plant.set(pump_speed_cmd=ctl.get("pump_speed_cmd"))
        plant.slave.doStep(t, H)
        ref.slave.doStep(t, H)
        rows.append([x1d, ctl.get("pump_speed_cmd"), *plant.get_reals(["angle", "p1", "p2"])])
    for inst in (ref, ctl, plant):
        inst.free()
    return np.array(rows)


def test_eight_closed_loops_in_eight_threads_equal_sequential_runs():
    sequential = [closed_loop(k) for k in range(N_THREADS)]
    results: list[np.ndarray | None] = [None] * N_THREADS
    errors: list[BaseException] = []
    start = threading.Barrier(N_THREADS)

    def job(k: int) -> None:
        try:
            start.wait()
            results[k] = closed_loop(k)
        except BaseException as exc:  # reported below, not lost in the thread
            errors.append(exc)

    threads = [threading.Thread(target=job, args=(k,)) for k in range(N_THREADS)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors
    for k in range(N_THREADS):
        assert np.array_equal(results[k], sequential[k]), k
    # the runs differ from each other, so cross-talk would have shown
    assert len({r.tobytes() for r in sequential}) == N_THREADS
    assert all(math.isfinite(x) for r in sequential for x in r.ravel())
