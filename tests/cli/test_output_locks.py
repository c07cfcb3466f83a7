"""One writer per output folder or file (vsphs.engine.lock): while a vsphs process holds an
output, every other writer of it (sweep, run --out, cases, tune, fair, baseline) is refused in
one line naming the holder, before it writes anything; the OS releases the lock when the holder
dies, even by SIGKILL. Two sweeps into one --out-dir at once: the second is refused (both
used to exit 0 and one's rows were lost)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, SCENARIOS, shortened
from vsphs.engine.lock import OutputLock, lock_path

ENV = {**os.environ, "PYTHONPATH": str(REPO)}

HOLDER = """
import sys
from vsphs.engine.lock import OutputLock
with OutputLock(sys.argv[1], folder=sys.argv[2] == "folder", what="--out", error=RuntimeError):
    print("locked", flush=True)
    sys.stdin.read()          # until the test closes stdin (or kills this process)
"""


class Holder:
    """A process holding the lock of ``target``; ready once it has printed "locked"."""

    def __init__(self, target: Path, folder: bool):
        self.proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(target),
                                      "folder" if folder else "file"], env=ENV,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "locked"   # the readiness signal

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


def vsphs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vsphs", *args], cwd=REPO, env=ENV,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    return shortened(SCENARIOS / "sweep_case1.toml", tmp_path_factory.mktemp("sw"), 0.5,
                     (0.25, 0.5))


def writers(tmp: Path, fmu: str, sweep: Path) -> dict[str, tuple[Path, bool, list[str]]]:
    """command: (the output it writes, a folder?, its arguments)."""
    case = str(SCENARIOS / "case1_slow.toml")
    common = ["--fmu-dir", fmu]
    return {
        "sweep": (tmp / "sweep", True, ["sweep", str(sweep), "--samples", "1", "--workers", "0",
                                        "--out-dir", str(tmp / "sweep"), "--no-plot", *common]),
        "run": (tmp / "run.csv", False, ["run", case, "--out", str(tmp / "run.csv"), *common]),
        "cases": (tmp / "cases", True, ["cases", "--out-dir", str(tmp / "cases"), *common]),
        "tune": (tmp / "t.toml", False, ["tune", str(sweep), "--controller", "pid", "--budget",
                                         "2", "--workers", "0", "--out", str(tmp / "t.toml"),
                                         *common]),
        "fair": (tmp / "fair", True, ["fair", "--out-dir", str(tmp / "fair"), "--budget", "2",
                                      "--workers", "0", *common]),
        "baseline": (tmp / "base", True, ["baseline", case, "--out", str(tmp / "base"),
                                          *common]),
    }


@pytest.mark.parametrize("command", ["sweep", "run", "cases", "tune", "fair", "baseline"])
def test_a_second_writer_is_refused_while_the_first_holds_the_output(
        tmp_path, fmu_dir, sweep_file, command):
    target, folder, args = writers(tmp_path, str(fmu_dir), sweep_file)[command]
    if folder:
        target.mkdir()
    holder = Holder(target, folder)
    try:
        p = vsphs(*args)
    finally:
        holder.close()
    assert p.returncode == 2, (p.returncode, p.stderr[-3000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-3000:]
    assert f"{target}: another vsphs process is writing it (pid {holder.proc.pid}" in lines[0], \
        lines[0]
    written = sorted(q.name for q in target.iterdir()) if folder else [target.exists()]
    assert written in ([], [False]), written      # nothing written, the lock file removed


def test_the_lock_is_released_when_its_holder_is_killed(tmp_path):
    """SIGKILL runs no cleanup: the kernel drops the flock, and the next writer takes it."""
    holder = Holder(tmp_path, folder=True)
    with pytest.raises(RuntimeError, match=f"pid {holder.proc.pid}"):
        OutputLock(tmp_path, folder=True, what="--out-dir", error=RuntimeError).acquire()
    holder.kill()
    assert lock_path(tmp_path, folder=True).exists()     # left behind by the killed holder
    with OutputLock(tmp_path, folder=True, what="--out-dir", error=RuntimeError):
        assert f"pid {os.getpid()}" in lock_path(tmp_path, folder=True).read_text()
    assert not lock_path(tmp_path, folder=True).exists()


def test_two_sweeps_into_one_folder_at_once(tmp_path, fmu_dir, sweep_file):
    """The issue's race: a long sweep runs; a second one into its --out-dir is refused (exit 2)
    while the first goes on; the first, stopped with Ctrl-C, keeps all its rows."""
    out = tmp_path / "o"
    first = subprocess.Popen([sys.executable, "-m", "vsphs", "sweep", str(sweep_file),
                              "--fmu-dir", str(fmu_dir), "--workers", "0", "--samples", "4000",
                              "--controllers", "deso", "--out-dir", str(out), "--no-plot",
                              "--progress"],
                             cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        # readiness: the progress bar's first update, written once the lock is held
        for line in iter(lambda: first.stderr.read(1), ""):
            if line == "|":
                break
        second = vsphs("sweep", str(sweep_file), "--fmu-dir", str(fmu_dir), "--workers", "0",
                       "--samples", "2", "--controllers", "deso", "--out-dir", str(out),
                       "--no-plot")
        assert second.returncode == 2, second.stderr[-2000:]
        assert f"pid {first.pid}" in second.stderr and "choose another --out-dir" in second.stderr
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 130, err
    kept = (out / "samples.partial.csv").read_text().splitlines()
    assert kept[0].startswith("sample,controller") and all(
        line.split(",")[1] == "deso" for line in kept[1:])
