"""The one exception type of bad input to the study commands (exit code 2 in the CLI)."""

from __future__ import annotations

__all__ = ["UsageError"]


class UsageError(ValueError):
    """Bad arguments or an unusable input file; the message is one line naming what is wrong."""
