"""Result CSVs recorded at a coarser grid than the run: every n-th communication point.

``cases`` keeps every 10th point on disk by default (10 ms for h = 1 ms): its metrics and
figures are computed from the full-resolution runs in memory before anything is written, so
only the stored CSVs are thinned. That cuts ``make cases``' CSVs from 60 MB to 6 MB, and they
stay in fmpy's CSV format on the same grid as the shipped references (tests/references/), so
``check`` compares them point for point. ``--every 1`` stores every point.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .results import Result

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
    return replace(result, data=result.data[rows], record_every=result.record_every * every)


def write_every(result: Result, csv_path: str | Path, every: int) -> Path:
    """Write every ``every``-th point of ``result`` (CSV + .meta.json, whose ``record_every``
    says how many communication points one row stands for)."""
    return thin(result, every).write(csv_path)
