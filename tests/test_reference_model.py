"""Checks of the independent reference model against closed forms and exact properties."""

import math
import os
import sys

import numpy as np
import pytest
from scipy.linalg import expm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_model as rm


def _tip_b(params, i, theta):
    """z offset b_i of tip i from the COM (eq. 4)."""
    c = params["cilia"]
    phi = math.radians(c["angle_deg"][i])
    return (
        c["root_x_m"][i] * math.sin(theta)
        + c["root_z_m"][i] * math.cos(theta)
        - c["length_m"][i] * math.sin(theta + phi)
    )


def _motor_constants(params):
    m = params["motor"]
    tau = (
        m["rotor_inertia_kg_m2"]
        * m["resistance_ohm"]
        / (m["torque_constant_n_m_a"] * m["back_emf_v_s_rad"])
    )
    return m, tau


def _free_flight(params, z0=1.0):
    params["body"]["z0_m"] = z0
    return params


# -- parameters --------------------------------------------------------------------------------


def test_default_params_table1():
    p = rm.default_params()
    assert p["cilia"]["count"] == 8
    assert p["cilia"]["root_x_m"] == [0.035, 0.025, 0.015, 0.005, -0.005, -0.015, -0.025, -0.035]
    assert all(z == -0.02 for z in p["cilia"]["root_z_m"])
    assert p["motor"]["duty"] == [[0.0, 1.0]]
    assert p["body"]["z0_m"] == "equilibrium"
    # No-load speed V / K_E and mechanical time constant of docs/model.md.
    m, tau = _motor_constants(p)
    assert m["supply_voltage_v"] / m["back_emf_v_s_rad"] == pytest.approx(885.0, rel=1e-3)
    assert tau == pytest.approx(0.029, rel=0.02)
    # Centrifugal amplitude at the no-load speed.
    w = m["supply_voltage_v"] / m["back_emf_v_s_rad"]
    assert m["eccentric_mass_kg"] * m["eccentric_radius_m"] * w**2 == pytest.approx(2.8, rel=0.01)


def test_invalid_friction_angle_rejected():
    p = rm.default_params()
    p["cilia"]["angle_deg"][3] = 80.0  # mu0 tan(80 deg) = 1.30 >= 1
    with pytest.raises(ValueError, match=r"eq\. 7"):
        rm.simulate_reference(p, 0.001)


def test_mirror_params_is_an_involution():
    p = rm.default_params()
    p["body"]["theta0_rad"] = 0.01
    p["motor"]["initial_angle_rad"] = 0.4
    q = rm.mirror_params(rm.mirror_params(p))
    assert q["body"] == p["body"]
    assert q["motor"]["supply_voltage_v"] == p["motor"]["supply_voltage_v"]
    assert q["motor"]["initial_angle_rad"] == pytest.approx(0.4, abs=1e-15)
    assert q["cilia"]["root_x_m"] == p["cilia"]["root_x_m"]
    assert q["cilia"]["angle_deg"] == pytest.approx(p["cilia"]["angle_deg"], abs=1e-13)


# -- equilibrium height ------------------------------------------------------------------------


def test_equilibrium_height_balances_weight():
    p = rm.default_params()
    z = rm.equilibrium_height(p)
    robot = rm._Robot(p)
    weight = robot.M * robot.g
    assert rm._static_load(robot, z, 0.0) == pytest.approx(weight, rel=1e-12)
    # Preload: eight tips about 5e-8 m deep, far below Table I's 0.5 mm.
    depth = -(z + _tip_b(p, 0, 0.0))
    assert 1e-8 < depth < 1e-7
    # Adjacent floats bracket the weight: the root is resolved to the last bit.
    assert rm._static_load(robot, np.nextafter(z, 0.0), 0.0) >= weight
    assert rm._static_load(robot, np.nextafter(z, 1.0), 0.0) <= weight


def test_equilibrium_height_without_gravity_touches():
    p = rm.default_params()
    p["environment"]["gravity_m_s2"] = 0.0
    p["body"]["theta0_rad"] = 0.003
    z = rm.equilibrium_height(p)
    tips = [z + _tip_b(p, i, 0.003) for i in range(8)]
    assert min(tips) == 0.0


