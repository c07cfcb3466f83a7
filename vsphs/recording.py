"""Result CSVs recorded at a coarser grid than the run: every n-th communication point.

``cases`` keeps every 10th point on disk by default (10 ms for h = 1 ms): its metrics and
figures are computed from the full-resolution runs in memory before anything is written, so
only the stored CSVs are thinned. That cuts ``make cases``' CSVs from 60 MB to 6 MB, and they
stay in fmpy's CSV format on the same grid as the shipped references (tests/references/), so
``check`` compares them point for point. ``--every 1`` stores every point.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from .results import Result, meta_path

__all__ = ["thin", "write_every"]


def thin(result: Result, every: int) -> Result:
    """A copy of ``result`` with rows 0, every, 2*every, ... and always the last one."""
    if every < 1:
        raise ValueError(f"every = {every}: expected an integer >= 1")
    n = len(result.data)
    if every == 1 or n == 0:
        return result
    rows = np.arange(0, n, every)
    if rows[-1] != n - 1:
        rows = np.append(rows, n - 1)
    return replace(result, data=result.data[rows])


def write_every(result: Result, csv_path: str | Path, every: int) -> Path:
    """Write every ``every``-th point of ``result`` (CSV + .meta.json, which records
    ``recorded_every`` and the full run's row count as ``run_rows``)."""
    path = thin(result, every).write(csv_path)
    mp = meta_path(path)
    meta = json.loads(mp.read_text(encoding="utf-8"))
    meta["recorded_every"] = every
    meta["run_rows"] = int(len(result.data))
    mp.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return path
