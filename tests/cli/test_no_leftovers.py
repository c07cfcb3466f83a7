"""No extracted-FMU folder is left in the temporary folder on any exit path: the FMUs are
extracted once into a cache keyed by their SHA-256 (vsphs.engine.fmucache), shared by the
processes and kept for the next run. Checked with a private TMPDIR and a private cache for the
command: after a sweep of 2 worker processes stopped by Ctrl-C or SIGTERM, and after a run
killed by SIGKILL, TMPDIR holds nothing of vsphs and the cache one folder per FMU (3)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from conftest import REPO, SCENARIOS, shortened


def env_for(tmp):
    tmpdir, cache = tmp / "tmp", tmp / "cache"
    tmpdir.mkdir()
    return {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmpdir),
            "VSPHS_FMU_CACHE": str(cache)}, tmpdir, cache


def leftovers(tmpdir):
    # multiprocessing's own pymp-* folders are removed by its resource tracker, a moment
    # after the parent: only what vsphs or fmpy would extract counts
    return sorted(p.name for p in tmpdir.iterdir() if not p.name.startswith("pymp-"))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_sweep_leaves_no_extracted_fmus(tmp_path, fmu_dir, sig):
    env, tmpdir, cache = env_for(tmp_path)
    sweep = shortened(SCENARIOS / "sweep_case1.toml", tmp_path, 0.5, (0.25, 0.5))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "vsphs", "sweep", str(sweep), "--fmu-dir",
                             str(fmu_dir), "--workers", "2", "--samples", "4000", "--out-dir",
                             str(out), "--no-plot", "--controllers", "deso", "--progress"],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        # readiness: the progress bar moves once the first run has finished (the workers
        # have extracted and instantiated the FMUs)
        seen = ""
        while "1/4000" not in seen and proc.poll() is None:
            seen += proc.stderr.read(1)
        os.killpg(proc.pid, sig)
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode in (130, 143)
    assert leftovers(tmpdir) == []
    assert sorted(p.name.split("-")[0] for p in cache.iterdir()) == [
        "vsphs_controller", "vsphs_plant", "vsphs_reference"]


def test_a_killed_run_leaves_no_extracted_fmus(tmp_path, fmu_dir):
    """SIGKILL runs no cleanup at all: only a cache makes this one clean."""
    env, tmpdir, cache = env_for(tmp_path)
    case = shortened(SCENARIOS / "case1_slow.toml", tmp_path, 400.0, (10.0, 400.0))
    proc = subprocess.Popen([sys.executable, "-m", "vsphs", "run", str(case), "--fmu-dir",
                             str(fmu_dir), "--progress"], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while "|" not in proc.stderr.read(1) and proc.poll() is None:
            pass                      # readiness: the progress bar, once the FMUs are loaded
        proc.kill()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert leftovers(tmpdir) == []
    assert len(list(cache.iterdir())) == 3
