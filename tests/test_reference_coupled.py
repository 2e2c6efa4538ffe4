"""Checks of the references' coupled eccentric drive (docs/model.md, "The coupled eccentric
drive", "The audit becomes the system's") against its invariants, limits and closed forms.

The momenta, the kinetic energy and the centre of mass are computed here from the recorded
columns and the parameters, not by the references' own functions.
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_anchored as ra
import reference_model as rm

REFERENCES = {"anchored": ra, "printed": rm}
TIGHT = {"rtol": 1e-12, "atol": 1e-15}


def _simulate(ref, p, duration_s, rate_hz, info=None, **kwargs):
    if ref is ra:
        return ra.simulate_anchored_reference(p, duration_s, rate_hz=rate_hz, info=info, **kwargs)
    return rm.simulate_reference(p, duration_s, rate_hz=rate_hz, info=info, **kwargs)


def _free_flight(ref, eccentric, g_m=(0.004, -0.002)):
    """g = 0, the body 65 mm above the ground (no cilium touches), an off-centre motor axis."""
    p = ref.default_params()
    p["environment"]["gravity_m_s2"] = 0.0
    p["body"]["z0_m"] = 0.1
    p["motor"]["force_point_x_m"], p["motor"]["force_point_z_m"] = g_m
    p["motor"]["eccentric"] = eccentric
    return p


def _bodies(p, r):
    """Positions and velocities of the three bodies from the recorded columns."""
    m, re = p["motor"]["eccentric_mass_kg"], p["motor"]["eccentric_radius_m"]
    gmx, gmz = p["motor"]["force_point_x_m"], p["motor"]["force_point_z_m"]
    th, thd = r["theta_rad"], r["theta_dot_rad_s"]
    psi, psid = th + r["motor_angle_rad"], thd + r["motor_speed_rad_s"]
    bx = gmx * np.cos(th) - gmz * np.sin(th)
    bz = gmx * np.sin(th) + gmz * np.cos(th)
    G = np.stack([r["x_m"], r["z_m"]])
    Gd = np.stack([r["vx_m_s"], r["vz_m_s"]])
    pe = G + np.stack([bx + re * np.cos(psi), bz + re * np.sin(psi)])
    ped = Gd + np.stack([-thd * bz - re * psid * np.sin(psi), thd * bx + re * psid * np.cos(psi)])
    return G, Gd, pe, ped, thd, psid, m


def _invariants(p, r):
    """Total momentum, angular momentum about the initial system COM, the three bodies'
    kinetic energy and the system COM."""
    M, J = p["body"]["mass_kg"], p["body"]["inertia_kg_m2"]
    G, Gd, pe, ped, thd, psid, m = _bodies(p, r)
    Jr = p["motor"]["rotor_inertia_kg_m2"] - m * p["motor"]["eccentric_radius_m"] ** 2
    com = (M * G + m * pe) / (M + m)
    c0 = com[:, :1]

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    P = M * Gd + m * ped
    L = M * cross(G - c0, Gd) + J * thd + Jr * psid + m * cross(pe - c0, ped)
    kinetic = 0.5 * (M * (Gd**2).sum(0) + J * thd**2 + Jr * psid**2 + m * (ped**2).sum(0))
    return P, L, kinetic, com


# -- parameters and refusals -------------------------------------------------------------------


@pytest.mark.parametrize("ref", REFERENCES.values(), ids=REFERENCES.keys())
def test_reference_defaults_stay_centrifugal(ref):
    # The references' defaults keep eqs. 8 and 11 (the anchored reference's existing checks of
    # the rest and of the carrier's audit are those of the printed drive).
    assert ref.default_params()["motor"]["eccentric"] == "centrifugal"


@pytest.mark.parametrize("ref", REFERENCES.values(), ids=REFERENCES.keys())
@pytest.mark.parametrize(
    "key, value, match",
    [
        ("reaction_torque", "paper", r"motor\.reaction_torque"),
        ("reaction_torque", "off", r"motor\.reaction_torque"),
        ("rotor_inertia_kg_m2", 1.08e-8 * (1 - 1e-9), r"J_r = J_M - m r_e\^2"),
        ("rotor_inertia_kg_m2", 1.0e-8, r"J_r = J_M - m r_e\^2"),
        ("gravity_load_torque", True, r"motor\.gravity_load_torque"),
        ("eccentric", "inertial", r"motor\.eccentric"),
    ],
)
def test_coupled_refusals(ref, key, value, match):
    p = _free_flight(ref, "coupled")
    p["motor"][key] = value
    with pytest.raises(ValueError, match=match):
        _simulate(ref, p, 0.001, 1000.0)


@pytest.mark.parametrize("ref", REFERENCES.values(), ids=REFERENCES.keys())
def test_centrifugal_keeps_the_printed_options(ref):
    p = _free_flight(ref, "centrifugal")
    p["motor"]["reaction_torque"] = "off"
    p["motor"]["rotor_inertia_kg_m2"] = 1.0e-8  # J_r < 0 does not matter to eqs. 8 and 11
    p["motor"]["force_point_x_m"] = p["motor"]["force_point_z_m"] = 0.0
    r = _simulate(ref, p, 0.01, 1000.0)
    assert r["motor_speed_rad_s"][-1] > 0.0
    assert np.all(r["theta_rad"] == 0.0)  # no reaction torque, no arm: the body does not turn


# -- free flight: the invariants ---------------------------------------------------------------

# Measured (0.5 s from rest, 3 V, DOP853 at rtol 1e-12, atol 1e-15): anchored |dP| 4.9e-15
# kg m/s, |dL| 2.2e-17 kg m^2/s, energy 3.8e-17 J of 1.2e-2 J, COM 2.5e-16 m; printed 5.9e-15,
# 2.4e-17, 1.2e-16 J, 4.6e-16 m (docs/model.md's independent check: 4.6e-15, 2e-17, 7e-17 J,
# 3e-16 m). From the spinning start (0.25 s, |P| 2.8e-2, L 6.0e-3): |dP| 1.9e-14, |dL| 1.1e-16,
# energy 1.4e-16 J, COM 7.8e-16 m. The bounds are about five times these.
STARTS = {
    "rest": None,
    # Rotor near its no-load speed, the body moving and turning; with an inductance and
    # viscous damping, so that 1/2 L I^2 and the viscous loss enter.
    "spinning": {
        "vx_m_s": 0.01,
        "vz_m_s": -0.02,
        "theta_dot_rad_s": 0.3,
        "motor_speed_rad_s": 850.0,
    },
}


@pytest.fixture(scope="module")
def free_flights():
    runs = {}

    def run(name, start, eccentric="coupled", duration_s=0.5, rate_hz=200.0):
        key = (name, start, eccentric, duration_s, rate_hz)
        if key not in runs:
            ref = REFERENCES[name]
            p = _free_flight(ref, eccentric)
            if start == "spinning":
                p["motor"]["inductance_h"] = 2e-3
                p["motor"]["viscous_damping_n_m_s_rad"] = 2e-7
            info = {}
            r = _simulate(
                ref, p, duration_s, rate_hz, info=info, initial_rates=STARTS[start], **TIGHT
            )
            runs[key] = (p, r, info)
        return runs[key]

    return run


@pytest.mark.slow
@pytest.mark.parametrize("start", STARTS.keys())
@pytest.mark.parametrize("name", REFERENCES.keys())
def test_free_flight_conserves_momentum_and_com(free_flights, name, start):
    p, r, _ = free_flights(name, start, duration_s=0.5 if start == "rest" else 0.25)
    assert np.all(r["contacts"] == 0)
    P, L, _, com = _invariants(p, r)
    assert np.max(np.abs(P - P[:, :1])) < 1e-13  # kg m/s, of m r_e omega = 3.2e-3
    assert np.max(np.abs(L - L[0])) < 1e-16 + 1e-13 * abs(L[0])  # kg m^2/s
    # The COM moves at P / (M + m) (at rest from rest).
    assert np.max(np.abs(com - com[:, :1] - P[:, :1] / 1.4012 * r["t_s"])) < 4e-15  # m
    # The recorded COM is this one.
    assert np.max(np.abs(r["com_x_m"] - com[0])) < 1e-17
    assert np.max(np.abs(r["com_z_m"] - com[1])) < 1e-16
    if start == "rest":
        assert np.max(np.abs(P)) < 3e-14
        # Spin-up to about the no-load speed; the carrier does move, against the rotor.
        assert r["motor_speed_rad_s"][-1] == pytest.approx(3.0 / 3.39e-3, rel=1e-6)
        assert np.max(np.abs(r["vx_m_s"])) > 2e-3


@pytest.mark.slow
@pytest.mark.parametrize("start", STARTS.keys())
@pytest.mark.parametrize("name", REFERENCES.keys())
def test_free_flight_energy_is_drawn_minus_losses(free_flights, name, start):
    p, r, info = free_flights(name, start, duration_s=0.5 if start == "rest" else 0.25)
    _, _, kinetic, _ = _invariants(p, r)
    e = info["energy"]
    # Stored: the three bodies' kinetic energy, and 1/2 L I^2 (I(0) = 0) with an inductance.
    L_M = p["motor"]["inductance_h"]
    magnetic = e["stored_energy_end_j"] - kinetic[-1]
    if L_M == 0.0:
        assert magnetic == pytest.approx(0.0, abs=1e-17)
    elif name == "printed":
        assert magnetic == pytest.approx(0.5 * L_M * r["motor_current_a"][-1] ** 2, rel=1e-9)
    else:  # 0 < 1/2 L I^2 < 1/2 L (V/R)^2
        assert 0.0 < magnetic < 0.5 * L_M * (3.0 / 11.0) ** 2
    assert e["stored_energy_start_j"] == pytest.approx(kinetic[0], rel=1e-14)
    if name == "anchored":
        losses = e["dissipated_copper_j"] + e["dissipated_viscous_j"]
        assert (e["dissipated_viscous_j"] > 0) == (start == "spinning")
        assert e["dissipated_dampers_j"] == e["dissipated_friction_j"] == 0.0
        # The carrier's own audit closes with the bearing's work and the reaction torque's.
        assert abs(e["carrier_energy_created_j"]) < 1e-14
    else:
        losses = e["energy_dissipated_j"]
        # Per sample: kinetic (+ magnetic) = drawn - losses.
        if start == "rest":
            net = r["energy_drawn_j"] - r["energy_dissipated_j"]
            assert np.max(np.abs(kinetic - net)) < 1e-15
    assert kinetic[-1] + magnetic - kinetic[0] == pytest.approx(
        e["energy_drawn_j"] - losses, rel=0, abs=1e-15
    )
    assert abs(e["energy_created_j"]) < 1e-15
    if start == "rest":
        assert kinetic[-1] == pytest.approx(1.198e-2, rel=1e-3)


# -- limits -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", REFERENCES.keys())
def test_without_eccentric_mass_the_motor_follows_eq12(name):
    """m = 0: eq. 12 exactly, with the inertia the motor actually drives. In free flight the
    carrier turns back (J theta ddot = -tau), so the relative speed omega obeys eq. 12 with the
    reduced inertia J_M J / (J_M + J); on a clamped carrier, with J_M itself."""
    ref = REFERENCES[name]
    m = ref.default_params()["motor"]
    V, KE, KT, R, JM = (
        m["supply_voltage_v"],
        m["back_emf_v_s_rad"],
        m["torque_constant_n_m_a"],
        m["resistance_ohm"],
        m["rotor_inertia_kg_m2"],
    )
    for J, clamp in ((0.02, False), (1e12, True)):
        p = _free_flight(ref, "coupled")
        p["motor"]["eccentric_mass_kg"] = 0.0
        p["body"]["inertia_kg_m2"] = J
        if clamp:
            p["body"]["mass_kg"] = 1e12
        r = _simulate(ref, p, 0.2, 500.0, **TIGHT)
        t = r["t_s"]
        J_eff = JM * J / (JM + J)
        tau = J_eff * R / (KT * KE)
        exact = V / KE * (1.0 - np.exp(-t / tau))  # eq. 12
        assert np.max(np.abs(r["motor_speed_rad_s"] - exact)) < 1e-9 * V / KE
        angle = V / KE * (t - tau * (1.0 - np.exp(-t / tau)))
        assert np.max(np.abs(r["motor_angle_rad"] - angle)) < 1e-9
        # No eccentric mass: no force on the carrier, the COM is G.
        assert np.all(r["eccentric_force_x_n"] == 0.0) and np.all(r["eccentric_force_z_n"] == 0.0)
        assert np.all(r["x_m"] == r["x_m"][0]) and np.all(r["vz_m_s"] == 0.0)
        assert np.max(np.abs(r["com_x_m"] - r["x_m"])) < 1e-17
        if not clamp:
            # The free carrier's reaction is visible: eq. 12 with J_M is off by 1.5e-6.
            with_JM = V / KE * (1.0 - np.exp(-t * KT * KE / (JM * R)))
            assert np.max(np.abs(r["motor_speed_rad_s"] - with_JM)) > 1e-4
            # theta dot = -J_M psi dot / J: the angular momentum J theta dot + J_M psi dot = 0.
            psid = r["theta_dot_rad_s"] + r["motor_speed_rad_s"]
            assert np.max(np.abs(J * r["theta_dot_rad_s"] + JM * psid)) < 1e-19


@pytest.mark.parametrize("name", REFERENCES.keys())
def test_a_clamped_carrier_feels_eq8(name):
    """Very large M and J: the bearing's force on the carrier is m r_e omega^2 u - m r_e
    omega dot n (eq. 8 plus the tangential reaction of the spin-up), and eq. 8 once the speed
    is steady."""
    ref = REFERENCES[name]
    p = _free_flight(ref, "coupled")
    p["body"]["mass_kg"] = p["body"]["inertia_kg_m2"] = 1e12
    mo = p["motor"]
    m, re, V, KE = (
        mo["eccentric_mass_kg"],
        mo["eccentric_radius_m"],
        mo["supply_voltage_v"],
        mo["back_emf_v_s_rad"],
    )
    tau = mo["rotor_inertia_kg_m2"] * mo["resistance_ohm"] / (mo["torque_constant_n_m_a"] * KE)
    r = _simulate(ref, p, 0.4, 1000.0, **TIGHT)
    t, w = r["t_s"], r["motor_speed_rad_s"]
    assert np.max(np.abs(w - V / KE * (1.0 - np.exp(-t / tau)))) < 1e-9 * V / KE  # eq. 12
    psi = r["theta_rad"] + r["motor_angle_rad"]
    w_dot = V / KE / tau * np.exp(-t / tau)
    Fx = m * re * (w**2 * np.cos(psi) + w_dot * np.sin(psi))
    Fz = m * re * (w**2 * np.sin(psi) - w_dot * np.cos(psi))
    amplitude = m * re * (V / KE) ** 2  # 2.82 N
    assert np.max(np.abs(r["eccentric_force_x_n"] - Fx)) < 1e-9 * amplitude
    assert np.max(np.abs(r["eccentric_force_z_n"] - Fz)) < 1e-9 * amplitude
    # At 0.35 s omega dot has fallen to 0.17 rad/s^2 (m r_e omega dot = 6e-7 N).
    late = t >= 0.35
    eq8 = m * re * w**2
    assert np.max(np.abs(r["eccentric_force_x_n"] - eq8 * np.cos(psi))[late]) < 3e-7 * amplitude
    assert np.max(np.abs(r["eccentric_force_z_n"] - eq8 * np.sin(psi))[late]) < 3e-7 * amplitude
    # The tangential part is real during the spin-up: m r_e omega dot(0) = 0.11 N.
    assert np.max(np.abs(r["eccentric_force_x_n"] - eq8 * np.cos(psi))) > 0.05


# -- the printed drive, for contrast -----------------------------------------------------------


@pytest.mark.slow
def test_centrifugal_free_flight_drifts(free_flights):
    """The same free flight under eqs. 8 and 11: the spin-up's momentum kick never goes away.

    docs/model.md's (-0.324, +0.395) mm/s is what the mean of the carrier's sampled velocity
    over the run's last 0.1 s gives (sampled at 20 kHz: -0.3240, +0.3950; at 5 kHz: -0.3208,
    +0.3950): the carrier's velocity swings by +-2.3 mm/s within a revolution and 0.1 s is not
    a whole number of them. The drift itself (the system COM's velocity, the total momentum
    over M + m) is (-0.3386, +0.3946) mm/s: 7.3e-4 kg m/s from nothing."""
    p, r, _ = free_flights("anchored", "rest", eccentric="centrifugal", rate_hz=5000.0)
    t = r["t_s"]
    last = t >= 0.4
    assert r["vx_m_s"][last].mean() * 1e3 == pytest.approx(-0.3208, abs=1e-3)
    assert r["vz_m_s"][last].mean() * 1e3 == pytest.approx(0.3950, abs=1e-3)
    after = t >= 0.2
    vx = np.polyfit(t[after], r["com_x_m"][after], 1)[0]
    vz = np.polyfit(t[after], r["com_z_m"][after], 1)[0]
    assert vx * 1e3 == pytest.approx(-0.3386, abs=1e-3)
    assert vz * 1e3 == pytest.approx(0.3946, abs=1e-3)
    P, _, _, _ = _invariants(p, r)
    assert np.hypot(*P[:, -1]) == pytest.approx(7.3e-4, rel=0.02)
    # The coupled drive, same run: the COM stays put.
    _, rc, _ = free_flights("anchored", "rest")
    assert np.max(np.abs(rc["com_x_m"] - rc["com_x_m"][0])) < 2e-15
    assert np.max(np.abs(rc["com_z_m"] - rc["com_z_m"][0])) < 2e-15


# -- on the ground ----------------------------------------------------------------------------


@pytest.mark.slow
def test_coupled_equilibrium_carries_the_whole_weight():
    p = ra.default_params()
    p["motor"]["eccentric"] = "coupled"
    eq = ra.equilibrium_anchored(p)
    M, m, g = p["body"]["mass_kg"], p["motor"]["eccentric_mass_kg"], 5.0e-4
    assert sum(eq["forces_z_n"]) == pytest.approx((M + m) * g, rel=0, abs=1e-12)
    assert abs(sum(eq["forces_x_n"])) < 1e-12
    # The eccentric's weight at r_e (Omega0 = 0) about the COM: sum of the tips' torques.
    torque = sum(
        (a - eq["x_m"]) * fz - (0.0 - eq["z_m"]) * fx
        for a, fx, fz in zip(eq["anchors_m"], eq["forces_x_n"], eq["forces_z_n"], strict=True)
    )
    assert torque == pytest.approx(m * g * p["motor"]["eccentric_radius_m"], rel=1e-6)
    centrifugal = ra.equilibrium_anchored(ra.default_params())
    assert eq["z_m"] < centrifugal["z_m"]
    pm = rm.default_params()
    pm["motor"]["eccentric"] = "coupled"
    robot = rm._Robot(pm)
    assert rm._static_load(robot, rm.equilibrium_height(pm), 0.0) == pytest.approx(
        (M + m) * g, rel=1e-12
    )


@pytest.mark.slow
def test_ground_audit_closes_under_the_anchored_law():
    """Default robot at 3 V on the ground, 0.5 s, at the reference's own tolerances (rtol
    1e-10, atol 1e-13): the system's residual is integration error only."""
    p = ra.default_params()
    p["motor"]["eccentric"] = "coupled"
    info = {}
    r = ra.simulate_anchored_reference(p, 0.5, rate_hz=200.0, info=info)
    e = info["energy"]
    assert info["touch_downs"] > 100 and info["jams"] == 0
    assert e["energy_drawn_j"] == pytest.approx(0.0240, rel=0.01)
    assert e["dissipated_dampers_j"] > 0 and e["dissipated_friction_j"] > 0
    assert e["work_eccentric_j"] > 1e-6
    balance = (
        e["stored_energy_end_j"]
        - e["stored_energy_start_j"]
        - e["energy_drawn_j"]
        + e["dissipated_copper_j"]
        + e["dissipated_viscous_j"]
        + e["dissipated_dampers_j"]
        + e["dissipated_friction_j"]
        + e["dissipated_drag_j"]
    )
    assert e["energy_created_j"] == pytest.approx(balance, rel=1e-9, abs=1e-20)
    # Measured 5.1e-13 J (system) and 5.5e-13 J (carrier) against 2.4e-2 J drawn and 4.3e-6 J
    # of work of the bearing's force on the carrier; at rtol 1e-12, atol 1e-15 they shrink to
    # 1.1e-14 J and 7.4e-15 J (the same 528 touch-downs).
    assert abs(e["energy_created_j"]) < 2e-12
    assert abs(e["carrier_energy_created_j"]) < 2e-12
    # Where the energy went: the copper takes half of what is drawn, the rotor holds the rest.
    assert e["dissipated_copper_j"] == pytest.approx(0.01198, rel=1e-3)
    assert e["stored_energy_end_j"] == pytest.approx(0.01200, rel=1e-3)
    # From the rest, the coupled robot's first 0.5 s carry it forward (23 um; its COM 20 um).
    assert (r["x_m"][-1] - r["x_m"][0]) * 1e6 == pytest.approx(23.17, abs=0.05)
    assert (r["com_x_m"][-1] - r["com_x_m"][0]) * 1e6 == pytest.approx(19.84, abs=0.05)
