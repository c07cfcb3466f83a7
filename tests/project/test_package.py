"""The pip-installable package: the wheel carries the three FMUs (built by CMake through
scikit-build-core) and the shipped scenarios, and installed in a fresh virtual environment its
`vsphs` command runs a shipped scenario from any folder, finding the installed FMUs.

To keep CI short the wheel is built without build isolation (scikit-build-core and fmpy come
from the test environment, see requirements.txt) and the fresh environment reaches the other
dependencies through a .pth file instead of downloading them again; its own site-packages come
first, so `vsphs` is the wheel's. The full path, `python -m venv v && v/bin/pip install .`,
downloads the build backend and the dependencies from PyPI (docs/engine.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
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
    assert "vsphs = vsphs.cli.main:entry" in scripts


def test_installed_command_runs_a_shipped_scenario_from_any_folder(wheel, tmp_path):
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True).stdout.strip()
    Path(site, "test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    p = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index",
                        "--disable-pip-version-check", "-q", str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VSPHS_FMU_DIR")}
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
