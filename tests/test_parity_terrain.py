"""Both contact laws on terrain (docs/model.md, "Terrain"). The anchored law against the slow,
independent NumPy/SciPy reference (tests/reference_anchored.py, which never calls the core) on
a sampled sinusoid with friction patches and on a step; and the core against its own flat model
where the terrain is flat (a profile of two points) or a constant slope (equal to
`environment.slope_deg` after rotating the coordinates), for both laws."""

from __future__ import annotations

import math
import os
import sys

import ciliahop
import numpy as np
import pytest
from ciliahop import _core

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_anchored as ra

RATE_HZ = 100.0
TIGHT = {"solver.rtol": 1e-11, "solver.atol": 1e-14}
WAVELENGTH_M = 0.01  # the spacing of the default robot's tips
AMPLITUDE_M = 1e-3
PER_WAVELENGTH = 250  # polyline vertices per wavelength: 40 µm apart


def core_dict(overrides=None, terrain=None):
    """The resolved dict of the default robot with `overrides`, on `terrain` (None: flat)."""
    d = ciliahop.load_params(overrides=overrides or {}).to_core_dict()
    d.pop("terrain", None)
    if terrain is not None:
        d["terrain"] = {"points_m": [], "rocks": [], "friction_patches": [], **terrain}
    return d


def undeformed_tips_x(d):
    """x of the undeformed tips at body.x0_m, θ = 0 (eq. 4)."""
    c, x0 = d["cilia"], d["body"]["x0_m"]
    return [
        x0 + rx - h * math.cos(math.radians(a))
        for rx, h, a in zip(c["root_x_m"], c["length_m"], c["angle_deg"], strict=True)
    ]


def sinusoid(x_crest, x_from, x_to):
    """z = A cos(2π(x − x_crest)/λ) sampled at phases (j + 1/2)·2π/n from the crests: each crest
    is the middle of a level segment (the heights are taken from the index, so that its two ends
    are equal exactly), which is what an equilibrium start needs under the tips."""
    n = PER_WAVELENGTH
    j_from = math.floor((x_from - x_crest) / WAVELENGTH_M * n)
    j_to = math.ceil((x_to - x_crest) / WAVELENGTH_M * n)
    return [
        [
            x_crest + (j + 0.5) / n * WAVELENGTH_M,
            AMPLITUDE_M * math.cos(2.0 * math.pi * ((j % n) + 0.5) / n),
        ]
        for j in range(j_from, j_to)
    ]


def sinusoid_case():
    """The default robot at rest on the crests of a 1 mm sinusoid of wavelength 10 mm (its tip
    spacing), two friction patches 20 µm ahead of tips 1 and 5."""
    d = core_dict(TIGHT)
    tips = undeformed_tips_x(d)
    patches = [
        [tips[1] + 2e-5, tips[1] + 3e-3, 0.4],
        [tips[5] + 2e-5, tips[5] + 3e-3, 0.1],
    ]
    points = sinusoid(tips[0], tips[-1] - 0.01, tips[0] + 0.01)
    return core_dict(TIGHT, {"points_m": points, "friction_patches": patches})


def step_up_case():
    """A step up of 1 mm over 0.1 mm, 1 µm ahead of the front tip: the tip slides into the
    step's foot (a kink), sticks in the corner, slides on up the 84° riser and comes off it."""
    tip = undeformed_tips_x(core_dict())[0]
    return core_dict(TIGHT, {"points_m": [[tip + 1e-6, 0.0], [tip + 1e-6 + 1e-4, 1e-3]]})


def step_down_case():
    """A plank 1 mm high between tips 1 and 0, its front edge a step down over 0.1 mm whose foot
    is 1 µm behind the front tip. When the robot drifts back (after about 0.8 s) that tip slides
    back into the foot again and again: it sticks in the corner, then slides back up the riser
    (judged on the riser: its tangent, normal and F¹) or forward off the corner."""
    tip = undeformed_tips_x(core_dict())[0]
    points = [
        [tip - 5e-3, 0.0],
        [tip - 5e-3 + 1e-4, 1e-3],
        [tip - 1e-6 - 1e-4, 1e-3],
        [tip - 1e-6, 0.0],
    ]
    return core_dict(TIGHT, {"points_m": points})


