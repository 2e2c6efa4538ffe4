"""Independent reference implementation of the ciliary micro-hopping model.

Nagaoka & Yoshida, IROS 2013, with the resolutions of docs/model.md and the hybrid semantics of
docs/numerics.md. Plain Python + NumPy + SciPy, written to be read and checked against the
paper, not to be fast. It does not use the ciliahop package.

Equation numbers in comments are the paper's (eqs. 1-12).

Integration: a SciPy Runge-Kutta solver (DOP853 by default) is driven one step at a time, as
solve_ivp does, so that events follow numerics.md exactly: directional crossings compared
between the two ends of every accepted step, located by the Illinois method on the step's dense
output, the step ended at the bracket's far side, the modes decided afresh there and the
integrator restarted (fresh RHS evaluation). solve_ivp's own event logic cannot do this: it
fires on a function that is zero at both ends of a step, and it ends at the root estimate rather
than on the new side.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from scipy.integrate import DOP853, RK23, RK45
from scipy.optimize import brentq

__all__ = [
    "COLUMNS",
    "default_params",
    "equilibrium_height",
    "mirror_params",
    "simulate_reference",
]

COLUMNS = (
    "t_s",
    "x_m",
    "z_m",
    "theta_rad",
    "vx_m_s",
    "vz_m_s",
    "theta_dot_rad_s",
    "motor_angle_rad",
    "motor_speed_rad_s",
    "motor_current_a",
    "voltage_v",
    "contacts",
    "energy_drawn_j",
    "energy_dissipated_j",
    # The system's COM (M G + m p_e) / (M + m), p_e = G + b + r_e u(theta + Omega); under
    # "centrifugal" where the eccentric mass would be.
    "com_x_m",
    "com_z_m",
    # The eccentric mass's force on the carrier: eq. 8 under "centrifugal", m (g - p_e ddot)
    # under "coupled".
    "eccentric_force_x_n",
    "eccentric_force_z_n",
)

# Rates a run may start with (simulate_reference's initial_rates), by column name.
_RATE_SLOTS = {"vx_m_s": 3, "vz_m_s": 4, "theta_dot_rad_s": 5, "motor_speed_rad_s": 7}

# Cilium modes (numerics.md, "Modes and switching surfaces").
AIR, UNLOADED, SLIP_FWD, SLIP_BWD, STICK, SMOOTH = range(6)
MODE_NAMES = ("air", "unloaded", "slip_forward", "slip_backward", "stick", "smooth")

# State layout (numerics.md, "State").
IX, IZ, ITH, IVX, IVZ, IW_BODY, IOM, IW, II, IED, IEX = range(11)
N_STATE = 11

_METHODS = {"DOP853": DOP853, "RK45": RK45, "RK23": RK23}
_EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def default_params():
    """Table I of the paper with the resolutions of docs/model.md, as a resolved parameter dict."""
    n = 8
    return {
        "body": {
            "mass_kg": 1.4,
            "inertia_kg_m2": 0.02,
            "x0_m": 0.05,
            "z0_m": "equilibrium",
            "theta0_rad": 0.0,
        },
        "environment": {"gravity_m_s2": 5.0e-4, "slope_deg": 0.0},
        "cilia": {
            "count": n,
            "length_m": [0.01596] * n,
            "angle_deg": [70.0] * n,
            # Erratum: i = 0..n-1, symmetric about the COM. In millimetres, so that each value
            # is the double nearest its decimal and the set is exactly symmetric.
            "root_x_m": [(35 - 10 * i) / 1000 for i in range(n)],
            # Erratum: the roots are below the COM.
            "root_z_m": [-0.02] * n,
            "stiffness_n_m": [2e3] * n,
            "damping_n_s_m": [0.1] * n,
            "rot_stiffness_n_m_rad": [1e-5] * n,
            "rot_damping_n_m_s_rad": [1e-5] * n,
            "friction_mu0": [0.23] * n,
        },
        "motor": {
            "eccentric_mass_kg": 0.0012,
            "eccentric_radius_m": 0.003,
            "shaft_offset_m": 0.003,
            "force_point_x_m": 0.0,
            "force_point_z_m": 0.0,
            "back_emf_v_s_rad": 3.39e-3,
            "torque_constant_n_m_a": 3.39e-3,
            "resistance_ohm": 11.0,
            "inductance_h": 0.0,
            "rotor_inertia_kg_m2": 3.06e-8,
            "viscous_damping_n_m_s_rad": 0.0,
            "initial_angle_rad": 0.0,
            "supply_voltage_v": 3.0,
            "duty": [[0.0, 1.0]],
            "reaction_torque": "physical",
            "gravity_load_torque": False,
            # "centrifugal": eqs. 8 and 11 as printed; "coupled": the three-body drive of
            # docs/model.md ("The coupled eccentric drive"). A dict without the key means
            # "centrifugal".
            "eccentric": "centrifugal",
        },
        "contact": {
            "friction_law": "coulomb",
            "smooth_velocity_m_s": 1e-4,
            "unilateral": True,
        },
        "solver": {
            "method": "dop853",
            "rtol": 1e-8,
            "atol": 1e-11,
            "max_step_s": math.inf,
            "first_step_s": 0.0,
            "max_steps": 100_000_000,
            "fixed_step_s": 1e-5,
            "event_tolerance_s": 1e-12,
        },
    }


def mirror_params(params):
    """The mirror image of a robot (docs/model.md, "Mirror symmetry").

    It follows (-X, Z, -theta, pi - Omega, -omega) of the original exactly.
    """
    p = copy.deepcopy(params)
    c, m, b = p["cilia"], p["motor"], p["body"]
    c["angle_deg"] = [180.0 - a for a in c["angle_deg"]]
    c["root_x_m"] = [-x for x in c["root_x_m"]]
    m["force_point_x_m"] = -m["force_point_x_m"]
    m["supply_voltage_v"] = -m["supply_voltage_v"]
    m["initial_angle_rad"] = math.pi - m["initial_angle_rad"]
    b["x0_m"] = -b["x0_m"]
    b["theta0_rad"] = -b["theta0_rad"]
    return p


class _Robot:
    """The model's constants, unpacked from a parameter dict, and its force laws."""

    def __init__(self, params):
        body, env, cil = params["body"], params["environment"], params["cilia"]
        mot, con = params["motor"], params["contact"]
        self.params = params
        self.M = float(body["mass_kg"])
        self.J = float(body["inertia_kg_m2"])
        self.g = float(env["gravity_m_s2"])
        # A tilted surface: gravity (g sin a, -g cos a) in the surface frame.
        self.slope = math.radians(float(env.get("slope_deg", 0.0)))

        n = int(cil["count"])
        self.n = n
        for key in (
            "length_m",
            "angle_deg",
            "root_x_m",
            "root_z_m",
            "stiffness_n_m",
            "damping_n_s_m",
            "rot_stiffness_n_m_rad",
            "rot_damping_n_m_s_rad",
            "friction_mu0",
        ):
            if len(cil[key]) != n:
                raise ValueError(f"cilia.{key} has {len(cil[key])} entries, count is {n}")
        self.h = [float(v) for v in cil["length_m"]]
        self.phi = [math.radians(float(v)) for v in cil["angle_deg"]]
        self.rx = [float(v) for v in cil["root_x_m"]]
        self.rz = [float(v) for v in cil["root_z_m"]]
        self.kh = [float(v) for v in cil["stiffness_n_m"]]
        self.ch = [float(v) for v in cil["damping_n_s_m"]]
        self.kphi = [float(v) for v in cil["rot_stiffness_n_m_rad"]]
        self.cphi = [float(v) for v in cil["rot_damping_n_m_s_rad"]]
        mu0 = [float(v) for v in cil["friction_mu0"]]

        # Eq. 7 with the fixed cilia angle phi_i.
        self.mu_plus, self.mu_minus = [], []
        for i in range(n):
            t = math.tan(self.phi[i])
            if mu0[i] * abs(t) >= 1.0:
                raise ValueError(
                    f"cilia {i}: friction_mu0 * |tan(angle)| = {mu0[i] * abs(t):.4g} >= 1, "
                    "eq. 7 has no meaning"
                )
            self.mu_plus.append(mu0[i] / (1.0 + mu0[i] * t))
            self.mu_minus.append(mu0[i] / (1.0 - mu0[i] * t))

        self.m = float(mot["eccentric_mass_kg"])
        self.re = float(mot["eccentric_radius_m"])
        self.rm = float(mot["shaft_offset_m"])
        self.gmx = float(mot["force_point_x_m"])
        self.gmz = float(mot["force_point_z_m"])
        self.KE = float(mot["back_emf_v_s_rad"])
        self.Kt = float(mot["torque_constant_n_m_a"])
        self.R = float(mot["resistance_ohm"])
        self.L = float(mot["inductance_h"])
        self.JM = float(mot["rotor_inertia_kg_m2"])
        self.nu = float(mot["viscous_damping_n_m_s_rad"])
        self.Omega0 = float(mot["initial_angle_rad"])
        self.supply = float(mot["supply_voltage_v"])
        duty = mot["duty"]
        if isinstance(duty, (int, float)):
            duty = [[0.0, float(duty)]]
        self.duty_t = np.array([float(p[0]) for p in duty])
        self.duty_v = np.array([float(p[1]) for p in duty])
        if np.any(np.diff(self.duty_t) <= 0):
            raise ValueError("motor.duty times must increase")
        self.reaction = mot["reaction_torque"]
        if self.reaction not in ("physical", "paper", "off"):
            raise ValueError(f"motor.reaction_torque = {self.reaction!r}")
        self.gravity_load = bool(mot["gravity_load_torque"])
        if self.L < 0 or self.R <= 0 or self.JM <= 0:
            raise ValueError("motor: need inductance >= 0, resistance > 0, rotor inertia > 0")
        self.eccentric = mot.get("eccentric", "centrifugal")
        if self.eccentric not in ("coupled", "centrifugal"):
            raise ValueError(f"motor.eccentric = {self.eccentric!r}: 'coupled' or 'centrifugal'")
        self.coupled = self.eccentric == "coupled"
        # The rotor's own inertia: Table I's J_M includes the eccentric mass.
        self.Jr = self.JM - self.m * self.re**2
        if self.coupled:
            if self.reaction != "physical":
                raise ValueError(
                    f"motor.reaction_torque = {self.reaction!r} is refused under "
                    "motor.eccentric = 'coupled' (the motor's reaction is part of the coupling): "
                    "use 'physical'"
                )
            if self.gravity_load:
                raise ValueError(
                    "motor.gravity_load_torque = true is refused under motor.eccentric = "
                    "'coupled': the eccentric mass's weight is already in the coupled equations"
                )
            if not self.Jr > 0.0:
                raise ValueError(
                    f"motor.rotor_inertia_kg_m2 = {self.JM!r}: under motor.eccentric = 'coupled' "
                    "the rotor's own inertia J_r = J_M - m r_e^2 (motor.eccentric_mass_kg, "
                    f"motor.eccentric_radius_m) must be positive, it is {self.Jr!r}"
                )

        self.law = con["friction_law"]
        if self.law not in ("coulomb", "smooth"):
            raise ValueError(f"contact.friction_law = {self.law!r}")
        self.vs = float(con["smooth_velocity_m_s"])
        self.unilateral = bool(con["unilateral"])

    # -- motor ----------------------------------------------------------------------------

    def voltage(self, t):
        """V_M = duty(t) x supply; the duty is piecewise linear, held outside its points."""
        if len(self.duty_t) == 1:
            return float(self.duty_v[0]) * self.supply
        return float(np.interp(t, self.duty_t, self.duty_v)) * self.supply

    def current(self, t, y):
        if self.L > 0.0:
            return y[II]
        # Eq. 10 with L_M = 0 (the first-order model of eq. 11).
        return (self.voltage(t) - self.KE * y[IW]) / self.R

    # -- one cilium -----------------------------------------------------------------------

    def tip(self, i, X, Z, th, vx, vz, thd, xp=math):
        """Eq. 4 and its rate: (a_i, b_i, p_iz, p_ix dot, p_iz dot). With xp = numpy, i may
        index several cilia at once (the constants then being arrays)."""
        rx, rz, h, phi = self.rx[i], self.rz[i], self.h[i], self.phi[i]
        a = rx * xp.cos(th) - rz * xp.sin(th) - h * xp.cos(th + phi)
        b = rx * xp.sin(th) + rz * xp.cos(th) - h * xp.sin(th + phi)
        pz = Z + b
        vpx = vx - thd * b
        vpz = vz + thd * a
        return a, b, pz, vpx, vpz

    def cilium_force(self, i, th, thd, pz, vpz, xp=math):
        """Eq. 6 as printed (no unilateral clamp): (F_ix, F_iz, h* dot, phi* dot)."""
        h, phi = self.h[i], self.phi[i]
        s, c = xp.sin(th + phi), xp.cos(th + phi)
        h_s = h + pz * s  # equivalent deformation
        phi_s = phi + pz * c / h  # equivalent rotation angle
        h_s_dot = vpz * s + pz * c * thd
        phi_s_dot = (vpz * c - pz * s * thd) / h
        F_h = self.kh[i] * (h - h_s) - self.ch[i] * h_s_dot  # erratum: rate of h*
        F_phi = (self.kphi[i] * (phi - phi_s) - self.cphi[i] * phi_s_dot) / h_s
        Fx = F_h * xp.cos(th + phi_s) - F_phi * xp.sin(th + phi_s)  # eq. 6
        Fz = F_h * xp.sin(th + phi_s) + F_phi * xp.cos(th + phi_s)
        return Fx, Fz, h_s_dot, phi_s_dot

    def cilium_state(self, i, y):
        """(p_iz, F_iz of eq. 6, p_ix dot) of cilium i: the quantities events watch."""
        th, thd = y[ITH], y[IW_BODY]
        _, _, pz, vpx, vpz = self.tip(i, y[IX], y[IZ], th, y[IVX], y[IVZ], thd)
        _, Fz, _, _ = self.cilium_force(i, th, thd, pz, vpz)
        return pz, Fz, vpx

    # -- the whole robot ------------------------------------------------------------------

    def evaluate(self, t, y, modes):
        """Right-hand side for the given cilium modes.

        Returns (dy/dt as a list, rho), rho being the stick group's friction ratio (0 when the
        group is empty or carries no load).
        """
        if self.coupled:
            return self.evaluate_coupled(t, y, modes)
        th, vx, vz, thd = y[ITH], y[IVX], y[IVZ], y[IW_BODY]
        Om = y[IOM]
        w = y[IW]
        M, J = self.M, self.J

        # DC motor, eqs. 9-11.
        V = self.voltage(t)
        if self.L > 0.0:
            I = y[II]
            I_dot = (V - self.R * I - self.KE * w) / self.L  # eq. 10
        else:
            I = (V - self.KE * w) / self.R  # eq. 11 (L_M = 0)
            I_dot = 0.0
        tau_r = (
            self.m * self.g * self.re * math.cos(Om + th - self.slope) if self.gravity_load else 0.0
        )
        w_dot = (self.Kt * I - self.nu * w - tau_r) / self.JM  # eq. 9
        if self.reaction == "physical":
            tau_m = self.Kt * I - self.nu * w
        elif self.reaction == "paper":
            tau_m = self.Kt * I / self.rm
        else:
            tau_m = 0.0

        # Eccentric mass, eq. 8, world frame.
        Fm = self.m * self.re * w * w
        Fmx = Fm * math.cos(Om + th)
        Fmz = Fm * math.sin(Om + th)

        # Eqs. 1-3 without the stick group's friction: A_x, A_z, A_theta.
        Ax = Fmx + M * self.g * math.sin(self.slope)
        Az = Fmz - M * self.g * math.cos(self.slope)
        Ath = (
            (self.gmx * math.cos(th) - self.gmz * math.sin(th)) * Fmz
            - (self.gmx * math.sin(th) + self.gmz * math.cos(th)) * Fmx
            - tau_m
        )
        dissipated = self.R * I * I + self.nu * w * w
        Ax, Az, Ath, dissipated, W, Wa, Wb = self.cilia_terms(y, modes, Ax, Az, Ath, dissipated)

        # Stick group: f_j = rho F_jz with zero load-weighted slip acceleration.
        rho = 0.0
        if W != 0.0:
            a_w, b_w = Wa / W, Wb / W
            rho = (-Ax / M + b_w * Ath / J + thd * thd * a_w) / (W * (1.0 / M + b_w * b_w / J))
            Ax += rho * W
            Ath -= rho * W * b_w

        dydt = [vx, vz, thd, Ax / M, Az / M, Ath / J, w, w_dot, I_dot, V * I, dissipated]
        return dydt, rho

    # -- the coupled eccentric drive (docs/model.md, "The coupled eccentric drive") ----------
    #
    # Three bodies: the carrier (M, J about its COM G), the rotor (J_r = J_M - m r_e^2 about its
    # axis A = G + b, b = R(theta) (g_mx, g_mz)) and the eccentric point mass m at
    # p_e = A + r_e u(psi), psi = theta + Omega the rotor's absolute angle. Coordinates
    # q = (X_G, Z_G, theta, psi); the state keeps Omega and omega = Omega dot, so that
    # omega dot = psi ddot - theta ddot.

    def gravity_vector(self):
        """g in the surface frame: (g sin a, -g cos a)."""
        return self.g * math.sin(self.slope), -self.g * math.cos(self.slope)

    def eccentric_kinematics(self, y):
        """(b, u, p_e, p_e dot): the arm b = R(theta) g_m from G to the motor axis, u(psi), the
        eccentric mass's position p_e = G + b + r_e u and velocity
        p_e dot = G dot + theta dot b_perp + r_e psi dot n, b_perp = (-b_z, b_x), n = (-u_z, u_x).
        Defined under both drives (under "centrifugal" where the mass would be)."""
        th, thd = y[ITH], y[IW_BODY]
        psi, psid = th + y[IOM], thd + y[IW]
        c, s = math.cos(th), math.sin(th)
        bx = self.gmx * c - self.gmz * s
        bz = self.gmx * s + self.gmz * c
        ux, uz = math.cos(psi), math.sin(psi)
        px = y[IX] + bx + self.re * ux
        pz = y[IZ] + bz + self.re * uz
        vx = y[IVX] - thd * bz - self.re * psid * uz
        vz = y[IVZ] + thd * bx + self.re * psid * ux
        return (bx, bz), (ux, uz), (px, pz), (vx, vz)

    def centre_of_mass(self, y):
        """The system's COM (M G + m p_e) / (M + m)."""
        _, _, (px, pz), _ = self.eccentric_kinematics(y)
        total = self.M + self.m
        return (self.M * y[IX] + self.m * px) / total, (self.M * y[IZ] + self.m * pz) / total

    def eccentric_force(self, t, y, dydt):
        """The eccentric mass's force on the carrier: eq. 8's F_m under "centrifugal"; under
        "coupled" the bearing's reaction at the motor axis, F_e = m (g - p_e ddot), with
        p_e ddot = G ddot + theta ddot b_perp - theta dot^2 b + r_e psi ddot n - r_e psi dot^2 u
        from the right-hand side dydt. At constant psi dot on a carrier at rest (g = 0) it is
        eq. 8's m r_e omega^2 u."""
        if not self.coupled:
            Fm = self.m * self.re * y[IW] * y[IW]
            return Fm * math.cos(y[IOM] + y[ITH]), Fm * math.sin(y[IOM] + y[ITH])
        thd, psid = y[IW_BODY], y[IW_BODY] + y[IW]
        (bx, bz), (ux, uz), _, _ = self.eccentric_kinematics(y)
        gx, gz = self.gravity_vector()
        Xdd, Zdd, thdd = dydt[IVX], dydt[IVZ], dydt[IW_BODY]
        psidd = dydt[IW] + thdd
        ax = Xdd - thdd * bz - thd * thd * bx - self.re * psidd * uz - self.re * psid * psid * ux
        az = Zdd + thdd * bx - thd * thd * bz + self.re * psidd * ux - self.re * psid * psid * uz
        return self.m * (gx - ax), self.m * (gz - az)

    def evaluate_coupled(self, t, y, modes):
        """The right-hand side under the coupled drive (same layout and return as evaluate).

        The symmetric mass matrix of the kinetic energy
        T = 1/2 M |G dot|^2 + 1/2 J theta dot^2 + 1/2 J_r psi dot^2 + 1/2 m |p_e dot|^2,
        solved each evaluation:

            [(M+m) I2    m b_perp       m r_e n    ] [G dd ]   [F + (M+m) g + m thd^2 b + m r_e psid^2 u ]
            [m b_perp^T  J + m |b|^2    m r_e b.u  ] [th dd] = [torque - tau + m r_e psid^2 b x u + m b x g]
            [m r_e n^T   m r_e b.u      J_M        ] [ps dd]   [tau + m r_e thd^2 u x b + m r_e u x g   ]

        F and torque: the cilia's eqs. 1-3 terms; tau = K_tau I - nu_M omega the motor's net
        torque on the rotor (-tau on the carrier). The stick group's friction f_j = rho F_jz
        enters as the generalised force rho W c, c = (1, 0, -b_w, 0), and rho is fixed by the
        same zero load-weighted slip acceleration, c . q ddot = theta dot^2 a_w, now through the
        mass matrix: rho W (c . A^-1 c) = theta dot^2 a_w - c . A^-1 f (with A diagonal this is
        evaluate's formula).
        """  # noqa: E501
        vx, vz, thd = y[IVX], y[IVZ], y[IW_BODY]
        w = y[IW]
        psid = thd + w
        M, J, m, re = self.M, self.J, self.m, self.re

        V = self.voltage(t)
        if self.L > 0.0:
            I = y[II]
            I_dot = (V - self.R * I - self.KE * w) / self.L  # eq. 10
        else:
            I = (V - self.KE * w) / self.R  # eq. 11's current (L_M = 0)
            I_dot = 0.0
        tau = self.Kt * I - self.nu * w

        dissipated = self.R * I * I + self.nu * w * w
        Fx, Fz, torque, dissipated, W, Wa, Wb = self.cilia_terms(
            y, modes, 0.0, 0.0, 0.0, dissipated
        )

        (bx, bz), (ux, uz), _, _ = self.eccentric_kinematics(y)
        gx, gz = self.gravity_vector()
        b_dot_u = bx * ux + bz * uz
        b_cross_u = bx * uz - bz * ux  # = -(u x b)
        mass = np.array(
            [
                [M + m, 0.0, -m * bz, -m * re * uz],
                [0.0, M + m, m * bx, m * re * ux],
                [-m * bz, m * bx, J + m * (bx * bx + bz * bz), m * re * b_dot_u],
                [-m * re * uz, m * re * ux, m * re * b_dot_u, self.JM],
            ]
        )
        force = np.array(
            [
                Fx + (M + m) * gx + m * thd * thd * bx + m * re * psid * psid * ux,
                Fz + (M + m) * gz + m * thd * thd * bz + m * re * psid * psid * uz,
                torque - tau + m * re * psid * psid * b_cross_u + m * (bx * gz - bz * gx),
                tau - m * re * thd * thd * b_cross_u + m * re * (ux * gz - uz * gx),
            ]
        )
        acc = np.linalg.solve(mass, force)
        rho = 0.0
        if W != 0.0:
            a_w, b_w = Wa / W, Wb / W
            c = np.array([1.0, 0.0, -b_w, 0.0])
            response = np.linalg.solve(mass, c)
            rho = (thd * thd * a_w - c @ acc) / (W * (c @ response))
            acc = acc + rho * W * response
        Xdd, Zdd, thdd, psidd = (float(v) for v in acc)
        dydt = [vx, vz, thd, Xdd, Zdd, thdd, w, psidd - thdd, I_dot, V * I, dissipated]
        return dydt, rho

    def stored_energy(self, t, y):
        """Under the coupled drive, the system's stored energy: kinetic energy of the carrier,
        the rotor (1/2 J_r psi dot^2) and the eccentric mass (1/2 m |p_e dot|^2), 1/2 L_M I^2,
        gravity of M and m (surface frame), and the cilia's elastic energy
        1/2 k_h (h - h*)^2 + 1/2 k_phi (phi - phi*)^2 with the printed law's h*, phi* where
        p_iz <= 0 (0 in the air)."""
        _, _, (px, pz), (pvx, pvz) = self.eccentric_kinematics(y)
        psid = y[IW_BODY] + y[IW]
        gx, gz = self.gravity_vector()
        E = (
            0.5 * self.M * (y[IVX] ** 2 + y[IVZ] ** 2)
            + 0.5 * self.J * y[IW_BODY] ** 2
            + 0.5 * self.Jr * psid**2
            + 0.5 * self.m * (pvx**2 + pvz**2)
            - self.M * (gx * y[IX] + gz * y[IZ])
            - self.m * (gx * px + gz * pz)
        )
        if self.L > 0.0:
            E += 0.5 * self.L * y[II] ** 2
        th = y[ITH]
        for i in range(self.n):
            _, _, pzi, _, _ = self.tip(i, y[IX], y[IZ], th, 0.0, 0.0, 0.0)
            if pzi > 0.0:
                continue
            s, c = math.sin(th + self.phi[i]), math.cos(th + self.phi[i])
            h_s = self.h[i] + pzi * s
            phi_s = self.phi[i] + pzi * c / self.h[i]
            E += 0.5 * self.kh[i] * (self.h[i] - h_s) ** 2
            E += 0.5 * self.kphi[i] * (self.phi[i] - phi_s) ** 2
        return E

    def cilia_terms(self, y, modes, Ax, Az, Ath, dissipated):
        """Eqs. 1-3's cilia terms added to Ax, Az, Ath and the dissipated power, cilium by
        cilium; also the stick group's load W and its moments Wa, Wb."""
        X, Z, th, vx, vz, thd = y[IX], y[IZ], y[ITH], y[IVX], y[IVZ], y[IW_BODY]
        W = Wa = Wb = 0.0
        for i in range(self.n):
            mode = modes[i]
            if mode in (AIR, UNLOADED):
                continue  # eq. 5 / unilateral
            a, b, pz, vpx, vpz = self.tip(i, X, Z, th, vx, vz, thd)
            Fx, Fz, h_s_dot, phi_s_dot = self.cilium_force(i, th, thd, pz, vpz)
            if mode == SLIP_FWD:
                f = -self.mu_plus[i] * Fz  # eq. 7, p_ix dot > 0
            elif mode == SLIP_BWD:
                f = self.mu_minus[i] * Fz  # eq. 7, p_ix dot < 0
            elif mode == SMOOTH:
                mu = self.mu_plus[i] if vpx >= 0.0 else self.mu_minus[i]
                f = -math.tanh(vpx / self.vs) * mu * Fz
            else:  # STICK: rho F_iz below
                f = 0.0
                W += Fz
                Wa += Fz * a
                Wb += Fz * b
            Ax += Fx + f  # eq. 1
            Az += Fz  # eq. 2
            Ath += a * Fz - b * (Fx + f)  # eq. 3
            dissipated += self.ch[i] * h_s_dot**2 + self.cphi[i] * phi_s_dot**2
            if mode != STICK:
                dissipated += abs(f * vpx)
        return Ax, Az, Ath, dissipated, W, Wa, Wb


