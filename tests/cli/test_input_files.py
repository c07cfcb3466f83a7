"""Every file the CLI reads is a regular file of bounded size, decoded with a one-line error:
a scenario or parameter overlay with bad UTF-8 (was a UnicodeDecodeError traceback), /dev/zero
given as one (was a MemoryError from an unbounded read), a pipe, a folder, a file beyond the
size bound (sparse, so the test writes nothing), and a result CSV or its metadata the same way.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, SCENARIOS
from vsphs.engine.files import TEXT_LIMIT

ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def vsphs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vsphs", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120, env=ENV)


def one_line_error(p: subprocess.CompletedProcess, *fragments: str) -> None:
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    for f in fragments:
        assert f in lines[0], lines[0]


def bad_inputs(tmp: Path, good: bytes) -> dict[str, tuple[str, str]]:
    """name: (path, what the message says)."""
    latin = tmp / "latin1.toml"
    latin.write_bytes(good.replace(b"description", b"# caf\xe9\ndescription", 1))
    big = tmp / "big.toml"
    with open(big, "wb") as f:
        f.truncate(TEXT_LIMIT + 1)     # sparse: no data written
    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    return {"bad UTF-8": (str(latin), "is not UTF-8 text (byte 0xe9 at offset"),
            "/dev/zero": ("/dev/zero", "as a regular file, but it is a device"),
            "pipe": (str(fifo), "as a regular file, but it is a pipe"),
            "folder": (str(tmp), "as a regular file, but it is a folder"),
            "too large": (str(big), "is 16.0 MiB; expected at most 16 MiB")}


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    return bad_inputs(tmp_path_factory.mktemp("bad"),
                      (SCENARIOS / "case1_slow.toml").read_bytes())


@pytest.mark.parametrize("case", ["bad UTF-8", "/dev/zero", "pipe", "folder", "too large"])
def test_a_scenario_that_is_not_a_bounded_text_file_is_refused_in_one_line(bad, fmu_dir, case):
    path, fragment = bad[case]
    one_line_error(vsphs("describe", path, "--fmu-dir", str(fmu_dir)), path, "scenario file",
                   fragment)


@pytest.mark.parametrize("case", ["bad UTF-8", "/dev/zero", "too large"])
def test_a_parameter_file_that_is_not_a_bounded_text_file_is_refused_in_one_line(
        bad, fmu_dir, tmp_path, case):
    path, fragment = bad[case]
    one_line_error(vsphs("run", str(SCENARIOS / "case1_slow.toml"), "--fmu-dir", str(fmu_dir),
                         "--params-file", path, "--out", str(tmp_path / "r.csv")),
                   path, "parameter file", fragment)
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("case", ["bad UTF-8 CSV", "/dev/zero", "folder", "bad UTF-8 metadata"])
def test_a_result_file_that_is_not_a_bounded_text_file_is_refused_in_one_line(tmp_path, case):
    csv = tmp_path / "r.csv"
    csv.write_bytes(b'"time","x"\n0.0,1.0\n1.0,2.0\n')
    if case == "bad UTF-8 CSV":
        csv.write_bytes(b'"time","\xff"\n0.0,1.0\n')
        path, fragment = str(csv), "is not a result CSV"
    elif case == "/dev/zero":
        path, fragment = "/dev/zero", "as a regular file, but it is a device"
    elif case == "folder":
        path, fragment = str(tmp_path), "as a regular file, but it is a folder"
    else:
        (tmp_path / "r.meta.json").write_bytes(b'{"scenario": "caf\xe9"}')
        path, fragment = str(csv), "result metadata is not UTF-8 text"
    one_line_error(vsphs("plot", path, "--out-dir", str(tmp_path / "plots")), fragment)
