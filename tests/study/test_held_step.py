"""What the default controller does on a held reference (scenarios/held_step.toml: a smooth
20 deg step at 1-2 s to 25 deg, then held to 70 s, 10 kg), pinned: the drift of the estimates
that the observer's slow mode allows (docs/controller.md, "The observer's real dynamics"), and
whether the actuator hunts.  With the default filters it does not; with tau1 = 3 ms, tau2 = 1 ms
it hunts (a stick-slip cycle near 4 Hz), which shows that the hunting check can fail."""
from __future__ import annotations

import numpy as np
import pytest

from fmi_harness import REPO
from vsphs.study.master import System
from vsphs.study.paper import controller_mode
from vsphs.study.scenario import load_scenario

pytestmark = pytest.mark.slow
HOLD = (10.0, 70.0)
COUNT = 360.0 / (4 * 5000)  # one encoder count [deg]


@pytest.fixture(scope="module")
def runs(fmu_dir):
    sc = load_scenario(REPO / "scenarios" / "held_step.toml", fmu_dir=fmu_dir)
    out = {}
    with System(sc) as system:
        for ctrl in ("deso", "seso"):
            for label, extra in (("default", {}),
                                 ("tau 3/1 ms", {"controller.tau1": 3e-3, "controller.tau2": 1e-3})):
                r = system.run(parameters={"controller.mode": controller_mode(ctrl), **extra},
                               progress=False)
                out[ctrl, label] = r
    return out


def hold(r, name):
    sel = (r.time >= HOLD[0]) & (r.time < HOLD[1])
    return r.time[sel], r[name][sel]


def hunting(r) -> tuple[float, float, float]:
    """(fraction of the hold's samples with |w| > 1e-3 rad/s, peak-to-peak error over the last
    10 s [deg], frequency of the error's largest spectral peak over the hold [Hz])."""
    t, w = hold(r, "plant.velocity")
    _, ref = hold(r, "reference.angle_ref")
    _, phi = hold(r, "plant.angle")
    e = np.degrees(ref - phi)
    last = t >= HOLD[1] - 10.0
    spec = np.abs(np.fft.rfft(e - e.mean()))
    f = np.fft.rfftfreq(len(e), t[1] - t[0])
    return float(np.mean(np.abs(w) > 1e-3)), float(np.ptp(e[last])), float(f[1 + np.argmax(spec[1:])])


@pytest.mark.parametrize("ctrl", ["deso", "seso"])
def test_no_hunting_at_the_defaults(runs, ctrl):
    """The actuator stands still over the hold: it moves faster than 1e-3 rad/s in no sample
    (measured 0), and the error's peak-to-peak over the last 10 s is below one encoder count,
    0.018 deg (measured 0.000 DESO, 0.0008 SESO): what is left is the encoder's quantization."""
    moving, p2p, _ = hunting(runs[ctrl, "default"])
    assert moving < 1e-3, moving
    assert p2p < COUNT, p2p


@pytest.mark.parametrize("ctrl", ["deso", "seso"])
def test_hunting_with_the_filters_at_tau2_equal_to_ts(runs, ctrl):
    """The counter-check: with tau1 = 3 ms, tau2 = 1 ms the same loop hunts: the actuator moves
    in almost every sample (measured 97.5 %), the error swings by about 1 deg peak to peak
    (measured 1.04-1.05), at 3.5-5 Hz (measured 4.05 DESO, 4.3 SESO)."""
    moving, p2p, f = hunting(runs[ctrl, "tau 3/1 ms"])
    assert moving > 0.5, moving
    assert p2p > 0.5, p2p
    assert 3.5 < f < 5.0, f


@pytest.mark.parametrize("ctrl", ["deso", "seso"])
def test_estimates_drift_at_the_slow_modes_rate(runs, ctrl):
    """Over the hold, xe1_hat falls linearly at about -29 rad/s^3 per second (measured -29.4
    DESO, -29.3 SESO; x3_hat -0.040 and -0.035 rad/s^2 per s): the observer's slow mode
    (-0.0014 1/s at standstill, a time constant of 12 min, docs/controller.md) lets the
    matched-disturbance estimate wander along the direction its innovation hardly corrects,
    while the angle stays put.  A straight line fits it (residual rms below 1 % of the change
    over the hold); the bounds, -35 to -24 rad/s^3 per s, allow about 20 % for what the plant's
    integrator tolerance and its check-valve flows may do to the rate."""
    t, xe1 = hold(runs[ctrl, "default"], "controller.xe1_hat")
    p = np.polyfit(t, xe1, 1)
    resid = xe1 - np.polyval(p, t)
    assert -35.0 < p[0] < -24.0, p[0]
    assert np.sqrt(np.mean(resid ** 2)) < 0.01 * abs(p[0]) * (HOLD[1] - HOLD[0]), resid.std()