# --------------------------------------------------------------------------------------------
# Equilibrium height
# --------------------------------------------------------------------------------------------


def _static_load(robot, Z, th):
    """Sum of F_iz of eq. 6 at height Z, pitch th, all rates zero."""
    total = 0.0
    for i in range(robot.n):
        _, _, pz, _, vpz = robot.tip(i, 0.0, Z, th, 0.0, 0.0, 0.0)
        if pz > 0.0:
            continue
        _, Fz, _, _ = robot.cilium_force(i, th, 0.0, pz, vpz)
        if robot.unilateral and Fz < 0.0:
            Fz = 0.0
        total += Fz
    return total


def equilibrium_height(params):
    """Z_G at which sum F_iz = M g at theta = theta0, all rates zero (numerics.md).

    With g = 0 the lowest tip exactly touches (p_iz = 0).
    """
    robot = _Robot(params)
    th = float(params["body"]["theta0_rad"])
    b_min = min(robot.tip(i, 0.0, 0.0, th, 0.0, 0.0, 0.0)[1] for i in range(robot.n))
    z_touch = -b_min
    weight = robot.M * robot.g * math.cos(robot.slope)
    if robot.coupled:
        weight = (robot.M + robot.m) * robot.g * math.cos(robot.slope)  # the whole robot
    if weight <= 0.0:
        return z_touch

    def excess(Z):
        return _static_load(robot, Z, th) - weight

    depth = 1e-12
    while excess(z_touch - depth) <= 0.0:
        depth *= 2.0
        if depth > min(robot.h):
            raise ValueError("no equilibrium height: the cilia cannot carry the weight")
    lo, hi = z_touch - depth, z_touch  # excess(lo) > 0 >= excess(hi)
    z = brentq(excess, lo, hi, xtol=1e-300, rtol=4 * _EPS, maxiter=500)
    # Finish by bisection down to two adjacent floats.
    if excess(z) > 0.0:
        lo = z
    else:
        hi = z
    while True:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return lo if abs(excess(lo)) < abs(excess(hi)) else hi


