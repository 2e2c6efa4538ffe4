"""Checks of the independent reference of the anchored contact law against the model page's figures,
closed forms and exact properties ("The anchored law", "The energy audit")."""

import itertools
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_anchored as ra


def _motor_off(p):
    p["motor"]["supply_voltage_v"] = 0.0
    return p


@pytest.fixture(scope="module")
def default_run():
    """The default robot at 3 V over 1.2 s: spin-up, then steady micro-hopping."""
    info = {}
    r = ra.simulate_anchored_reference(ra.default_params(), 1.2, rate_hz=1000.0, info=info)
    return r, info


# -- parameters ------------------------------------------------------------------------------


def test_default_params_anchored_table1():
    p = ra.default_params()
    assert p["contact"]["law"] == "anchored"
    assert p["contact"]["tip_friction"] == "isotropic"
    assert p["environment"]["drag_n_s_m"] == 0.0
    assert p["body"]["z0_m"] == "equilibrium"
    assert p["cilia"]["root_x_m"] == [0.035, 0.025, 0.015, 0.005, -0.005, -0.015, -0.025, -0.035]
    assert all(z == -0.02 for z in p["cilia"]["root_z_m"])


def test_mirror_params_is_an_involution():
    p = ra.default_params()
    p["body"]["theta0_rad"] = 0.01
    p["motor"]["initial_angle_rad"] = 0.4
    p["environment"]["slope_deg"] = 2.0
    q = ra.mirror_params(ra.mirror_params(p))
    assert q["body"] == p["body"]
    assert q["environment"] == p["environment"]
    assert q["motor"]["initial_angle_rad"] == pytest.approx(0.4, abs=1e-15)
    assert q["cilia"]["root_x_m"] == p["cilia"]["root_x_m"]
    assert q["cilia"]["angle_deg"] == pytest.approx(p["cilia"]["angle_deg"], abs=1e-13)
    m = ra.mirror_params(p)
    assert m["environment"]["slope_deg"] == -2.0
    assert m["cilia"]["angle_deg"] == [110.0] * 8


@pytest.mark.parametrize(
    "change, key",
    [
        (("cilia", "damping_n_s_m", [0.0] * 8), "cilia.damping_n_s_m"),
        (("contact", "friction_law", "smooth"), "contact.friction_law"),
        (("contact", "unilateral", False), "contact.unilateral"),
        (("body", "theta0_rad", 0.01), "body.z0_m"),
        (("body", "z0_m", 0.0345), "body.z0_m"),
    ],
)
def test_refusals_name_the_key(change, key):
    p = ra.default_params()
    section, name, value = change
    p[section][name] = value
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        ra.simulate_anchored_reference(p, 0.001)


# -- the force law ----------------------------------------------------------------------------


def test_slip_force_is_affine_with_model_F1():
    """F(xidot) = F0 + xidot F1, F1 = c_h cos psi* e_r - (c_phi sin psi*/h*^2) e_t
    (docs/model.md)."""
    p = ra.default_params()
    c = p["cilia"]
    state = (0.0503, 0.0345 - 0.0006, 0.003, 0.0021, -0.0013, 0.41)
    i = 5
    robot = ra._Robot(p)
    Rx, Rz, _, _ = robot.root(i, *state)
    xi = Rx - 0.0155 * math.cos(1.17)  # a tip bent to psi* near 67 degrees
    (F0x, F0z), (F1x, F1z), force = ra.slip_force_split(p, i, state, xi)
    # The split reproduces the formulas evaluated from scratch, and F1 is their derivative.
    for xidot in (0.0, 1e-3, -2.5e-3):
        Fx, Fz = force(xidot)
        assert Fx == pytest.approx(F0x + xidot * F1x, rel=1e-12, abs=1e-18)
        assert Fz == pytest.approx(F0z + xidot * F1z, rel=1e-12, abs=1e-18)
    d = 1e-4
    (fxp, fzp), (fxm, fzm) = force(d), force(-d)
    assert (fxp - fxm) / (2 * d) == pytest.approx(F1x, rel=1e-8)
    assert (fzp - fzm) / (2 * d) == pytest.approx(F1z, rel=1e-8)
    # The model page's closed form.
    hs = math.hypot(Rx - xi, Rz)
    psi = math.atan2(Rz, Rx - xi)
    ch, cp = c["damping_n_s_m"][i], c["rot_damping_n_m_s_rad"][i]
    er, et = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi), math.cos(psi)])
    F1 = ch * math.cos(psi) * er - cp * math.sin(psi) / hs**2 * et
    assert np.allclose([F1x, F1z], F1, rtol=1e-13, atol=0)
    # The backward denominator D_b = F1_x - mu- F1_z in the model page's form.
    mu = 0.23
    Db = math.cos(psi) ** 2 * (
        ch * (1 - mu * math.tan(psi)) + cp / hs**2 * (math.tan(psi) ** 2 + mu * math.tan(psi))
    )
    assert F1x - mu * F1z == pytest.approx(Db, rel=1e-12)
    assert Db > 0  # Table I: no jams


