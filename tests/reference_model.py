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
)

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

    def initial_state(self):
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
        )

    def run(self, duration_s, rate_hz):
        robot = self.robot
        T = float(duration_s)
        n_samples = math.floor(T * rate_hz * (1.0 + 1e-12)) + 1
        sample_t = [k / rate_hz for k in range(n_samples)]
        rows = []
        next_sample = 0

        breakpoints = sorted(float(t) for t in robot.duty_t if 0.0 < t < T)

        y = self.initial_state()
        t = 0.0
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
):
    """Run the model for duration_s and sample it at t = k / rate_hz from the dense output.

    `robot_class` replaces the model's equations with a subclass of `_Robot` (the benchmark's
    vectorised right-hand side).

    Returns a dict of NumPy arrays keyed by COLUMNS. If `info` is a dict it receives
    rhs_evaluations, steps, events, event_times_s (the restart times at mode changes),
    final_modes and mode_log (time and cilium modes after every decision, t = 0 included).
    """
    robot = (robot_class or _Robot)(params)
    sim = _Simulation(robot, rtol, atol, method)
    rows = sim.run(duration_s, rate_hz)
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
    return out
