"""The geometry of one animation frame, from the robot's parameters and one state: pure functions
of NumPy arrays, with no drawing in them, so that every point drawn can be tested against the
paper's equations.

World frame (docs/model.md): X along the surface, Z its outward normal, the surface at Z = 0, θ the
body pitch counter-clockwise. All lengths in m, angles in rad, forces in N.

Hops are micrometres against a body of centimetres, so a frame may exaggerate vertical motion:
every drawn point P is moved to ``z_rest(P) + factor · (z(P) − z_rest(P))``, where z_rest(P) is
the height of the same material point with the robot at rest (θ = 0, the lowest undeformed tip
just touching the surface) and x is left at true scale. One factor thus scales the hop, the
pitch (which appears as a shear of the body) and the cilia deflections alike, and a tip that
touches the surface is still drawn on it. With ``factor = 1`` the frame is the true geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import _core

if TYPE_CHECKING:
    from .._core import CiliaGeometry
    from ..api import Result
    from ..config import Params

__all__ = [
    "Robot",
    "Scene",
    "State",
    "cilia_geometry",
    "exaggerate",
    "force_columns",
    "scene",
    "tip_columns",
    "vertical_excursion_m",
]

Array = npt.NDArray[np.float64]

# The paper gives no body shape; the outline is a box this far beyond the first and last roots.
_BODY_OVERHANG_M = 0.01


@dataclass(frozen=True)
class Robot:
    """The body-frame geometry of a robot (paper Fig. 5), arrays of one value per cilium.

    Attributes:
        root_x_m, root_z_m: root offsets r_ix, r_iz from the COM, body frame (m).
        length_m: free cilia lengths h_i (m).
        angle_rad: cilia angles φ_i (rad).
        outline_m: the schematic body outline, (k, 2) polygon in the body frame (m).
        shaft_m: the motor shaft (g_mx, g_mz), where the centrifugal force acts, body frame (m).
        eccentric_radius_m: r_e, radius of the eccentric mass's circle (m).
        rest_tip_m: the undeformed tips' offsets (a_i, b_i) from the COM at θ = 0, (n, 2) (m,
            eq. 4).
        rest_height_m: Z_G at rest: θ = 0 and the lowest undeformed tip on the surface (m).
        core_params: the resolved parameters as the core takes them (`to_core_dict`).
    """

    root_x_m: Array
    root_z_m: Array
    length_m: Array
    angle_rad: Array
    outline_m: Array
    shaft_m: Array
    eccentric_radius_m: float
    rest_tip_m: Array
    rest_height_m: float
    core_params: dict[str, Any] = field(compare=False, repr=False, default_factory=dict)

    @property
    def count(self) -> int:
        return int(self.root_x_m.shape[0])

    @classmethod
    def from_params(cls, params: Params) -> Robot:
        """The geometry of resolved parameters (per-cilium values from `to_core_dict`)."""
        core = params.to_core_dict()
        cilia, motor = core["cilia"], core["motor"]
        rx = np.asarray(cilia["root_x_m"], dtype=float)
        rz = np.asarray(cilia["root_z_m"], dtype=float)
        h = np.asarray(cilia["length_m"], dtype=float)
        phi = np.radians(np.asarray(cilia["angle_deg"], dtype=float))
        shaft = np.array([motor["force_point_x_m"], motor["force_point_z_m"]], dtype=float)
        r_e = float(motor["eccentric_radius_m"])
        level = _core.cilia_geometry(core, np.zeros(1), np.zeros(1), np.zeros(1))
        rest_tip = np.column_stack([level["tip_x_m"][0], level["tip_z_m"][0]])
        return cls(
            root_x_m=rx,
            root_z_m=rz,
            length_m=h,
            angle_rad=phi,
            outline_m=_outline(rx, rz, shaft, r_e),
            shaft_m=shaft,
            eccentric_radius_m=r_e,
            rest_tip_m=rest_tip,
            # eq. 4 at θ = 0: p_iz = Z_G + b_i; the lowest tip at 0
            rest_height_m=float(np.max(-rest_tip[:, 1])),
            core_params=core,
        )


def _outline(rx: Array, rz: Array, shaft: Array, r_e: float) -> Array:
    """A box spanning the roots, symmetric in height about the COM, holding the motor."""
    left = min(float(rx.min()), shaft[0] - r_e) - _BODY_OVERHANG_M
    right = max(float(rx.max()), shaft[0] + r_e) + _BODY_OVERHANG_M
    bottom = min(float(rz.min()), shaft[1] - 2 * r_e, -0.005)
    top = max(-bottom, shaft[1] + 2 * r_e)
    return np.array([[left, bottom], [right, bottom], [right, top], [left, top]])


@dataclass(frozen=True)
class State:
    """One instant of a run, the columns of a `Result` at one sample.

    Attributes:
        t_s: time (s). x_m, z_m: COM position X_G, Z_G (m). theta_rad: pitch θ (rad).
        motor_angle_rad: Ω (rad). motor_speed_rad_s: ω (rad/s).
        force_x_n, force_z_n: the force of each cilium on the robot, horizontal
            (F_ix + f_i, the ``tangential_force_n_{i}`` columns) and normal (F_iz,
            ``normal_force_n_{i}``), N; None when the run did not record forces.
    """

    t_s: float
    x_m: float
    z_m: float
    theta_rad: float
    motor_angle_rad: float = 0.0
    motor_speed_rad_s: float = 0.0
    force_x_n: Array | None = None
    force_z_n: Array | None = None
    tip_m: Array | None = None
    mode: npt.NDArray[np.int64] | None = None

    @classmethod
    def from_result(cls, result: Result, index: int) -> State:
        """The state of sample `index` of a run; with the core's per-cilium columns the tips
        are where the core put them (the anchored law's tracked tips)."""
        forces = force_columns(result)
        tips = tip_columns(result)

        def at(name: str) -> float:
            return float(result[name][index]) if name in result else 0.0

        return cls(
            t_s=at("t_s"),
            x_m=at("x_m"),
            z_m=at("z_m"),
            theta_rad=at("theta_rad"),
            motor_angle_rad=at("motor_angle_rad"),
            motor_speed_rad_s=at("motor_speed_rad_s"),
            force_x_n=None if forces is None else forces[0][index],
            force_z_n=None if forces is None else forces[1][index],
            tip_m=None if tips is None else tips[0][index],
            mode=None if tips is None else tips[1][index],
        )


def tip_columns(result: Result) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None:
    """The core's per-cilium tips and modes: (samples, n, 2) positions (m) and (samples, n)
    mode codes (`MODE_NAMES`); None when the run did not record them (`simulate --forces`)."""
    n = int(result.params.cilia.count)
    names = [f"{base}_{i}" for base in ("tip_x_m", "tip_z_m", "mode") for i in range(n)]
    if not all(name in result for name in names):
        return None
    x = np.column_stack([np.asarray(result[f"tip_x_m_{i}"], dtype=float) for i in range(n)])
    z = np.column_stack([np.asarray(result[f"tip_z_m_{i}"], dtype=float) for i in range(n)])
    mode = np.column_stack([np.asarray(result[f"mode_{i}"], dtype=np.int64) for i in range(n)])
    return np.stack([x, z], axis=-1), mode


def force_columns(result: Result) -> tuple[Array, Array] | None:
    """The per-cilium forces on the robot, (samples, n) arrays: horizontal F_ix + f_i and normal
    F_iz (N); None when the run did not record them (`simulate --forces`)."""
    n = int(result.params.cilia.count)
    names_x = [f"tangential_force_n_{i}" for i in range(n)]
    names_z = [f"normal_force_n_{i}" for i in range(n)]
    if not all(name in result for name in names_x + names_z):
        return None
    fx = np.column_stack([np.asarray(result[name], dtype=float) for name in names_x])
    fz = np.column_stack([np.asarray(result[name], dtype=float) for name in names_z])
    return fx, fz


def cilia_geometry(
    robot: Robot, x_m: Array | float, z_m: Array | float, theta_rad: Array | float
) -> CiliaGeometry:
    """The core's cilia geometry at the given states (`ciliahop._core.cilia_geometry`), arrays
    of shape (states, n): the roots, eq. 4's undeformed tips (``tip_z_m`` is p_iz), the
    deflected lengths h* and angles φ* of docs/model.md (eq. 6's equivalent deformation, h and
    φ in the air) and the deflected tips root − h* (cos(θ+φ*), sin(θ+φ*)), in m and rad."""

    def column(values: Array | float) -> Array:
        return np.ascontiguousarray(np.atleast_1d(np.asarray(values, dtype=float)))

    return _core.cilia_geometry(robot.core_params, column(x_m), column(z_m), column(theta_rad))


def exaggerate(points_m: Array, rest_z_m: Array | float, factor: float) -> Array:
    """Scale the vertical displacement of world points from their rest heights by `factor`,
    leaving x at true scale: (x, z) → (x, z_rest + factor (z − z_rest)). `points_m` is (..., 2);
    `rest_z_m` broadcasts against its leading shape."""
    out = np.array(points_m, dtype=float, copy=True)
    rest = np.asarray(rest_z_m, dtype=float)
    out[..., 1] = rest + factor * (out[..., 1] - rest)
    return out


@dataclass(frozen=True)
class Scene:
    """Everything a frame draws, in world coordinates after the vertical exaggeration (m).

    Attributes:
        t_s: the state's time (s).
        factor: the vertical exaggeration applied.
        outline: the body outline, closed polygon (k, 2).
        com: the centre of mass (2,).
        roots: the cilia roots (n, 2).
        tips: the drawn tips (n, 2): the core's recorded tips where the run has them (the
            anchored law's tracked tips, relaxing in the air); otherwise, for the printed law,
            eq. 4's undeformed tip in the air and the deflected tip
            root − h* (cos(θ+φ*), sin(θ+φ*)) in contact.
        in_contact: (n,) bool: on the surface (printed: p_iz ≤ 0).
        sliding: (n,) bool: the tip slides (the core's mode slip_forward or slip_backward).
        p_z_m: eq. 4's undeformed tip heights, true scale (n,).
        h_star_m, phi_star_rad: deflected lengths and angles, true scale (n,).
        shaft: the motor shaft (2,); mass: the eccentric mass, at the world angle Ω + θ of
            eq. 8, a true-scale r_e from the shaft (2,).
        force_n: force of each cilium on the robot (n, 2) (N), zero in the air; None when not
            recorded. It acts at the tip (eq. 3's arm).
    """

    t_s: float
    factor: float
    outline: Array
    com: Array
    roots: Array
    tips: Array
    in_contact: npt.NDArray[np.bool_]
    sliding: npt.NDArray[np.bool_]
    p_z_m: Array
    h_star_m: Array
    phi_star_rad: Array
    shaft: Array
    mass: Array
    force_n: Array | None


def scene(robot: Robot, state: State, factor: float = 1.0, ground_m: float = 0.0) -> Scene:
    """The geometry of one frame: body, roots, deflected cilia, eccentric mass and forces, with
    vertical displacements from rest scaled by `factor` (see the module's doc). On a terrain
    the rest stands on the ground under the centre of mass, `ground_m` high (m)."""
    x, z, theta = state.x_m, state.z_m, state.theta_rad
    z_rest = robot.rest_height_m + ground_m
    c, s = np.cos(theta), np.sin(theta)

    def body_points(local: Array) -> tuple[Array, Array]:
        world = np.column_stack(
            [x + local[:, 0] * c - local[:, 1] * s, z + local[:, 0] * s + local[:, 1] * c]
        )
        return world, z_rest + local[:, 1]

    outline, outline_rest = body_points(robot.outline_m)
    (com, shaft), (com_rest, shaft_rest) = body_points(np.vstack([[0.0, 0.0], robot.shaft_m]))

    cilia = cilia_geometry(robot, x, z, theta)
    root = np.column_stack([cilia["root_x_m"][0], cilia["root_z_m"][0]])
    root_rest = z_rest + robot.root_z_m
    p_z, h_star, phi_star = cilia["tip_z_m"][0], cilia["h_star_m"][0], cilia["phi_star_rad"][0]
    tip_rest = z_rest + robot.rest_tip_m[:, 1]
    if state.tip_m is not None and state.mode is not None:
        tips = np.asarray(state.tip_m, dtype=float)
        names = np.asarray(_core.schema()["modes"])[np.asarray(state.mode, dtype=np.intp)]
        in_contact = names != "air"
        sliding = np.isin(names, ("slip_forward", "slip_backward"))
        delta = tips - root
        h_star = np.hypot(delta[:, 0], delta[:, 1])
        phi_star = np.arctan2(-delta[:, 1], -delta[:, 0]) - theta
    else:
        tips = np.column_stack([cilia["deflected_tip_x_m"][0], cilia["deflected_tip_z_m"][0]])
        in_contact = p_z <= 0.0
        sliding = np.zeros(robot.count, dtype=bool)

    shaft_drawn = exaggerate(shaft, shaft_rest, factor)
    angle = state.motor_angle_rad + theta  # eq. 8: the force, and the mass, at Ω + θ
    mass = shaft_drawn + robot.eccentric_radius_m * np.array([np.cos(angle), np.sin(angle)])

    force = None
    if state.force_x_n is not None and state.force_z_n is not None:
        force = np.column_stack([state.force_x_n, state.force_z_n]).astype(float)

    return Scene(
        t_s=float(state.t_s),
        factor=float(factor),
        outline=exaggerate(outline, outline_rest, factor),
        com=exaggerate(com, com_rest, factor),
        roots=exaggerate(root, root_rest, factor),
        tips=exaggerate(tips, tip_rest, factor),
        in_contact=in_contact,
        sliding=sliding,
        p_z_m=p_z,
        h_star_m=h_star,
        phi_star_rad=phi_star,
        shaft=shaft_drawn,
        mass=mass,
        force_n=force,
    )


def vertical_excursion_m(robot: Robot, z_m: Array, theta_rad: Array) -> float:
    """The largest vertical displacement from rest of any body corner or undeformed tip over
    the given states (m): what the exaggeration has to make visible."""
    z_all, theta_all = np.asarray(z_m, dtype=float), np.asarray(theta_rad, dtype=float)
    local = np.vstack([robot.outline_m, np.column_stack([robot.root_x_m, robot.root_z_m])])
    tip_rest = robot.rest_height_m + robot.rest_tip_m[:, 1]
    largest = 0.0
    chunk = 65536  # bounded temporaries on long runs
    for k in range(0, z_all.size, chunk):
        z = z_all[k : k + chunk, None]
        theta = theta_all[k : k + chunk, None]
        c, s = np.cos(theta), np.sin(theta)
        body = z + local[:, 0] * s + local[:, 1] * c - (robot.rest_height_m + local[:, 1])
        x = np.zeros(z.shape[0])
        tip = cilia_geometry(robot, x, z[:, 0], theta[:, 0])["tip_z_m"] - tip_rest
        largest = max(largest, float(np.max(np.abs(body))), float(np.max(np.abs(tip))))
    return largest
