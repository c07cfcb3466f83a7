"""The exceptions of vsphs, one hierarchy: every error vsphs raises on purpose is a
:class:`VsphsError`. Bad input (exit code 2 in the CLI) is a :class:`UsageError`, with one line
naming what is wrong and what was expected; the engine's :class:`DescriptionError` (a system
description, a scenario file: vsphs.study.scenario.ScenarioError) and
:class:`~vsphs.engine.execution.SimulationError` (an FMU failed during a run) derive from
VsphsError; the others derive from these."""

from __future__ import annotations

__all__ = ["DescriptionError", "Terminated", "UsageError", "VsphsError", "terminate_as_interrupt"]


class VsphsError(Exception):
    """The root of vsphs' exceptions."""


class UsageError(VsphsError, ValueError):
    """Bad arguments or an unusable input file; the message is one line naming what is wrong."""


class DescriptionError(VsphsError):
    """A system description (or a run's parameter values) that cannot be used; the message
    names the file or the key and what was expected."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (a timeout, a CI cancel, a cluster pre-emption), raised in the main thread where
    Ctrl-C raises KeyboardInterrupt: a subclass, so that every path that keeps the work done so
    far on Ctrl-C (a sweep's partial file, a tuning's best result) keeps it on SIGTERM too."""


class terminate_as_interrupt:
    """While active (main thread only), SIGTERM raises :class:`Terminated`; the previous
    handler is restored on exit."""

    def __enter__(self) -> "terminate_as_interrupt":
        import signal
        import threading
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGTERM, _raise_terminated)
        return self

    def __exit__(self, *exc: object) -> None:
        import signal
        if self.previous is not None:
            signal.signal(signal.SIGTERM, self.previous)


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated()