# -- closed forms ------------------------------------------------------------------------------


def test_motor_speed_matches_eq12_in_free_flight():
    p = _free_flight(rm.default_params())
    m, tau = _motor_constants(p)
    V, KE, R = m["supply_voltage_v"], m["back_emf_v_s_rad"], m["resistance_ohm"]
    r = rm.simulate_reference(p, 0.2, rate_hz=500.0)
    t = r["t_s"]
    w_exact = V / KE * (1.0 - np.exp(-t / tau))  # eq. 12
    i_exact = V / R * np.exp(-t / tau)
    assert np.max(np.abs(r["motor_speed_rad_s"] - w_exact)) < 1e-9 * V / KE
    assert np.max(np.abs(r["motor_current_a"] - i_exact)) < 1e-9 * V / R
    assert np.all(r["contacts"] == 0)
    assert np.all(r["voltage_v"] == V)
    # Energy: what the winding does not burn is the rotor's kinetic energy.
    kinetic = 0.5 * m["rotor_inertia_kg_m2"] * r["motor_speed_rad_s"] ** 2
    e_net = r["energy_drawn_j"] - r["energy_dissipated_j"]
    assert np.max(np.abs(e_net - kinetic)) < 1e-9 * kinetic[-1]
    # Motor angle is the integral of eq. 12.
    om_exact = V / KE * (t - tau * (1.0 - np.exp(-t / tau)))
    assert np.max(np.abs(r["motor_angle_rad"] - om_exact)) < 1e-8


def test_second_order_motor_matches_linear_solution():
    p = _free_flight(rm.default_params())
    p["motor"]["inductance_h"] = 2e-3  # L/R = 0.18 ms
    m = p["motor"]
    JM, KT, KE = m["rotor_inertia_kg_m2"], m["torque_constant_n_m_a"], m["back_emf_v_s_rad"]
    R, L, V = m["resistance_ohm"], m["inductance_h"], m["supply_voltage_v"]
    # Eqs. 9-10: d/dt [w, I] = A [w, I] + B V.
    A = np.array([[0.0, KT / JM], [-KE / L, -R / L]])
    B = np.array([0.0, 1.0 / L])
    # Tight tolerances: the samples come from the dense output, less accurate than step ends.
    r = rm.simulate_reference(p, 0.03, rate_hz=2000.0, rtol=1e-12, atol=1e-15)
    for k in range(0, len(r["t_s"]), 6):
        t = r["t_s"][k]
        x = np.linalg.solve(A, (expm(A * t) - np.eye(2)) @ B * V)
        assert r["motor_speed_rad_s"][k] == pytest.approx(x[0], abs=1e-8 * V / KE)
        assert r["motor_current_a"][k] == pytest.approx(x[1], abs=1e-9 * V / R)


def test_duty_ramp_then_hold():
    p = _free_flight(rm.default_params())
    p["motor"]["duty"] = [[0.0, 0.0], [0.05, 1.0]]
    m, tau = _motor_constants(p)
    V, KE = m["supply_voltage_v"], m["back_emf_v_s_rad"]
    r = rm.simulate_reference(p, 0.1, rate_hz=1000.0)
    t = r["t_s"]
    # d w/dt = (V(t)/K_E - w)/tau with V = s t, then held at V.
    s = V / 0.05

    def ramp(u):
        return s / KE * (u - tau * (1.0 - np.exp(-u / tau)))

    w1 = ramp(0.05)
    w_exact = np.where(t <= 0.05, ramp(t), V / KE + (w1 - V / KE) * np.exp(-(t - 0.05) / tau))
    assert np.max(np.abs(r["motor_speed_rad_s"] - w_exact)) < 1e-9 * V / KE
    assert np.allclose(r["voltage_v"], np.minimum(s * t, V), rtol=0, atol=1e-14)


