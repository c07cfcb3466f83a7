"""Values with units (vsphs.engine.units): converted by the FMU's own UnitDefinitions and
DisplayUnits, or by pint; a wrong dimension is a one-line error naming the value and the
variable's unit; a bare number stays in the variable's unit (SI)."""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from vsphs.engine.description import check_value
from vsphs.engine.units import UnitError, parse_quantity


@pytest.fixture(scope="module")
def plant(fake_fmu_dir):
    md = read_model_description(str(fake_fmu_dir / "vsphs_plant.fmu"))
    return md, {v.name: v for v in md.modelVariables}


# Expected values are the exact conversions (SI definitions of the units) evaluated in double
# precision; the tolerance, 1e-15 relative (about 4.5 ulp), covers the display-unit factor
# written to 17 digits in modelDescription.xml (1 ulp), pint's chained factors (a few
# roundings) and the roundings of the expected expression itself.
@pytest.mark.parametrize("name, text, expected", [
    ("phi0", "20 deg", math.radians(20.0)),             # the FMU's display unit deg
    ("pump_speed_cmd", "1500 rpm", 1500 * 2 * math.pi / 60),   # display unit rpm
    ("p_relief", "160 bar", 160e5),                      # pint: 1 bar = 1e5 Pa
    ("C_t", "2.6 L/min/MPa", 2.6e-3 / 60 / 1e6),         # pint: m^3/(s Pa)
    ("tau_ext", "5 kN*m", 5000.0),
    ("phi0", "0.25 rad", 0.25),                          # the variable's own unit
    ("phi0", "0.25", 0.25),                              # a bare number: as it stands
])
def test_values_with_units_become_the_variables_unit(plant, name, text, expected):
    md, v = plant
    got = parse_quantity(text, v[name], md.unitDefinitions)
    assert got == pytest.approx(expected, rel=1e-15, abs=0.0)
    assert check_value(v[name], text, md.unitDefinitions) == got


@pytest.mark.parametrize("name, text, words", [
    ("phi0", "20 m", ["'20 m'", "phi0", "rad"]),
    ("p_relief", "160 rpm", ["'160 rpm'", "p_relief", "Pa"]),
    ("tau_ext", "3 parsecs per fortnight", ["'3 parsecs per fortnight'"]),
    ("phi0", "twenty deg", ["expected a number", "'twenty deg'"]),
])
def test_a_wrong_unit_is_a_one_line_error_naming_value_and_unit(plant, name, text, words):
    md, v = plant
    with pytest.raises(UnitError) as exc:
        parse_quantity(text, v[name], md.unitDefinitions)
    msg = str(exc.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_a_converted_value_still_meets_the_declared_range(plant):
    md, v = plant      # phi_min's declared range is [-1e3, 1e3] rad
    with pytest.raises(ValueError, match="outside the declared range"):
        check_value(v["phi_min"], "1e6 deg", md.unitDefinitions)