# -- the equilibrium start --------------------------------------------------------------------


def _check_balance(p, eq):
    M, g = p["body"]["mass_kg"], p["environment"]["gravity_m_s2"]
    assert sum(eq["forces_z_n"]) == pytest.approx(M * g, rel=0, abs=1e-12)
    assert abs(sum(eq["forces_x_n"])) < 1e-12
    assert eq["residual_n"] < 1e-13
    robot = ra._Robot(p)
    for i, mode in enumerate(eq["modes"]):
        Fx, Fz = eq["forces_x_n"][i], eq["forces_z_n"][i]
        mup, mum = robot.mup[i], robot.mum[i]
        assert Fz > 0
        if mode == "stick":
            assert -mup * Fz - 1e-15 <= Fx <= mum * Fz + 1e-15
        elif mode == "slip_forward":
            assert Fx == pytest.approx(-mup * Fz, abs=1e-14)
            assert eq["anchor_shift_m"][i] > 0
        elif mode == "slip_backward":
            assert Fx == pytest.approx(mum * Fz, abs=1e-14)
            assert eq["anchor_shift_m"][i] < 0


def test_equilibrium_table1_isotropic():
    p = ra.default_params()
    eq = ra.equilibrium_anchored(p)
    assert eq["z_touch_m"] == pytest.approx(0.02 + 0.01596 * math.sin(math.radians(70)), rel=1e-14)
    assert (eq["z_m"] - eq["z_touch_m"]) * 1e3 == pytest.approx(-0.3221, abs=5e-5)
    assert (eq["x_m"] - p["body"]["x0_m"]) * 1e3 == pytest.approx(0.8146, abs=5e-5)
    assert eq["theta_rad"] == pytest.approx(-6.69e-7, rel=2e-3)
    assert eq["modes"] == ["stick"] * 7 + ["slip_forward"]
    assert eq["anchor_shift_m"][:7] == [0.0] * 7
    assert eq["anchor_shift_m"][7] == pytest.approx(14e-9, rel=0.05)
    assert np.degrees(eq["psi_rad"]) == pytest.approx([66.85] * 8, abs=0.01)
    _check_balance(p, eq)


@pytest.mark.slow
def test_equilibrium_table1_eq7():
    p = ra.default_params()
    p["contact"]["tip_friction"] = "eq7"
    eq = ra.equilibrium_anchored(p)
    assert (eq["z_m"] - eq["z_touch_m"]) * 1e3 == pytest.approx(-0.3221, abs=5e-5)
    assert (eq["x_m"] - p["body"]["x0_m"]) * 1e3 == pytest.approx(0.8146, abs=5e-5)
    assert eq["theta_rad"] == pytest.approx(-1.09e-6, rel=5e-3)
    assert eq["modes"] == ["stick"] * 4 + ["slip_forward"] * 4
    _check_balance(p, eq)


