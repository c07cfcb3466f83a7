"""An exclusive OS lock on an output folder or file, held while a command writes it, so that a
second writer is refused instead of mixing its rows with the first's.

The lock is ``flock`` on a lock file (``<folder>/.vsphs.lock`` for a folder, ``.<name>.lock``
beside a file): the kernel releases it when the holder exits, however it exits (a crash, a
SIGKILL), so a stale lock cannot block the next run. The holder writes its pid and command into
the lock file for the message a second writer gets. The file is removed on release; a writer
that locked a file another one removed meanwhile (its inode no longer at the path) locks anew.
"""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path
from typing import Callable

__all__ = ["OutputLock", "lock_path"]


def lock_path(target: str | Path, folder: bool) -> Path:
    """The lock file of an output folder (``folder``) or of an output file."""
    target = Path(target)
    return target / ".vsphs.lock" if folder else target.with_name(f".{target.name}.lock")


class OutputLock:
    """``with OutputLock(target, folder=True, what="--out-dir", error=UsageError):`` holds the
    lock of ``target`` or raises ``error(message)`` naming the holder."""

    def __init__(self, target: str | Path, *, folder: bool, what: str,
                 error: Callable[[str], Exception]):
        self.target = Path(target)
        self.path = lock_path(self.target, folder)
        self.what = what
        self.error = error
        self.fd: int | None = None

    def acquire(self) -> "OutputLock":
        import fcntl
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read_holder(fd)
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise self.error(f"{self.what} {self.target}: cannot lock {self.path}:"
                                     f" {exc.strerror or exc}") from None
                raise self.error(f"{self.what} {self.target}: another vsphs process is writing"
                                 f" it ({holder or 'unknown holder'}); wait until it ends or"
                                 f" choose another {self.what}") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"pid {os.getpid()}: {' '.join(_command())}\n".encode())
                self.fd = fd
                return self
            os.close(fd)       # removed by a holder that released it meanwhile: lock anew
        raise self.error(f"{self.what} {self.target}: could not lock {self.path}")

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)   # while still held: a waiting writer then locks anew
        except FileNotFoundError:
            pass
        os.close(self.fd)          # releases the flock
        self.fd = None

    def __enter__(self) -> "OutputLock":
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_holder(fd: int) -> str:
    try:
        return os.pread(fd, 512, 0).decode("utf-8", "replace").strip()
    except OSError:
        return ""


def _command() -> list[str]:
    argv = list(sys.argv)
    if argv and argv[0].endswith("__main__.py"):
        argv[0] = "vsphs"
    return argv[:6] + (["..."] if len(argv) > 6 else [])
