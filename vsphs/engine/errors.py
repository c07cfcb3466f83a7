"""The one exception type of bad input to the study commands (exit code 2 in the CLI)."""

from __future__ import annotations

__all__ = ["Terminated", "UsageError", "terminate_as_interrupt"]


class UsageError(ValueError):
    """Bad arguments or an unusable input file; the message is one line naming what is wrong."""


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