@pytest.mark.slow
def test_equilibrium_at_50_degrees_mixed_edges():
    """docs/model.md: at 50 degrees tips 0-1 at the backward edge, 2 stuck, 3-7 forward."""
    p = ra.default_params()
    p["cilia"]["angle_deg"] = [50.0] * 8
    eq = ra.equilibrium_anchored(p)
    assert eq["modes"] == ["slip_backward"] * 2 + ["stick"] + ["slip_forward"] * 5
    _check_balance(p, eq)


@pytest.mark.slow
def test_equilibrium_mirror():
    p = ra.default_params()
    p["contact"]["tip_friction"] = "eq7"
    a, b = ra.equilibrium_anchored(p), ra.equilibrium_anchored(ra.mirror_params(p))
    swap = {"stick": "stick", "slip_forward": "slip_backward", "slip_backward": "slip_forward"}
    assert b["modes"] == [swap[m] for m in a["modes"]]
    assert b["x_m"] == pytest.approx(-a["x_m"], abs=1e-15)
    assert b["z_m"] == pytest.approx(a["z_m"], abs=1e-15)
    assert b["theta_rad"] == pytest.approx(-a["theta_rad"], abs=1e-13)
    assert b["anchors_m"] == pytest.approx([-x for x in a["anchors_m"]], abs=1e-15)


def test_equilibrium_without_gravity_is_the_touch_point():
    p = ra.default_params()
    p["environment"]["gravity_m_s2"] = 0.0
    eq = ra.equilibrium_anchored(p)
    assert eq["z_m"] == pytest.approx(eq["z_touch_m"], abs=1e-16)
    assert eq["x_m"] == pytest.approx(p["body"]["x0_m"], abs=1e-16)
    assert eq["modes"] == ["stick"] * 8
    assert np.max(np.abs(eq["forces_z_n"])) < 1e-13


# -- runs -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_motor_off_rest_holds():
    # The rest is exact to round-off of the solve: with a step bound that keeps DOP853 inside
    # its stability region for the axial cilia mode (about 110 rad/s), to 1e-15 m over 10 s.
    p = _motor_off(ra.default_params())
    p["solver"]["max_step_s"] = 0.01
    info = {}
    r = ra.simulate_anchored_reference(p, 10.0, rate_hz=10.0, info=info)
    eq = info["equilibrium"]
    assert np.max(np.abs(r["x_m"] - eq["x_m"])) < 1e-15
    assert np.max(np.abs(r["z_m"] - eq["z_m"])) < 1e-15
    assert np.max(np.abs(r["theta_rad"] - eq["theta_rad"])) < 1e-14
    assert info["touch_downs"] == info["lift_offs"] == info["jams"] == 0
    assert abs(info["energy"]["energy_created_j"]) < 1e-18
    assert np.all(r["contacts"] == 8)
    assert np.all(r["anchor_m"] == np.array(eq["anchors_m"]))
    # Unbounded steps ride the stability boundary: the rest holds to the error control's
    # scale (rtol |X| about 5e-12 m), the model page's "<= 1e-12 m and 1e-10 rad".
    p["solver"]["max_step_s"] = math.inf
    r = ra.simulate_anchored_reference(p, 5.0, rate_hz=10.0)
    assert np.max(np.abs(r["x_m"] - eq["x_m"])) < 1e-12
    assert np.max(np.abs(r["z_m"] - eq["z_m"])) < 2e-12
    assert np.max(np.abs(r["theta_rad"] - eq["theta_rad"])) < 1e-10


