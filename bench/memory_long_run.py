"""Peak memory against run length: one run each of 1e3, 1e4, 1e5 and 1e6 s of simulated time
with the recording thinned to about the same number of rows, each in its own process, whose
peak resident set size (ru_maxrss) is printed. The engine builds the communication points per
chunk of steps (vsphs.engine.execution.Grid), so the peak should stay flat while the steps grow
a thousandfold.

    .venv/bin/python bench/memory_long_run.py [--system reference|closed-loop] [--step H]
                                              [--rows N] [--stops 1e3,1e4,1e5,1e6]

``reference`` (the default) runs the trajectory FMU alone, the cheapest system, at h = 10 ms
(1e8 steps for 1e6 s): what is measured is the engine's memory, which does not depend on the
FMUs' cost. ``closed-loop`` runs the case-1 loop (reference, controller, plant) at the given
step (default 10 ms, the controller sampling every 1 ms inside each step): slower per step.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

REFERENCE = """
name = "memory_reference"
stop_time = {stop}
step = {step}
[fmus.reference]
fmu = "vsphs_reference.fmu"
parameters = {{ shape = 1, offset = 0.08726646259971647, amplitude = 0.5235987755982988, omega = 0.3141592653589793, t_rise = 1.0 }}
[record]
variables = ["reference.angle_ref", "reference.angle_ref_der"]
every = {every}
"""

CLOSED_LOOP = """
name = "memory_closed_loop"
stop_time = {stop}
step = {step}
connections = [
  ["reference.angle_ref", "controller.angle_ref"],
  ["reference.angle_ref_der", "controller.angle_ref_der"],
  ["plant.angle_meas", "controller.angle_meas"],
  ["controller.pump_speed_cmd", "plant.pump_speed_cmd"],
]
[fmus.reference]
fmu = "vsphs_reference.fmu"
parameters = {{ shape = 1, offset = 0.08726646259971647, amplitude = 0.5235987755982988, omega = 0.3141592653589793, t_rise = 1.0 }}
[fmus.controller]
fmu = "vsphs_controller.fmu"
parameters = {{ Ts = 1e-3 }}
[fmus.plant]
fmu = "vsphs_plant.fmu"
parameters = {{ load_mass = 10.0, phi0 = 0.08726646259971647 }}
[record]
variables = ["reference.angle_ref", "plant.angle", "plant.p1", "plant.p2"]
every = {every}
"""

CHILD = """
import sys, time
from vsphs.study.scenario import load_scenario
from vsphs.engine.execution import Simulator
sc = load_scenario(sys.argv[1])
cpu = time.process_time()
with Simulator(sc) as sim:
    r = sim.run(progress=False)
print(len(r.data), sc.n_steps, sim.stepped_in, time.process_time() - cpu)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system", choices=("reference", "closed-loop"), default="reference")
    ap.add_argument("--step", type=float, default=1e-2)
    ap.add_argument("--rows", type=int, default=2000, help="recorded rows per run (about)")
    ap.add_argument("--stops", default="1e3,1e4,1e5,1e6")
    args = ap.parse_args()
    template = REFERENCE if args.system == "reference" else CLOSED_LOOP
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    print(f"system {args.system}, h = {args.step:g} s, about {args.rows} recorded rows per run;"
          f" {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start")
    print(f"{'stop [s]':>10} {'steps':>12} {'rows':>7} {'every':>9} {'stepped in':>10}"
          f" {'CPU [s]':>9} {'peak RSS [MiB]':>15}")
    with tempfile.TemporaryDirectory() as tmp:
        for stop in (float(s) for s in args.stops.split(",")):
            n = round(stop / args.step)
            every = max(1, n // args.rows)
            path = Path(tmp, f"run_{stop:g}.toml")
            path.write_text(template.format(stop=stop, step=args.step, every=every))
            start = time.perf_counter()
            p = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], env=env,
                                 stdout=subprocess.PIPE, text=True)
            out = p.stdout.read()
            _, status, usage = os.wait4(p.pid, 0)
            p.returncode = os.waitstatus_to_exitcode(status)
            if p.returncode != 0:
                sys.exit(f"the run of {stop:g} s failed (exit {p.returncode})")
            rows, steps, how, cpu = out.split()
            print(f"{stop:>10g} {int(steps):>12d} {int(rows):>7d} {every:>9d} {how:>10}"
                  f" {float(cpu):>9.1f} {usage.ru_maxrss / 1024:>15.1f}"
                  f"   (wall {time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
