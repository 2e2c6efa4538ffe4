"""Properties over random valid robots under both contact laws (hypothesis): mirror symmetry,
determinism, batches equal to single runs, and sane summaries."""

from __future__ import annotations

import math
import os
import sys
from typing import Any

import ciliahop
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_model as rm

DURATION_S = 0.5


def _standing(r: dict[str, Any]) -> dict[str, Any]:
    """The anchored rest is defined for level tips (θ0 = 0), and soft-bending cilia at shallow
    angles or under heavy loads collapse (a refusal, tested elsewhere): robots that stand."""
    if r["contact.law"] != "anchored":
        return r
    return {
        **r,
        "body.theta0_rad": 0.0,
        "cilia.angle_deg": max(r["cilia.angle_deg"], 55.0),
        "cilia.count": max(r["cilia.count"], 4),
        "environment.gravity_m_s2": 5e-4,
    }


robots = st.fixed_dictionaries(
    {
        "cilia.count": st.integers(2, 8),
        "cilia.angle_deg": st.floats(35.0, 76.0),
        "cilia.stiffness_n_m": st.floats(5e2, 5e3),
        "cilia.friction_mu0": st.floats(0.05, 0.25),
        "motor.supply_voltage_v": st.floats(0.5, 4.0),
        "motor.initial_angle_rad": st.floats(0.0, 2 * math.pi),
        "body.theta0_rad": st.floats(-0.01, 0.01),
        "environment.gravity_m_s2": st.sampled_from([5e-4, 1e-2, 0.1]),
        "contact.law": st.sampled_from(["anchored", "printed"]),
    }
).map(lambda r: _standing(dict(r)))


# Derandomized: the same examples every run, so that CI cannot turn on a lucky draw.
SETTINGS = settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


def _with_roots(robot: dict) -> dict:
    n = robot["cilia.count"]
    return {**robot, "cilia.root_x_m": [0.035 - 0.07 * i / (n - 1) for i in range(n)]}


@pytest.mark.slow
@SETTINGS
@given(robots)
def test_mirror_image_follows_the_mirrored_trajectory(robot):
    # The anchored law at rtol 1e-12: its switches make the mirror's integration-error
    # difference grow (to 3e-7 rad at the default 1e-10 on some robots, 2e-11 at 1e-12).
    anchored = robot["contact.law"] == "anchored"
    tight = {"solver.rtol": 1e-12, "solver.atol": 1e-15} if anchored else {}
    a = ciliahop.simulate(DURATION_S, overrides={**_with_roots(robot), **tight}, rate_hz=200.0)
    mirrored = rm.mirror_params(a.params.to_core_dict())
    b = ciliahop.simulate(DURATION_S, preset=None, config=mirrored, rate_hz=200.0)
    # Printed law, round-off grown over the run: over 300 random robots the worst were 1e-11 m
    # (X), 6e-11 m (Z), 5e-11 rad (θ) and 7e-9 rad/s (ω). The anchored law holds the mirror to
    # integration tolerance (its switches are located to 1e-12 s, not bit for bit).
    bound = 1e-8 if anchored else 1e-9
    assert np.max(np.abs(a["x_m"] + b["x_m"])) < bound
    assert np.max(np.abs(a["z_m"] - b["z_m"])) < bound
    assert np.max(np.abs(a["theta_rad"] + b["theta_rad"])) < bound
    assert np.max(np.abs(a["motor_speed_rad_s"] + b["motor_speed_rad_s"])) < 1e-7
    if anchored:
        # A switch within 1e-12 s of a sample may fall on either side of it in the mirror.
        assert np.count_nonzero(a["contacts"] != b["contacts"]) <= 2
    else:
        np.testing.assert_array_equal(a["contacts"], b["contacts"])


@pytest.mark.slow
@SETTINGS
@given(robots)
def test_runs_are_deterministic_and_batches_equal_single_runs(robot):
    overrides = _with_roots(robot)
    single = ciliahop.simulate(DURATION_S, overrides=overrides, rate_hz=500.0)
    again = ciliahop.simulate(DURATION_S, overrides=overrides, rate_hz=500.0)
    batch = ciliahop.simulate_batch([{}, overrides], DURATION_S, rate_hz=500.0)
    for name in single.columns:
        np.testing.assert_array_equal(single[name], again[name])
        np.testing.assert_array_equal(single[name], batch[1][name])
    np.testing.assert_equal(single.summary, batch[1].summary)  # nan equals nan
    assert single.stats == batch[1].stats


@SETTINGS
@given(robots)
def test_summaries_are_consistent_with_the_columns(robot):
    anchored = robot["contact.law"] == "anchored"
    # The audit's residual is integration error: at rtol 1e-12 it is below 1e-6 of the budget
    # on every robot (at the default 1e-10 a slow-motor robot shows 4e-5).
    tight = {"solver.rtol": 1e-12, "solver.atol": 1e-15} if anchored else {}
    r = ciliahop.simulate(DURATION_S, overrides={**_with_roots(robot), **tight}, rate_hz=1000.0)
    s = r.summary
    assert s["displacement_m"] == r["x_m"][-1] - r["x_m"][0]
    assert math.isclose(s["mean_velocity_m_s"], s["displacement_m"] / DURATION_S)
    assert 0.0 <= s["contact_fraction"] <= 1.0
    assert np.all((r["contacts"] >= 0) & (r["contacts"] <= robot["cilia.count"]))
    assert s["max_abs_pitch_rad"] == np.max(np.abs(r["theta_rad"]))
    assert s["energy_drawn_j"] == r["energy_drawn_j"][-1] and s["energy_drawn_j"] > 0
    # Dissipation never decreases (to the round-off of the dense output between steps).
    dissipated = r["energy_dissipated_j"]
    assert np.all(np.diff(dissipated) >= -4 * np.finfo(float).eps * dissipated.max())
    # The energy audit: its running column ends at the summary's figure, and under the anchored
    # law nothing is created beyond integration error.
    assert math.isclose(
        r["energy_created_j"][-1], s["energy_created_j"], rel_tol=1e-9, abs_tol=1e-18
    )
    if anchored:
        budget = s["work_eccentric_j"] + s["dissipated_dampers_j"] + s["dissipated_friction_j"]
        assert abs(s["energy_created_j"]) <= 1e-6 * budget + 1e-16
    flying = r["contacts"] == 0
    if np.any(flying):
        assert s["max_hop_height_m"] == max(0.0, np.max(r["clearance_m"][flying]))