def test_free_fall_then_all_eight_touch_together():
    p = _motor_off(ra.default_params())
    eq = ra.equilibrium_anchored(p)
    gap = 1e-6
    p["body"]["z0_m"] = eq["z_touch_m"] + gap
    g = p["environment"]["gravity_m_s2"]
    t_touch = math.sqrt(2 * gap / g)
    info = {}
    r = ra.simulate_anchored_reference(p, t_touch + 0.005, rate_hz=1000.0, info=info)
    t1, modes = info["mode_log"][1]
    assert info["mode_log"][0][1] == ("air",) * 8
    assert t1 == pytest.approx(t_touch, rel=1e-9)
    # The impact's damper reaction is inside the cone (F_x/F_z = 0.21 < 0.23): all stick; the
    # axial springs' push (cot 70 deg = 0.36) then makes them slide backward.
    assert modes == ("stick",) * 8
    assert info["mode_log"][-1][1] == ("slip_backward",) * 8
    assert info["touch_downs"] == 8 and info["lift_offs"] == 0
    assert info["equilibrium"] is None
    before = r["t_s"] < t_touch
    assert np.all(r["contacts"][before] == 0) and r["contacts"][-1] == 8
    assert np.all(np.isnan(r["anchor_m"][before]))
    assert (
        np.max(np.abs(r["z_m"][before] - (p["body"]["z0_m"] - 0.5 * g * r["t_s"][before] ** 2)))
        < 1e-16
    )
    assert abs(info["energy"]["energy_created_j"]) < 1e-15
    # The anchors are the undeformed tips' x at touch-down: a sample just after it.
    T = t_touch + 2e-6
    r = ra.simulate_anchored_reference(p, T, rate_hz=1.0 / T)
    robot = ra._Robot(p)
    tips = [robot.undeformed_tip(i, p["body"]["x0_m"], 0.0, 0.0)[0] for i in range(8)]
    assert r["t_s"][-1] == pytest.approx(T, rel=1e-12)
    assert r["anchor_m"][-1] == pytest.approx(tips, abs=1e-15)


def test_air_relaxation_closed_form():
    p = ra.default_params()
    robot = ra._Robot(p)
    air = (0.25, 0.0155, math.radians(66.0))
    for dt in (0.0, 1e-5, 5e-5, 3e-4, 0.5, 2.0):
        hs, ps, hs_dot, ps_dot = robot.air_shape(0, 0.25 + dt, air)
        assert hs - robot.h[0] == pytest.approx(
            (0.0155 - robot.h[0]) * math.exp(-dt / 5e-5), rel=1e-12, abs=1e-300
        )
        assert ps - robot.phi[0] == pytest.approx(
            (math.radians(66.0) - robot.phi[0]) * math.exp(-dt), rel=1e-12
        )
        # A massless cilium in the air: k (h - h*) = c h* dot, k_phi (phi - phi*) = c_phi phi* dot.
        assert 2e3 * (robot.h[0] - hs) == pytest.approx(0.1 * hs_dot, rel=1e-12, abs=1e-300)
        assert 1e-5 * (robot.phi[0] - ps) == pytest.approx(1e-5 * ps_dot, rel=1e-12)


@pytest.mark.slow
def test_default_run_energy_closes(default_run):
    _, info = default_run
    e = info["energy"]
    assert e["work_eccentric_j"] > 3e-6
    assert e["dissipated_dampers_j"] > 0 and e["dissipated_friction_j"] > 0
    assert e["dissipated_drag_j"] == 0.0
    balance = (
        e["mechanical_energy_end_j"]
        - e["mechanical_energy_start_j"]
        - e["work_eccentric_j"]
        - e["work_reaction_torque_j"]
        + e["dissipated_dampers_j"]
        + e["dissipated_friction_j"]
        + e["dissipated_drag_j"]
    )
    assert e["energy_created_j"] == pytest.approx(balance, rel=1e-9, abs=1e-20)
    assert abs(e["energy_created_j"]) < 1e-7 * e["work_eccentric_j"]


