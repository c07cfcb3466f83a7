"""Reading input files with a bound on their size and a one-line error on failure.

Every file a command reads goes through :func:`checked_file` (a regular file of at most a
given size: not a device such as /dev/zero, a pipe or a folder) and, for text, through
:func:`read_text` (decoded as UTF-8, a bad byte reported with its offset). The error type is
the caller's, so that each layer raises its own (a scenario error, a result-file error).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Callable

__all__ = ["TEXT_LIMIT", "checked_file", "read_text"]

#: the largest text input file (scenario, overlay, metadata, manifest) read [bytes]
TEXT_LIMIT = 16 * 2**20

ErrorType = Callable[[str], Exception]


def checked_file(path: str | Path, what: str, limit: int, error: ErrorType) -> Path:
    """``path`` if it is a regular file of at most ``limit`` bytes, else ``error(message)``
    is raised, naming the file, what it should be and what it is."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a device"
                if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a pipe"
                if stat.S_ISFIFO(st.st_mode) else "not a regular file")
        raise error(f"{path}: expected the {what} as a regular file, but it is {kind}")
    if st.st_size > limit:
        raise error(f"{path}: the {what} is {st.st_size / 2**20:.1f} MiB; expected at most"
                    f" {limit / 2**20:g} MiB")
    return path


def read_text(path: str | Path, what: str, error: ErrorType, limit: int = TEXT_LIMIT) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes, or ``error(message)``."""
    path = checked_file(path, what, limit, error)
    try:
        with open(path, "rb") as f:
            raw = f.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(raw) > limit:  # grew since the check
        raise error(f"{path}: the {what} is larger than {limit / 2**20:g} MiB")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: the {what} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at"
                    f" offset {exc.start}: {exc.reason}); expected a UTF-8 text file") from None