# (case, duration, bound on |ΔX| and |ΔZ| (m), bound on |Δθ| (rad), fewest kinks). Observed:
# sinusoid in 0.75 s (a quarter of the reference's cost of 1.5 s) 8.1e-12 m, 1.1e-11 m,
# 1.1e-10 rad, 11 kinks and 808 touch-downs (in 1.5 s |ΔX| 9.9e-12 m, 18 kinks; it depends on
# the step sequence: 3.0e-14 m before the shorter step after a slip start of the core's
# driver); step up in 0.25 s (the tip 5.2 µm up the riser; a quarter of the cost of 0.5 s)
# 1.8e-11 m, 3.9e-11 m, 1.1e-10 rad, 1 kink, 252 touch-downs (in 0.5 s 5.9e-11 m, 1.3e-10 m,
# 4.1e-10 rad); step down 5.7e-11 m, 1.5e-10 m, 4.2e-10 rad (11 kinks). A tip sliding on a riser
# relaxes at about k_h/c_h while the steps are set by the body: its micro-hops there converge
# slowly. The bounds are about ten times that, inside the 1e-6 m and 1e-5 rad asked of the law.
def under_dop853(build):
    """The same case under DOP853 (the default is the segmented integrator)."""

    def case():
        d = build()
        d["solver"]["method"] = "dop853"
        return d

    return case