def test_free_fall_contact_time():
    p = rm.default_params()
    p["motor"]["supply_voltage_v"] = 0.0
    theta0 = 0.02
    p["body"]["theta0_rad"] = theta0
    z0 = 0.0360
    p["body"]["z0_m"] = z0
    g = p["environment"]["gravity_m_s2"]
    tips = [z0 + _tip_b(p, i, theta0) for i in range(8)]
    lowest = int(np.argmin(tips))  # the rear one, 7
    h = tips[lowest]
    t_contact = math.sqrt(2.0 * h / g)
    info = {}
    r = rm.simulate_reference(p, t_contact + 0.01, rate_hz=1000.0, info=info)
    assert info["event_times_s"][0] == pytest.approx(t_contact, rel=1e-10)
    _, modes = info["mode_log"][1]
    assert [i for i, m in enumerate(modes) if m != "air"] == [lowest]
    before = r["t_s"] < t_contact
    assert np.all(r["contacts"][before] == 0)
    assert r["contacts"][-1] >= 1
    # Flight is exact: Z = z0 - g t^2 / 2, theta and X unchanged.
    zb = z0 - 0.5 * g * r["t_s"][before] ** 2
    assert np.max(np.abs(r["z_m"][before] - zb)) < 1e-15
    assert np.all(r["theta_rad"][before] == theta0)


def test_motor_off_creep_from_equilibrium():
    p = rm.default_params()
    p["motor"]["supply_voltage_v"] = 0.0
    c = p["cilia"]
    M, g = p["body"]["mass_kg"], p["environment"]["gravity_m_s2"]
    z = rm.equilibrium_height(p)
    # Static eq. 6 at the common depth (all tips alike at theta = 0).
    h, phi, k, kphi = (
        c["length_m"][0],
        math.radians(c["angle_deg"][0]),
        c["stiffness_n_m"][0],
        c["rot_stiffness_n_m_rad"][0],
    )
    pz = z + _tip_b(p, 0, 0.0)
    s, co = math.sin(phi), math.cos(phi)
    h_s, phi_s = h + pz * s, phi + pz * co / h
    F_h, F_phi = -k * pz * s, kphi * (-pz * co / h) / h_s
    Fx = F_h * math.cos(phi_s) - F_phi * math.sin(phi_s)
    Fz = F_h * math.sin(phi_s) + F_phi * math.cos(phi_s)
    assert 8 * Fz == pytest.approx(M * g, rel=1e-9)
    mu0 = c["friction_mu0"][0]
    mu_plus = mu0 / (1 + mu0 * math.tan(phi))
    a = 8 * (Fx - mu_plus * Fz) / M
    assert a == pytest.approx(1.115e-4, rel=1e-3)

    info = {}
    T = 2.0
    r = rm.simulate_reference(p, T, rate_hz=50.0, info=info)
    assert info["mode_log"][0][1] == ["slip_forward"] * 8
    assert info["final_modes"] == ["slip_forward"] * 8
    assert np.all(r["contacts"] == 8)
    t = r["t_s"][1:]
    dx = r["x_m"][1:] - p["body"]["x0_m"]
    rel = np.abs(dx / (0.5 * a * t**2) - 1.0)
    # docs/model.md bounds the effect of the theta wobble by about 1e-3; it is 6e-7 at 2 s.
    assert rel[-1] < 1e-4
    assert np.max(rel[t >= 0.5]) < 1e-4
    assert np.max(np.abs(r["theta_rad"])) < 2e-6  # small wobble


def test_exact_rest_without_gravity():
    p = rm.default_params()
    p["motor"]["supply_voltage_v"] = 0.0
    p["environment"]["gravity_m_s2"] = 0.0
    r = rm.simulate_reference(p, 1.0, rate_hz=100.0)
    z = rm.equilibrium_height(p)
    assert np.all(r["x_m"] == p["body"]["x0_m"])
    assert np.all(r["z_m"] == z)
    for name in (
        "theta_rad",
        "vx_m_s",
        "vz_m_s",
        "theta_dot_rad_s",
        "motor_speed_rad_s",
        "motor_current_a",
        "energy_drawn_j",
        "energy_dissipated_j",
    ):
        assert np.all(r[name] == 0.0), name
    assert np.all(r["contacts"] == 8)


