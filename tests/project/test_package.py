"""The pip-installable package: the wheel carries the three FMUs (built by CMake through
scikit-build-core) and the shipped scenarios, and installed in a fresh virtual environment its
`vsphs` command runs a shipped scenario from any folder, finding the installed FMUs.

To keep CI short the wheel is built without build isolation (scikit-build-core and fmpy come
from the test environment, see requirements.txt). The fresh environment gets nothing from the
test environment: pip installs the wheel there with the dependencies the wheel declares (from
the package registry, at the versions of requirements.txt, which pip's cache usually holds), so
that a command whose dependency pyproject.toml leaves out, or whose data file the wheel leaves
out, fails here. Every subcommand of the parser runs once, from a folder outside the checkout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    pytest.importorskip("scikit_build_core")
    out = tmp_path_factory.mktemp("wheel")
    build = tmp_path_factory.mktemp("wheel_build")
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-build-isolation",
                        "--no-deps", "--disable-pip-version-check", "-w", str(out),
                        f"--config-settings=build-dir={build}", str(REPO)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    wheels = list(out.glob("vsphs-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_wheel_contains_fmus_scenarios_and_the_command(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        entry = next(n for n in names if n.endswith("entry_points.txt"))
        scripts = z.read(entry).decode()
    for fmu in ("vsphs_plant", "vsphs_controller", "vsphs_reference"):
        assert f"vsphs/fmus/{fmu}.fmu" in names
    for sc in ("case1_slow", "case2_fast", "sweep_case1"):
        assert f"vsphs/scenarios/{sc}.toml" in names
    assert "vsphs/engine/execution.py" in names and "vsphs/study/dask_task.py" in names
    assert "vsphs/vsphs_stepper.so" in names          # the compiled stepping kernel
    for case in ("case1_slow", "case2_fast"):          # what `check` and `references` read
        for ctrl in ("deso", "seso", "pid"):
            assert f"vsphs/references/{case}/{ctrl}.csv" in names
    assert "vsphs/references/manifest.json" in names
    assert "vsphs = vsphs.cli.main:entry" in scripts


SHORT = """name = "short"
stop_time = 0.5
step = 1e-3
metric_window = [0.2, 0.5]
connections = [
  ["reference.angle_ref", "controller.angle_ref"],
  ["reference.angle_ref_der", "controller.angle_ref_der"],
  ["plant.angle_meas", "controller.angle_meas"],
  ["controller.pump_speed_cmd", "plant.pump_speed_cmd"],
]
[fmus.reference]
fmu = "vsphs_reference.fmu"
parameters = { shape = 1, offset = 0.0872664626, amplitude = 0.5235987756, omega = 0.3141592654 }
[fmus.controller]
fmu = "vsphs_controller.fmu"
[fmus.plant]
fmu = "vsphs_plant.fmu"
parameters = { load_mass = 10.0, phi0 = 0.0872664626 }
[[events]]
time = 0.25
set = { "plant.tau_ext" = 1.0 }
[metrics]
error = ["reference.angle_ref", "plant.angle"]
energy = "plant.pump_energy"
[sweep]
samples = 2
seed = 1
controllers = ["pid"]
[sweep.parameters]
"plant.load_mass" = { uniform = [9.0, 11.0] }
"""


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A fresh virtual environment with the wheel and its declared dependencies only."""
    env_dir = tmp_path_factory.mktemp("fresh") / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    p = subprocess.run([str(py), "-m", "pip", "install", "--disable-pip-version-check", "-q",
                        "--constraint", str(REPO / "requirements.txt"), str(wheel)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VSPHS_FMU_DIR", "VIRTUAL_ENV")}
    env["MPLBACKEND"] = "Agg"
    return env_dir, env


def test_installed_command_runs_a_shipped_scenario_from_any_folder(installed, tmp_path):
    env_dir, env = installed
    py = env_dir / "bin" / "python"
    anywhere = tmp_path / "somewhere"
    anywhere.mkdir()
    where = subprocess.run([str(py), "-c", "import vsphs; print(vsphs.__file__)"], cwd=anywhere,
                           env=env, capture_output=True, text=True)
    assert where.stdout.strip().startswith(str(env_dir)), where
    kernel = subprocess.run([str(py), "-c", "from vsphs.engine.kernel import find_library,"
                             " load_library; load_library(); print(find_library())"],
                            cwd=anywhere, env=env, capture_output=True, text=True)
    assert kernel.stdout.strip().startswith(str(env_dir)), kernel   # the wheel's kernel
    p = subprocess.run([str(env_dir / "bin" / "vsphs"), "run", "case1_slow", "--controller",
                        "deso", "--json", "-q", "--out", "r.csv"], cwd=anywhere, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["scenario"] == "case1_slow" and report["controller"] == "deso"
    assert report["steps"] == 40000 and (anywhere / "r.csv").is_file()
    meta = json.loads((anywhere / "r.meta.json").read_text())
    assert meta["completed"]
    # the same FMU sources and compiler as build/: the same closed loop, bit for bit
    from vsphs.study.master import simulate
    from vsphs.study.metrics import metrics_of
    from vsphs.study.scenario import load_scenario
    from conftest import BUILD
    if (BUILD / "vsphs_plant.fmu").is_file():
        here = metrics_of(simulate(load_scenario(REPO / "scenarios" / "case1_slow.toml",
                                                 controller="deso", fmu_dir=BUILD),
                                   progress=False))
        assert report["M_e"] == here.M_e and report["sigma_e"] == here.sigma_e
    # the FMU directory defaults to the installed FMUs (no build/ beside the package)
    p = subprocess.run([str(env_dir / "bin" / "vsphs"), "describe", "case2_fast"],
                       cwd=anywhere, env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert str(env_dir) in p.stdout and "vsphs/fmus/vsphs_plant.fmu" in p.stdout


def _subcommands() -> set[str]:
    from vsphs.cli.main import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return set(sub.choices)


def test_every_subcommand_runs_from_the_installed_package(installed, tmp_path):
    """Each subcommand once, as a user of the wheel would call it, on a 0.5 s scenario (the
    shipped references: full-length runs) from a folder that is not the checkout. libcosim is
    an extra (vsphs[osp]), not installed here: it must say which extra to install."""
    env_dir, env = installed
    exe = str(env_dir / "bin" / "vsphs")
    (tmp_path / "short.toml").write_text(SHORT, encoding="utf-8")
    (tmp_path / "held.toml").write_text(SHORT.replace('name = "short"', 'name = "held"'),
                                        encoding="utf-8")

    def vsphs(*argv: str, expect: int = 0) -> subprocess.CompletedProcess:
        p = subprocess.run([exe, *argv], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=600)
        assert p.returncode == expect, f"vsphs {' '.join(argv)}: exit {p.returncode}\n" \
            + p.stdout[-2000:] + p.stderr[-2000:]
        assert "Traceback" not in p.stderr, p.stderr
        return p

    ran: set[str] = set()

    def run(*argv: str, expect: int = 0) -> subprocess.CompletedProcess:
        ran.add(argv[0])
        return vsphs(*argv, expect=expect)

    run("describe", "short.toml")
    assert json.loads(run("run", "short.toml", "--controller", "pid", "--out", "short.csv",
                          "--json", "-q").stdout)["steps"] == 500
    run("plot", "short.csv", "--out-dir", "figs")
    assert list((tmp_path / "figs").glob("*.png"))
    run("compare", "short.toml", "--json", "-q", "--out-dir", "cmp", "--plot-dir", "cmpfig")
    run("cases", "short.toml", "--json", "-q", "--out-dir", "cases")
    assert (tmp_path / "cases" / "summary.md").is_file()
    run("sweep", "short.toml", "--workers", "0", "--json", "-q", "--out-dir", "sweep")
    assert (tmp_path / "sweep" / "samples.csv").is_file()
    run("tune", "short.toml", "--controller", "pid", "--budget", "2", "--workers", "0",
        "--holdout", "held.toml", "--holdout-samples", "0", "-q", "--out", "tuned.toml")
    assert (tmp_path / "tuned.toml").is_file()        # cma, imported by tune and fair
    run("fair", "--cases", "short.toml", "--controllers", "pid", "--budget", "2", "--robust",
        "1", "--holdout-samples", "0", "--workers", "0", "-q", "--out-dir", "fair")
    run("baseline", "short.toml", "--controllers", "pid", "--out", "base", "-q")
    run("check", "short.csv", "base")
    # a full-length run against the reference shipped in the wheel
    vsphs("run", "case1_slow", "--controller", "pid", "--out", "pid.csv", "-q")
    run("check", "pid.csv")
    assert "ok" in run("references", "--check").stdout.lower()
    p = vsphs("references", expect=2)        # the installed references are not overwritten
    assert "--out-dir" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    p = run("bode", "sine_sweep", "--controller", "deso", "--json", "-q", "--out-dir", "bode")
    assert Path(json.loads(p.stdout)["png"]).is_file()
    run("export", "short.toml", "--format", "ssp", "--out", "short.ssp")
    assert (tmp_path / "short.ssp").is_file()
    p = run("libcosim", "short.toml", expect=1)
    assert "pip install 'vsphs[osp]'" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert ran == _subcommands(), f"not run: {_subcommands() - ran}"
