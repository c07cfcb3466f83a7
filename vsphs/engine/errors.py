"""The exceptions of vsphs, one hierarchy: every error vsphs raises on purpose is a
:class:`VsphsError`. Bad input (exit code 2 in the CLI) is a :class:`UsageError`, with one line
naming what is wrong and what was expected; the engine's :class:`DescriptionError` (a system
description, a scenario file: vsphs.study.scenario.ScenarioError) and
:class:`~vsphs.engine.execution.SimulationError` (an FMU failed during a run) derive from
VsphsError; the others derive from these."""

from __future__ import annotations

__all__ = ["DescriptionError", "UsageError", "VsphsError"]


class VsphsError(Exception):
    """The root of vsphs' exceptions."""


class UsageError(VsphsError, ValueError):
    """Bad arguments or an unusable input file; the message is one line naming what is wrong."""


class DescriptionError(VsphsError):
    """A system description (or a run's parameter values) that cannot be used; the message
    names the file or the key and what was expected."""