def test_stick_keeps_slip_at_zero():
    # A weak motor: the whole group sticks at t = 0 and then breaks away forward.
    p = rm.default_params()
    p["motor"]["supply_voltage_v"] = 0.3
    info = {}
    r = rm.simulate_reference(p, 0.0013, rate_hz=1e5, info=info)
    assert info["mode_log"][0][1] == ["stick"] * 8
    assert info["events"] == 0
    for i in range(8):
        th = r["theta_rad"]
        c = p["cilia"]
        b = (
            c["root_x_m"][i] * np.sin(th)
            + c["root_z_m"][i] * np.cos(th)
            - c["length_m"][i] * np.sin(th + math.radians(c["angle_deg"][i]))
        )
        slip = r["vx_m_s"] - r["theta_dot_rad_s"] * b
        assert np.max(np.abs(slip)) < 1e-14
    assert np.max(np.abs(r["vx_m_s"])) > 1e-7  # the body does move
    info = {}
    rm.simulate_reference(p, 0.002, rate_hz=1000.0, info=info)
    t_break, modes = info["mode_log"][1]
    assert 0.0013 < t_break < 0.002
    assert modes == ["slip_forward"] * 8


# -- symmetry ----------------------------------------------------------------------------------


def _assert_mirrored(a, b, tol_x):
    assert np.array_equal(a["contacts"], b["contacts"])
    assert np.max(np.abs(a["x_m"] + b["x_m"])) < tol_x
    assert np.max(np.abs(a["z_m"] - b["z_m"])) < tol_x
    assert np.max(np.abs(a["theta_rad"] + b["theta_rad"])) < 1e-8
    assert np.max(np.abs(math.pi - a["motor_angle_rad"] - b["motor_angle_rad"])) < 1e-8
    assert np.max(np.abs(a["motor_speed_rad_s"] + b["motor_speed_rad_s"])) < 1e-7
    # The energies are quadratures outside error control: relative 1e-7.
    for name in ("energy_drawn_j", "energy_dissipated_j"):
        assert np.max(np.abs(a[name] - b[name])) <= 1e-7 * np.max(np.abs(a[name])), name


@pytest.mark.slow
def test_mirror_symmetry_default_robot():
    p = rm.default_params()
    ia, ib = {}, {}
    a = rm.simulate_reference(p, 0.5, info=ia)
    b = rm.simulate_reference(rm.mirror_params(p), 0.5, info=ib)
    assert ia["events"] == ib["events"] > 10
    assert np.max(np.abs(a["x_m"] - p["body"]["x0_m"])) > 1e-4  # it did move
    _assert_mirrored(a, b, 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["options", "smooth"])
def test_mirror_symmetry_options(variant):
    p = rm.default_params()
    p["body"]["theta0_rad"] = 0.004
    p["motor"]["initial_angle_rad"] = 0.7
    p["motor"]["force_point_x_m"] = 0.002
    p["motor"]["force_point_z_m"] = 0.001
    if variant == "options":
        p["motor"]["supply_voltage_v"] = 0.3  # weak: sticks
        p["motor"]["inductance_h"] = 1e-3
        p["motor"]["viscous_damping_n_m_s_rad"] = 1e-7
        p["motor"]["gravity_load_torque"] = True
        p["motor"]["duty"] = [[0.0, 1.0], [0.1, 0.5]]
    else:
        p["contact"]["friction_law"] = "smooth"
        p["contact"]["unilateral"] = False
        p["motor"]["reaction_torque"] = "paper"
        p["motor"]["supply_voltage_v"] = 1.0
    info = {}
    a = rm.simulate_reference(p, 0.3, info=info)
    b = rm.simulate_reference(rm.mirror_params(p), 0.3)
    if variant == "options":
        assert any("stick" in modes for _, modes in info["mode_log"])
    assert np.max(np.abs(a["x_m"] - p["body"]["x0_m"])) > 1e-7
    _assert_mirrored(a, b, 1e-9)
