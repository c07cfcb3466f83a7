"""The CPU time of one controller fmi2DoStep at its work bound (CONTROLLER_MAX_WORK,
fmu/controller/model.h), for each controller mode and observer discretization: the figure behind
the bound's documented "at most about 0.4 s of CPU time" (docs/fmi-interface-rules.md).

    .venv/bin/python bench/controller_bound.py [--fmu-dir build]

CPU time of the calling process (time.process_time), so a loaded machine changes it little.
"""
from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from vsphs.study.enumerations import ControllerMode

REPO = Path(__file__).resolve().parents[1]


def max_work() -> float:
    text = (REPO / "fmu" / "controller" / "model.h").read_text()
    return float(re.search(r"#define CONTROLLER_MAX_WORK (\S+)", text).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=REPO / "build")
    args = ap.parse_args()
    path = str(args.fmu_dir / "vsphs_controller.fmu")
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path)
    work = max_work()
    print(f"CONTROLLER_MAX_WORK = {work:.0f} observer sub-steps per call; one call at the bound:")
    print(f"{'mode':>5} {'discretization':>15} {'substeps':>9} {'h [s]':>8} {'CPU [s]':>8} {'ns/unit':>8}")
    worst = 0.0
    for disc, sub in ((1, 1), (2, 1), (2, 20), (3, 1), (3, 20)):
        for mode in (1, 2, 3):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b")
            fmu.instantiate()
            fmu.setInteger([vr["mode"], vr["discretization"], vr["observer_substeps"]],
                           [mode, disc, sub])
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            per = 1 if mode == ControllerMode.VF_PID else sub
            h = work / per * 1e-3  # Ts = 1 ms
            t = time.process_time()
            fmu.doStep(0.0, h)
            cpu = time.process_time() - t
            worst = max(worst, cpu)
            print(f"{mode:>5} {disc:>15} {sub:>9} {h:>8.0f} {cpu:>8.3f} {cpu / work * 1e9:>8.0f}")
            fmu.terminate()
            fmu.freeInstance()
    print(f"worst call: {worst:.3f} s of CPU time")


if __name__ == "__main__":
    main()
