"""The engine's front door, vsphs.engine.simulate / build_system: the paper's closed loop run
from Python without a scenario file gives what its scenario file gives, bit for bit; what the
builder derives (n_steps, order, variables) and what it and SystemDescription refuse."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from conftest import CLOSED_LOOP
from vsphs.engine import DescriptionError, build_system, simulate
from vsphs.engine.systemfile import read_system_file
from vsphs.study.paper import CONTROLLERS
from vsphs.study.scenario import load_scenario

REFERENCE_FMUS = Path(__file__).resolve().parents[1] / "reference_fmus"
VDP = REFERENCE_FMUS / "fmi2" / "VanDerPol.fmu"
FEEDTHROUGH = REFERENCE_FMUS / "fmi3" / "Feedthrough.fmu"

LOOP = [("reference.angle_ref", "controller.angle_ref"),
        ("reference.angle_ref_der", "controller.angle_ref_der"),
        ("plant.angle_meas", "controller.angle_meas"),
        ("controller.pump_speed_cmd", "plant.pump_speed_cmd")]


def test_the_closed_loop_from_python_is_its_scenario_file_bit_for_bit(fmu_dir, tmp_path):
    """Case 1's loop for 2 s with DESO-OFRBC: every recorded column identical."""
    mode = CONTROLLERS["deso"][0]
    fmus = {"reference": fmu_dir / "vsphs_reference.fmu",
            "controller": fmu_dir / "vsphs_controller.fmu",
            "plant": fmu_dir / "vsphs_plant.fmu"}
    res = simulate(fmus, connections=LOOP, start_values={"controller.mode": mode},
                   stop_time=2.0, step=1e-3)
    path = tmp_path / "loop.toml"
    path.write_text(f'name = "loop"\nstop_time = 2.0\nstep = 1e-3\n{CLOSED_LOOP}')
    sc = load_scenario(path, controller="deso", fmu_dir=fmu_dir)
    ref = simulate(sc)
    assert res.status == ref.status == "completed"
    assert res.columns == ref.columns and len(res.data) == 2001
    for c in res.columns:
        assert np.array_equal(res[c], ref[c]), c
    assert res.parameter("controller.mode") == mode


def test_the_builder_derives_steps_order_and_variables():
    desc = build_system({"ft": FEEDTHROUGH, "vdp": VDP},
                        connections=[("vdp.x0", "ft.Float64_continuous_input")],
                        stop_time=1.0, step=0.01, name="wired")
    assert desc.n_steps == 100
    # x0 is continuous: its consumer steps first and reads it at the start of the step
    assert desc.order == ["ft", "vdp"] and not desc.order_explicit
    assert "mu" in desc.fmus["vdp"].variables
    assert "vdp.x0" in desc.record and desc.recorded_rows == 101


def test_the_builder_and_the_system_file_give_the_same_system(tmp_path):
    path = tmp_path / "vdp.toml"
    path.write_text(f'name = "vdp"\nstop_time = 2.0\nstep = 0.01\n[fmus.m]\nfmu = "{VDP}"\n'
                    'parameters = { mu = 1.5 }\n')
    from_file = simulate(read_system_file(path))
    built = simulate({"m": VDP}, stop_time=2.0, step=0.01, start_values={"m.mu": 1.5},
                     name="vdp")
    assert from_file.columns == built.columns
    for c in built.columns:
        assert np.array_equal(from_file[c], built[c]), c


def test_defaults_come_from_the_default_experiment():
    # VanDerPol's modelDescription: DefaultExperiment stopTime 20, stepSize 1e-2
    res = simulate({"m": VDP}, output=["m.x0"])
    assert res.columns == ("time", "m.x0") and res.time[-1] == pytest.approx(20.0)
    assert len(res.data) == 2001


@pytest.mark.parametrize("kwargs, message", [
    (dict(stop_time=1.0, step=0.3), "whole multiple of step"),
    (dict(stop_time=1.0, step=0.01, start_values={"m.nope": 1.0}), "no variable 'nope'"),
    (dict(stop_time=1.0, step=0.01, start_values={"m.mu": float("nan")}), "finite"),
    (dict(stop_time=1.0, step=0.01, output=["m.x0", "m.x0"]), "listed twice"),
    (dict(stop_time=1.0, step=0.01, order=["m", "m"]), "exactly once"),
    (dict(stop_time=1.0, step=0.01, substeps={"q": 2}), "unknown FMU 'q'"),
    (dict(stop_time=1.0, step=0.01, events=[(0.5, "m.x0", 1.0)]), "expected an unconnected"),
])
def test_bad_input_is_refused_with_one_line_naming_it(kwargs, message):
    with pytest.raises(DescriptionError) as exc:
        simulate({"m": VDP}, **kwargs)
    text = str(exc.value)
    assert message in text and "\n" not in text and text.startswith("system 'system': ")


def test_a_hand_made_inconsistent_description_is_refused():
    """stop_time 1, step 0.01 and n_steps 50 would stop at t = 0.5 and say completed."""
    desc = build_system({"m": VDP}, stop_time=1.0, step=0.01)
    with pytest.raises(DescriptionError, match="n_steps = 50 does not match"):
        dataclasses.replace(desc, n_steps=50)
    with pytest.raises(DescriptionError, match="exactly once"):
        dataclasses.replace(desc, order=[])
    with pytest.raises(DescriptionError, match="names no variable"):
        dataclasses.replace(desc, record=["m.nope"])


def test_keywords_of_a_build_are_refused_with_a_built_system():
    desc = build_system({"m": VDP}, stop_time=1.0, step=0.01)
    with pytest.raises(DescriptionError, match="stop_time: given with a built system"):
        simulate(desc, stop_time=2.0)
