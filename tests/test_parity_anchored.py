"""Parity of the Rust core's anchored law with the slow, independent NumPy/SciPy reference
(tests/reference_anchored.py, which never calls the core), on several parameter sets."""

from __future__ import annotations

import os
import sys

import ciliahop
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_anchored as ra

# 0.25 s: 26 samples, 123 to 247 touch-downs and as many lift-offs a case matched event for
# event, a quarter of the reference's cost of 0.5 s (the motor's spin-up makes the events denser)
DURATION_S = 0.25
RATE_HZ = 100.0
TIGHT = {"solver.rtol": 1e-11, "solver.atol": 1e-14}

CASES = {
    "table1": {},
    "slope 5° downhill": {"environment.slope_deg": 5.0},
    "four cilia": {"cilia.count": 4, "cilia.root_x_m": [0.03, 0.01, -0.01, -0.03]},
    "eq7 tip friction": {"contact.tip_friction": "eq7"},
    "reversed motor, 60°": {"motor.supply_voltage_v": -2.5, "cilia.angle_deg": 60.0},
    "off-centre motor axis": {"motor.force_point_x_m": 0.004, "motor.force_point_z_m": -0.002},
    "soft bending cilium": {
        "cilia.rot_stiffness_n_m_rad": 6e-6,
        "cilia.rot_damping_n_m_s_rad": 3e-6,
    },
    "DOP853 integrator": {"solver.method": "dop853"},
}


@pytest.mark.slow
@pytest.mark.parametrize("overrides", CASES.values(), ids=CASES.keys())
def test_anchored_core_matches_the_reference(overrides):
    result = ciliahop.simulate(DURATION_S, overrides={**overrides, **TIGHT}, rate_hz=RATE_HZ)
    assert result.ok, result.error
    info: dict = {}
    reference = ra.simulate_anchored_reference(
        result.params.to_core_dict(), DURATION_S, rate_hz=RATE_HZ, rtol=1e-11, atol=1e-14, info=info
    )
    assert len(reference["t_s"]) == len(result)
    # Observed over these cases in 0.25 s at most 2.6e-11 m (X), 4.8e-11 m (Z) and 2.2e-11 rad
    # (θ); the soft bending cilium reaches 9.9e-11 m (X), 2.0e-10 m (Z) and 1.6e-10 rad (θ) (in
    # 0.5 s: 1.9e-10 m, 3.4e-10 m, 4.4e-10 rad; in 1.5 s: 2.9e-10 m, 4.3e-10 m, 1.4e-9 rad). The
    # bounds are ten times that, far inside the 1e-6 m and 1e-5 rad asked of the law.
    for name, tolerance in [("x_m", 2e-9), ("z_m", 2e-9), ("theta_rad", 5e-9)]:
        error = np.max(np.abs(np.asarray(reference[name]) - result[name]))
        assert error < tolerance, f"{name}: {error:.3e}"
    assert info["touch_downs"] == result.stats["touch_down_events"]
    assert info["lift_offs"] == result.stats["lift_off_events"]
    assert result.stats["touch_down_events"] > 120  # observed 123 (four cilia) to 247


@pytest.mark.slow
@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"contact.tip_friction": "eq7"},
        {"cilia.angle_deg": 50.0},
        {"cilia.angle_deg": 40.0},
        {"environment.slope_deg": 5.0},
        {"cilia.count": 4, "cilia.root_x_m": [0.03, 0.01, -0.01, -0.03]},
    ],
    ids=["table1", "eq7", "50°", "40°", "slope 5°", "four cilia"],
)
def test_the_anchored_rest_matches_the_reference(overrides):
    params = ciliahop.load_params(overrides=overrides)
    start = ciliahop._core.start_state(params.to_core_dict())
    reference = ra.equilibrium_anchored(params.to_core_dict())
    assert start["modes"] == list(reference["modes"])
    for key in ("x_m", "z_m"):
        assert abs(start[key] - reference[key]) < 1e-12, key
    assert abs(start["theta_rad"] - reference["theta_rad"]) < 1e-10
    anchors = np.asarray(start["anchors_m"], dtype=float)
    np.testing.assert_allclose(anchors, np.asarray(reference["anchors_m"], float), atol=1e-12)