# --------------------------------------------------------------------------------------------
# Events
# --------------------------------------------------------------------------------------------
#
# A watched function is (kind, cilium, sign, closed): u = sign * value, and the function has
# crossed when u enters the exit region, u <= 0 if closed else u < 0. The regions match the
# mode decision exactly (contact iff p_iz <= 0, loaded iff F_iz >= 0, slip zero is a stick
# candidate, stick holds on the closed interval of rho), so the far side of a located crossing
# is always in the new mode. It fires only when u(start) is outside and u(end) inside: a
# function that starts a mode already at its boundary does not fire again at once.


def _in_exit(u, closed):
    return u <= 0.0 if closed else u < 0.0


class _Simulation:
    def __init__(self, robot, rtol, atol, method):
        self.robot = robot
        self.method = _METHODS[method]
        solver = robot.params["solver"]
        self.event_tol = float(solver.get("event_tolerance_s", 1e-12))
        self.max_step = float(solver.get("max_step_s", math.inf))
        self.first_step = float(solver.get("first_step_s", 0.0))
        self.max_steps = int(solver.get("max_steps", 100_000_000))
        self.modes = [AIR] * robot.n
        self.rhs_evaluations = 0
        self.steps = 0
        self.event_times = []
        self.mode_log = []

        # Error norm of numerics.md: RMS over the mechanical and motor states only. The energy
        # quadratures (and the current slot when it is algebraic) get an infinite scale; the
        # tolerances are scaled so that SciPy's RMS over all slots equals the RMS over the
        # controlled ones. Omega's scale is atol + rtol*pi: its relative tolerance is zero,
        # set on each solver after construction (SciPy's validation would raise it to 100 eps).
        controlled = [IX, IZ, ITH, IVX, IVZ, IW_BODY, IOM, IW] + ([II] if robot.L > 0 else [])
        k = math.sqrt(len(controlled) / N_STATE)
        self.rtol = np.full(N_STATE, rtol * k)
        self.atol = np.full(N_STATE, math.inf)
        self.atol[controlled] = atol * k
        self.rtol[IOM] = 0.0
        self.atol[IOM] = (atol + rtol * math.pi) * k
        self.rtol_validated = np.maximum(self.rtol, 100 * _EPS)

    # -- right-hand side and watched functions -------------------------------------------

    def rhs(self, t, y):
        self.rhs_evaluations += 1
        dydt, _ = self.robot.evaluate(t, y, self.modes)
        return dydt

    def stick_group(self, modes):
        return [i for i, m in enumerate(modes) if m == STICK]

    def watch_list(self, modes):
        unilateral = self.robot.unilateral
        watch = []
        for i, mode in enumerate(modes):
            if mode == AIR:
                watch.append(("pz", i, 1.0, True))  # p_iz falls to 0
                continue
            watch.append(("pz", i, -1.0, False))  # p_iz rises above 0
            if mode == UNLOADED:
                watch.append(("fz", i, -1.0, True))  # F_iz rises to 0
                continue
            if unilateral:
                watch.append(("fz", i, 1.0, False))  # F_iz falls below 0
            if mode == SLIP_FWD:
                watch.append(("slip", i, 1.0, True))  # p_ix dot falls to 0
            elif mode == SLIP_BWD:
                watch.append(("slip", i, -1.0, True))  # p_ix dot rises to 0
        group = self.stick_group(modes)
        if group:
            watch.append(("rho_lo", -1, 1.0, False))  # rho < -min mu+
            watch.append(("rho_hi", -1, 1.0, False))  # rho > min mu-
        return watch

    def watched_value(self, item, t, y):
        kind, i, sign, _ = item
        if kind == "pz":
            _, _, pz, _, _ = self.robot.tip(i, y[IX], y[IZ], y[ITH], y[IVX], y[IVZ], y[IW_BODY])
            value = pz
        elif kind in ("fz", "slip"):
            pz, Fz, vpx = self.robot.cilium_state(i, y)
            value = {"pz": pz, "fz": Fz, "slip": vpx}[kind]
        else:
            _, rho = self.robot.evaluate(t, y, self.modes)
            group = self.stick_group(self.modes)
            if kind == "rho_lo":
                value = rho + min(self.robot.mu_plus[j] for j in group)
            else:
                value = min(self.robot.mu_minus[j] for j in group) - rho
        return sign * value

    def watched_values(self, watch, t, y):
        return [self.watched_value(item, t, y) for item in watch]

    def stage_dips(self, watch, solver, u_start, fired):
        """Watched functions that entered their exit region at one of the step's stage
        states y0 + h Σ a_sj k_j (s = 1…11) although not at its end."""
        candidates = [
            k
            for k, item in enumerate(watch)
            if k not in fired and not _in_exit(u_start[k], item[3])
        ]
        if not candidates:
            return []
        h = solver.t - solver.t_old
        K = solver.K
        # All stage states at once: row s is y0 + h Σ_j a_sj k_j.
        n = solver.n_stages
        stages = solver.y_old + h * (solver.A[1:n, :n] @ K[:n])
        robot = self.robot
        th, Z = stages[:, ITH], stages[:, IZ]
        dipped = set()
        for k in candidates:
            kind, i, sign, closed = watch[k]
            if kind == "pz":
                # Eq. 4 for every stage (the common case: tips in the air), vectorised.
                pz = (
                    Z
                    + robot.rx[i] * np.sin(th)
                    + robot.rz[i] * np.cos(th)
                    - robot.h[i] * np.sin(th + robot.phi[i])
                )
                values = sign * pz
                hit = np.any(values <= 0.0) if closed else np.any(values < 0.0)
            else:
                hit = any(
                    _in_exit(
                        self.watched_value(watch[k], solver.t_old + solver.C[s] * h, stages[s - 1]),
                        closed,
                    )
                    for s in range(1, n)
                )
            if hit:
                dipped.add(k)
        return sorted(dipped)

    def locate(self, item, dense, t_lo, u_lo, t_hi, u_hi):
        """Illinois method; returns the far side (new mode) of the final bracket."""
        closed = item[3]
        f_lo, f_hi = u_lo, u_hi
        last = 0
        for _ in range(400):
            if t_hi - t_lo <= max(self.event_tol, 4.0 * np.spacing(t_hi)):
                break
            denom = f_hi - f_lo
            t_c = t_lo - f_lo * (t_hi - t_lo) / denom if denom != 0.0 else 0.5 * (t_lo + t_hi)
            if not (t_lo < t_c < t_hi):
                t_c = 0.5 * (t_lo + t_hi)
            u_c = self.watched_value(item, t_c, dense(t_c))
            if _in_exit(u_c, closed):
                t_hi, f_hi = t_c, u_c
                if last == 1:
                    f_lo *= 0.5
                last = 1
            else:
                t_lo, f_lo = t_c, u_c
                if last == -1:
                    f_hi *= 0.5
                last = -1
        return t_hi

    # -- mode decision ----------------------------------------------------------------------

    def decide(self, t, y, redecide, slip_crossed):
        """Modes at an event (or t = 0) from the state y, per numerics.md.

        redecide: cilia whose watched functions crossed (all cilia at t = 0); members of the
        stick group are always re-decided. slip_crossed: cilia whose slip reached zero.
        """
        robot = self.robot
        modes = list(self.modes)
        candidates = []
        for i in range(robot.n):
            if i not in redecide and modes[i] != STICK:
                continue
            pz, Fz, vpx = robot.cilium_state(i, y)
            if pz > 0.0:
                modes[i] = AIR
            elif robot.unilateral and Fz < 0.0:
                modes[i] = UNLOADED
            elif robot.law == "smooth":
                modes[i] = SMOOTH
            elif i in slip_crossed or modes[i] == STICK or vpx == 0.0:
                candidates.append(i)
            else:
                modes[i] = SLIP_FWD if vpx > 0.0 else SLIP_BWD

        # Stick group: drop the most violated candidate until rho fits every bound.
        for i in candidates:
            modes[i] = STICK
        while True:
            group = self.stick_group(modes)
            if not group:
                break
            _, rho = robot.evaluate(t, y, modes)
            worst, worst_violation = -1, 0.0
            for j in group:  # index order: ties keep lowest
                violation = max(-rho - robot.mu_plus[j], rho - robot.mu_minus[j])
                if violation > worst_violation:
                    worst, worst_violation = j, violation
            if worst < 0:
                break
            modes[worst] = SLIP_FWD if rho < -robot.mu_plus[worst] else SLIP_BWD
        self.modes = modes
        self.mode_log.append((t, tuple(modes)))

    # -- the run ------------------------------------------------------------------------------

    def initial_state(self, initial_rates=None):
        robot = self.robot
        body = robot.params["body"]
        z0 = body["z0_m"]
        if isinstance(z0, str):
            if z0 != "equilibrium":
                raise ValueError(f"body.z0_m = {z0!r}")
            z0 = equilibrium_height(robot.params)
        y = np.zeros(N_STATE)
        y[IX] = float(body["x0_m"])
        y[IZ] = float(z0)
        y[ITH] = float(body["theta0_rad"])
        y[IOM] = robot.Omega0
        for name, value in (initial_rates or {}).items():
            y[_RATE_SLOTS[name]] = float(value)
        y[II] = 0.0 if robot.L > 0 else robot.current(0.0, y)
        return y

    def record(self, t, y):
        robot = self.robot
        contacts = sum(1 for i in range(robot.n) if robot.cilium_state(i, y)[0] <= 0.0)
        return (
            t,
            y[IX],
            y[IZ],
            y[ITH],
            y[IVX],
            y[IVZ],
            y[IW_BODY],
            y[IOM],
            y[IW],
            robot.current(t, y),
            robot.voltage(t),
            contacts,
            y[IED],
            y[IEX],
            *robot.centre_of_mass(y),
            *robot.eccentric_force(
                t, y, robot.evaluate(t, y, self.modes)[0] if robot.coupled else None
            ),
        )

    def run(self, duration_s, rate_hz, initial_rates=None):
        robot = self.robot
        T = float(duration_s)
        n_samples = math.floor(T * rate_hz * (1.0 + 1e-12)) + 1
        sample_t = [k / rate_hz for k in range(n_samples)]
        rows = []
        next_sample = 0

        breakpoints = sorted(float(t) for t in robot.duty_t if 0.0 < t < T)

        y = self.initial_state(initial_rates)
        t = 0.0
        self.stored_start = robot.stored_energy(t, y) if robot.coupled else None
        self.decide(t, y, redecide=set(range(robot.n)), slip_crossed=set())
        h_next = self.first_step if self.first_step > 0 else None
        rows.append(self.record(t, y))
        next_sample = 1

        while t < T:
            t_bound = next((b for b in breakpoints if b > t), T)
            y = y.copy()
            if robot.L == 0.0:
                y[II] = robot.current(t, y)
            first = None if h_next is None else min(h_next, t_bound - t)
            solver = self.method(
                self.rhs,
                t,
                y,
                t_bound,
                max_step=self.max_step,
                rtol=self.rtol_validated,
                atol=self.atol,
                first_step=first,
            )
            solver.rtol = self.rtol  # Omega: no relative part
            watch = self.watch_list(self.modes)
            u_start = self.watched_values(watch, t, y)
            while True:
                message = solver.step()
                if solver.status == "failed":
                    raise RuntimeError(f"integration failed at t = {solver.t!r} s: {message}")
                self.steps += 1
                if self.steps > self.max_steps:
                    raise RuntimeError(f"more than {self.max_steps} steps at t = {solver.t} s")
                if not np.all(np.isfinite(solver.y)):
                    bad = int(np.flatnonzero(~np.isfinite(solver.y))[0])
                    raise RuntimeError(f"non-finite state component {bad} at t = {solver.t} s")
                t0, t1, y1 = solver.t_old, solver.t, solver.y
                u_end = self.watched_values(watch, t1, y1)
                fired = [
                    k
                    for k, item in enumerate(watch)
                    if not _in_exit(u_start[k], item[3]) and _in_exit(u_end[k], item[3])
                ]
                brackets = {k: (t1, u_end[k]) for k in fired}
                dense = None
                # A function back on its side at the step's end may have dipped inside the
                # step: numerics.md looks at the stage states, then at 15 interior points.
                dipped = self.stage_dips(watch, solver, u_start, fired)
                if dipped:
                    dense = solver.dense_output()
                for k in dipped:
                    for j in range(1, 16):
                        t_probe = t0 + (t1 - t0) * j / 16.0
                        u_probe = self.watched_value(watch[k], t_probe, dense(t_probe))
                        if _in_exit(u_probe, watch[k][3]):
                            brackets[k] = (t_probe, u_probe)
                            break
                if brackets:
                    fired = sorted(brackets)
                    if dense is None:
                        dense = solver.dense_output()
                    t_event = min(
                        self.locate(watch[k], dense, t0, u_start[k], *brackets[k]) for k in fired
                    )
                    # At the step's end its own state: the crossing was seen there.
                    t_end = t_event
                    y_end = y1 if t_event == t1 else dense(t_event)
                else:
                    t_end, y_end = t1, y1

                # Samples in (t0, t_end] of this (possibly shortened) step.
                while next_sample < n_samples and sample_t[next_sample] <= t_end:
                    ts = sample_t[next_sample]
                    if ts == t_end:
                        ys = y_end
                    else:
                        if dense is None:
                            dense = solver.dense_output()
                        ys = dense(ts)
                    rows.append(self.record(ts, ys))
                    next_sample += 1

                if fired:
                    # Every function that has crossed by t_event is handled now.
                    u_event = self.watched_values(watch, t_end, y_end)
                    redecide, slip_crossed = set(), set()
                    for k, item in enumerate(watch):
                        if not _in_exit(u_start[k], item[3]) and _in_exit(u_event[k], item[3]):
                            if item[1] >= 0:
                                redecide.add(item[1])
                            if item[0] == "slip":
                                slip_crossed.add(item[1])
                    self.event_times.append(t_end)
                    h_next = solver.h_abs
                    t, y = t_end, np.array(y_end, dtype=float)
                    self.decide(t, y, redecide, slip_crossed)
                    break
                u_start = u_end
                if solver.status == "finished":
                    h_next = solver.h_abs
                    t, y = t1, np.array(y1, dtype=float)
                    break

        # A last sample that rounding put a hair beyond T.
        while next_sample < n_samples:
            rows.append(self.record(sample_t[next_sample], y))
            next_sample += 1
        if robot.coupled:
            # docs/model.md, "The audit becomes the system's": energy enters as electrical
            # work and leaves through copper, viscous, damper and friction losses. For the
            # printed law the residual is also what its F_ix creates (0 in free flight).
            stored_end = robot.stored_energy(t, y)
            self.energy = {
                "energy_drawn_j": float(y[IED]),
                "energy_dissipated_j": float(y[IEX]),
                "stored_energy_start_j": self.stored_start,
                "stored_energy_end_j": stored_end,
                "energy_created_j": stored_end - self.stored_start - y[IED] + y[IEX],
            }
        return rows


