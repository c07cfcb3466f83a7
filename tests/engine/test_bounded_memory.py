"""A run's memory is bounded by what it records, not by its length: the communication points are
computed per chunk of steps (vsphs.engine.execution.Grid), and the load-time check counts what
grows with the recorded rows. bench/memory_long_run.py prints the peak RSS of 1e3 .. 1e6 s runs.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from vsphs.engine.execution import KERNEL_CHUNK, Execution, Grid, Simulator, communication_points
from vsphs.study.scenario import ScenarioError, load_scenario

REFERENCE_ONLY = """name = "long"
stop_time = {stop}
step = {step}
[fmus.reference]
fmu = "vsphs_reference.fmu"
parameters = {{ shape = 4, amplitude = 0.5, omega = 2.0 }}
[record]
variables = ["reference.angle_ref"]
every = {every}
"""


@pytest.mark.parametrize("t0, h, n", [(0.0, 1e-3, 10_000), (12.5, 1e-3, 3000),
                                      (0.0, 1.0 / 3.0, 5000), (-7.0, 2.5e-4, 4000)])
def test_the_grid_gives_the_same_doubles_however_asked(t0, h, n):
    """grid[k], grid.at(ks) and grid.chunk(k0, k1) are the same doubles as the whole-array
    communication points, on the integer-nanosecond grid (1 ms, 0.25 ms) and off it (1/3 s),
    so a run stepped per chunk is the run stepped on one array, bit for bit."""
    whole = communication_points(t0, h, n)
    g = Grid(t0, h, n)
    assert len(g) == n + 1
    assert [g[k] for k in range(n + 1)] == whole.tolist()
    assert np.array_equal(g.at(np.arange(0, n + 1, 7)), whole[::7])
    for k0, k1 in ((0, 1), (n // 3, n // 2), (n - 5, n)):
        assert np.array_equal(g.chunk(k0, k1), whole[k0:k1 + 1])
    with pytest.raises(IndexError):
        g[n + 1]


def run_part(sim: Simulator, sc, kernel, k1: int, traced: bool) -> tuple[np.ndarray, int]:
    """The rows of the first k1 steps and the bytes allocated at the peak (0 if not traced)."""
    sim._reset_units()
    if traced:
        tracemalloc.start()
    ex = Execution(sc, sim.units, sim.plan, "gauss-seidel", progress=False, kernel=kernel)
    ex.initialize(sim._parameters({})[0])
    ex.advance(0, k1)
    peak = tracemalloc.get_traced_memory()[1] if traced else 0
    tracemalloc.stop()
    assert ex.k == k1
    return ex.recorder.flat[:ex.recorder.rows].copy(), peak


def test_a_run_of_1e7_steps_allocates_no_grid(fmu_dir, tmp_path):
    """1e5 s at h = 10 ms (1e7 steps) recorded every 1e4 steps: setting up the execution and
    stepping its first 2e5 steps (three kernel chunks and a part) allocates well under 8 MB
    (the grid of the whole run alone would be 80 MB, its Python list 320 MB more). The rows
    recorded across a chunk boundary are those of the same steps in the Python loop, bit for
    bit."""
    path = tmp_path / "long.toml"
    path.write_text(REFERENCE_ONLY.format(stop=1e5, step=0.01, every=10_000))
    sc = load_scenario(path, fmu_dir=fmu_dir)
    assert sc.n_steps == 10_000_000
    with Simulator(sc) as sim:
        kernel = sim.kernel_library
        k1 = 2 * KERNEL_CHUNK + 70_000 if kernel is not None else 20_000
        _, peak = run_part(sim, sc, kernel, k1, traced=True)
        assert peak < 8 * 2**20, f"{peak / 2**20:.1f} MiB allocated for {k1} steps"
        if kernel is not None:
            k2 = KERNEL_CHUNK + 20_000
            in_kernel, _ = run_part(sim, sc, kernel, k2, traced=False)
            in_python, _ = run_part(sim, sc, None, k2, traced=False)
            assert in_kernel.shape == (k2 // 10_000 + 1, 2)
            assert np.array_equal(in_kernel, in_python)


def test_the_load_time_check_counts_the_row_index(fmu_dir, tmp_path, monkeypatch):
    """The check counts per recorded row the time, the columns and the recorder's row index:
    (1 + 1 + 1) * 8 bytes for one recorded variable. 1e6 s at h = 1 ms recorded every 150th
    point (the value a refusal suggests at the default limit for a wider record) is 6.7e6 rows,
    160 MB: accepted at a limit of 200 MiB, refused at 100 MiB with the way out named."""
    path = tmp_path / "week.toml"
    path.write_text(REFERENCE_ONLY.format(stop=1e6, step=1e-3, every=150))
    monkeypatch.setenv("VSPHS_MAX_RESULT_MB", "200")
    sc = load_scenario(path, fmu_dir=fmu_dir)
    assert sc.recorded_rows == 1_000_000_000 // 150 + 2
    monkeypatch.setenv("VSPHS_MAX_RESULT_MB", "100")
    with pytest.raises(ScenarioError, match=r"the result would take 0\.149 GiB .* and a row "
                                            r"index.*\[record\] every = 300 or more"):
        load_scenario(path, fmu_dir=fmu_dir)
