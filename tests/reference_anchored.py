"""Independent reference of the anchored contact law (docs/model.md, "The anchored law").

Nagaoka & Yoshida, IROS 2013, with the resolutions of docs/model.md and `contact.law = "anchored"`:
massless cilia whose tips anchor on the surface, each tip in one of the modes stick, slip
forward, slip backward, jam (stuck with its force outside the friction cone) or air; the air
phase relaxes in closed form; the start is the quasi-static equilibrium reached by a load ramp
with a one-at-a-time active-set rule. Plain Python + NumPy + SciPy, written to be read and
checked against docs/model.md, not to be fast. It does not use the ciliahop package and shares no
code with it.

Equation numbers in comments are the paper's (eqs. 1-12). Sections of docs/model.md are quoted in
double quotes.

Integration: SciPy's DOP853 is driven one step at a time. After every accepted step each mode's
event functions (positive while the mode holds) are checked at the step's end and at the RK
stages; a function that fell below -eps at a stage but not at the end is searched for at 15
interior points of the dense output. A function that fell below -eps is located at its zero by
the Illinois method on the dense output; the step ends at the far side of the earliest bracket,
every cilium whose function has crossed by then switches, and the solver restarts there.

State vector:

    y = [X_G, Z_G, theta, Xdot, Zdot, thetadot, Omega, omega, I_M, xi_0 .. xi_{n-1},
         W_ecc, W_tau, D_dampers, D_friction, D_drag]

(under `motor.eccentric = "coupled"` three more quadratures follow: E_drawn, D_copper,
D_viscous; Omega and omega stay the rotor's angle and speed relative to the body).

I_M is a state only with an inductance (otherwise its slot holds the algebraic current). xi_i is
the anchor of tip i; while the tip is in the air its slot is frozen and meaningless. The last
five (or eight) slots are energy quadratures, excluded from the error norm. An airborne cilium's
shape is not in y: it is the closed form of docs/model.md from the lift-off time and shape kept
per cilium.

Terrain (docs/model.md, "Terrain"; the `terrain` section of the parameter dict, absent: flat):
a height field H(x), the upper envelope of a ground polyline and circular rock caps, cut into
pieces that are each one line or one arc with one mu0 (class Terrain). Every rule of the flat
law holds in the frame of the ground under the tip, t = (1, H')/|(1, H')|, n = (-t_z, t_x):

- An anchored tip is at (xi, H(xi)) on its piece (that piece's own curve, continued past its
  ends) and moves at xidot (1, H'); F1 is taken along that direction, the cone on F_t = F.t and
  F_n = F.n, with the piece's mu0 where a friction patch gives one (eq. 7 applied to it with
  contact.tip_friction = "eq7"). Friction's power is -xidot F.(1, H').
- Touch-down: T_z - H(T_x) falls below -eps; the tip anchors at T_x on the piece under it (on a
  boundary, the one in the direction of the tip's velocity).
- Kink: a sliding tip watches the distance to the end of its piece in its slip direction. When
  it reaches it the anchor is put on the boundary and the tip belongs to both pieces: a forward
  slip (edge, denominator, F_n) is judged on the piece ahead, a backward one on the piece behind,
  each with its own tangent, normal and mu; the tip presses while either F0_n is positive (the
  larger counts). The decision of the flat law follows, the slip direction preferred; a slip
  leaves the boundary onto the piece in its direction, a stuck or jammed tip stays on the
  boundary, and only a slip ever changes a tip's piece.
- The equilibrium start needs level ground at one height under all undeformed tips; a numeric
  start anchors the tips within TOUCH_TOLERANCE of H.
"""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
from scipy.integrate import DOP853

__all__ = [
    "COLUMNS",
    "MODE_NAMES",
    "default_params",
    "equilibrium_anchored",
    "mirror_params",
    "simulate_anchored_reference",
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
    "contacts",
    # The system's COM (M G + m p_e) / (M + m), p_e = G + b + r_e u(theta + Omega); under
    # "centrifugal" where the eccentric mass would be.
    "com_x_m",
    "com_z_m",
    # The eccentric mass's force on the carrier: eq. 8 under "centrifugal", m (g - p_e ddot)
    # under "coupled".
    "eccentric_force_x_n",
    "eccentric_force_z_n",
)

# Rates a run may start with (simulate_anchored_reference's initial_rates), by column name.
_RATE_SLOTS = {"vx_m_s": 3, "vz_m_s": 4, "theta_dot_rad_s": 5, "motor_speed_rad_s": 7}

# Tip modes. A jam is a tip held stuck although its force is outside the cone ("Slip" in
# docs/model.md: where the slip's denominator is not positive a massless tip cannot slide).
AIR, STICK, SLIP_FWD, SLIP_BWD, JAM = range(5)
MODE_NAMES = ("air", "stick", "slip_forward", "slip_backward", "jam")

# State layout (see the module docstring).
IX, IZ, ITH, IVX, IVZ, IW_BODY, IOM, IW, II = range(9)
IXI = 9  # first anchor slot
N_ENERGY = 5  # W_ecc, W_tau, D_dampers, D_friction, D_drag

# Event thresholds (docs/model.md, "Events"): a function fires only when it falls below -eps.
EPS_LENGTH = 1e-15  # m, the air mode's tip height
EPS_FORCE = 1e-12  # N, cone margins and normal forces
EPS_DENOM = 1e-12  # N s/m, the slip denominators D_f, D_b
EPS_PRODUCT = 1e-14  # N^2 s/m, D * F_z of a jammed tip's slip

# Numeric z0: tips within this distance of the surface start anchored (docs/model.md, "Initial
# state").
TOUCH_TOLERANCE = 1e-12  # m
RAMP_STEPS = 50  # lambda = 1/50 ... 1

_EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def default_params():
    """Table I of the paper with the model page's resolutions, anchored law, isotropic tip
    friction."""
    n = 8
    return {
        "body": {
            "mass_kg": 1.4,
            "inertia_kg_m2": 0.02,
            "x0_m": 0.05,
            "z0_m": "equilibrium",
            "theta0_rad": 0.0,
        },
        "environment": {"gravity_m_s2": 5.0e-4, "slope_deg": 0.0, "drag_n_s_m": 0.0},
        "cilia": {
            "count": n,
            "length_m": [0.01596] * n,
            "angle_deg": [70.0] * n,
            # Erratum: i = 0..n-1, symmetric about the COM (in mm, so each value is the double
            # nearest its decimal and the set is exactly symmetric).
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
            "law": "anchored",
            "tip_friction": "isotropic",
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
    """The mirror image of a robot (docs/model.md, "Mirror symmetry" and the anchored law's).

    angle -> 180 - angle, root_x -> -root_x, g_mx -> -g_mx, x0 -> -x0, theta0 -> -theta0,
    V -> -V, Omega0 -> pi - Omega0, slope -> -slope. The mirror follows
    (-X, Z, -theta, pi - Omega, -omega) with anchors xi -> -xi and forward/backward slip swapped.
    """
    p = copy.deepcopy(params)
    c, m, b, e = p["cilia"], p["motor"], p["body"], p["environment"]
    c["angle_deg"] = [180.0 - a for a in _per_cilium(c["angle_deg"], int(c["count"]))]
    c["root_x_m"] = [-x for x in _per_cilium(c["root_x_m"], int(c["count"]))]
    m["force_point_x_m"] = -m["force_point_x_m"]
    m["supply_voltage_v"] = -m["supply_voltage_v"]
    m["initial_angle_rad"] = math.pi - m["initial_angle_rad"]
    b["x0_m"] = -b["x0_m"]
    b["theta0_rad"] = -b["theta0_rad"]
    e["slope_deg"] = -e.get("slope_deg", 0.0)
    return p


def _per_cilium(value, n):
    """A per-cilium list from a list or a scalar."""
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != n:
            raise ValueError(f"a per-cilium list has {len(value)} entries, cilia.count is {n}")
        return [float(v) for v in value]
    return [float(value)] * n


# --------------------------------------------------------------------------------------------
# Terrain: a height field z = H(x) in the surface frame
# --------------------------------------------------------------------------------------------

LINE, ARC = 0, 1  # the geometry of a terrain piece

# Where an arc is continued by its tangent line: beyond this fraction of its radius from the
# centre (an integrator that overshoots a piece's end must still see a smooth curve; the core's
# rule, kept so that both evaluate the same curve there).
ARC_CONTINUATION = 0.999
# Collinear neighbours are one piece: slopes within this relative amount, heights at the joint
# within SAME_HEIGHT_M.
SAME_SLOPE = 1e-14
SAME_HEIGHT_M = 1e-12


def _rows(section: dict, key: str) -> list:
    """A terrain key's rows, given as a list or an array (or missing)."""
    rows = section.get(key)
    return [] if rows is None else list(rows)


class Terrain:
    """The height field z = H(x) of a parameter dict's `terrain` section, cut into pieces.

    `points_m` [[x, z], ...] is a polyline G(x) (straight between the points, level beyond the
    end points; no points: z = 0). Each rock [x_c, r, h] is the upper half of the circle of
    centre (x_c, G(x_c) + h - r) and radius r (0 < h < r: a cap of height h above the ground
    under its centre, whose feet meet the ground at an angle below 90 degrees). H = max(G,
    caps): the upper envelope. `friction_patches` [[x_from, x_to, mu0], ...] give the tip
    friction mu0 for anchors in [x_from, x_to) (outside: the cilium's own mu0).

    A piece is an x interval [lo, hi) on which H is one line or one circular arc and mu0 one
    value. They are found by brute force: every candidate break (polyline vertices, cap ends,
    every intersection of a cap with a ground segment or another cap, patch edges) is a cut,
    the element on top is taken at each interval's midpoint, and neighbours that are one curve
    (the same cap, or collinear lines) with the same mu0 are merged. So the boundaries are the
    polyline vertices that are real corners, the joints of caps with the ground or each other,
    and the patch edges. Outside [lo, hi) a piece is evaluated by continuing its own line or
    circle (the circle by its tangent beyond ARC_CONTINUATION r from the centre).
    """

    def __init__(self, section):
        section = section or {}
        points = [(float(p[0]), float(p[1])) for p in _rows(section, "points_m")]
        rocks = [(float(r[0]), float(r[1]), float(r[2])) for r in _rows(section, "rocks")]
        patches = [
            (float(p[0]), float(p[1]), float(p[2])) for p in _rows(section, "friction_patches")
        ]
        for k in range(1, len(points)):
            if not points[k][0] > points[k - 1][0]:
                raise ValueError(
                    f"terrain.points_m: x must increase strictly (point {k}: "
                    f"{points[k][0]!r} after {points[k - 1][0]!r})"
                )
        for k, (xc, r, h) in enumerate(rocks):
            if not (r > 0.0 and 0.0 < h < r):
                raise ValueError(
                    f"terrain.rocks[{k}] = [{xc!r}, {r!r}, {h!r}]: need radius r > 0 and "
                    "0 < height h < r (a cap whose feet meet the ground below 90 degrees)"
                )
        for k, (a, b, mu) in enumerate(patches):
            if not (b > a and mu >= 0.0):
                raise ValueError(
                    f"terrain.friction_patches[{k}] = [{a!r}, {b!r}, {mu!r}]: "
                    "need x_from < x_to and mu0 >= 0"
                )
        order = sorted(patches)
        for (_, b, _), (a2, _, _) in itertools.pairwise(order):
            if a2 < b:
                raise ValueError("terrain.friction_patches overlap: give disjoint patches")
        self.points, self.rocks, self.patches = points, rocks, patches
        self.patch_mu = sorted({mu for _, _, mu in patches})

        # The ground polyline as lines (lo, hi, (x_a, z_a, slope)); the level ends are lines too.
        if not points:
            ground = [(-math.inf, math.inf, (0.0, 0.0, 0.0))]
        else:
            (xf, zf), (xl, zl) = points[0], points[-1]
            ground = [(-math.inf, xf, (xf, zf, 0.0))]
            for (x0, z0), (x1, z1) in itertools.pairwise(points):
                ground.append((x0, x1, (x0, z0, (z1 - z0) / (x1 - x0))))
            ground.append((xl, math.inf, (xl, zl, 0.0)))
        self._ground = ground
        self._ground_lo = np.array([g[0] for g in ground[1:]])  # breaks between ground lines

        caps = [(xc, self.ground_height(xc) + h - r, r) for xc, r, h in rocks]
        cuts = set(self._ground_lo.tolist())
        for xc, zc, r in caps:
            cuts.update((xc - r, xc + r))
            for lo, hi, line in ground:
                for x in _circle_line(xc, zc, r, *line):
                    if lo <= x <= hi:
                        cuts.add(x)
        for a in range(len(caps)):
            for b in range(a + 1, len(caps)):
                cuts.update(_circle_circle(caps[a], caps[b]))
        for a, b, _ in patches:
            cuts.update((a, b))
        cuts = sorted(c for c in cuts if math.isfinite(c))

        def on_top(x):
            """(kind, geometry) of the element on top at x."""
            line = ground[self._ground_index(x)][2]
            best, z = (LINE, line), _line_z(line, x)
            for xc, zc, r in caps:
                if abs(x - xc) < r:
                    zj = zc + math.sqrt(r * r - (x - xc) ** 2)
                    if zj > z:
                        best, z = (ARC, (xc, zc, r)), zj
            return best

        def mu_at(x):
            for a, b, mu in patches:
                if a <= x < b:
                    return mu
            return math.nan

        def one_curve(e1, e2, x):
            if e1[0] != e2[0]:
                return False
            if e1[0] == ARC:
                return e1[1] == e2[1]
            (_, _, s1), (_, _, s2) = e1[1], e2[1]
            x = x if math.isfinite(x) else 0.0
            return (
                abs(s1 - s2) <= SAME_SLOPE * (1.0 + abs(s1))
                and abs(_line_z(e1[1], x) - _line_z(e2[1], x)) <= SAME_HEIGHT_M
            )

        # Intervals between cuts, the element on top and mu0 at each midpoint; merge. A merged
        # piece keeps its first element's geometry.
        edges = [-math.inf, *cuts, math.inf]
        pieces = []  # [lo, hi, (kind, geometry), mu0]
        for lo, hi in itertools.pairwise(edges):
            if lo == -math.inf:
                mid = hi - 1.0 if math.isfinite(hi) else 0.0
            elif hi == math.inf:
                mid = lo + 1.0
            else:
                mid = 0.5 * (lo + hi)
            el, mu = on_top(mid), mu_at(mid)
            if pieces and _same(pieces[-1][3], mu) and one_curve(pieces[-1][2], el, lo):
                pieces[-1][1] = hi
            else:
                pieces.append([lo, hi, el, mu])
        self.lo = [p[0] for p in pieces]
        self.hi = [p[1] for p in pieces]
        self.bounds = np.array(self.lo[1:])  # piece k is [bounds[k-1], bounds[k])
        self.kind = [p[2][0] for p in pieces]
        self.geom = [p[2][1] for p in pieces]  # (x_a, z_a, slope) or (x_c, z_c, r)
        self.mu0 = [p[3] for p in pieces]
        self.n_pieces = len(pieces)

    def _ground_index(self, x):
        return int(np.searchsorted(self._ground_lo, x, side="right"))

    def ground_height(self, x):
        """G(x), the polyline alone."""
        return _line_z(self._ground[self._ground_index(x)][2], x)

    def piece_at(self, x, direction=1.0):
        """The piece whose [lo, hi) holds x; exactly on a boundary, the one on the side of
        `direction` (< 0: the piece that ends there)."""
        k = int(np.searchsorted(self.bounds, x, side="right"))
        if direction < 0.0 and k > 0 and x == self.bounds[k - 1]:
            k -= 1
        return k

    def height(self, x):
        """H(x)."""
        return self.piece_height(self.piece_at(x), x)

    def piece_height(self, k, x):
        """Height of piece k's own curve at x (continued beyond its ends)."""
        g = self.geom[k]
        if self.kind[k] == LINE:
            return _line_z(g, x)
        xc, zc, r = g
        dx = x - xc
        dc = min(max(dx, -ARC_CONTINUATION * r), ARC_CONTINUATION * r)
        root = math.sqrt(r * r - dc * dc)
        return zc + root - dc / root * (dx - dc)  # the tangent at dc beyond the clamp

    def piece_slope(self, k, x):
        """dz/dx of piece k's own curve at x."""
        g = self.geom[k]
        if self.kind[k] == LINE:
            return g[2]
        xc, _, r = g
        dc = min(max(x - xc, -ARC_CONTINUATION * r), ARC_CONTINUATION * r)
        return -dc / math.sqrt(r * r - dc * dc)

    def is_level_at(self, x):
        """(True, height) where the ground under x is level, else (False, height)."""
        k = self.piece_at(x)
        return self.piece_slope(k, x) == 0.0, self.piece_height(k, x)


def _line_z(line, x):
    xa, za, s = line
    return za + s * (x - xa)


def _same(a, b):
    return (a != a and b != b) or a == b


def _circle_line(xc, zc, r, xa, za, s):
    """x of the intersections of the circle (xc, zc, r) with the line z = za + s (x - xa)."""
    q = za + s * (xc - xa) - zc  # the line's height above the centre at x = xc
    disc = r * r * (1.0 + s * s) - q * q
    if disc < 0.0:
        return []
    root = math.sqrt(disc)
    return [xc + (-q * s + root) / (1.0 + s * s), xc + (-q * s - root) / (1.0 + s * s)]


def _circle_circle(c1, c2):
    """x of the intersections of two circles (xc, zc, r)."""
    (x1, z1, r1), (x2, z2, r2) = c1, c2
    dx, dz = x2 - x1, z2 - z1
    d = math.hypot(dx, dz)
    if d == 0.0 or d > r1 + r2 or d < abs(r1 - r2):
        return []
    a = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d)
    hgt = math.sqrt(max(r1 * r1 - a * a, 0.0))
    xm = x1 + a * dx / d
    return [xm - hgt * dz / d, xm + hgt * dz / d]


def terrain_height(params, x):
    """H(x) of a parameter dict's terrain (for tests and for placing a numeric start)."""
    return Terrain(params.get("terrain")).height(float(x))


class _Robot:
    """The model's constants, unpacked from a parameter dict, and its force laws."""

    def __init__(self, params):
        body, env, cil = params["body"], params["environment"], params["cilia"]
        mot, con = params["motor"], params["contact"]
        self.params = params

        law = con.get("law", "anchored")
        if law != "anchored":
            raise ValueError(f"contact.law = {law!r}: this reference implements 'anchored' only")
        if con.get("friction_law", "coulomb") != "coulomb":
            raise ValueError(
                "contact.friction_law = 'smooth' is a printed-law option; "
                "the anchored law has Coulomb friction only"
            )
        if not con.get("unilateral", True):
            raise ValueError(
                "contact.unilateral = false is a printed-law option; "
                "the anchored law's contact is unilateral"
            )
        self.tip_friction = con.get("tip_friction", "isotropic")
        if self.tip_friction not in ("isotropic", "eq7"):
            raise ValueError(f"contact.tip_friction = {self.tip_friction!r}")

        self.M = float(body["mass_kg"])
        self.J = float(body["inertia_kg_m2"])
        self.g = float(env["gravity_m_s2"])
        # A tilted surface: gravity (g sin a, -g cos a) in the surface frame.
        self.slope = math.radians(float(env.get("slope_deg", 0.0)))
        self.cd = float(env.get("drag_n_s_m", 0.0))

        n = int(cil["count"])
        self.n = n
        self.h = _per_cilium(cil["length_m"], n)
        self.phi = [math.radians(a) for a in _per_cilium(cil["angle_deg"], n)]
        self.rx = _per_cilium(cil["root_x_m"], n)
        self.rz = _per_cilium(cil["root_z_m"], n)
        self.kh = _per_cilium(cil["stiffness_n_m"], n)
        self.ch = _per_cilium(cil["damping_n_s_m"], n)
        self.kp = _per_cilium(cil["rot_stiffness_n_m_rad"], n)
        self.cp = _per_cilium(cil["rot_damping_n_m_s_rad"], n)
        mu0 = _per_cilium(cil["friction_mu0"], n)
        for i in range(n):
            if not self.ch[i] > 0.0:
                raise ValueError(
                    f"cilia.damping_n_s_m = {self.ch[i]!r} (cilium {i}): the anchored law needs "
                    "c_h > 0 (its slip rate divides by the dampers); use contact.law = 'printed'"
                )
            if self.cp[i] < 0.0 or self.kh[i] < 0.0 or self.kp[i] < 0.0 or self.h[i] <= 0.0:
                raise ValueError(f"cilium {i}: negative stiffness or damping, or length <= 0")

        # Tip friction: mu+ for sliding forward (xi dot > 0), mu- backward.
        self.mup, self.mum = [], []
        for i in range(n):
            mup, mum = self._tip_mu(i, mu0[i], "cilia.friction_mu0")
            self.mup.append(mup)
            self.mum.append(mum)

        # The terrain and the friction of each (cilium, piece): a friction patch's mu0 replaces
        # the cilium's own, and eq. 7 (if chosen) applies to it with the cilium's phi_i.
        self.terrain = Terrain(params.get("terrain"))
        self._patch_mu = {
            (i, mu): self._tip_mu(i, mu, "terrain.friction_patches")
            for i in range(n)
            for mu in self.terrain.patch_mu
        }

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
        self.gravity_load = bool(mot.get("gravity_load_torque", False))
        if self.L < 0 or self.R <= 0 or self.JM <= 0:
            raise ValueError("motor: need inductance >= 0, resistance > 0, rotor inertia > 0")
        self.eccentric = mot.get("eccentric", "centrifugal")
        self.coupled = self._check_eccentric()

    def _tip_mu(self, i, mu0, key):
        """(mu+, mu-) of cilium i for a tip friction mu0 (isotropic, or eq. 7 with phi_i)."""
        if self.tip_friction == "isotropic":
            return mu0, mu0
        t = math.tan(self.phi[i])
        if mu0 * abs(t) >= 1.0:
            raise ValueError(
                f"cilia {i}: {key} * |tan(angle)| = {mu0 * abs(t):.4g} >= 1, "
                "eq. 7 has no meaning (contact.tip_friction = 'eq7')"
            )
        return mu0 / (1.0 + mu0 * t), mu0 / (1.0 - mu0 * t)

    def mu(self, i, k):
        """(mu+, mu-) of cilium i's tip on terrain piece k."""
        mu0 = self.terrain.mu0[k]
        if mu0 != mu0:
            return self.mup[i], self.mum[i]
        return self._patch_mu[(i, mu0)]

    # -- motor, eqs. 8-11 -------------------------------------------------------------------

    def voltage(self, t):
        """V_M = duty(t) x supply; the duty is piecewise linear, held outside its points."""
        if len(self.duty_t) == 1:
            return float(self.duty_v[0]) * self.supply
        return float(np.interp(t, self.duty_t, self.duty_v)) * self.supply

    def motor(self, t, y):
        """(I, I dot, omega dot, tau_m, F_mx, F_mz, arm_x, arm_z) at (t, y)."""
        th, Om, w = y[ITH], y[IOM], y[IW]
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
        # Eq. 8, world frame.
        Fm = self.m * self.re * w * w
        Fmx = Fm * math.cos(Om + th)
        Fmz = Fm * math.sin(Om + th)
        # The force point (g_mx, g_mz), rotated into the world frame.
        c, s = math.cos(th), math.sin(th)
        arm_x = self.gmx * c - self.gmz * s
        arm_z = self.gmx * s + self.gmz * c
        return I, I_dot, w_dot, tau_m, Fmx, Fmz, arm_x, arm_z

    # -- the coupled eccentric drive (docs/model.md, "The coupled eccentric drive") ----------
    #
    # Three bodies: the carrier (M, J about its COM G), the rotor (J_r = J_M - m r_e^2 about its
    # axis A = G + b, b = R(theta) (g_mx, g_mz)) and the eccentric point mass m at
    # p_e = A + r_e u(psi), psi = theta + Omega the rotor's absolute angle. Coordinates
    # q = (X_G, Z_G, theta, psi); the state keeps Omega and omega = Omega dot, so that
    # omega dot = psi ddot - theta ddot.

    def _check_eccentric(self):
        """motor.eccentric and the checks of the coupled drive; True when coupled."""
        if self.eccentric not in ("coupled", "centrifugal"):
            raise ValueError(f"motor.eccentric = {self.eccentric!r}: 'coupled' or 'centrifugal'")
        # The rotor's own inertia: Table I's J_M includes the eccentric mass.
        self.Jr = self.JM - self.m * self.re**2
        if self.eccentric == "centrifugal":
            return False
        if self.reaction != "physical":
            raise ValueError(
                f"motor.reaction_torque = {self.reaction!r} is refused under motor.eccentric = "
                "'coupled' (the motor's reaction is part of the coupling): use 'physical'"
            )
        if self.gravity_load:
            raise ValueError(
                "motor.gravity_load_torque = true is refused under motor.eccentric = 'coupled': "
                "the eccentric mass's weight is already in the coupled equations"
            )
        if not self.Jr > 0.0:
            raise ValueError(
                f"motor.rotor_inertia_kg_m2 = {self.JM!r}: under motor.eccentric = 'coupled' the "
                "rotor's own inertia J_r = J_M - m r_e^2 (motor.eccentric_mass_kg, "
                f"motor.eccentric_radius_m) must be positive, it is {self.Jr!r}"
            )
        return True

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

    def coupled_drive(self, t, y, Fx, Fz, torque):
        """The coupled drive's accelerations (X ddot, Z ddot, theta ddot, psi ddot) and
        (I, I dot, tau), tau = K_tau I - nu_M omega the motor's net torque on the rotor (-tau on
        the carrier).

        Fx, Fz: the forces on the carrier other than gravity (cilia, drag); torque: the
        cilia's torques about G. The symmetric mass matrix of the kinetic energy
        T = 1/2 M |G dot|^2 + 1/2 J theta dot^2 + 1/2 J_r psi dot^2 + 1/2 m |p_e dot|^2,
        solved each evaluation:

            [(M+m) I2    m b_perp       m r_e n    ] [G dd ]   [F + (M+m) g + m thd^2 b + m r_e psid^2 u ]
            [m b_perp^T  J + m |b|^2    m r_e b.u  ] [th dd] = [torque - tau + m r_e psid^2 b x u + m b x g]
            [m r_e n^T   m r_e b.u      J_M        ] [ps dd]   [tau + m r_e thd^2 u x b + m r_e u x g   ]
        """  # noqa: E501
        thd, w = y[IW_BODY], y[IW]
        psid = thd + w
        V = self.voltage(t)
        if self.L > 0.0:
            I = y[II]
            I_dot = (V - self.R * I - self.KE * w) / self.L  # eq. 10
        else:
            I = (V - self.KE * w) / self.R  # eq. 11's current (L_M = 0)
            I_dot = 0.0
        tau = self.Kt * I - self.nu * w
        (bx, bz), (ux, uz), _, _ = self.eccentric_kinematics(y)
        gx, gz = self.gravity_vector()
        M, J, m, re = self.M, self.J, self.m, self.re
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
        return np.linalg.solve(mass, force), (I, I_dot, tau)

    def eccentric_reaction(self, y, acc):
        """The force of the eccentric mass (through the rotor's bearing) on the carrier, at the
        motor axis: F_e = m (g - p_e ddot), with
        p_e ddot = G ddot + theta ddot b_perp - theta dot^2 b + r_e psi ddot n - r_e psi dot^2 u
        and acc = (X ddot, Z ddot, theta ddot, psi ddot). At constant psi dot on a carrier at
        rest (g = 0) it is eq. 8's m r_e omega^2 u."""
        thd, psid = y[IW_BODY], y[IW_BODY] + y[IW]
        (bx, bz), (ux, uz), _, _ = self.eccentric_kinematics(y)
        gx, gz = self.gravity_vector()
        Xdd, Zdd, thdd, psidd = acc
        ax = Xdd - thdd * bz - thd * thd * bx - self.re * psidd * uz - self.re * psid * psid * ux
        az = Zdd + thdd * bx - thd * thd * bz + self.re * psidd * ux - self.re * psid * psid * uz
        return self.m * (gx - ax), self.m * (gz - az)

    # -- one cilium -------------------------------------------------------------------------

    def root(self, i, X, Z, th, vx, vz, thd):
        """Root R_i and its rate: R = (X + r_x cos th - r_z sin th, Z + r_x sin th + r_z cos th)."""
        c, s = math.cos(th), math.sin(th)
        ox = self.rx[i] * c - self.rz[i] * s
        oz = self.rx[i] * s + self.rz[i] * c
        return X + ox, Z + oz, vx - thd * oz, vz + thd * ox

    def surface(self, i, X, Z, th, vx, vz, thd, xi, piece=0):
        """A tip anchored at xi on terrain piece `piece`: shape, and the force on the body split
        as F = F0 + xidot F1, in world components and in the piece's local frame.

        The tip is T = (xi, H(xi)) with H the piece's own line or arc, its velocity xidot tau,
        tau = (1, H'(xi)); t = tau/|tau|, n = (-t_z, t_x). On flat ground T = (xi, 0), tau = (1, 0).
        h* = |R - T|, psi* = atan2(d_z, d_x), phi* = psi* - theta; with d = R - T and
        ddot = Rdot - xidot tau: h* dot = d.ddot / h*, psi* dot = (d_x ddot_z - d_z ddot_x) / h*^2.
        Returns a _Tip.
        """
        terrain = self.terrain
        Tz = terrain.piece_height(piece, xi)
        taux, tauz = 1.0, terrain.piece_slope(piece, xi)
        norm = math.hypot(taux, tauz)
        tx, tz = taux / norm, tauz / norm  # unit tangent; the outward normal is (-tz, tx)
        Rx, Rz, Rdx, Rdz = self.root(i, X, Z, th, vx, vz, thd)
        dx, dz = Rx - xi, Rz - Tz
        hs = math.hypot(dx, dz)
        erx, erz = dx / hs, dz / hs  # e_r = (cos psi*, sin psi*)
        psi = math.atan2(dz, dx)
        phis = psi - th
        # Rates with xidot = 0.
        hs_dot0 = erx * Rdx + erz * Rdz
        psi_dot0 = (dx * Rdz - dz * Rdx) / (hs * hs)
        phis_dot0 = psi_dot0 - thd
        Fh0 = self.kh[i] * (self.h[i] - hs) - self.ch[i] * hs_dot0
        Fp0 = (self.kp[i] * (self.phi[i] - phis) - self.cp[i] * phis_dot0) / hs
        # F = F_h e_r + F_phi e_t, e_t = (-sin psi*, cos psi*)  (eq. 6 with this shape).
        F0x = Fh0 * erx - Fp0 * erz
        F0z = Fh0 * erz + Fp0 * erx
        # F1 = dF/dxidot. d(ddot)/dxidot = -tau, so d(h* dot)/dxidot = -e_r.tau and
        # d(psi* dot)/dxidot = (d_z tau_x - d_x tau_z)/h*^2; hence dF_h/dxidot = c_h e_r.tau and
        # dF_phi/dxidot = -c_phi (sin psi* tau_x - cos psi* tau_z)/h*^2. On flat ground (tau =
        # (1, 0)): F1 = c_h cos psi* e_r - (c_phi sin psi*/h*^2) e_t.
        dhs = erx * taux + erz * tauz  # -d(h* dot)/dxidot
        dps = (erz * taux - erx * tauz) / hs  # d(phi* dot)/dxidot
        F1h = self.ch[i] * dhs
        F1p = -self.cp[i] * dps / hs
        F1x = F1h * erx - F1p * erz
        F1z = F1h * erz + F1p * erx
        # The local frame: F_t = F.t, F_n = F.n.
        F0t, F0n = F0x * tx + F0z * tz, F0z * tx - F0x * tz
        F1t, F1n = F1x * tx + F1z * tz, F1z * tx - F1x * tz
        mup, mum = self.mu(i, piece)
        return _Tip(
            xi, Tz, taux, tauz, hs, phis, dhs, dps, hs_dot0, phis_dot0,
            F0x, F0z, F1x, F1z, F0t, F0n, F1t, F1n, mup, mum,
        )  # fmt: skip

    @staticmethod
    def slip_rate(tip, mode):
        """xi dot of a tip in the given surface mode (0 for stick and jam)."""
        if mode == SLIP_FWD:
            return -(tip.F0t + tip.mup * tip.F0n) / (tip.F1t + tip.mup * tip.F1n)
        if mode == SLIP_BWD:
            return -(tip.F0t - tip.mum * tip.F0n) / (tip.F1t - tip.mum * tip.F1n)
        return 0.0

    def air_shape(self, i, t, air):
        """Closed-form relaxation in the air: (h*, phi*, h* dot, phi* dot).

        h* - h = (h*_L - h) exp(-(t - t_L) k_h/c_h), phi* - phi = (phi*_L - phi) exp(-(t - t_L)
        k_phi/c_phi), instantly where a damping is 0.
        """
        tL, hL, pL = air
        rate_h = self.kh[i] / self.ch[i]
        eh = math.exp(-(t - tL) * rate_h)
        hs = self.h[i] + (hL - self.h[i]) * eh
        hs_dot = -rate_h * (hs - self.h[i])
        if self.cp[i] > 0.0:
            rate_p = self.kp[i] / self.cp[i]
            ep = math.exp(-(t - tL) * rate_p)
            ps = self.phi[i] + (pL - self.phi[i]) * ep
            ps_dot = -rate_p * (ps - self.phi[i])
        else:
            ps, ps_dot = self.phi[i], 0.0
        return hs, ps, hs_dot, ps_dot

    def air_tip(self, i, t, y, air):
        """Tip position and velocity of an airborne cilium: T = R - h*(cos psi*, sin psi*)."""
        th, thd = y[ITH], y[IW_BODY]
        Rx, Rz, Rdx, Rdz = self.root(i, y[IX], y[IZ], th, y[IVX], y[IVZ], thd)
        hs, ps, hs_dot, ps_dot = self.air_shape(i, t, air)
        psi, psi_dot = th + ps, thd + ps_dot
        c, s = math.cos(psi), math.sin(psi)
        Tx, Tz = Rx - hs * c, Rz - hs * s
        Tdx = Rdx - hs_dot * c + hs * s * psi_dot
        Tdz = Rdz - hs_dot * s - hs * c * psi_dot
        return Tx, Tz, Tdx, Tdz

    def elastic(self, i, hs, phis):
        """Elastic energy of one cilium, 1/2 k_h (h - h*)^2 + 1/2 k_phi (phi - phi*)^2."""
        return (
            0.5 * self.kh[i] * (self.h[i] - hs) ** 2 + 0.5 * self.kp[i] * (self.phi[i] - phis) ** 2
        )

    def undeformed_tip(self, i, X, Z, th):
        """Eq. 4: the tip of an undeformed cilium."""
        Rx, Rz, _, _ = self.root(i, X, Z, th, 0.0, 0.0, 0.0)
        return (
            Rx - self.h[i] * math.cos(th + self.phi[i]),
            Rz - self.h[i] * math.sin(th + self.phi[i]),
        )


class _Tip:
    """Shape and force split of an anchored tip (see _Robot.surface): world components F0x ..
    F1z, local (tangent, normal) components F0t .. F1n, the piece's tip friction mup, mum."""

    __slots__ = (
        "F0n",
        "F0t",
        "F0x",
        "F0z",
        "F1n",
        "F1t",
        "F1x",
        "F1z",
        "Tz",
        "dhs",
        "dps",
        "hs",
        "hs_dot0",
        "mum",
        "mup",
        "phis",
        "phis_dot0",
        "taux",
        "tauz",
        "xi",
    )

    def __init__(
        self, xi, Tz, taux, tauz, hs, phis, dhs, dps, hs_dot0, phis_dot0,
        F0x, F0z, F1x, F1z, F0t, F0n, F1t, F1n, mup, mum,
    ):  # fmt: skip
        self.xi, self.Tz, self.taux, self.tauz = xi, Tz, taux, tauz
        self.hs, self.phis, self.dhs, self.dps = hs, phis, dhs, dps
        self.hs_dot0, self.phis_dot0 = hs_dot0, phis_dot0
        self.F0x, self.F0z, self.F1x, self.F1z = F0x, F0z, F1x, F1z
        self.F0t, self.F0n, self.F1t, self.F1n = F0t, F0n, F1t, F1n
        self.mup, self.mum = mup, mum


def slip_force_split(params, i, state, xi):
    """F0 and F1 of tip i anchored at xi, body state (X, Z, theta, Xdot, Zdot, thetadot).

    Exposed for tests: F(xidot) = F0 + xidot F1 exactly. Also returns F(xidot) computed from
    the formulas directly (no split) for a given xidot, as a function.
    """
    robot = _Robot(params)
    X, Z, th, vx, vz, thd = state
    tip = robot.surface(i, X, Z, th, vx, vz, thd, xi)

    def direct_force(xidot):
        # The formulas of docs/model.md evaluated from scratch with ddot = Rdot - (xidot, 0).
        Rx, Rz, Rdx, Rdz = robot.root(i, X, Z, th, vx, vz, thd)
        dx, dz = Rx - xi, Rz
        ddx, ddz = Rdx - xidot, Rdz
        hs = math.hypot(dx, dz)
        psi = math.atan2(dz, dx)
        hs_dot = (dx * ddx + dz * ddz) / hs
        psi_dot = (dx * ddz - dz * ddx) / hs**2
        phis, phis_dot = psi - th, psi_dot - thd
        Fh = robot.kh[i] * (robot.h[i] - hs) - robot.ch[i] * hs_dot
        Fp = (robot.kp[i] * (robot.phi[i] - phis) - robot.cp[i] * phis_dot) / hs
        return (Fh * math.cos(psi) - Fp * math.sin(psi), Fh * math.sin(psi) + Fp * math.cos(psi))

    return (tip.F0x, tip.F0z), (tip.F1x, tip.F1z), direct_force


# --------------------------------------------------------------------------------------------
# The quasi-static equilibrium start
# --------------------------------------------------------------------------------------------


def _static_forces(robot, X, Z, th, anchors, modes):
    """Per-tip (F_x, F_z, torque about the COM, F_t, F_n, mu+, mu-) at rest: elastic forces only
    (all rates 0), F_t and F_n in the frame of the ground under the tip."""
    out = []
    for i in range(robot.n):
        if modes[i] == AIR:
            out.append((0.0, 0.0, 0.0, 0.0, 0.0, robot.mup[i], robot.mum[i]))
            continue
        xi = anchors[i]
        tip = robot.surface(i, X, Z, th, 0.0, 0.0, 0.0, xi, robot.terrain.piece_at(xi))
        # Torque of the force applied at the tip (xi, H(xi)): (T_x - X) F_z - (T_z - Z) F_x.
        torque = (xi - X) * tip.F0z - (tip.Tz - Z) * tip.F0x
        out.append((tip.F0x, tip.F0z, torque, tip.F0t, tip.F0n, tip.mup, tip.mum))
    return out


def _static_residual(robot, lam, X, Z, th, anchors, modes):
    """Force and torque balance at load fraction lam, then each sliding tip's edge condition."""
    forces = _static_forces(robot, X, Z, th, anchors, modes)
    if robot.coupled:
        # The cilia carry the whole robot, the eccentric mass's weight at p_e (the rotor held
        # at Omega0 while the robot is lowered): (M + m) g, and m (b + r_e u) x g about G.
        gx, gz = robot.gravity_vector()
        c, s = math.cos(th), math.sin(th)
        psi = th + robot.Omega0
        ex = robot.gmx * c - robot.gmz * s + robot.re * math.cos(psi)
        ez = robot.gmx * s + robot.gmz * c + robot.re * math.sin(psi)
        total = robot.M + robot.m
        r = [
            lam * total * gx + sum(f[0] for f in forces),
            lam * total * gz + sum(f[1] for f in forces),
            lam * robot.m * (ex * gz - ez * gx) + sum(f[2] for f in forces),
        ]
    else:
        gx = lam * robot.M * robot.g * math.sin(robot.slope)
        gz = -lam * robot.M * robot.g * math.cos(robot.slope)
        r = [
            gx + sum(f[0] for f in forces),
            gz + sum(f[1] for f in forces),
            sum(f[2] for f in forces),
        ]
    for i in range(robot.n):
        _, _, _, Ft, Fn, mup, mum = forces[i]
        if modes[i] == SLIP_FWD:
            r.append(Ft + mup * Fn)  # on the forward edge: F_t = -mu+ F_n
        elif modes[i] == SLIP_BWD:
            r.append(Ft - mum * Fn)  # on the backward edge: F_t = mu- F_n
    return np.array(r), forces


def _solve_static(robot, lam, X, Z, th, anchors, modes):
    """Newton's method for X, Z, theta and the sliding tips' anchors (all rates zero).

    The Jacobian is a central difference. Returns (X, Z, theta, anchors, residual vector).
    """
    sliding = [i for i in range(robot.n) if modes[i] in (SLIP_FWD, SLIP_BWD)]
    # Unknowns as increments from the start, in metres (theta times a body length).
    length = max(max(abs(v) for v in robot.rx), max(abs(v) for v in robot.rz), 1e-3)
    base = [X, Z, th] + [anchors[i] for i in sliding]

    def unpack(u):
        a = list(anchors)
        for k, i in enumerate(sliding):
            a[i] = base[3 + k] + u[3 + k]
        return base[0] + u[0], base[1] + u[1], base[2] + u[2] / length, a

    def residual(u):
        Xu, Zu, thu, au = unpack(u)
        r, _ = _static_residual(robot, lam, Xu, Zu, thu, au, modes)
        r[2] /= length  # torque as a force
        return r

    m = 3 + len(sliding)
    u = np.zeros(m)
    r = residual(u)
    best_u, best_norm = u.copy(), np.max(np.abs(r))
    stalled = 0
    for _ in range(60):
        step = 1e-9
        jac = np.empty((m, m))
        for k in range(m):
            e = np.zeros(m)
            e[k] = step
            jac[:, k] = (residual(u + e) - residual(u - e)) / (2.0 * step)
        du = np.linalg.solve(jac, -r)
        u = u + du
        r = residual(u)
        norm = np.max(np.abs(r))
        if norm < best_norm:
            best_u, best_norm, stalled = u.copy(), norm, 0
        else:
            stalled += 1
        if np.max(np.abs(du)) < 1e-19 or stalled >= 3:
            break
    Xu, Zu, thu, au = unpack(best_u)
    r, _ = _static_residual(robot, lam, Xu, Zu, thu, au, modes)
    return Xu, Zu, thu, au, r


def _violations(robot, X, Z, th, anchors, prev_anchors, modes, forces, tol_f, tol_l):
    """Violations of the static tip rules: a list of (size, tip, new mode)."""
    out = []
    for i in range(robot.n):
        _, _, _, Fx, Fz, mup, mum = forces[i]  # in the local frame
        mode = modes[i]
        if mode == AIR:
            Tx, Tz = robot.undeformed_tip(i, X, Z, th)
            below = robot.terrain.height(Tx) - Tz
            if below > tol_l:  # a free tip below the surface
                out.append((robot.kh[i] * below, i, STICK))
            continue
        if mode == STICK:
            # Outside the cone (under tension it is outside both edges: the larger counts).
            fwd = -(Fx + mup * Fz)  # beyond the forward edge
            bwd = Fx - mum * Fz  # beyond the backward edge
            if max(fwd, bwd) > tol_f:
                out.append((fwd, i, SLIP_FWD) if fwd >= bwd else (bwd, i, SLIP_BWD))
        else:
            dxi = anchors[i] - prev_anchors[i]
            sign = 1.0 if mode == SLIP_FWD else -1.0
            if Fz < -tol_f:  # a sliding tip under tension comes free
                out.append((-Fz, i, AIR))
            elif sign * dxi < -tol_l:  # the anchor moved the wrong way
                out.append((robot.kh[i] * abs(dxi), i, STICK))
    return out


def _consistent_set(robot, lam, X, Z, th, anchors, modes):
    """The tip set at load fraction lam, from the previous step's set and anchors.

    One tip changes at a time, the largest violation first (docs/model.md). A change that would
    leave every anchored tip sliding has no static solution (the body would be free to
    translate), so the wrong-way slide that set would reveal cannot be seen; it is passed
    through by sticking one sliding tip again, the one that has slid least first. Where the
    path runs into a set already tried or one whose solve fails, the search backs up and takes
    the next largest violation: a depth-first search in the greedy order, which is the plain
    greedy path whenever that path succeeds. Returns (modes, X, Z, theta, anchors, residual,
    changes) or None.
    """
    # Tolerances: relative to the weight, with a floor at the round-off of the elastic forces
    # (k_h times the spacing of doubles near h).
    weight = robot.M * robot.g
    noise = max(k * np.spacing(h) for k, h in zip(robot.kh, robot.h, strict=True))
    tol_f = 1e-12 * weight + 10.0 * noise  # N
    tol_l = 1e-15  # m
    converged = 1e-9 * weight + 100.0 * robot.n * noise

    def key(node_modes, node_prev):
        return tuple(node_modes), tuple(None if a != a else a for a in node_prev)

    # A node: (modes, anchors at the start of this load step, warm start, changes so far).
    stack = [(list(modes), list(anchors), (X, Z, th), 0)]
    visited = set()
    solves = 0
    while stack:
        node_modes, prev, (Xw, Zw, thw), depth = stack.pop()
        k = key(node_modes, prev)
        if k in visited:
            continue
        visited.add(k)
        solves += 1
        if solves > 3**robot.n + 10:
            return None
        try:
            Xs, Zs, ths, a_s, r = _solve_static(robot, lam, Xw, Zw, thw, prev, node_modes)
        except np.linalg.LinAlgError:
            continue
        if not np.max(np.abs(r)) <= converged:
            continue
        _, forces = _static_residual(robot, lam, Xs, Zs, ths, a_s, node_modes)
        bad = _violations(robot, Xs, Zs, ths, a_s, prev, node_modes, forces, tol_f, tol_l)
        if not bad:
            return node_modes, Xs, Zs, ths, a_s, r, depth
        # Children, pushed so that the largest violation (ties: lowest index) is tried first.
        for _, i, new in sorted(bad, key=lambda v: (v[0], -v[1])):
            child_modes, child_prev = list(node_modes), list(prev)
            if new == STICK and node_modes[i] == AIR:
                # A free tip that would go through the surface anchors where it is.
                child_prev[i] = robot.undeformed_tip(i, Xs, Zs, ths)[0]
            if new == AIR:
                child_prev[i] = math.nan
            # Sliding starts and stick restarts from the anchor of the previous load step.
            child_modes[i] = new
            if any(m == STICK for m in child_modes) or all(m == AIR for m in child_modes):
                stack.append((child_modes, child_prev, (Xs, Zs, ths), depth + 1))
                continue
            # The change leaves every anchored tip sliding: that set has no static solution
            # (the body would be free to translate), so the wrong-way slide it would reveal
            # cannot be seen. Pass through it: with each sliding tip stuck again in turn, the
            # one that has slid least in this load step tried first.
            slid = sorted(
                (abs(a_s[j] - prev[j]), j)
                for j in range(robot.n)
                if j != i and child_modes[j] in (SLIP_FWD, SLIP_BWD)
            )
            for _, j in reversed(slid):
                grand_modes = list(child_modes)
                grand_modes[j] = STICK
                stack.append((grand_modes, child_prev, (Xs, Zs, ths), depth + 2))
    return None


def equilibrium_anchored(params):
    """The quasi-static start of docs/model.md ("Initial state" under the anchored law).

    Lower the robot at x0, theta0 with undeformed cilia until the first tip touches; anchor
    each tip where it touches; ramp the gravity vector by lambda = 1/50 ... 1; at each lambda
    solve X, Z, theta statically with each tip stuck, sliding (on a cone edge, anchor unknown
    with the slip's sign) or free, the set found by changing one tip at a time, the largest
    violation first (see _consistent_set for the two additions: passing through a set in which
    every anchored tip slides, and backing up from a dead end). Violations are compared as
    forces: a stuck tip's excess beyond the nearer-violated edge (the larger one under tension)
    and a sliding tip's tension in N; a wrong-way slide or a free tip's penetration as k_h times
    the distance. A sliding tip under tension comes free; a stuck one slides first.

    Returns a dict: x_m, z_m, theta_rad, anchors_m (nan for free tips), modes, z_touch_m,
    forces_x_n, forces_z_n, residual_n (max |force or torque imbalance|, N and N m),
    edge_residual_n, psi_rad (per tip, nan when free), anchor_shift_m (anchor minus touch point),
    ramp_changes (number of tip changes over the ramp).
    """
    robot = _Robot(params)
    body = params["body"]
    x0, th0 = float(body["x0_m"]), float(body["theta0_rad"])
    tips = [robot.undeformed_tip(i, x0, 0.0, th0) for i in range(robot.n)]
    heights = [tz for _, tz in tips]
    if th0 != 0.0 or max(heights) - min(heights) > TOUCH_TOLERANCE:
        raise ValueError(
            "body.z0_m = 'equilibrium' needs the undeformed tips level at body.theta0_rad "
            "(theta0 = 0 and equal cilia.length_m, cilia.angle_deg, cilia.root_z_m): "
            "give a numeric body.z0_m"
        )
    # On terrain the ground under every tip must be level and at one height.
    ground = [robot.terrain.is_level_at(tx) for tx, _ in tips]
    level = ground[0][1]
    if not all(flat and abs(z - level) <= TOUCH_TOLERANCE for flat, z in ground):
        raise ValueError(
            "body.z0_m = 'equilibrium' needs level ground under the tips at body.x0_m: "
            "give a numeric body.z0_m"
        )
    z_touch = level - min(heights)
    modes = [STICK] * robot.n
    anchors = [tx for tx, _ in tips]
    touch = list(anchors)
    X, Z, th = x0, z_touch, th0
    changes = 0
    r = np.zeros(3)
    for k in range(1, RAMP_STEPS + 1):
        lam = k / RAMP_STEPS
        found = _consistent_set(robot, lam, X, Z, th, anchors, modes)
        if found is None:
            raise ValueError(
                f"body.z0_m = 'equilibrium': no consistent tip set at load "
                f"fraction {lam:g}; give a numeric z0"
            )
        modes, X, Z, th, new_anchors, r, n_changes = found
        for i in range(robot.n):
            if modes[i] != AIR and math.isnan(anchors[i]):
                touch[i] = new_anchors[i]  # a free tip anchored again
        anchors = new_anchors
        changes += n_changes

    forces = _static_forces(robot, X, Z, th, anchors, modes)
    psi = []
    for i in range(robot.n):
        if modes[i] == AIR:
            psi.append(math.nan)
            continue
        Rx, Rz, _, _ = robot.root(i, X, Z, th, 0.0, 0.0, 0.0)
        psi.append(math.atan2(Rz - robot.terrain.height(anchors[i]), Rx - anchors[i]))
    return {
        "x_m": X,
        "z_m": Z,
        "theta_rad": th,
        "anchors_m": [a if modes[i] != AIR else math.nan for i, a in enumerate(anchors)],
        "modes": [MODE_NAMES[m] for m in modes],
        "z_touch_m": z_touch,
        "forces_x_n": [f[0] for f in forces],
        "forces_z_n": [f[1] for f in forces],
        "residual_n": float(np.max(np.abs(r[:3]))),
        "edge_residual_n": float(np.max(np.abs(r[3:]))) if len(r) > 3 else 0.0,
        "psi_rad": psi,
        "anchor_shift_m": [
            anchors[i] - touch[i] if modes[i] != AIR else math.nan for i in range(robot.n)
        ],
        "ramp_changes": changes,
    }


# --------------------------------------------------------------------------------------------
# The simulation
# --------------------------------------------------------------------------------------------


class _Simulation:
    def __init__(self, robot, rtol, atol):
        self.robot = robot
        n = robot.n
        self.n = n
        # Under the coupled drive three more quadratures: E_drawn, D_copper, D_viscous.
        self.n_energy = N_ENERGY + (3 if robot.coupled else 0)
        self.n_state = IXI + n + self.n_energy
        self.IE = IXI + n  # first energy slot
        solver = robot.params.get("solver", {})
        self.event_tol = float(solver.get("event_tolerance_s", 1e-12))
        self.max_step = float(solver.get("max_step_s", math.inf))
        self.first_step = float(solver.get("first_step_s", 0.0))
        self.max_steps = int(solver.get("max_steps", 100_000_000))

        self.modes = [AIR] * n
        self.jam_side = [0] * n  # +1 forward, -1 backward (the violated edge)
        self.jam_sub = [0] * n  # 1: its slip's D <= 0; 2: D > 0, that slip's F_n < 0
        # The terrain pieces (back, front) of each anchored tip: one piece, or the two sides of
        # the boundary a tip sits on after a kink (backward slip on the first, forward on the
        # second).
        self.pieces = [(0, 0)] * n
        self.kinks = 0
        self.air = [(0.0, robot.h[i], robot.phi[i]) for i in range(n)]  # (t_L, h*_L, phi*_L)
        self.air_energy = [0.0] * n  # elastic energy at lift-off
        self.air_loss = 0.0  # closed-form damper loss of finished air phases
        self.touch_downs = 0
        self.lift_offs = 0
        self.jams = 0
        self.inconsistent_starts = 0
        self.grazes = 0
        self.rhs_evaluations = 0
        self.steps = 0
        self.event_times = []
        self.mode_log = []

        # Error norm: RMS over the mechanical and motor states and the anchors. The energy
        # quadratures (and the current slot when it is algebraic) get an infinite scale; the
        # tolerances are scaled so that SciPy's RMS over all slots equals the RMS over the
        # controlled ones. Omega's scale is atol + rtol*pi (only its phase matters): its
        # relative tolerance is zero, set on each solver after construction.
        controlled = (
            [IX, IZ, ITH, IVX, IVZ, IW_BODY, IOM, IW]
            + ([II] if robot.L > 0 else [])
            + list(range(IXI, IXI + n))
        )
        k = math.sqrt(len(controlled) / self.n_state)
        self.rtol = np.full(self.n_state, rtol * k)
        self.atol = np.full(self.n_state, math.inf)
        self.atol[controlled] = atol * k
        self.rtol[IOM] = 0.0
        self.atol[IOM] = (atol + rtol * math.pi) * k
        self.rtol_validated = np.maximum(self.rtol, 100 * _EPS)

        # Watched functions: 4 slots per cilium, +inf where unused.
        self.recording = False
        self.stage_min = np.full((n, 4), math.inf)

    # -- one cilium, all of its terms -----------------------------------------------------

    def tips(self, i, y, rates=True):
        """Cilium i's anchored shape on its front piece and on its back piece (one object off a
        boundary). With rates=False the body's rates are taken as zero (the shape alone)."""
        back, front = self.pieces[i]
        state = (y[IX], y[IZ], y[ITH])
        state += (y[IVX], y[IVZ], y[IW_BODY]) if rates else (0.0, 0.0, 0.0)
        xi = y[IXI + i]
        ahead = self.robot.surface(i, *state, xi, front)
        behind = ahead if back == front else self.robot.surface(i, *state, xi, back)
        return ahead, behind

    def cilium(self, i, t, y):
        """Everything cilium i contributes at (t, y) in its current mode.

        Returns (F_x, F_z, torque, xi dot, damper power, friction power, watch), watch being the
        4 event functions of the mode (positive while the mode holds, +inf where unused). The
        cone is in the frame of the ground under the tip: forward slip on the piece ahead,
        backward slip on the piece behind (one piece off a boundary).
        """
        robot = self.robot
        mode = self.modes[i]
        inf = math.inf
        if mode == AIR:
            Tx, Tz, _, _ = robot.air_tip(i, t, y, self.air[i])
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (Tz - robot.terrain.height(Tx), inf, inf, inf)
        X, Z = y[IX], y[IZ]
        xi = y[IXI + i]
        ahead, behind = self.tips(i, y)
        fwd_margin = ahead.F0t + ahead.mup * ahead.F0n  # >= 0 inside the forward edge
        bwd_margin = behind.mum * behind.F0n - behind.F0t  # >= 0 inside the backward edge
        pressing = max(ahead.F0n, behind.F0n)
        Df = ahead.F1t + ahead.mup * ahead.F1n
        Db = behind.F1t - behind.mum * behind.F1n
        tip = behind if mode == SLIP_BWD else ahead
        xidot = robot.slip_rate(tip, mode)
        Fx = tip.F0x + xidot * tip.F1x
        Fz = tip.F0z + xidot * tip.F1z
        Fn = tip.F0n + xidot * tip.F1n
        hs_dot = tip.hs_dot0 - xidot * tip.dhs
        phis_dot = tip.phis_dot0 + xidot * tip.dps
        p_damp = robot.ch[i] * hs_dot * hs_dot + robot.cp[i] * phis_dot * phis_dot
        # The tip moves at xidot tau: friction's power is -xidot F.tau.
        p_fric = -xidot * (Fx * tip.taux + Fz * tip.tauz)
        # The force acts at the tip (xi, H(xi)): torque (T_x - X) F_z - (T_z - Z) F_x.
        torque = (xi - X) * Fz - (tip.Tz - Z) * Fx
        terrain = robot.terrain
        if mode == STICK:
            watch = (fwd_margin, bwd_margin, pressing, inf)
        elif mode == SLIP_FWD:
            # The fourth: the distance to the end of the piece (a kink or a patch edge).
            watch = (-fwd_margin, Fn, Df, terrain.hi[self.pieces[i][1]] - xi)
        elif mode == SLIP_BWD:
            watch = (-bwd_margin, Fn, Db, xi - terrain.lo[self.pieces[i][0]])
        else:  # JAM, in the frame of the violated edge's piece
            if self.jam_side[i] > 0:
                D, num, side = Df, fwd_margin, ahead
                margin = -fwd_margin
            else:
                D, num, side = Db, -bwd_margin, behind
                margin = -bwd_margin
            # The slip's F_n times D: D F0_n - num F1_n (num = the slip rate's numerator).
            product = D * side.F0n - num * side.F1n
            # jam_sub 1: D <= 0 at the segment's start; otherwise D > 0 but that slip's F_n < 0.
            if self.jam_sub[i] == 1:
                watch = (margin, pressing, -D, inf)
            else:
                watch = (margin, pressing, D, -product)
        return Fx, Fz, torque, xidot, p_damp, p_fric, watch

    def cilia_sum(self, t, y, Ax, Az, Ath):
        """The cilia's forces and torques added to (Ax, Az, Ath), cilium by cilium; also the
        slip rates and the dampers' and friction's power. Records the stage minima of the
        watched functions while a step is being taken."""
        dxi = [0.0] * self.n
        p_damp = p_fric = 0.0
        record = self.recording
        for i in range(self.n):
            Fx, Fz, torque, xidot, pd, pf, watch = self.cilium(i, t, y)
            Ax += Fx
            Az += Fz
            Ath += torque
            dxi[i] = xidot
            p_damp += pd
            p_fric += pf
            if record:
                row = self.stage_min[i]
                for k in range(4):
                    if watch[k] < row[k]:
                        row[k] = watch[k]
        return Ax, Az, Ath, dxi, p_damp, p_fric

    def rhs(self, t, y):
        self.rhs_evaluations += 1
        if self.robot.coupled:
            return self.rhs_coupled(t, y)[0]
        robot = self.robot
        vx, vz, thd = y[IVX], y[IVZ], y[IW_BODY]
        w = y[IW]
        _, I_dot, w_dot, tau_m, Fmx, Fmz, arm_x, arm_z = robot.motor(t, y)
        M, J, g = robot.M, robot.J, robot.g

        # Eqs. 1-3 under the anchored law.
        Ax = Fmx + M * g * math.sin(robot.slope) - robot.cd * vx
        Az = Fmz - M * g * math.cos(robot.slope) - robot.cd * vz
        Ath = arm_x * Fmz - arm_z * Fmx - tau_m
        Ax, Az, Ath, dxi, p_damp, p_fric = self.cilia_sum(t, y, Ax, Az, Ath)

        p_ecc = Fmx * (vx - thd * arm_z) + Fmz * (vz + thd * arm_x)
        p_tau = -tau_m * thd
        p_drag = robot.cd * (vx * vx + vz * vz)
        return np.array(
            [
                *(vx, vz, thd, Ax / M, Az / M, Ath / J, w, w_dot, I_dot),
                *dxi,
                *(p_ecc, p_tau, p_damp, p_fric, p_drag),
            ]
        )

    def rhs_coupled(self, t, y):
        """The right-hand side under the coupled drive, and the accelerations (X ddot, Z ddot,
        theta ddot, psi ddot).

        Energy slots: W_ecc, W_tau, D_dampers, D_friction, D_drag as under "centrifugal", then
        E_drawn = int V I dt, D_copper = int R_M I^2 dt, D_viscous = int nu_M omega^2 dt.
        W_ecc is the work of the eccentric mass's reaction on the carrier: the power
        F_e . (G dot + theta dot b_perp), F_e = m (g - p_e ddot) the force the rotor's bearing
        passes to the carrier at the motor axis (the weight of m included); W_tau = -int tau
        theta dot the motor's reaction torque on the carrier. With them the carrier's own audit
        closes as well (carrier_energy_created_j).
        """
        robot = self.robot
        vx, vz, thd = y[IVX], y[IVZ], y[IW_BODY]
        w = y[IW]
        Fx, Fz, torque, dxi, p_damp, p_fric = self.cilia_sum(
            t, y, -robot.cd * vx, -robot.cd * vz, 0.0
        )
        acc, (I, I_dot, tau) = robot.coupled_drive(t, y, Fx, Fz, torque)
        Xdd, Zdd, thdd, psidd = acc
        Fex, Fez = robot.eccentric_reaction(y, acc)
        (bx, bz), _, _, _ = robot.eccentric_kinematics(y)
        p_ecc = Fex * (vx - thd * bz) + Fez * (vz + thd * bx)
        p_tau = -tau * thd
        p_drag = robot.cd * (vx * vx + vz * vz)
        p_drawn = robot.voltage(t) * I
        p_copper = robot.R * I * I
        p_visc = robot.nu * w * w
        dydt = np.array(
            [
                *(vx, vz, thd, Xdd, Zdd, thdd, w, psidd - thdd, I_dot),
                *dxi,
                *(p_ecc, p_tau, p_damp, p_fric, p_drag, p_drawn, p_copper, p_visc),
            ]
        )
        return dydt, acc

    def eccentric_force(self, t, y):
        """The eccentric mass's force on the carrier: eq. 8's F_m under "centrifugal", the
        bearing's reaction m (g - p_e ddot) under "coupled"."""
        robot = self.robot
        if not robot.coupled:
            _, _, _, _, Fmx, Fmz, _, _ = robot.motor(t, y)
            return Fmx, Fmz
        recording, self.recording = self.recording, False
        _, acc = self.rhs_coupled(t, y)
        self.recording = recording
        return robot.eccentric_reaction(y, acc)

    def watch_values(self, t, y):
        return np.array([self.cilium(i, t, y)[6] for i in range(self.n)])

    def watch_value(self, i, k, t, y):
        return self.cilium(i, t, y)[6][k]

    @staticmethod
    def eps_table(modes):
        """The threshold eps of every slot, by mode."""
        rows = []
        for m in modes:
            if m == AIR:
                rows.append((EPS_LENGTH, math.inf, math.inf, math.inf))
            elif m == JAM:
                rows.append((EPS_FORCE, EPS_FORCE, EPS_DENOM, EPS_PRODUCT))
            elif m == STICK:
                rows.append((EPS_FORCE, EPS_FORCE, EPS_FORCE, math.inf))
            else:  # slip: the fourth is the distance to the piece's end
                rows.append((EPS_FORCE, EPS_FORCE, EPS_DENOM, EPS_LENGTH))
        return np.array(rows)

    # -- energy -------------------------------------------------------------------------------

    def mechanical_energy(self, t, y):
        """Kinetic + gravity potential (surface frame) + every cilium's elastic energy."""
        robot = self.robot
        E = (
            0.5 * robot.M * (y[IVX] ** 2 + y[IVZ] ** 2)
            + 0.5 * robot.J * y[IW_BODY] ** 2
            + robot.M * robot.g * (y[IZ] * math.cos(robot.slope) - y[IX] * math.sin(robot.slope))
        )
        for i in range(self.n):
            E += self.cilium_elastic(i, t, y)
        return E

    def system_energy(self, t, y):
        """Under the coupled drive, the stored energy of the system: the kinetic energy of the
        carrier, the rotor (1/2 J_r psi dot^2) and the eccentric mass (1/2 m |p_e dot|^2),
        1/2 L_M I^2, gravity of M and m (surface frame) and every cilium's elastic energy."""
        robot = self.robot
        _, _, (px, pz), (pvx, pvz) = robot.eccentric_kinematics(y)
        psid = y[IW_BODY] + y[IW]
        gx, gz = robot.gravity_vector()
        E = (
            0.5 * robot.M * (y[IVX] ** 2 + y[IVZ] ** 2)
            + 0.5 * robot.J * y[IW_BODY] ** 2
            + 0.5 * robot.Jr * psid**2
            + 0.5 * robot.m * (pvx**2 + pvz**2)
            - robot.M * (gx * y[IX] + gz * y[IZ])
            - robot.m * (gx * px + gz * pz)
        )
        if robot.L > 0.0:
            E += 0.5 * robot.L * y[II] ** 2
        for i in range(self.n):
            E += self.cilium_elastic(i, t, y)
        return E

    def cilium_elastic(self, i, t, y):
        robot = self.robot
        if self.modes[i] == AIR:
            hs, ps, _, _ = robot.air_shape(i, t, self.air[i])
            return robot.elastic(i, hs, ps)
        tip, _ = self.tips(i, y, rates=False)
        return robot.elastic(i, tip.hs, tip.phis)

    # -- mode decisions -------------------------------------------------------------------------

    def decide_surface(self, i, t, y, tol=0.0, prefer=0.0):
        """The mode of a tip anchored at y[xi_i]: stick, slip, air (lift-off) or jam.

        Everything in the frame of the ground under the tip (F_t = F.t, F_n = F.n). On a
        piece boundary (a tip that slid onto a kink or a patch edge and stays there) the
        forward edge and forward slip are judged on the piece ahead, the backward ones on the
        piece behind, and the tip presses while either normal force is positive.

        Stick if F0 is in the cone (within tol) and presses. Else each edge that F0 violates
        offers its slip where the slip's denominator D is positive; the slip is admissible if
        its F_n >= 0 (both admissible, only possible when F0_n < 0: the direction of `prefer`,
        the tip's velocity, else the larger violation). With none admissible: a jam where a
        violated edge has D <= 0 and F0_n > 0 (a massless tip cannot slide that way);
        otherwise the tip leaves the surface (with D > 0, a slip F_n < 0 means the free tip
        would rise).
        """
        robot = self.robot
        ahead, behind = self.tips(i, y)
        fwd_margin = ahead.F0t + ahead.mup * ahead.F0n
        bwd_margin = behind.mum * behind.F0n - behind.F0t
        pressing = max(ahead.F0n, behind.F0n)
        if fwd_margin >= -tol and bwd_margin >= -tol and pressing >= -tol:
            return STICK, 0
        Df = ahead.F1t + ahead.mup * ahead.F1n
        Db = behind.F1t - behind.mum * behind.F1n
        fwd_ok = bwd_ok = False
        if fwd_margin < 0.0 and Df > 0.0:
            fwd_ok = ahead.F0n + robot.slip_rate(ahead, SLIP_FWD) * ahead.F1n >= 0.0
        if bwd_margin < 0.0 and Db > 0.0:
            bwd_ok = behind.F0n + robot.slip_rate(behind, SLIP_BWD) * behind.F1n >= 0.0
        if fwd_ok and bwd_ok:
            if prefer == 0.0:
                prefer = 1.0 if -fwd_margin >= -bwd_margin else -1.0
            return (SLIP_FWD if prefer > 0.0 else SLIP_BWD), 0
        if fwd_ok:
            return SLIP_FWD, 0
        if bwd_ok:
            return SLIP_BWD, 0
        if fwd_margin < 0.0 and Df <= 0.0 and ahead.F0n > 0.0:
            return JAM, 1
        if bwd_margin < 0.0 and Db <= 0.0 and behind.F0n > 0.0:
            return JAM, -1
        return AIR, 0

    def set_mode(self, i, t, y, mode, side=0):
        """Switch cilium i, with the book-keeping of lift-offs, touch-downs and jams. A slip
        leaves a boundary onto the piece in its direction."""
        old = self.modes[i]
        robot = self.robot
        if mode == AIR and old != AIR:
            # Lift-off: the air phase starts from the current shape.
            tip, _ = self.tips(i, y, rates=False)
            self.air[i] = (t, tip.hs, tip.phis)
            self.air_energy[i] = robot.elastic(i, tip.hs, tip.phis)
            self.lift_offs += 1
        if mode == JAM and old != JAM:
            self.jams += 1
        back, front = self.pieces[i]
        if mode == SLIP_FWD:
            self.pieces[i] = (front, front)
        elif mode == SLIP_BWD:
            self.pieces[i] = (back, back)
        self.modes[i] = mode
        self.jam_side[i] = side if mode == JAM else 0

    def touch_down(self, i, t, y):
        """The tip anchors where it touches, on the piece under it (on a boundary, the one in
        the direction of its velocity); the mode by the stick/slip rule at that instant.

        Returns False (the tip stays in the air, its anchor slot untouched in effect) when no
        surface mode is consistent, which needs a tip that would rise: a grazing touch.
        """
        robot = self.robot
        Tx, _, Tdx, _ = robot.air_tip(i, t, y, self.air[i])
        hs, ps, _, _ = robot.air_shape(i, t, self.air[i])
        old_xi, old_pieces = y[IXI + i], self.pieces[i]
        y[IXI + i] = Tx
        k = robot.terrain.piece_at(Tx, Tdx)
        self.pieces[i] = (k, k)
        self.modes[i] = STICK  # provisional, so the surface rule applies
        mode, side = self.decide_surface(i, t, y, prefer=Tdx)
        if mode == AIR:
            self.modes[i] = AIR
            y[IXI + i] = old_xi
            self.pieces[i] = old_pieces
            self.grazes += 1
            return False
        self.air_loss += self.air_energy[i] - robot.elastic(i, hs, ps)
        self.touch_downs += 1
        self.set_mode(i, t, y, mode, side)
        return True

    def cross_kink(self, i, t, y):
        """A sliding tip reached the end of its piece (a corner of the terrain or a friction
        patch's edge): it is put on the boundary, between the piece it leaves and the next, and
        judged there with its slip's direction preferred. It slides on onto the next piece,
        slides back, sticks on the boundary (then a later slip picks the piece in its
        direction) or lifts off."""
        terrain = self.robot.terrain
        back, front = self.pieces[i]
        if self.modes[i] == SLIP_FWD:
            y[IXI + i] = terrain.hi[front]
            self.pieces[i] = (front, front + 1)
            prefer = 1.0
        else:
            y[IXI + i] = terrain.lo[back]
            self.pieces[i] = (back - 1, back)
            prefer = -1.0
        self.kinks += 1
        new, side = self.decide_surface(i, t, y, prefer=prefer)
        self.set_mode(i, t, y, new, side)

    def switch(self, i, t, y, crossed):
        """Cilium i's watched slots `crossed` have crossed at (t, y): its new mode."""
        mode = self.modes[i]
        if mode == AIR:
            self.touch_down(i, t, y)
            return
        if mode in (SLIP_FWD, SLIP_BWD):
            if 1 in crossed:  # F_n of the slip reached 0: lift-off
                self.set_mode(i, t, y, AIR)
                return
            if 3 in crossed:  # the end of the piece
                self.cross_kink(i, t, y)
                return
            if 2 in crossed and 0 not in crossed:
                # The denominator reached 0: stick if F0 is in the cone or on its edge.
                new, side = self.decide_surface(i, t, y, tol=EPS_FORCE)
                if new != STICK:
                    new, side = JAM, (1 if mode == SLIP_FWD else -1)
                self.set_mode(i, t, y, new, side)
                return
            new, side = self.decide_surface(i, t, y)
            self.set_mode(i, t, y, new, side)
            return
        if mode == JAM:
            if 1 in crossed:  # F0_n reached 0: lift-off
                self.set_mode(i, t, y, AIR)
                return
            if 0 in crossed:  # F0 back on the violated edge
                new, side = self.decide_surface(i, t, y)
                self.set_mode(i, t, y, new, side)
                return
            # The denominator turned positive or that slip's F_n reached 0: slip if admissible.
            new, side = self.decide_surface(i, t, y)
            slip = SLIP_FWD if self.jam_side[i] > 0 else SLIP_BWD
            if new == slip:
                self.set_mode(i, t, y, new)
            return
        # STICK
        new, side = self.decide_surface(i, t, y)
        self.set_mode(i, t, y, new, side)

    def segment_setup(self, t, y):
        """Jam sub-states, watched values and location levels at a segment's start."""
        self.jam_sub = [0] * self.n
        for i in range(self.n):
            if self.modes[i] == JAM:
                ahead, behind = self.tips(i, y)
                if self.jam_side[i] > 0:
                    D = ahead.F1t + ahead.mup * ahead.F1n
                else:
                    D = behind.F1t - behind.mum * behind.F1n
                self.jam_sub[i] = 1 if D <= 0.0 else 2
        u = self.watch_values(t, y)
        eps = self.eps_table(self.modes)
        # A function is located at its zero. One that starts within eps of 0 (a switch has
        # just left it there) is located at -eps instead: its zero near the segment's start is
        # round-off (a tip that has just lifted off grazes the surface, T_z ~ 1e-18 m), and
        # locating it would re-trigger the switch at the same instant. One that starts below
        # -eps is inconsistent and not watched.
        level = np.where(u > eps, 0.0, -eps)
        bad = (u < -eps) & np.isfinite(eps)
        if np.any(bad):
            self.inconsistent_starts += int(np.count_nonzero(bad))
            level[bad] = -math.inf
        return u, eps, level

    def log_modes(self, t):
        self.mode_log.append((float(t), tuple(MODE_NAMES[m] for m in self.modes)))

    # -- events ---------------------------------------------------------------------------------

    def locate(self, i, k, level, dense, t_lo, u_lo, t_hi, u_hi):
        """Illinois method for watch[i][k] = level; returns the far side of the final bracket."""
        f_lo, f_hi = u_lo - level, u_hi - level
        last = 0
        for _ in range(400):
            if t_hi - t_lo <= max(self.event_tol, 4.0 * np.spacing(t_hi)):
                break
            denom = f_hi - f_lo
            t_c = t_lo - f_lo * (t_hi - t_lo) / denom if denom != 0.0 else 0.5 * (t_lo + t_hi)
            if not (t_lo < t_c < t_hi):
                t_c = 0.5 * (t_lo + t_hi)
            f_c = self.watch_value(i, k, t_c, dense(t_c)) - level
            if f_c < 0.0:
                t_hi, f_hi = t_c, f_c
                if last == 1:
                    f_lo *= 0.5
                last = 1
            else:
                t_lo, f_lo = t_c, f_c
                if last == -1:
                    f_hi *= 0.5
                last = -1
        return t_hi

    # -- the run ------------------------------------------------------------------------------

    def initial_state(self, initial_rates=None):
        robot = self.robot
        body = robot.params["body"]
        n = self.n
        y = np.zeros(self.n_state)
        z0 = body["z0_m"]
        self.equilibrium = None
        if isinstance(z0, str):
            if z0 != "equilibrium":
                raise ValueError(f"body.z0_m = {z0!r}")
            eq = equilibrium_anchored(robot.params)
            self.equilibrium = eq
            y[IX], y[IZ], y[ITH] = eq["x_m"], eq["z_m"], eq["theta_rad"]
            for i in range(n):
                if eq["modes"][i] == "air":
                    self.modes[i] = AIR
                    self.air[i] = (0.0, robot.h[i], robot.phi[i])
                else:
                    y[IXI + i] = eq["anchors_m"][i]
                    k = robot.terrain.piece_at(y[IXI + i])
                    self.pieces[i] = (k, k)
                    self.modes[i] = STICK
        else:
            y[IX], y[IZ], y[ITH] = float(body["x0_m"]), float(z0), float(body["theta0_rad"])
            for i in range(n):
                Tx, Tz = robot.undeformed_tip(i, y[IX], y[IZ], y[ITH])
                gap = Tz - robot.terrain.height(Tx)
                if gap < -TOUCH_TOLERANCE:
                    raise ValueError(
                        f"body.z0_m = {float(z0)!r} puts tip {i} {-gap:.3g} m below the surface: "
                        "the anchored law has no penetration (use contact.law = 'printed' for "
                        "Table I's printed 0.0345 m)"
                    )
                self.air[i] = (0.0, robot.h[i], robot.phi[i])
                if gap <= TOUCH_TOLERANCE:
                    y[IXI + i] = Tx
                    k = robot.terrain.piece_at(Tx)
                    self.pieces[i] = (k, k)
                    self.modes[i] = STICK
                else:
                    self.modes[i] = AIR
        y[IOM] = robot.Omega0
        for name, value in (initial_rates or {}).items():
            y[_RATE_SLOTS[name]] = float(value)
        if robot.L == 0.0:
            y[II] = (robot.voltage(0.0) - robot.KE * y[IW]) / robot.R
        # Modes at t = 0: a tip within eps of a cone edge starts stuck; touch-down rule otherwise.
        for i in range(n):
            if self.modes[i] != AIR:
                mode, side = self.decide_surface(i, 0.0, y, tol=EPS_FORCE)
                if mode == AIR:
                    # Only possible with rates: at t = 0 they are zero and F0 = 0 or at rest.
                    raise ValueError(f"tip {i} has no consistent mode at t = 0")
                self.set_mode(i, 0.0, y, mode, side)
        return y

    def record(self, t, y):
        anchors = [y[IXI + i] if self.modes[i] != AIR else math.nan for i in range(self.n)]
        contacts = sum(1 for m in self.modes if m != AIR)
        row = (t, y[IX], y[IZ], y[ITH], y[IVX], y[IVZ], y[IW_BODY], y[IOM], y[IW], contacts)
        row += self.robot.centre_of_mass(y) + self.eccentric_force(t, y)
        return row, anchors, list(self.modes)

    def run(self, duration_s, rate_hz, initial_rates=None):
        robot = self.robot
        T = float(duration_s)
        n_samples = math.floor(T * rate_hz * (1.0 + 1e-12)) + 1
        sample_t = [k / rate_hz for k in range(n_samples)]
        rows, anchors, modes_out = [], [], []

        def keep(sample):
            rows.append(sample[0])
            anchors.append(sample[1])
            modes_out.append(sample[2])

        breakpoints = sorted(float(b) for b in robot.duty_t if 0.0 < b < T)
        y = self.initial_state(initial_rates)
        t = 0.0
        self.energy_start = self.mechanical_energy(t, y)
        if robot.coupled:
            self.system_energy_start = self.system_energy(t, y)
        self.log_modes(t)
        keep(self.record(t, y))
        next_sample = 1
        h_next = self.first_step if self.first_step > 0 else None

        while t < T:
            t_bound = next((b for b in breakpoints if b > t), T)
            y = np.array(y, dtype=float)
            if robot.L == 0.0:
                y[II] = (robot.voltage(t) - robot.KE * y[IW]) / robot.R
            first = None if h_next is None else min(h_next, t_bound - t)
            solver = DOP853(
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
            u_start, eps, level = self.segment_setup(t, y)
            watched = np.isfinite(level)
            while True:
                self.stage_min.fill(math.inf)
                self.recording = True
                message = solver.step()
                self.recording = False
                if solver.status == "failed":
                    raise RuntimeError(f"integration failed at t = {solver.t!r} s: {message}")
                self.steps += 1
                if self.steps > self.max_steps:
                    raise RuntimeError(f"more than {self.max_steps} steps at t = {solver.t} s")
                if not np.all(np.isfinite(solver.y)):
                    bad = int(np.flatnonzero(~np.isfinite(solver.y))[0])
                    raise RuntimeError(f"non-finite state component {bad} at t = {solver.t} s")
                t0, t1, y1 = solver.t_old, solver.t, solver.y
                u_end = self.watch_values(t1, y1)
                brackets = {}
                for i, k in zip(*np.nonzero(watched & (u_end < -eps)), strict=True):
                    brackets[(i, k)] = (t1, u_end[i, k])
                dense = None
                # Dips inside the step: seen at a stage, searched for on the dense output.
                dipped = watched & (self.stage_min < -eps) & ~(u_end < -eps)
                for i, k in zip(*np.nonzero(dipped), strict=True):
                    if dense is None:
                        dense = solver.dense_output()
                    for j in range(1, 16):
                        t_probe = t0 + (t1 - t0) * j / 16.0
                        u_probe = self.watch_value(i, k, t_probe, dense(t_probe))
                        if u_probe < -eps[i, k]:
                            brackets[(i, k)] = (t_probe, u_probe)
                            break
                if brackets:
                    if dense is None:
                        dense = solver.dense_output()
                    t_event = min(
                        self.locate(i, k, level[i, k], dense, t0, u_start[i, k], *brackets[(i, k)])
                        for (i, k) in brackets
                    )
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
                    keep(self.record(ts, ys))
                    next_sample += 1

                if brackets:
                    # Every function that has crossed by t_event switches its cilium now.
                    y_event = np.array(y_end, dtype=float)
                    u_event = self.watch_values(t_end, y_event)
                    crossed = watched & (u_event < level)
                    by_cilium = {}
                    for i, k in zip(*np.nonzero(crossed), strict=True):
                        by_cilium.setdefault(int(i), set()).add(int(k))
                    for i in sorted(by_cilium):
                        self.switch(i, t_end, y_event, by_cilium[i])
                    self.event_times.append(t_end)
                    self.log_modes(t_end)
                    h_next = solver.h_abs
                    t, y = t_end, y_event
                    break
                u_start = u_end
                if solver.status == "finished":
                    h_next = solver.h_abs
                    t, y = t1, np.array(y1, dtype=float)
                    break

        # A last sample that rounding put a hair beyond T.
        while next_sample < n_samples:
            keep(self.record(sample_t[next_sample], y))
            next_sample += 1

        # Energy audit (docs/model.md, "The energy audit").
        self.t_end, self.y_end = t, y
        loss_open = sum(
            self.air_energy[i] - self.cilium_elastic(i, t, y)
            for i in range(self.n)
            if self.modes[i] == AIR
        )
        IE = self.IE
        W_ecc, W_tau, D_damp, D_fric, D_drag = (float(v) for v in y[IE : IE + N_ENERGY])
        D_damp += self.air_loss + loss_open
        E_end = self.mechanical_energy(t, y)
        self.energy = {
            "work_eccentric_j": W_ecc,
            "work_reaction_torque_j": W_tau,
            "dissipated_dampers_j": D_damp,
            "dissipated_friction_j": D_fric,
            "dissipated_drag_j": D_drag,
            "mechanical_energy_start_j": self.energy_start,
            "mechanical_energy_end_j": E_end,
            "energy_created_j": (E_end - self.energy_start)
            - W_ecc
            - W_tau
            + D_damp
            + D_fric
            + D_drag,
        }
        if robot.coupled:
            # docs/model.md, "The audit becomes the system's": energy enters only as
            # electrical work and leaves through the losses; the carrier's audit above (W_ecc,
            # W_tau) closes too, as carrier_energy_created_j.
            E_drawn, D_copper, D_visc = (float(v) for v in y[IE + N_ENERGY : IE + N_ENERGY + 3])
            S_end = self.system_energy(t, y)
            carrier = self.energy["energy_created_j"]
            self.energy.update(
                {
                    "energy_drawn_j": E_drawn,
                    "dissipated_copper_j": D_copper,
                    "dissipated_viscous_j": D_visc,
                    "stored_energy_start_j": self.system_energy_start,
                    "stored_energy_end_j": S_end,
                    "carrier_energy_created_j": carrier,
                    "energy_created_j": (S_end - self.system_energy_start)
                    - E_drawn
                    + D_copper
                    + D_visc
                    + D_damp
                    + D_fric
                    + D_drag,
                }
            )
        return rows, anchors, modes_out


def simulate_anchored_reference(
    params, duration_s, rate_hz=1000.0, rtol=1e-10, atol=1e-13, info=None, initial_rates=None
):
    """Run the anchored law for duration_s and sample it at t = k / rate_hz (dense output).

    Returns a dict of NumPy arrays keyed by COLUMNS, plus "anchor_m" (samples x n, nan in the
    air) and "mode" (samples x n mode names; "jam" is a tip held stuck outside its cone). A
    sample at an event instant shows the modes before the switch.

    If `info` is a dict it receives touch_downs, lift_offs, jams, mode_log (time and the tuple
    of mode names at t = 0 and after every event instant), energy (the audit), equilibrium
    (equilibrium_anchored's dict, or None for a numeric z0), rhs_evaluations, steps, events,
    event_times_s, final_modes, inconsistent_starts (event functions that started a segment
    below -eps and were therefore not watched; 0 in a healthy run), grazes (touch-downs
    refused because the tip would rise at once; 0 in a healthy run) and kinks (sliding tips
    that reached the end of their terrain piece).

    The drive is params["motor"]["eccentric"]: "centrifugal" (eqs. 8 and 11 as printed; also
    when the key is missing) or "coupled" (the three-body drive). The energy audit's keys:
    work_eccentric_j, work_reaction_torque_j, dissipated_dampers_j, dissipated_friction_j,
    dissipated_drag_j, mechanical_energy_start_j and mechanical_energy_end_j (the carrier's:
    kinetic, gravity of M, the cilia's elastic energy) and energy_created_j. Under "coupled"
    energy_created_j is the system's residual, stored_energy_end_j - stored_energy_start_j -
    energy_drawn_j + dissipated_copper_j + dissipated_viscous_j + the cilia's, friction's and
    drag's dissipation (stored: the three bodies' kinetic energy, 1/2 L_M I^2, gravity of M and
    m, elastic), and carrier_energy_created_j the carrier's (the centrifugal audit's formula).

    `initial_rates` (a dict, optional) starts the run with some of the rates vx_m_s, vz_m_s,
    theta_dot_rad_s, motor_speed_rad_s (Omega dot) instead of zero.
    """
    robot = _Robot(params)
    sim = _Simulation(robot, rtol, atol)
    rows, anchors, modes = sim.run(duration_s, rate_hz, initial_rates)
    data = np.array(rows, dtype=float).reshape(-1, len(COLUMNS))
    out = {name: data[:, j].copy() for j, name in enumerate(COLUMNS)}
    out["contacts"] = out["contacts"].astype(np.int32)
    out["anchor_m"] = np.array(anchors, dtype=float).reshape(-1, robot.n)
    out["mode"] = np.array([[MODE_NAMES[m] for m in row] for row in modes], dtype="<U13").reshape(
        -1, robot.n
    )
    if info is not None:
        info["touch_downs"] = sim.touch_downs
        info["lift_offs"] = sim.lift_offs
        info["jams"] = sim.jams
        info["mode_log"] = sim.mode_log
        info["energy"] = dict(sim.energy)
        info["equilibrium"] = sim.equilibrium
        info["rhs_evaluations"] = sim.rhs_evaluations
        info["steps"] = sim.steps
        info["events"] = len(sim.event_times)
        info["event_times_s"] = np.array(sim.event_times)
        info["final_modes"] = [MODE_NAMES[m] for m in sim.modes]
        info["inconsistent_starts"] = sim.inconsistent_starts
        info["grazes"] = sim.grazes
        info["kinks"] = sim.kinks
    return out
