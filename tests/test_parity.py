"""Parity of the Rust core with the slow, independent NumPy/SciPy reference of the same
equations (tests/reference_model.py, which never calls the core), on several parameter sets."""

from __future__ import annotations

import os
import sys

import ciliahop
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_model as rm

DURATION_S = 5.0
# The stick phases under Earth gravity switch thousands of times a second and the reference
# steps through every switch in Python (about 57 s for 5 s): 2 s hold 5,000 slip and stick
# events and already reach the largest differences of the 5 s run.
DURATIONS_S = {"earth gravity, stick phases": 2.0}
RATE_HZ = 200.0
TIGHT = {"solver.rtol": 1e-10, "solver.atol": 1e-13}

CASES = {
    "table1": {},
    "angle 60°, 2.5 V": {"cilia.angle_deg": 60.0, "motor.supply_voltage_v": 2.5},
    "smooth friction, reversed motor": {
        "contact.friction_law": "smooth",
        "motor.supply_voltage_v": -3.0,
    },
    "inductance, damping, duty ramp": {
        "motor.inductance_h": 2e-3,
        "motor.viscous_damping_n_m_s_rad": 2e-7,
        "motor.duty": [[0.0, 0.3], [1.0, 1.0]],
    },
    "slope 5° downhill, gravity load torque": {
        "environment.slope_deg": 5.0,
        "environment.gravity_m_s2": 2e-3,
        "motor.gravity_load_torque": True,
    },
    "earth gravity, stick phases": {
        "environment.gravity_m_s2": 9.81,
        "cilia.angle_deg": [70.0, 110.0] * 4,
    },
    "segmented integrator": {"solver.method": "segmented"},
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES.keys())
def test_core_matches_the_reference(case):
    overrides = CASES[case]
    duration_s = DURATIONS_S.get(case, DURATION_S)
    result = ciliahop.simulate(
        duration_s, preset="paper", overrides={**overrides, **TIGHT}, rate_hz=RATE_HZ
    )
    info: dict = {}
    reference = rm.simulate_reference(
        result.params.to_core_dict(), duration_s, rate_hz=RATE_HZ, info=info
    )
    assert len(reference["t_s"]) == len(result)
    np.testing.assert_array_equal(reference["t_s"], result["t_s"])
    # Observed over these cases at most 6.2e-10 m (X), 7.5e-11 m (Z) and 1.3e-9 rad (θ), all
    # three in the smooth-friction case (the others 4e-11 m and 1.2e-9 rad and below): the
    # bounds are about ten times that.
    for name, tolerance in [("x_m", 1e-8), ("z_m", 1e-9), ("theta_rad", 2e-8)]:
        error = np.max(np.abs(reference[name] - result[name]))
        assert error < tolerance, f"{name}: {error:.3e}"
    # The motor is decoupled from the contacts: observed at most 2.3e-6 rad/s (with the
    # inductance and the duty ramp; 4e-12 rad/s elsewhere) of about 885 rad/s.
    speed_error = np.max(np.abs(reference["motor_speed_rad_s"] - result["motor_speed_rad_s"]))
    assert speed_error < 3e-5
    np.testing.assert_array_equal(reference["contacts"], result["contacts"])
    # The same touch-downs and lift-offs at the same times. (Slip and stick switches are not
    # compared one by one: when the tips of a group reach zero slip within round-off of each
    # other, one implementation may handle them as one instant and the other as several, and
    # split the statically indeterminate friction differently among the tips, with the same
    # motion of the body.)
    core_contacts = _clusters(result.events["t_s"][result.events["kind"] == "contact"])
    reference_contacts = _clusters(_contact_switch_times(info["mode_log"]))
    assert len(core_contacts) == len(reference_contacts)
    if len(core_contacts):
        # Late in a run a grazing touch-down amplifies a 1e-12 m difference into time.
        assert np.max(np.abs(core_contacts - reference_contacts)) < 1e-6
    flying = overrides.get("environment.gravity_m_s2", 5e-4) < 1.0
    assert len(core_contacts) > 0 if flying else len(core_contacts) == 0


def _contact_switch_times(mode_log) -> np.ndarray:
    """Times at which some cilium went from the air to the surface or back."""
    times, previous = [], None
    for t, modes in mode_log:
        touching = tuple(m != "air" for m in modes)
        if previous is not None and touching != previous:
            times.append(float(t))
        previous = touching
    return np.asarray(times)


def _clusters(times_s: np.ndarray, gap_s: float = 1e-7) -> np.ndarray:
    """The first time of each run of event times closer than `gap_s` to the previous one."""
    t = np.sort(times_s)
    if len(t) == 0:
        return t
    return t[np.concatenate([[True], np.diff(t) > gap_s])]