CASES = {
    "sinusoid with patches": (sinusoid_case, 0.75, 2e-9, 5e-9, 10),
    "step up": (step_up_case, 0.25, 2e-9, 5e-9, 1),
    "step up, DOP853 integrator": (under_dop853(step_up_case), 0.25, 2e-9, 5e-9, 1),
    "step down": (step_down_case, 1.0, 2e-9, 5e-9, 8),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_anchored_core_matches_the_reference_on_terrain(case):
    build, duration, tolerance_m, tolerance_rad, fewest_kinks = case
    d = build()
    # The reference models the cilia only; the body is 15 mm above this ground, its contact
    # is zero either way (and costs a scan of the terrain's peaks under it per evaluation).
    d["body"]["contact_stiffness_n_m"] = 0.0
    result = _core.simulate(d, duration, RATE_HZ)
    assert result["status"] == "ok", result["error"]
    core = result["columns"]
    info: dict = {}
    reference = ra.simulate_anchored_reference(
        d, duration, rate_hz=RATE_HZ, rtol=1e-11, atol=1e-14, info=info
    )
    assert len(reference["t_s"]) == len(core["t_s"])
    bounds = {"x_m": tolerance_m, "z_m": tolerance_m, "theta_rad": tolerance_rad}
    for name, tolerance in bounds.items():
        error = np.max(np.abs(np.asarray(reference[name]) - core[name]))
        assert error < tolerance, f"{name}: {error:.3e}"
    stats = result["stats"]
    assert info["kinks"] == stats["kink_events"] >= fewest_kinks
    assert info["jams"] == stats["jams"] == 0
    assert abs(info["touch_downs"] - stats["touch_down_events"]) <= 2
    assert stats["touch_down_events"] > 150 * duration
    assert info["inconsistent_starts"] == 0 and info["grazes"] == 0


def test_the_step_is_climbed_and_the_sinusoid_is_sampled_off_its_crests():
    """The cases exercise what they are for: the front tip up a riser, loaded tips on sloped
    segments."""
    for build, duration in ((step_up_case, 0.3), (step_down_case, 1.0)):
        d = build()
        d["body"]["contact_stiffness_n_m"] = 0.0
        r = _core.simulate(d, duration, 1000.0, True)
        assert r["status"] == "ok"
        assert np.nanmax(r["columns"]["tip_z_m_0"]) > 3e-6  # up the riser
    d = sinusoid_case()
    d["body"]["contact_stiffness_n_m"] = 0.0
    r = _core.simulate(d, 1.5, 1000.0, True)
    crest = AMPLITUDE_M * math.cos(math.pi / PER_WAVELENGTH)
    loaded = np.concatenate(
        [r["columns"][f"tip_z_m_{i}"][r["columns"][f"normal_force_n_{i}"] > 0] for i in range(8)]
    )
    assert np.min(loaded) < crest - 1e-7  # loaded tips off the level crest segments


@pytest.mark.parametrize("law", ["anchored", "printed"])
def test_a_flat_profile_runs_as_the_flat_model(law):
    flat = core_dict({"contact.law": law})
    profile = core_dict({"contact.law": law}, {"points_m": [[-1.0, 0.0], [1.0, 0.0]]})
    a, b = _core.simulate(flat, 2.0, RATE_HZ), _core.simulate(profile, 2.0, RATE_HZ)
    assert a["status"] == b["status"] == "ok"
    # Observed: equal bit for bit (one level piece; the local frame of (1, 0) is the identity).
    for name in ("x_m", "z_m", "theta_rad", "vx_m_s", "motor_speed_rad_s"):
        np.testing.assert_allclose(b["columns"][name], a["columns"][name], rtol=0, atol=1e-12)
    assert a["stats"]["events"] == b["stats"]["events"] > 50


@pytest.mark.slow
@pytest.mark.parametrize("law", ["anchored", "printed"])
@pytest.mark.parametrize("slope_deg", [5.0, -5.0])
def test_a_constant_slope_profile_is_the_tilted_flat_model(law, slope_deg):
    """environment.slope_deg = α puts gravity at (g sin α, −g cos α) in the surface frame: the
    ground descends toward +X. The same robot on the profile z = −x tan α under gravity (0, −g):
    world = X û + Z n̂ with û = (cos α, −sin α), n̂ = (sin α, cos α), and θ_world = θ − α."""
    alpha = math.radians(slope_deg)
    ca, sa, ta = math.cos(alpha), math.sin(alpha), math.tan(alpha)
    tilted = core_dict({"contact.law": law, "environment.slope_deg": slope_deg})
    c = tilted["cilia"]
    # A numeric start with the undeformed tips on the ground (an air start, no rest solve).
    x0 = tilted["body"]["x0_m"]
    z0 = -c["root_z_m"][0] + c["length_m"][0] * math.sin(math.radians(c["angle_deg"][0]))
    tilted["body"]["z0_m"] = z0
    line = [[-10.0, 10.0 * ta], [10.0, -10.0 * ta]]
    profile = core_dict({"contact.law": law}, {"points_m": line})
    profile["body"].update(x0_m=x0 * ca + z0 * sa, z0_m=-x0 * sa + z0 * ca, theta0_rad=-alpha)
    a, b = _core.simulate(tilted, 2.0, RATE_HZ), _core.simulate(profile, 2.0, RATE_HZ)
    assert a["status"] == b["status"] == "ok"
    p = b["columns"]
    rotated = {
        "x_m": p["x_m"] * ca - p["z_m"] * sa,
        "z_m": p["x_m"] * sa + p["z_m"] * ca,
        "theta_rad": p["theta_rad"] + alpha,
    }
    # Observed at most 4.1e-12 (anchored, θ) and 2.9e-13 (printed): round-off of the rotation.
    for name, value in rotated.items():
        error = np.max(np.abs(value - a["columns"][name]))
        assert error < 1e-9, f"{name}: {error:.3e}"
    # It moves: down the slope it drifts by tens of micrometres in 2 s.
    assert abs(a["columns"]["x_m"][-1] - a["columns"]["x_m"][0]) > 3e-5
