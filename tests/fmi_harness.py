"""Test harness: load one of the project's FMUs through fmpy, with its log messages captured.

The tests talk to the FMUs through fmpy's FMU2Slave, as a user's master would.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from vsphs.engine.fmu import LogBook, log_callbacks

REPO = Path(__file__).resolve().parent.parent
BUILD = Path(os.environ.get("VSPHS_FMU_DIR") or REPO / "build")  # as tests/conftest.py
FMU_NAMES = ("vsphs_plant", "vsphs_controller", "vsphs_reference")

__all__ = ["FMICallException", "FMU_NAMES", "Instance", "fmu_path", "unzipped"]


def fmu_path(name: str) -> Path:
    path = BUILD / f"{name}.fmu"
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: build the FMUs first with `make fmus`")
    return path


_UNZIPPED: dict[str, tuple[str, object]] = {}


def unzipped(name: str):
    """(unzip directory, model description) of an FMU, extracted once per test session."""
    if name not in _UNZIPPED:
        path = fmu_path(name)
        _UNZIPPED[name] = (extract(str(path), tempfile.mkdtemp(prefix=name + "_")),
                           read_model_description(str(path)))
    return _UNZIPPED[name]


@dataclass
class Instance:
    """One FMU instance with its variables by name and its log messages in `messages`."""

    name: str
    instance_name: str = "instance"
    logging_on: bool = False
    guid: str | None = None

    def __post_init__(self) -> None:
        directory, self.md = unzipped(self.name)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.guid or self.md.guid, unzipDirectory=directory,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=self.instance_name)
        # messages reach this instance's log book through the callbacks' componentEnvironment
        self.log = LogBook(self.instance_name, maxlen=10000)
        self._callbacks = log_callbacks(self.log)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=self.logging_on)

    # -- values by name
    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            kind = self.vars[name].type
            if kind == "Real":
                self.slave.setReal([self.vr(name)], [float(value)])
            elif kind == "Integer":
                self.slave.setInteger([self.vr(name)], [int(value)])
            else:
                self.slave.setBoolean([self.vr(name)], [bool(value)])

    def get(self, name: str):
        kind = self.vars[name].type
        getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                  "Boolean": self.slave.getBoolean}[kind]
        return getter([self.vr(name)])[0]

    def get_reals(self, names) -> list[float]:
        return self.slave.getReal([self.vr(n) for n in names])

    def init(self, start_time: float = 0.0, **params) -> "Instance":
        self.slave.setupExperiment(startTime=start_time)
        self.set(**params)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        return self

    @property
    def messages(self) -> list[tuple[int, str, str]]:
        return list(self.log.messages)

    def last_error(self) -> str:
        errors = [m for s, _c, m in self.log.messages if s >= 3]
        return errors[-1] if errors else ""

    def free(self) -> None:
        # freeInstance of fmpy also unloads the library; keep it loaded for other instances
        self.slave.fmi2FreeInstance(self.slave.component)


def copy_fmu(name: str, directory: Path) -> Path:
    """A copy of a built FMU in `directory` (for tests that unpack or modify it)."""
    target = directory / f"{name}.fmu"
    shutil.copy(fmu_path(name), target)
    return target
