"""Friction identification from a slope test, the paper's Fig. 8, and the same test in the model.

The paper places a cilia unit on an acrylic plate, tilts the plate until the unit starts to
slide, and takes the tilt as the angle of friction, tan α = μ, in eq. 7. Sliding toward +X
(forward) gives μ+ = μ0 / (1 + μ0 tan φ), toward −X (backward) μ− = μ0 / (1 − μ0 tan φ), so
each measured angle inverts to a μ0:

    forward:  μ0 = tan α / (1 − tan α tan φ)      (needs tan α · tan φ < 1)
    backward: μ0 = tan α / (1 + tan α tan φ)

The model itself does not slide at tan α = μ±: at rest the slanted cilia springs push the body
forward by κ ≈ cot φ of their load (eq. 6), so the simulated robot slides forward when
tan α > μ+ − κ and backward when tan α < −(μ− + κ), with α the tilt downhill toward +X, unless
it tips over its front or rear tip first (docs/experiments.md derives both). `predicted_onset`
evaluates the limits from the static balance of eqs. 1-3; `slope_test` runs the test in the
simulator.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import optimize, stats

from .. import _core
from .._figures import add_grid, new_figure, save_png
from .._plain import json_text
from ..api import Result, run_failure, simulate_batch
from ..config import Params, format_value
from ..design.backends import DEFAULT_BATCH_SIZE, Backend, map_runs
from ..errors import CiliahopError, ConfigError
from ._io import MeasurementError, read_table

__all__ = [
    "DIRECTIONS",
    "Estimate",
    "FrictionIdentification",
    "OnsetPrediction",
    "RestState",
    "SlopeAngles",
    "SlopeTest",
    "angle_from_mu0",
    "apparent_friction",
    "cilia_angle_deg",
    "identify_mu0",
    "mu0_from_angle",
    "plot_friction",
    "predicted_onset",
    "read_slope_angles",
    "rest_state",
    "slope_test",
]

DIRECTIONS: tuple[str, ...] = ("forward", "backward")
"""Sliding directions: forward is toward +X (μ+ of eq. 7 applies), backward toward −X (μ−)."""


# ---------------------------------------------------------------------------------------------
# Eq. 7 and its inverse.


def apparent_friction(mu0: npt.ArrayLike, phi_deg: float) -> tuple[Any, Any]:
    """The apparent friction coefficients (μ+, μ−) of eq. 7 at cilia angle φ:
    μ0 / (1 + μ0 tan φ) for sliding toward +X, μ0 / (1 − μ0 tan φ) toward −X."""
    mu0 = np.asarray(mu0, dtype=np.float64)
    t = math.tan(math.radians(phi_deg))
    return mu0 / (1.0 + mu0 * t), mu0 / (1.0 - mu0 * t)


def angle_from_mu0(mu0: npt.ArrayLike, direction: str, phi_deg: float) -> Any:
    """The slope angle (deg) at which eq. 7 with tan α = μ± says a unit starts to slide."""
    plus, minus = apparent_friction(mu0, phi_deg)
    mu = plus if _direction(direction) == "forward" else minus
    return np.degrees(np.arctan(mu))


def mu0_from_angle(angle_deg: npt.ArrayLike, direction: str | Sequence[str], phi_deg: float) -> Any:
    """Invert eq. 7 with tan α = μ±: the μ0 that makes a unit at cilia angle φ slide at tilt α.

    forward: μ0 = tan α / (1 − tan α tan φ); backward: μ0 = tan α / (1 + tan α tan φ).
    A forward angle with tan α · tan φ ≥ 1 has no μ0 (NaN): eq. 7 caps μ+ below 1 / tan φ.
    """
    mu = np.tan(np.radians(np.asarray(angle_deg, dtype=np.float64)))
    t = math.tan(math.radians(phi_deg))
    directions = np.broadcast_to(
        np.asarray(
            [_direction(direction)]
            if isinstance(direction, str)
            else [_direction(d) for d in direction]
        ),
        mu.shape if mu.ndim else (1,),
    )
    forward = directions == "forward"
    denominator = np.where(forward, 1.0 - mu * t, 1.0 + mu * t)
    with np.errstate(divide="ignore", invalid="ignore"):
        result = np.where(denominator > 0.0, mu / denominator, np.nan)
    return result if np.ndim(angle_deg) else float(np.ravel(result)[0])


def _direction(text: str) -> str:
    name = text.strip().lower()
    if name not in DIRECTIONS:
        raise ConfigError(
            f'direction "{text}": must be "forward" (sliding toward +X) or "backward"',
            key="direction",
            value=text,
        )
    return name


def cilia_angle_deg(params: Params) -> float:
    """The one cilia angle φ of the configuration (deg); refused if the bundles differ."""
    angles = params.cilia.values("angle_deg")
    if max(angles) != min(angles):
        raise ConfigError(
            f"`cilia.angle_deg` = {format_value(list(angles))}: the slope test inverts eq. 7 at "
            "one cilia angle; give a single value (--set cilia.angle_deg=...)",
            key="cilia.angle_deg",
            value=list(angles),
        )
    return float(angles[0])


# ---------------------------------------------------------------------------------------------
# Measured angles.


@dataclass(frozen=True)
class SlopeAngles:
    """Slope-test angles, one per trial: `trial` labels, `direction` ("forward"/"backward"),
    `angle_deg` (the plate's tilt at the onset of sliding, in (0°, 90°)), and the line of each
    in `path`."""

    path: Path | None
    trial: tuple[str, ...]
    direction: tuple[str, ...]
    angle_deg: npt.NDArray[np.float64]
    lines: npt.NDArray[np.int64]


def read_slope_angles(path: str | os.PathLike[str]) -> SlopeAngles:
    """Read a CSV with the columns `trial`, `direction` (forward or backward) and `angle_deg`.

    Raises:
        MeasurementError: naming the file, line, column and value of the first problem.
    """
    table = read_table(path, ("trial", "direction", "angle_deg"), what="slope-test angle file")
    directions = []
    for row, raw in enumerate(table.text["direction"]):
        name = raw.strip().lower()
        if name not in DIRECTIONS:
            raise table.error(
                f'column `direction` = "{raw}": must be "forward" (sliding toward +X, μ+) or '
                '"backward" (toward −X, μ−)',
                row=row,
                column="direction",
                value=raw,
            )
        directions.append(name)
    angles = table.numbers("angle_deg", unit="deg")
    for row, a in enumerate(angles):
        if not 0.0 < a < 90.0:
            raise table.error(
                f"column `angle_deg` = {float(a):.10g}: a slope angle must be strictly "
                "between 0° and 90°",
                row=row,
                column="angle_deg",
                value=float(a),
            )
    return SlopeAngles(
        table.path, tuple(table.text["trial"]), tuple(directions), angles, table.lines
    )


@dataclass(frozen=True)
class Estimate:
    """The mean of per-trial μ0 values with its spread.

    Attributes:
        mean: the mean μ0.
        std: the sample standard deviation (ddof = 1; NaN for one trial).
        n: the number of trials.
        ci95: the 95 % confidence interval of the mean, mean ± t(0.975, n−1)·std/√n (Student;
            NaN bounds for one trial).
    """

    mean: float
    std: float
    n: int
    ci95: tuple[float, float]

    def as_dict(self) -> dict[str, Any]:
        return {"mu0": self.mean, "std": self.std, "n": self.n, "ci95": list(self.ci95)}


def _estimate(values: npt.NDArray[np.float64], confidence: float) -> Estimate | None:
    n = int(values.shape[0])
    if n == 0:
        return None
    mean = float(values.mean())
    if n < 2:
        return Estimate(mean, math.nan, n, (math.nan, math.nan))
    std = float(values.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / math.sqrt(n)
    return Estimate(mean, std, n, (mean - half, mean + half))


@dataclass(frozen=True)
class FrictionIdentification:
    """μ0 from slope-test angles by eq. 7 (the paper's Fig. 8).

    Attributes:
        angles: the trials.
        phi_deg: the cilia angle φ used to invert eq. 7 (deg).
        mu_apparent: tan α of each trial: μ+ for forward, μ− for backward trials.
        mu0: μ0 of each trial.
        forward, backward: the estimates of each direction (None when it has no trial).
        pooled: the estimate over all trials.
    """

    angles: SlopeAngles
    phi_deg: float
    mu_apparent: npt.NDArray[np.float64]
    mu0: npt.NDArray[np.float64]
    forward: Estimate | None
    backward: Estimate | None
    pooled: Estimate

    def table(self) -> dict[str, Any]:
        """The per-trial output table."""
        return {
            "trial": list(self.angles.trial),
            "direction": list(self.angles.direction),
            "angle_deg": self.angles.angle_deg,
            "mu_apparent": self.mu_apparent,
            "mu0": self.mu0,
        }

    def as_dict(
        self, test: SlopeTest | None = None, prediction: OnsetPrediction | None = None
    ) -> dict[str, Any]:
        """The report of `ciliahop friction --json`: the pooled μ0 with its interval, each
        direction's estimate, and with `test` and `prediction` the simulated slope test
        beside the onsets the model predicts."""

        def details(estimate: Estimate | None) -> dict[str, Any] | None:
            return None if estimate is None else estimate.as_dict()

        report: dict[str, Any] = {
            "mu0": self.pooled.mean,
            "mu0_forward": None if self.forward is None else self.forward.mean,
            "mu0_backward": None if self.backward is None else self.backward.mean,
            "ci95": list(self.pooled.ci95),
            "std": self.pooled.std,
            "n": self.pooled.n,
            "cilia_angle_deg": self.phi_deg,
            "forward": details(self.forward),
            "backward": details(self.backward),
        }
        if test is not None and prediction is not None:
            report["slope_test"] = {**test.as_dict(), "predicted": prediction.as_dict()}
        return report

    def to_json(
        self, test: SlopeTest | None = None, prediction: OnsetPrediction | None = None
    ) -> str:
        """`as_dict` as strict JSON (what `ciliahop friction --json` prints)."""
        return json_text(self.as_dict(test, prediction))


def identify_mu0(angles: SlopeAngles, phi_deg: float) -> FrictionIdentification:
    """Invert eq. 7 for every trial and summarise per direction and pooled (Fig. 8).

    Raises:
        MeasurementError: for a forward angle with tan α · tan φ ≥ 1, which no μ0 explains.
    """
    mu = np.tan(np.radians(angles.angle_deg))
    mu0 = np.asarray(mu0_from_angle(angles.angle_deg, angles.direction, phi_deg), dtype=float)
    limit = math.degrees(math.atan(1.0 / math.tan(math.radians(phi_deg))))
    for row, value in enumerate(mu0):
        if not math.isfinite(value):
            raise MeasurementError(
                f"column `angle_deg` = {float(angles.angle_deg[row]):.10g} (forward): "
                f"eq. 7 caps μ+ = tan α below 1/tan φ, so a forward angle must be below "
                f"{limit:.4g}° at the cilia angle φ = {phi_deg:g}°",
                key="angle_deg",
                value=float(angles.angle_deg[row]),
                file=angles.path,
                line=int(angles.lines[row]) if angles.path is not None else None,
            )
    forward = np.asarray([d == "forward" for d in angles.direction])
    pooled = _estimate(mu0, 0.95)
    assert pooled is not None
    return FrictionIdentification(
        angles=angles,
        phi_deg=phi_deg,
        mu_apparent=mu,
        mu0=mu0,
        forward=_estimate(mu0[forward], 0.95),
        backward=_estimate(mu0[~forward], 0.95),
        pooled=pooled,
    )


# ---------------------------------------------------------------------------------------------
# The model at rest on a tilted surface.


@dataclass(frozen=True)
class _Cilia:
    """Per-cilium arrays of the resolved parameters (all shape (n,)) and the core's static
    forces of the printed law."""

    params: Params
    core: dict[str, Any]
    root_z: npt.NDArray[np.float64]
    length: npt.NDArray[np.float64]
    phi: npt.NDArray[np.float64]
    k_h: npt.NDArray[np.float64]
    mu_plus: npt.NDArray[np.float64]
    mu_minus: npt.NDArray[np.float64]

    @classmethod
    def of(cls, params: Params) -> _Cilia:
        c = params.cilia
        phi = np.radians(c.values("angle_deg"))
        mu0 = np.asarray(c.values("friction_mu0"))
        t = np.tan(phi)
        return cls(
            params=params,
            core=params.with_overrides({"contact.law": "printed"}).to_core_dict(),
            root_z=np.asarray(c.values("root_z_m")),
            length=np.asarray(c.values("length_m")),
            phi=phi,
            k_h=np.asarray(c.values("stiffness_n_m")),
            mu_plus=mu0 / (1.0 + mu0 * t),  # eq. 7, sliding toward +X
            mu_minus=mu0 / (1.0 - mu0 * t),  # eq. 7, toward −X
        )

    def static_forces(self, z_m: float, theta: float) -> tuple[npt.NDArray[np.float64], ...]:
        """Tip offsets (a_i, b_i) of eq. 4 and the transmitted forces (F_ix, F_iz) of eq. 6
        with all rates zero, from the core (the dampers carry nothing at rest)."""
        a, b, fx, fz = _core.printed_static_forces(self.core, float(z_m), float(theta))
        return np.asarray(a), np.asarray(b), np.asarray(fx), np.asarray(fz)


@dataclass(frozen=True)
class RestState:
    """The robot at rest on a surface tilted by α, motor off.

    Attributes:
        slope_deg: α, downhill toward +X (deg).
        z_m, theta_rad: the height and pitch at which eqs. 2 and 3 balance (m, rad).
        normal_load_n: Σ F_iz = M g cos α (N).
        spring_push_n: Σ F_ix, the x-component of the slanted cilia forces (N).
        kappa: Σ F_ix / Σ F_iz (≈ cot φ).
        friction_ratio: ρ = −(M g sin α + Σ F_ix) / Σ F_iz, the friction per unit load needed
            to hold the robot still; it slides forward below −min μ+, backward above min μ−.
        sliding: "forward", "backward" or None (held).
        balanced: False when no pitch balances eq. 3: the friction of a steep slide tips the
            robot onto one cilium whatever its pitch; the state is then level (θ = 0) with the
            height balancing eq. 2, and the robot starts to rotate as it slides.
    """

    slope_deg: float
    z_m: float
    theta_rad: float
    normal_load_n: float
    spring_push_n: float
    kappa: float
    friction_ratio: float
    sliding: str | None
    balanced: bool = True


def rest_state(params: Params, slope_deg: float) -> RestState:
    """Solve the static balance of eqs. 2 and 3 (all rates zero, motor off) on tilt α.

    With ω = 0 and V_M = 0 the motor exerts nothing (eqs. 8, 11). The friction is the stick
    rule's (docs/numerics.md): f_i = ρ F_iz with ρ = −(M g sin α + Σ F_ix) / Σ F_iz, clipped
    to its bounds [−min μ+, min μ−] when the robot slides, in which case each cilium carries
    its own −μ+ F_iz or +μ− F_iz. The unknowns (Z_G, θ) are found by Powell's hybrid method on
    the height of the lowest tip and the pitch, scaled by the static depth M g cos α / Σ k_h
    sin²φ.

    Raises:
        ConfigError: when gravity is zero (nothing loads the cilia).
    """
    body = params.body
    g = params.environment.gravity_m_s2
    if not g > 0.0:
        raise ConfigError(
            "`environment.gravity_m_s2` = 0: the slope test needs gravity to load the cilia",
            key="environment.gravity_m_s2",
            value=g,
        )
    cilia = _Cilia.of(params)
    alpha = math.radians(slope_deg)
    weight_n = body.mass_kg * g
    load_n = weight_n * math.cos(alpha)
    depth_scale = load_n / float(np.sum(cilia.k_h * np.sin(cilia.phi) ** 2))
    a0, *_ = cilia.static_forces(0.0, 0.0)
    arm_m = float(np.max(np.abs(a0)))
    pitch_scale = depth_scale / arm_m

    def touch_height(theta: float) -> float:
        _, b, _, _ = cilia.static_forces(0.0, theta)
        return float(-np.min(b))

    def balance(z_m: float, theta: float) -> tuple[float, float, float, float, float]:
        a, b, fx, fz = cilia.static_forces(z_m, theta)
        w = float(fz.sum())
        push = float(fx.sum())
        rho = -(weight_n * math.sin(alpha) + push) / w if w > 0.0 else 0.0
        if rho < -float(cilia.mu_plus.min()):
            friction = -cilia.mu_plus * fz
        elif rho > float(cilia.mu_minus.min()):
            friction = cilia.mu_minus * fz
        else:
            friction = rho * fz
        torque = float(np.sum(a * fz - b * (fx + friction)))  # eq. 3, motor terms zero
        return w - load_n, torque, w, push, rho  # eq. 2 at rest: Σ F_iz = M g cos α

    def residual(u: npt.NDArray[np.float64]) -> list[float]:
        theta = u[1] * pitch_scale
        z_m = touch_height(theta) - u[0] * depth_scale
        force, torque, *_ = balance(z_m, theta)
        return [force / load_n, torque / (load_n * arm_m)]

    def converged(z_m: float, theta: float) -> bool:
        force, torque, *_ = balance(z_m, theta)
        return abs(force) < 1e-9 * load_n and abs(torque) < 1e-9 * load_n * arm_m

    solution = optimize.root(residual, [1.0, 0.0], method="hybr", options={"xtol": 1e-13})
    theta = float(solution.x[1] * pitch_scale)
    z_m = touch_height(theta) - float(solution.x[0]) * depth_scale
    balanced = True
    if not converged(z_m, theta):
        # Powell's method can stall where cilia lift off (the balance is only piecewise
        # smooth); fall back to nested bracketing: the depth carrying the load at each pitch
        # (Σ F_iz grows with depth), then the pitch where the torque vanishes
        def height(theta: float) -> float:
            top = touch_height(theta)

            def excess(depth: float) -> float:
                return balance(top - depth * depth_scale, theta)[0] / load_n

            deep = 2.0
            while excess(deep) < 0.0:
                deep *= 2.0
            return top - optimize.brentq(excess, 0.0, deep, xtol=1e-15) * depth_scale

        def torque_at(u: float) -> float:
            theta = u * pitch_scale
            return balance(height(theta), theta)[1] / (load_n * arm_m)

        # widen a bracket about level until the torque changes sign: the balance nearest to
        # level is the stable one (further out, the rotation about the last loaded tip
        # reverses the torque again). If none is found by a thousand times the pitch that
        # unloads all but one cilium, the tilt tips the robot: start level.
        span, theta = 1.0, math.nan
        while span <= 1024.0:
            if torque_at(-span) * torque_at(span) <= 0.0:
                theta = optimize.brentq(torque_at, -span, span, xtol=1e-14) * pitch_scale
                break
            span *= 4.0
        if not math.isfinite(theta):
            balanced, theta = False, 0.0
        z_m = height(theta)
    force, torque, w, push, rho = balance(z_m, theta)
    if not (abs(force) < 1e-6 * load_n and (abs(torque) < 1e-6 * load_n * arm_m or not balanced)):
        raise CiliahopError(
            f"no rest state found on a tilt of {slope_deg:g}°: the static balance of eqs. 2-3 "
            f"left a force of {force:.3g} N and a torque of {torque:.3g} N·m"
        )
    sliding = (
        "forward"
        if rho < -float(cilia.mu_plus.min())
        else "backward"
        if rho > float(cilia.mu_minus.min())
        else None
    )
    return RestState(
        slope_deg=float(slope_deg),
        z_m=z_m,
        theta_rad=theta,
        normal_load_n=w,
        spring_push_n=push,
        kappa=push / w,
        friction_ratio=rho,
        sliding=sliding,
        balanced=balanced,
    )


@dataclass(frozen=True)
class OnsetPrediction:
    """Where the model at rest, motor off, starts to move, as tilts in the moving direction
    (deg; the convention of the angle file): forward = α, backward = −α.

    Two limits bound the rest region. Friction: the robot slides once tan α + κ leaves
    [−min μ−, min μ+]. Tipping: eq. 3 balances only while the contact force, which carries the
    weight, passes between the front and the rear tip, −b_i tan α = a_i (the gravity line
    through the centre of mass leaves the support).

    Attributes:
        forward_deg, backward_deg: the predicted onsets: the nearer of the two limits.
        forward_mode, backward_mode: "slide" or "tip", the limit reached first.
        slide_forward_deg, slide_backward_deg: the friction limits from the exact static
            balance (`rest_state`): the roots of tan α + κ(α) = min μ+ and = −min μ−.
        slide_forward_closed_deg, slide_backward_closed_deg: the same in closed form with
            κ = cot φ for identical cilia: tan α_f = −cot φ / (1 + μ0 tan φ) and
            tan α_b = cot φ / (1 − μ0 tan φ) (NaN when the cilia differ).
        tip_forward_deg, tip_backward_deg: the tipping limits, from the last balanced rest
            state (bisected); atan(a_i / −b_i) of the front and rear tips for a rigid robot.
        paper_forward_deg, paper_backward_deg: atan μ+ and atan μ−, the paper's reading.
        kappa: Σ F_ix / Σ F_iz at rest on the flat surface.
        mu_plus, mu_minus: the apparent coefficients of eq. 7 (the smallest over the cilia).
    """

    forward_deg: float
    backward_deg: float
    forward_mode: str
    backward_mode: str
    slide_forward_deg: float
    slide_backward_deg: float
    slide_forward_closed_deg: float
    slide_backward_closed_deg: float
    tip_forward_deg: float
    tip_backward_deg: float
    paper_forward_deg: float
    paper_backward_deg: float
    kappa: float
    mu_plus: float
    mu_minus: float

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _tip_limit(params: Params, rigid_deg: float, sign: float) -> float:
    """The tilt (signed α) beyond which no pitch balances eq. 3, bisected on `rest_state`
    within a degree inside the rigid estimate `rigid_deg`; `sign` is +1 toward +X."""
    inner, outer = rigid_deg - sign * 1.0, min(89.0, max(-89.0, rigid_deg + sign * 0.5))
    if not rest_state(params, inner).balanced or rest_state(params, outer).balanced:
        return rigid_deg
    while abs(outer - inner) > 1e-7:
        middle = 0.5 * (inner + outer)
        if rest_state(params, middle).balanced:
            inner = middle
        else:
            outer = middle
    return 0.5 * (inner + outer)


def anchored_onset_deg(params: Params) -> tuple[float, float]:
    """The anchored law's onsets in closed form (forward, backward; deg, in the moving
    direction). A massless cilium passes to the body exactly the force the surface exerts on
    its tip, so at rest the tips together carry the load (M g sin α, M g cos α): the robot is
    held while tan α stays inside the tips' friction cone, whatever the cilia angle. It slides
    forward at atan μ+ and backward at atan μ−: atan μ0 both ways with isotropic tips, eq. 7's
    coefficients with `contact.tip_friction = "eq7"`."""
    mu0 = np.asarray(params.cilia.values("friction_mu0"))
    if params.contact.tip_friction == "eq7":
        cilia = _Cilia.of(params)
        plus, minus = float(cilia.mu_plus.min()), float(cilia.mu_minus.min())
    else:
        plus = minus = float(mu0.min())
    return math.degrees(math.atan(plus)), math.degrees(math.atan(minus))


def predicted_onset(params: Params) -> OnsetPrediction:
    """The tilts at which the model, at rest with the motor off, starts to move each way.

    At rest Σ F_iz = M g cos α (eq. 2) and the friction must cancel M g sin α + Σ F_ix (eq. 1),
    so the robot is held while −min μ− ≤ tan α + κ ≤ min μ+ with κ = Σ F_ix / Σ F_iz; both
    sides scale with cos α, which is why the slope enters through tan α. κ depends on α only
    through the cilia's depth and the pitch of the rest state, solved by `rest_state`. The
    torque balance (eq. 3) adds the tipping limits; whichever limit comes first is the onset.
    Under the anchored law the onsets are `anchored_onset_deg`'s closed form.
    """
    cilia = _Cilia.of(params)
    mu_plus, mu_minus = float(cilia.mu_plus.min()), float(cilia.mu_minus.min())
    if params.contact.law == "anchored":
        forward, backward = anchored_onset_deg(params)
        return OnsetPrediction(
            forward_deg=forward,
            backward_deg=backward,
            forward_mode="slide",
            backward_mode="slide",
            slide_forward_deg=forward,
            slide_backward_deg=backward,
            slide_forward_closed_deg=forward,
            slide_backward_closed_deg=backward,
            tip_forward_deg=math.nan,
            tip_backward_deg=math.nan,
            paper_forward_deg=math.degrees(math.atan(mu_plus)),
            paper_backward_deg=math.degrees(math.atan(mu_minus)),
            kappa=math.nan,
            mu_plus=mu_plus,
            mu_minus=mu_minus,
        )

    def excess(alpha_deg: float, bound: float) -> float:
        state = rest_state(params, alpha_deg)
        return math.tan(math.radians(alpha_deg)) + state.kappa - bound

    limit = 89.0
    slide_forward = optimize.brentq(excess, -limit, limit, args=(mu_plus,), xtol=1e-12)
    slide_backward = optimize.brentq(excess, -limit, limit, args=(-mu_minus,), xtol=1e-12)
    uniform = all(np.ptp(v) == 0.0 for v in (cilia.phi, cilia.mu_plus, cilia.length, cilia.root_z))
    if uniform:
        phi = float(cilia.phi[0])
        mu0 = float(np.asarray(params.cilia.values("friction_mu0"))[0])
        cot, tan = 1.0 / math.tan(phi), math.tan(phi)
        forward_closed = math.degrees(math.atan(-cot / (1.0 + mu0 * tan)))
        backward_closed = math.degrees(math.atan(cot / (1.0 - mu0 * tan)))
    else:
        forward_closed = backward_closed = math.nan

    flat = rest_state(params, 0.0)
    a, b, _, fz = cilia.static_forces(flat.z_m, flat.theta_rad)
    loaded = fz > 0.0
    lean = np.degrees(np.arctan2(a[loaded], -b[loaded]))  # the support seen from the COM
    tip_forward = _tip_limit(params, float(lean.max()), +1.0)
    tip_backward = _tip_limit(params, float(lean.min()), -1.0)

    forward_mode = "slide" if slide_forward <= tip_forward else "tip"
    backward_mode = "slide" if slide_backward >= tip_backward else "tip"
    return OnsetPrediction(
        forward_deg=min(slide_forward, tip_forward),
        backward_deg=-max(slide_backward, tip_backward),
        forward_mode=forward_mode,
        backward_mode=backward_mode,
        slide_forward_deg=slide_forward,
        slide_backward_deg=-slide_backward,
        slide_forward_closed_deg=forward_closed,
        slide_backward_closed_deg=backward_closed,
        tip_forward_deg=tip_forward,
        tip_backward_deg=-tip_backward,
        paper_forward_deg=math.degrees(math.atan(mu_plus)),
        paper_backward_deg=math.degrees(math.atan(mu_minus)),
        kappa=flat.kappa,
        mu_plus=mu_plus,
        mu_minus=mu_minus,
    )


# ---------------------------------------------------------------------------------------------
# The slope test in the simulator.


@dataclass
class SlopeTest:
    """The simulated slope test: the robot, motor off, on a tilt raised step by step.

    Attributes:
        tilt_deg: every tilt α run, downhill toward +X (deg), sorted.
        displacement_m: X_G(hold) − X_G(0) at each tilt (m).
        motion: +1 moved forward, −1 moved backward, 0 held, at each tilt.
        onset_forward_deg: the smallest tilt toward +X at which it moves forward (deg).
        onset_backward_deg: the smallest tilt toward −X at which it moves backward (deg; the
            angle file's convention, i.e. −α). NaN when the scan found no onset. The motion
            is a slide, or a tip over the front or rear tip where that comes first
            (`OnsetPrediction`).
        step_deg, tolerance_deg, hold_s: the scan: grid step, refined bracket width, run length.
        mu0: the μ0 of the runs.
    """

    tilt_deg: npt.NDArray[np.float64]
    displacement_m: npt.NDArray[np.float64]
    motion: npt.NDArray[np.int64]
    onset_forward_deg: float
    onset_backward_deg: float
    step_deg: float
    tolerance_deg: float
    hold_s: float
    mu0: float
    runs: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "onset_forward_deg": self.onset_forward_deg,
            "onset_backward_deg": self.onset_backward_deg,
            "mu0": self.mu0,
            "step_deg": self.step_deg,
            "tolerance_deg": self.tolerance_deg,
            "hold_s": self.hold_s,
            "runs": self.runs,
        }


def slope_test(
    params: Params,
    *,
    step_deg: float = 0.5,
    tolerance_deg: float = 1e-3,
    hold_s: float = 1.0,
    max_tilt_deg: float = 89.0,
    backend: Backend | None = None,
    batch_size: int = DEFAULT_BATCH_SIZE,
) -> SlopeTest:
    """Run the slope test in the simulator, both ways.

    The tilt α is raised in steps of `step_deg` from −max_tilt_deg to +max_tilt_deg (gravity
    (g sin α, −g cos α) in the surface frame, `environment.slope_deg`). At each step the robot
    starts at rest in its static balance on that tilt (`rest_state`), as on a plate tilted so
    slowly that it is always at rest before it slides, with the motor off (`motor.duty` = 0);
    it is run for `hold_s` and counts as moving when X_G changed by more than 1e-6 of
    g·hold²/2 (a robot held by friction moves by rounding error only, 1e-15 m).
    The step where the motion changes is then bisected, eight points at a time, until its
    bracket is narrower than `tolerance_deg`.

    Args:
        params: the robot (its duty and start state are replaced).
        step_deg: the tilt step of the scan (deg).
        tolerance_deg: the width to which each onset is bracketed (deg).
        hold_s: how long each tilt is held (s).
        max_tilt_deg: the scan's largest tilt either way (deg), below 90.
        backend: where each step's batch of tilts runs (`ciliahop.design.backends`); None:
            this process.
        batch_size: tilts per batch (one Dask task).

    Returns:
        The `SlopeTest`; each onset is the first moving tilt of its final bracket.
    """
    for name, value in (
        ("step_deg", step_deg),
        ("tolerance_deg", tolerance_deg),
        ("hold_s", hold_s),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"`{name}` = {value!r}: must be a finite number > 0", key=name)
    if not 0.0 < max_tilt_deg < 90.0:
        raise ConfigError(
            f"`max_tilt_deg` = {max_tilt_deg!r}: must be strictly between 0 and 90",
            key="max_tilt_deg",
        )
    base = params.with_overrides({"motor.duty": 0.0})
    g = base.environment.gravity_m_s2
    threshold_m = 1e-6 * 0.5 * g * hold_s**2
    done: dict[float, tuple[float, int]] = {}
    anchored = base.contact.law == "anchored"

    def run(tilts: Sequence[float]) -> None:
        todo = [float(a) for a in tilts if float(a) not in done]
        if not todo:
            return
        if anchored:
            held = map_runs(backend, _anchored_rest_batch, todo, base, batch_size=batch_size)
            for alpha, at_rest in zip(todo, held, strict=True):
                done[alpha] = (0.0, 0) if at_rest else (math.nan, 1 if alpha > 0 else -1)
            return
        entries = []
        for alpha in todo:
            state = rest_state(base, alpha)
            entries.append(
                {
                    "environment.slope_deg": alpha,
                    "body.z0_m": state.z_m,
                    "body.theta0_rad": state.theta_rad,
                }
            )
        results = map_runs(backend, _hold_batch, entries, base, hold_s, batch_size=batch_size)
        for alpha, result in zip(todo, results, strict=True):
            if isinstance(result, Result):
                raise run_failure(result, f"the slope test at α = {alpha:g}° failed")
            moved = result
            done[alpha] = (moved, int(np.sign(moved)) if abs(moved) > threshold_m else 0)

    count = math.floor(2 * max_tilt_deg / step_deg + 1e-9)
    grid = [-max_tilt_deg + k * step_deg for k in range(count + 1)]
    run(grid)

    def bisect(held: float, slid: float, direction: int) -> float:
        """Narrow the bracket between a tilt where the robot is not sliding `direction` and
        one where it is; returns the sliding end."""
        while abs(slid - held) > tolerance_deg:
            points = [float(a) for a in np.linspace(held, slid, 9)[1:-1]]
            run(points)
            values = [held, *points, slid]
            for near, far in itertools.pairwise(values):
                if done[near][1] != direction and done[far][1] == direction:
                    held, slid = near, far
                    break
            else:  # not monotone within the bracket: keep it as it is
                break
        return slid

    ordered = sorted(done)
    motions = [done[a][1] for a in ordered]
    # forward: the first tilt from which every steeper tilt toward +X slides forward
    k = len(ordered)
    while k > 0 and motions[k - 1] == 1:
        k -= 1
    onset_forward = bisect(ordered[k - 1], ordered[k], 1) if 0 < k < len(ordered) else math.nan
    # backward: the same toward −X, reported as a tilt in the sliding direction (−α)
    k = 0
    while k < len(ordered) and motions[k] == -1:
        k += 1
    onset_backward = -bisect(ordered[k], ordered[k - 1], -1) if 0 < k < len(ordered) else math.nan
    tilts = np.asarray(sorted(done))
    return SlopeTest(
        tilt_deg=tilts,
        displacement_m=np.asarray([done[a][0] for a in tilts]),
        motion=np.asarray([done[a][1] for a in tilts], dtype=np.int64),
        onset_forward_deg=float(onset_forward),
        onset_backward_deg=float(onset_backward),
        step_deg=float(step_deg),
        tolerance_deg=float(tolerance_deg),
        hold_s=float(hold_s),
        mu0=float(np.mean(base.cilia.values("friction_mu0"))),
        runs=len(done),
    )


# ---------------------------------------------------------------------------------------------
# Fig. 8.


def _anchored_rest_batch(tilts: Sequence[float], base: Params) -> list[bool]:
    """One batch of `slope_test` under the anchored law (on any worker): whether the robot is
    held at each tilt α (deg). The quasi-static plate holds it at α exactly when the core finds
    its anchored rest there (the weight ramped on at that tilt); with the motor off a rest stays
    a rest. Past the onset there is none: it slides downhill."""
    held = []
    for alpha in tilts:
        tilted = base.with_overrides({"environment.slope_deg": float(alpha)})
        try:
            _core.start_state(tilted.to_core_dict())
            held.append(True)
        except ValueError:
            held.append(False)
    return held


def _hold_batch(
    entries: Sequence[Mapping[str, float]], base: Params, hold_s: float
) -> list[float | Result]:
    """One batch of `slope_test` (on any worker): how far X_G moved (m) in `hold_s` from each
    entry's rest, or the failed `Result`."""
    results = simulate_batch(list(entries), hold_s, preset=None, config=base, rate_hz=4.0 / hold_s)
    out: list[float | Result] = []
    for result in results:
        if not result.ok:
            out.append(result)
            continue
        x = np.asarray(result["x_m"])
        out.append(float(x[-1] - x[0]))
    return out


def plot_friction(
    identification: FrictionIdentification,
    path: str | os.PathLike[str],
    *,
    test: SlopeTest | None = None,
    prediction: OnsetPrediction | None = None,
) -> Path:
    """Write Fig. 8 as a PNG: the measured slope angles per trial with the angles eq. 7 gives
    at the pooled μ0 (left), and μ0 per trial with the means and 95 % intervals (right). With a
    simulated slope test, a lower panel shows the friction per unit load the robot needs to
    stay at rest, −(tan α + κ), against the tilt, with the bounds μ+ and μ− of eq. 7, the runs
    that held or slid, and the onsets: the model's and the paper's tan α = μ±."""

    rows = 2 if test is not None else 1
    figure = new_figure(9.0, 4.2 * rows, dpi=85)
    grid = figure.add_gridspec(rows, 2)
    ax_angle = figure.add_subplot(grid[0, 0])
    ax_mu = figure.add_subplot(grid[0, 1])
    angles = identification.angles
    colours = {"forward": "C0", "backward": "C3"}
    pooled = identification.pooled
    phi = identification.phi_deg
    position = np.arange(len(angles.trial))
    for name in DIRECTIONS:
        chosen = np.asarray([d == name for d in angles.direction])
        if not chosen.any():
            continue
        ax_angle.plot(
            position[chosen],
            angles.angle_deg[chosen],
            "o",
            color=colours[name],
            label=f"{name} (toward {'+' if name == 'forward' else '−'}X)",
        )
        ax_angle.axhline(
            float(angle_from_mu0(pooled.mean, name, phi)),
            color=colours[name],
            linewidth=0.8,
            linestyle="--",
        )
        ax_mu.plot(
            position[chosen], identification.mu0[chosen], "o", color=colours[name], label=name
        )
        estimate = identification.forward if name == "forward" else identification.backward
        if estimate is not None and math.isfinite(estimate.ci95[0]):
            x = float(position[chosen].mean())
            ax_mu.errorbar(
                x,
                estimate.mean,
                yerr=[[estimate.mean - estimate.ci95[0]], [estimate.ci95[1] - estimate.mean]],
                fmt="D",
                color=colours[name],
                markerfacecolor="white",
                capsize=4,
                label=f"{name} mean {estimate.mean:.4f}, 95 % CI",
            )
    ax_angle.set_xticks(position, list(angles.trial), fontsize=7)
    ax_angle.set_xlabel("trial")
    ax_angle.set_ylabel("slope angle at the onset of sliding (deg)")
    ax_angle.set_title(f"measured angles; dashed: eq. 7 at the pooled μ0, φ = {phi:g}°", fontsize=9)
    add_grid(ax_angle)
    ax_angle.legend(fontsize=8)
    if math.isfinite(pooled.ci95[0]):
        ax_mu.axhspan(
            pooled.ci95[0], pooled.ci95[1], color="0.85", zorder=0, label="pooled 95 % CI"
        )
    ax_mu.axhline(pooled.mean, color="k", linewidth=1.0, label=f"pooled μ0 = {pooled.mean:.4f}")
    ax_mu.set_xticks(position, list(angles.trial), fontsize=7)
    ax_mu.set_xlabel("trial")
    ax_mu.set_ylabel("μ0 (eq. 7 inverted)")
    ax_mu.set_title("identified friction coefficient μ0 (Fig. 8)", fontsize=9)
    add_grid(ax_mu)
    ax_mu.legend(fontsize=7, loc="lower right")

    if test is not None:
        ax = figure.add_subplot(grid[1, :])
        pred = prediction
        plus, minus = apparent_friction(test.mu0, phi)
        kappa = pred.kappa if pred is not None else 1.0 / math.tan(math.radians(phi))
        mu_plus = pred.mu_plus if pred is not None else float(plus)
        mu_minus = pred.mu_minus if pred is not None else float(minus)
        backward_onset = -test.onset_backward_deg if math.isfinite(test.onset_backward_deg) else -50
        lo = min(-60.0, backward_onset - 10.0)
        hi = 30.0 if pred is None else max(30.0, pred.tip_forward_deg + 5.0)
        alpha = np.linspace(lo, hi, 400)
        needed = -(np.tan(np.radians(alpha)) + kappa)
        ax.plot(
            alpha,
            needed,
            color="k",
            linewidth=1.0,
            label=f"friction needed to stay at rest, −(tan α + κ), κ = {kappa:.4f}",
        )
        ax.axhline(-mu_plus, color="C0", linewidth=0.8, label=f"−μ+ = {-mu_plus:.4f} (eq. 7)")
        ax.axhline(mu_minus, color="C3", linewidth=0.8, label=f"μ− = {mu_minus:.4f} (eq. 7)")
        if pred is not None:
            # beyond these tilts the weight's line leaves the support and no pitch balances
            ax.axvspan(
                lo,
                -pred.tip_backward_deg,
                color="C3",
                alpha=0.08,
                linewidth=0,
                label="the robot tips over (no torque balance, eq. 3)",
            )
            ax.axvspan(pred.tip_forward_deg, hi, color="C0", alpha=0.08, linewidth=0)
        shown = (test.tilt_deg >= lo) & (test.tilt_deg <= hi)
        for value, colour, label in (
            (0, "0.5", "simulated: held"),
            (1, "C0", "simulated: moved forward"),
            (-1, "C3", "simulated: moved backward"),
        ):
            chosen = shown & (test.motion == value)
            ax.plot(
                test.tilt_deg[chosen],
                -(np.tan(np.radians(test.tilt_deg[chosen])) + kappa),
                ".",
                color=colour,
                markersize=4,
                label=label,
            )
        modes = {"forward": "", "backward": ""}
        if pred is not None:
            modes = {"forward": f" ({pred.forward_mode}s)", "backward": f" ({pred.backward_mode}s)"}
        if math.isfinite(test.onset_forward_deg):
            ax.axvline(test.onset_forward_deg, color="C0", linewidth=1.2)
            ax.annotate(
                f"model forward onset{modes['forward']}\nα = {test.onset_forward_deg:.3f}°",
                (test.onset_forward_deg, 1.05),
                fontsize=7,
                color="C0",
                xytext=(4, 0),
                textcoords="offset points",
            )
        if math.isfinite(test.onset_backward_deg):
            ax.axvline(backward_onset, color="C3", linewidth=1.2)
            ax.annotate(
                f"model backward onset{modes['backward']}\nα = {backward_onset:.3f}°",
                (backward_onset, 1.05),
                fontsize=7,
                color="C3",
                xytext=(4, 0),
                textcoords="offset points",
            )
        paper_f = math.degrees(math.atan(mu_plus))
        paper_b = math.degrees(math.atan(mu_minus))
        ax.axvline(paper_f, color="C0", linewidth=0.8, linestyle=":")
        ax.axvline(-paper_b, color="C3", linewidth=0.8, linestyle=":")
        ax.annotate(
            f"paper: tan α = μ+\nα = {paper_f:.2f}°",
            (paper_f, -1.2),
            fontsize=7,
            color="C0",
            xytext=(4, 0),
            textcoords="offset points",
        )
        ax.annotate(
            f"paper: tan α = −μ−\nα = {-paper_b:.2f}°",
            (-paper_b, -1.2),
            fontsize=7,
            color="C3",
            xytext=(4, 0),
            textcoords="offset points",
        )
        ax.set_xlim(lo, hi)
        ax.set_ylim(-1.3, 1.3)
        ax.set_xlabel("tilt α of the surface, downhill toward +X (deg)")
        ax.set_ylabel("friction / normal load")
        ax.set_title(
            f"simulated slope test, motor off, μ0 = {test.mu0:.4f}: the robot stays at rest while "
            "the friction it needs lies\nbetween −μ+ and μ− (eq. 7) and the weight's line stays "
            "between its front and rear tips",
            fontsize=9,
        )
        add_grid(ax)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
    return save_png(figure, path)