@pytest.mark.slow
def test_default_run_hops(default_run):
    r, info = default_run
    assert info["jams"] == 0 and info["inconsistent_starts"] == 0 and info["grazes"] == 0
    # One touch-down per cilium per revolution once the motor is up to speed (141 Hz).
    steady = [m for t, m in info["mode_log"] if t >= 1.0]
    log = [(t, m) for t, m in info["mode_log"] if t >= 1.0]
    touch = sum(
        1
        for (_, a), (_, b) in itertools.pairwise(log)
        for x, y in zip(a, b, strict=True)
        if x == "air" and y != "air"
    )
    assert 0.2 * 900 < touch < 0.2 * 1200
    assert abs(info["touch_downs"] - info["lift_offs"]) <= 8
    assert steady
    # Samples: anchors exactly where the tips are on the surface, contacts counted from modes.
    on = r["mode"] != "air"
    assert np.all(np.isnan(r["anchor_m"]) == ~on)
    assert np.all(r["contacts"] == on.sum(axis=1))
    late = r["t_s"] >= 1.0
    assert 0.1 < r["contacts"][late].mean() / 8 < 0.3
    # The motor approaches its no-load speed V / K_E.
    assert r["motor_speed_rad_s"][-1] == pytest.approx(3.0 / 3.39e-3, rel=0.01)


@pytest.mark.slow
def test_energy_error_shrinks_with_the_tolerance():
    p = ra.default_params()
    e = []
    for rtol, atol in ((1e-9, 1e-12), (1e-12, 1e-15)):
        info = {}
        ra.simulate_anchored_reference(p, 0.3, rate_hz=100.0, rtol=rtol, atol=atol, info=info)
        e.append(info["energy"])
    assert abs(e[1]["energy_created_j"]) < 1e-14
    assert abs(e[1]["energy_created_j"]) < abs(e[0]["energy_created_j"]) / 100


@pytest.mark.slow
def test_drag_dissipation_is_accounted():
    p = ra.default_params()
    p["environment"]["drag_n_s_m"] = 0.05
    info = {}
    ra.simulate_anchored_reference(p, 0.2, rate_hz=100.0, info=info)
    e = info["energy"]
    assert e["dissipated_drag_j"] > 0
    assert abs(e["energy_created_j"]) < 1e-7 * e["work_eccentric_j"]


@pytest.mark.slow
def test_mirror_symmetry_short_run():
    p = ra.default_params()
    p["contact"]["tip_friction"] = "eq7"
    a_info, b_info = {}, {}
    a = ra.simulate_anchored_reference(p, 0.3, rate_hz=1000.0, info=a_info)
    b = ra.simulate_anchored_reference(ra.mirror_params(p), 0.3, rate_hz=1000.0, info=b_info)
    assert np.allclose(b["x_m"], -a["x_m"], rtol=0, atol=1e-12)
    assert np.allclose(b["z_m"], a["z_m"], rtol=0, atol=1e-12)
    assert np.allclose(b["theta_rad"], -a["theta_rad"], rtol=0, atol=1e-10)
    assert np.allclose(b["vx_m_s"], -a["vx_m_s"], rtol=0, atol=1e-9)
    assert np.allclose(b["motor_angle_rad"], math.pi - a["motor_angle_rad"], rtol=0, atol=1e-9)
    assert np.allclose(b["motor_speed_rad_s"], -a["motor_speed_rad_s"], rtol=0, atol=1e-9)
    on = ~np.isnan(a["anchor_m"])
    assert np.array_equal(on, ~np.isnan(b["anchor_m"]))
    # Anchors of sliding tips carry integration error of their fast slip relaxation (a few
    # 1e-10 m at rtol 1e-10, shrinking with the tolerance; the body barely feels it).
    assert np.allclose(b["anchor_m"][on], -a["anchor_m"][on], rtol=0, atol=2e-9)
    swap = {
        "air": "air",
        "stick": "stick",
        "jam": "jam",
        "slip_forward": "slip_backward",
        "slip_backward": "slip_forward",
    }
    assert [[swap[m] for m in row] for row in a["mode"]] == b["mode"].tolist()
    assert a_info["touch_downs"] == b_info["touch_downs"] > 0
    assert a_info["lift_offs"] == b_info["lift_offs"]


