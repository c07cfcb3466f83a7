"""FMUs extracted once into a cache folder keyed by their content's SHA-256, instead of into a
fresh temporary folder per use: no exit path (Ctrl-C, SIGTERM, a killed worker) leaves an
extracted copy behind, and every process using the same FMU shares one copy.

The cache is ``$VSPHS_FMU_CACHE``, else ``$XDG_CACHE_HOME/vsphs/fmus``, else
``~/.cache/vsphs/fmus``. An entry is written into a temporary folder inside the cache and
renamed into place, so that concurrent processes never see half an extraction; a temporary
folder left by a process killed while extracting is removed by the next extraction after an
hour. When no cache folder can be made, :func:`extracted` returns None and the caller extracts
into a temporary folder of its own, which it removes on close.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

__all__ = ["cache_dir", "cached_fmu_file", "extracted"]

_STALE_S = 3600.0


def cache_dir() -> Path | None:
    """The cache folder (created), or None if none can be made."""
    env = os.environ.get("VSPHS_FMU_CACHE")
    if env:
        root = Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = Path(base) / "vsphs" / "fmus"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return root if os.access(root, os.W_OK) else None


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:24]


def _clear_stale(root: Path) -> None:
    now = time.time()
    for p in root.glob(".partial-*"):
        try:
            if now - p.stat().st_mtime > _STALE_S:
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink()
        except OSError:
            pass


def extracted(fmu: str | Path) -> str | None:
    """The folder holding the extracted ``fmu`` in the cache, or None (no cache folder)."""
    import fmpy
    root = cache_dir()
    if root is None:
        return None
    data = Path(fmu).read_bytes()
    folder = root / f"{Path(fmu).stem}-{_digest(data)}"
    if (folder / "modelDescription.xml").is_file():
        return str(folder)
    _clear_stale(root)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".partial-"))
    try:
        fmpy.extract(str(fmu), unzipdir=str(tmp))
        try:
            os.rename(tmp, folder)
        except OSError:          # another process put the same entry in place first
            if not (folder / "modelDescription.xml").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return str(folder)


def cached_fmu_file(data: bytes, name: str) -> Path | None:
    """The bytes of an FMU (sent to a remote worker) as a file in the cache, or None."""
    root = cache_dir()
    if root is None:
        return None
    path = root / f"{Path(name).stem}-{_digest(data)}.fmu"
    if path.is_file() and path.stat().st_size == len(data):
        return path
    fd, tmp = tempfile.mkstemp(dir=root, prefix=".partial-", suffix=".fmu")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