def simulate_reference(
    params,
    duration_s,
    rate_hz=1000.0,
    rtol=1e-10,
    atol=1e-13,
    method="DOP853",
    info=None,
    robot_class=None,
    initial_rates=None,
):
    """Run the model for duration_s and sample it at t = k / rate_hz from the dense output.

    `robot_class` replaces the model's equations with a subclass of `_Robot` (the benchmark's
    vectorised right-hand side).

    Returns a dict of NumPy arrays keyed by COLUMNS. If `info` is a dict it receives
    rhs_evaluations, steps, events, event_times_s (the restart times at mode changes),
    final_modes and mode_log (time and cilium modes after every decision, t = 0 included).

    The drive is params["motor"]["eccentric"]: "centrifugal" (eqs. 8 and 11 as printed; also
    when the key is missing) or "coupled" (the three-body drive). Under "coupled" `info` also
    receives energy: energy_drawn_j, energy_dissipated_j (copper, viscous, dampers, friction),
    stored_energy_start_j, stored_energy_end_j and energy_created_j, the system's residual
    stored_end - stored_start - drawn + dissipated (see _Robot.stored_energy).

    `initial_rates` (a dict, optional) starts the run with some of the rates vx_m_s, vz_m_s,
    theta_dot_rad_s, motor_speed_rad_s (Omega dot) instead of zero.
    """
    robot = (robot_class or _Robot)(params)
    sim = _Simulation(robot, rtol, atol, method)
    rows = sim.run(duration_s, rate_hz, initial_rates)
    data = np.array(rows, dtype=float).reshape(-1, len(COLUMNS))
    out = {name: data[:, j].copy() for j, name in enumerate(COLUMNS)}
    out["contacts"] = out["contacts"].astype(np.int32)
    if info is not None:
        info["rhs_evaluations"] = sim.rhs_evaluations
        info["steps"] = sim.steps
        info["events"] = len(sim.event_times)
        info["event_times_s"] = np.array(sim.event_times)
        info["final_modes"] = [MODE_NAMES[m] for m in sim.modes]
        info["mode_log"] = [(t, [MODE_NAMES[m] for m in modes]) for t, modes in sim.mode_log]
        if robot.coupled:
            info["energy"] = dict(sim.energy)
    return out