def test_jam_decision_where_the_backward_denominator_is_negative():
    """A stuck tip pushed past the backward edge slides back, unless D_b <= 0 (small c_phi with
    eq. 7's mu- = 0.625): then it jams, and the jam ends by stick once F0 is back in the cone."""
    results = {}
    # (c_phi, the body's velocity): moving back, the stuck tip's force leans forward past mu-.
    for c_phi, velocity in ((1e-5, (-0.01, -0.005)), (1e-6, (-0.2, 0.04))):
        p = ra.default_params()
        p["contact"]["tip_friction"] = "eq7"
        p["cilia"]["rot_damping_n_m_s_rad"] = [c_phi] * 8
        p["body"]["z0_m"] = 0.1  # numeric: no equilibrium solve
        robot = ra._Robot(p)
        sim = ra._Simulation(robot, 1e-10, 1e-13)
        i = 2
        y = np.zeros(sim.n_state)
        # The tip on the surface at psi* = 67 deg, the cilium's length unchanged.
        psi, h = math.radians(67.0), robot.h[i]
        y[ra.IX], y[ra.IZ] = 0.05, 0.02 + h * math.sin(psi)
        Rx, _, _, _ = robot.root(i, y[ra.IX], y[ra.IZ], 0.0, 0.0, 0.0, 0.0)
        y[ra.IXI + i] = Rx - h * math.cos(psi)
        y[ra.IVX], y[ra.IVZ] = velocity
        sim.modes[i] = ra.STICK
        tip = robot.surface(i, *y[:6], y[ra.IXI + i])
        assert tip.F0z > 0 and tip.F0x > robot.mum[i] * tip.F0z
        Db = tip.F1x - robot.mum[i] * tip.F1z
        mode, side = sim.decide_surface(i, 0.0, y)
        results[c_phi] = (mode, side, Db)
        if mode == ra.JAM:
            sim.set_mode(i, 0.0, y, mode, side)
            assert sim.jams == 1
            sim.segment_setup(0.0, y)
            assert sim.jam_sub[i] == 1  # D_b <= 0: watch it turn positive
            watch = sim.cilium(i, 0.0, y)[6]
            assert watch[0] > 0 and watch[1] > 0 and watch[2] == pytest.approx(-Db)
            # The jam is stuck: no slip rate, the force is F0 (outside the cone).
            Fx, Fz, _, xidot, _, p_fric, _ = sim.cilium(i, 0.0, y)
            assert xidot == 0.0 and p_fric == 0.0 and Fx == tip.F0x and Fz == tip.F0z
            # A slower backward motion puts F0 back inside the cone (F0_x/F0_z = 0.55): stick.
            y[ra.IVX], y[ra.IVZ] = -0.05, 0.005
            sim.switch(i, 0.0, y, {0})
            assert sim.modes[i] == ra.STICK
    assert results[1e-5][:2] == (ra.SLIP_BWD, 0) and results[1e-5][2] > 0
    assert results[1e-6][:2] == (ra.JAM, -1) and results[1e-6][2] < 0


def test_no_slip_with_a_positive_denominator_means_the_tip_leaves():
    # F0 far outside the cone (F0_x/F0_z = 12, not reachable continuously): with D_b > 0 the
    # backward slip would need F_z < 0, i.e. the free tip rises: the surface rule says air.
    p = ra.default_params()
    p["body"]["z0_m"] = 0.1
    robot = ra._Robot(p)
    sim = ra._Simulation(robot, 1e-10, 1e-13)
    i, psi, h = 2, math.radians(67.0), robot.h[2]
    y = np.zeros(sim.n_state)
    y[ra.IX], y[ra.IZ] = 0.05, 0.02 + h * math.sin(psi)
    y[ra.IXI + i] = robot.root(i, y[ra.IX], y[ra.IZ], 0.0, 0.0, 0.0, 0.0)[0] - h * math.cos(psi)
    y[ra.IVX], y[ra.IVZ] = -0.5, 0.1
    sim.modes[i] = ra.STICK
    tip = robot.surface(i, *y[:6], y[ra.IXI + i])
    assert tip.F0z > 0 and tip.F0x / tip.F0z > 10
    assert tip.F1x - robot.mum[i] * tip.F1z > 0
    assert sim.decide_surface(i, 0.0, y) == (ra.AIR, 0)
