"""The functions a Dask scheduler sees for a sweep, sent by value (cloudpickle), so that the
scheduler needs nothing of vsphs: it passes tasks along without importing this package. Only
the workers import vsphs (installed there with its dependencies, `pip install vsphs[dask]`);
the job reaches them as pickled bytes and the results come back as plain dicts.

Keep this module free of imports of vsphs at module level: cloudpickle copies these functions'
code, and their globals must not pull the package into the scheduler."""

from __future__ import annotations

from typing import Any


def run_task(job_blob: bytes, task: tuple[int, str, tuple[float, ...]]) -> dict[str, Any]:
    """One sweep run on a worker: (sample, controller, values) -> the row."""
    from vsphs.study.sweep import run_blob
    return run_blob(job_blob, task)


def forget(job_key: str) -> int:
    """Close a finished job's cached FMU instances on a worker."""
    try:
        from vsphs.study.sweep import _forget
    except ImportError:
        return 0
    return _forget(job_key)


def probe() -> dict[str, Any]:
    """What a worker has: vsphs (version and location) or why it cannot import it."""
    import sys
    try:
        import vsphs
        from importlib.metadata import PackageNotFoundError, version
        try:
            ver = version("vsphs")
        except PackageNotFoundError:
            ver = "not installed (imported from a folder)"
        return {"ok": True, "version": ver, "location": vsphs.__file__,
                "python": sys.version.split()[0]}
    except Exception as exc:  # ImportError and whatever a broken install raises
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                "python": sys.version.split()[0]}
