"""FMI 3.0 array variables (the Reference-FMU StateSpace, tests/reference_fmus: A, B, C, D, x0,
u, y and x are arrays): the engine exchanges one value per variable, so an array that a
scenario would connect, record or set is refused at load, in one line naming it and saying what
is expected; the FMU's scalar variables stay usable. Its array start values used to reach
parse_start and raise "could not convert string to float: '1 0 0 0 1 0 0 0 1'"."""
from __future__ import annotations

from pathlib import Path

import pytest

from vsphs.engine.description import is_array, is_supported
from vsphs.study.scenario import ScenarioError, load_scenario

STATE_SPACE = Path(__file__).resolve().parents[1] / "reference_fmus" / "fmi3" / "StateSpace.fmu"


def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "ss.toml"
    path.write_text(f'name = "ss"\nstop_time = 1.0\nstep = 0.1\n[fmus.ss]\nfmu = "{STATE_SPACE}"\n')
    return path


def test_the_array_variables_are_recognised():
    from fmpy import read_model_description
    md = read_model_description(str(STATE_SPACE))
    arrays = sorted(v.name for v in md.modelVariables if is_array(v))
    assert arrays == ["A", "B", "C", "D", "der(x)", "u", "x", "x0", "y"]
    assert not any(is_supported(v) for v in md.modelVariables if is_array(v))


def test_the_default_record_would_hold_an_array_output_and_is_refused(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario(tmp_path))
    msg = str(info.value)
    assert "\n" not in msg and "ss.y: an array output of StateSpace.fmu" in msg and \
        "[record] variables" in msg, msg


@pytest.mark.parametrize("extra, fragment", [
    ('[record]\nvariables = ["ss.y"]', "ss.y: an array variable (1 dimensions, FMI 3.0);"
                                       " expected a scalar variable"),
    ('[record]\nvariables = ["ss.x"]', "ss.x: an array variable"),
])
def test_recording_an_array_is_refused_naming_it(tmp_path, extra, fragment):
    path = tmp_path / "ss.toml"
    path.write_text(f'name = "ss"\nstop_time = 1.0\nstep = 0.1\n[fmus.ss]\nfmu = "{STATE_SPACE}"\n'
                    f'{extra}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert fragment in str(info.value), str(info.value)


def test_setting_an_array_parameter_is_refused_naming_it(tmp_path):
    path = tmp_path / "ss.toml"
    path.write_text(f'name = "ss"\nstop_time = 1.0\nstep = 0.1\n[fmus.ss]\nfmu = "{STATE_SPACE}"\n'
                    'parameters = { A = 2.0 }\n[record]\nvariables = []\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "A is an array variable (2 dimensions, FMI 3.0); expected a scalar parameter" in \
        str(info.value), str(info.value)


def test_an_fmu_with_arrays_runs_for_its_scalar_variables(tmp_path):
    """Recording nothing of it (only time), the FMU loads, initializes with its own start
    values (the array ones left to it) and steps to the end."""
    from vsphs.engine.execution import Simulator
    path = tmp_path / "ss.toml"
    path.write_text(f'name = "ss"\nstop_time = 1.0\nstep = 0.1\n[fmus.ss]\nfmu = "{STATE_SPACE}"\n'
                    '[record]\nvariables = []\n')
    sc = load_scenario(path)
    with Simulator(sc) as sim:
        res = sim.run(progress=False)
    assert res.completed and len(res.data) == 11 and res.data["time"][-1] == 1.0
