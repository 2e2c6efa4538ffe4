"""The steady gait: the robot's periodic orbit, found directly (docs/design.md, "Steady gaits").

At constant drive on flat ground the robot takes minutes to reach its speed, because each hop
changes the body's forward speed very little; a run of seconds measures its start. The steady
gait is a fixed point of the k-revolution map P_k: the state at a Poincaré section (the rotor
at ψ = θ + Ω ≡ ψ₀ mod 2π) returns after k revolutions with X advanced by ΔX. Newton's method
on P_k(s) − s, with a Jacobian by finite differences of the map, finds it in a few dozen
revolutions; the Jacobian's eigenvalues are the orbit's Floquet multipliers (one near
1 − kT/τ is the slow forward-speed mode), and a multiplier through −1 is a period doubling.

The section state leaves out X (translation invariance on flat ground) and Ω (fixed by the
section): s = (Z, θ, Ẋ, Ż, θ̇, ω[, I], and per cilium its bend in the air, or its anchor
relative to X on the ground). The section is chosen where the warm-up shows the fewest tips on
the ground (for Table I: all in the air from ψ ≈ 100° to 380°), so that s changes smoothly.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from ._figures import new_figure, save_png
from ._plain import jsonable
from .config import DEFAULT_PRESET, Params, load_params
from .errors import ConfigError, SimulationError
from .state import HybridState

__all__ = ["GAIT_METRICS", "Gait", "continue_gait", "poincare_sections", "steady_gait"]

# mode codes of the core (`_core.schema()["modes"]`): 0 is "air"
_AIR = 0
# state layout of the core (`_core.schema()["state"]`)
_X, _Z, _THETA, _VX, _VZ, _THETA_DOT, _ANGLE, _SPEED, _CURRENT = range(9)
_QUADRATURES = range(9, 17)
_BASE = 17
# typical sizes of the section state's components: the scale of the finite differences and of
# the convergence test (positions m, angles rad, rates /s, current A)
_SCALES = {
    "z_m": 1e-3,
    "theta_rad": 1e-3,
    "vx_m_s": 1e-3,
    "vz_m_s": 1e-2,
    "theta_dot_rad_s": 1e-1,
    "motor_speed_rad_s": 1e2,
    "motor_current_a": 1e-2,
    "bend_rad": 1e-2,
    "anchor_m": 1e-3,
}
_REVOLUTION = 2.0 * math.pi
# Periods of the map whose Jacobian gives the multipliers' moduli (`_multipliers`).
_SPAN = 10


GAIT_METRICS: dict[str, type] = {
    "gait_found": int,
    "gait_period_revs": int,
    "steady_speed_m_s": float,
    "gait_stable": int,
    "energy_per_metre_j_m": float,
    "energy_per_revolution_j": float,
    "slow_time_constant_s": float,
    "gait_period_s": float,
    "gait_residual": float,
    "hop_height_m": float,
    "contact_fraction": float,
    "mean_motor_speed_rad_s": float,
    "mean_current_a": float,
    "long_run_speed_m_s": float,
    "long_run_speed_stderr_m_s": float,
    "speed_m_s": float,
    "speed_stderr_m_s": float,
    "gait_simulated_s": float,
}
"""The metrics a design tool records of a steady gait (`mode = "steady"`) and their types:
booleans as 0/1, NaN where there is no gait (the long-run figures where there is).
`speed_m_s` ranks every point: the gait's speed where one closed (standard error 0), the
long-run mean where none did."""


@dataclass
class Gait:
    """A steady gait, or why none was found.

    Attributes:
        found: whether a periodic orbit closed (``residual`` below the tolerance).
        period_revs: its period k in motor revolutions (found, not assumed).
        period_s: the time of those k revolutions (s).
        steady_speed_m_s: ΔX / (k T): the speed the robot settles to (m/s).
        stable: all Floquet multipliers inside the unit circle.
        multipliers: the Floquet multipliers (eigenvalues of the k-revolution map's Jacobian),
            largest modulus first.
        slow_time_constant_s: τ of the largest multiplier's modulus (|λ| = e^(−kT/τ)): how
            slowly a run approaches the gait (s).
        residual: max_j |P_k(s)_j − s_j| / scale_j at the orbit: the convergence certificate.
        hop_height_m, contact_fraction, mean_motor_speed_rad_s, mean_current_a: over one
            period.
        energy_per_metre_j_m, energy_per_revolution_j: electrical energy drawn over a period
            per metre advanced and per revolution (the coupled drive's audit is the system's).
        energy_created_j: the audit's residual over the period (integration error).
        section_deg: the section's rotor angle ψ₀ (deg, in [0, 360)).
        simulated_s: the simulated time the search cost, warm-up included (s).
        newton_iterations: Newton steps taken at the period found.
        reason: why no gait was found (empty when one was).
        long_run_speed_m_s, long_run_speed_stderr_m_s: without a gait, the mean speed over
            20 s after a minute of running and its standard error (from the means of ten
            sub-windows); NaN else.
        orbit_state: the hybrid state on the orbit at the section (resume from it: a run on
            the steady gait), or None.
    """

    found: bool
    period_revs: int
    period_s: float
    steady_speed_m_s: float
    stable: bool
    multipliers: npt.NDArray[np.complex128]
    slow_time_constant_s: float
    residual: float
    hop_height_m: float
    contact_fraction: float
    mean_motor_speed_rad_s: float
    mean_current_a: float
    energy_per_metre_j_m: float
    energy_per_revolution_j: float
    energy_created_j: float
    section_deg: float
    simulated_s: float
    newton_iterations: int
    reason: str = ""
    long_run_speed_m_s: float = math.nan
    long_run_speed_stderr_m_s: float = math.nan
    orbit_state: HybridState | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        """The figures as plain data (multipliers as [re, im] pairs and their moduli)."""
        out: dict[str, Any] = {
            k: getattr(self, k)
            for k in (
                "found",
                "period_revs",
                "period_s",
                "steady_speed_m_s",
                "stable",
                "slow_time_constant_s",
                "residual",
                "hop_height_m",
                "contact_fraction",
                "mean_motor_speed_rad_s",
                "mean_current_a",
                "energy_per_metre_j_m",
                "energy_per_revolution_j",
                "energy_created_j",
                "section_deg",
                "simulated_s",
                "newton_iterations",
                "reason",
                "long_run_speed_m_s",
                "long_run_speed_stderr_m_s",
            )
        }
        out["multipliers"] = [[float(z.real), float(z.imag)] for z in self.multipliers]
        out["multiplier_moduli"] = [float(abs(z)) for z in self.multipliers]
        return out

    def metrics(self) -> dict[str, float | int]:
        """The figures under the names of `GAIT_METRICS`."""
        d = self.as_dict()
        renamed = {
            "gait_found": int(self.found),
            "gait_period_revs": self.period_revs,
            "gait_stable": int(self.stable),
            "gait_period_s": d["period_s"],
            "gait_residual": d["residual"],
            "gait_simulated_s": d["simulated_s"],
            "speed_m_s": self.steady_speed_m_s if self.found else self.long_run_speed_m_s,
            "speed_stderr_m_s": 0.0 if self.found else self.long_run_speed_stderr_m_s,
        }
        return {name: renamed[name] if name in renamed else d[name] for name in GAIT_METRICS}

    def start_at(self, x0_m: float, params: Params | None = None) -> HybridState:
        """The orbit's state moved to X = `x0_m` (anchors on the ground with it), as a first
        start at t = 0: recorded from there, the audit's reference taken there."""
        assert self.orbit_state is not None, "no orbit: the gait was not found"
        raw = json.loads(json.dumps(dict(self.orbit_state.raw), allow_nan=True))
        raw["recorded_until_s"] = math.nan
        raw["energy_reference_j"] = math.nan
        shift = x0_m - raw["y"][_X]
        raw["y"][_X] += shift
        for i, code in enumerate(raw["modes"]):
            if code != _AIR:
                raw["y"][_BASE + i] += shift
        return HybridState(raw, params if params is not None else self.orbit_state.params)

    def to_json(self) -> str:
        """`as_dict` as JSON (NaN as null), as `ciliahop gait --json` prints it."""
        return json.dumps(jsonable(self.as_dict()))


class _Map:
    """The k-revolution map of one robot at one section, as a function of section states."""

    def __init__(self, params: Params, section_rad: float, direction: float, rate_hz: float):
        self.params = params
        self.core = params.to_core_dict()
        self.section_rad = section_rad
        self.direction = direction
        self.rate_hz = rate_hz
        self.inductance = params.motor.inductance_h > 0.0
        self.simulated_s = 0.0
        self.template: dict[str, Any] | None = None
        # the nearest approach to an orbit seen: (scaled residual, hybrid state at X = 0)
        self.best: tuple[float, dict[str, Any]] | None = None

    def note(self, residual: float, s: npt.NDArray[np.float64]) -> None:
        if self.best is None or residual < self.best[0]:
            self.best = (residual, self.state(s))

    # -- the section state as a vector and back ---------------------------------------------

    def layout(self, raw: Mapping[str, Any]) -> list[str]:
        names = ["z_m", "theta_rad", "vx_m_s", "vz_m_s", "theta_dot_rad_s", "motor_speed_rad_s"]
        if self.inductance:
            names.append("motor_current_a")
        for code in raw["modes"]:
            names.append("bend_rad" if code == _AIR else "anchor_m")
        return names

    def vector(self, raw: Mapping[str, Any]) -> npt.NDArray[np.float64]:
        y = raw["y"]
        values = [y[_Z], y[_THETA], y[_VX], y[_VZ], y[_THETA_DOT], y[_SPEED]]
        if self.inductance:
            values.append(y[_CURRENT])
        for i, code in enumerate(raw["modes"]):
            if code == _AIR:
                values.append(raw["flights"][i][2] if "flights" in raw else 0.0)
            else:
                values.append(y[_BASE + i] - y[_X])
        return np.asarray(values, dtype=float)

    def state(self, s: npt.NDArray[np.float64]) -> dict[str, Any]:
        """A hybrid state at the section, X = 0 and t = 0, from a section vector."""
        assert self.template is not None
        raw = json.loads(json.dumps(self.template))  # a deep copy of plain data
        y = raw["y"]
        y[_X] = 0.0
        y[_Z], y[_THETA], y[_VX], y[_VZ], y[_THETA_DOT], y[_SPEED] = (float(v) for v in s[:6])
        k = 6
        if self.inductance:
            y[_CURRENT] = float(s[6])
            k = 7
        y[_ANGLE] = self.section_rad - y[_THETA]
        for q in _QUADRATURES:
            y[q] = 0.0
        for i, code in enumerate(raw["modes"]):
            if code == _AIR:
                if "flights" in raw:
                    flight = raw["flights"][i]
                    raw["flights"][i] = [0.0, flight[1], float(s[k]), float(s[k])]
            else:
                y[_BASE + i] = float(s[k])
            k += 1
        raw["t_s"] = 0.0
        raw["recorded_until_s"] = 0.0
        if "reference_s" in raw:
            raw["reference_s"] = 0.0
            raw["finished_flight_loss_j"] = 0.0
        return raw

    # -- one evaluation ----------------------------------------------------------------------

    def run(self, raw: Mapping[str, Any], revolutions: int, *, rate_hz: float | None = None) -> Any:
        """Run from `raw` until the rotor has turned `revolutions` more from the section."""
        y = raw["y"]
        target = y[_THETA] + y[_ANGLE] + self.direction * _REVOLUTION * revolutions
        return self.reach(raw, target, rate_hz=rate_hz)

    def next_crossing_rad(self, raw: Mapping[str, Any]) -> float:
        """The rotor angle of the section's next crossing after `raw` (a full turn if `raw`
        is on the section)."""
        psi = raw["y"][_THETA] + raw["y"][_ANGLE]
        turns = (self.direction * (self.section_rad - psi) / _REVOLUTION) % 1.0 or 1.0
        return float(psi + self.direction * _REVOLUTION * turns)

    def reach(
        self, raw: Mapping[str, Any], target_rad: float, *, rate_hz: float | None = None
    ) -> Any:
        """Run from `raw` until the rotor's angle ψ reaches `target_rad`; SimulationError if
        it does not."""
        y = raw["y"]
        turns = abs(target_rad - (y[_THETA] + y[_ANGLE])) / _REVOLUTION
        # a generous bound: the no-load speed is the fastest the rotor turns
        speed = abs(self.params.motor.supply_voltage_v * _duty(self.params)) / max(
            self.params.motor.back_emf_v_s_rad, 1e-30
        )
        bound = 4.0 * _REVOLUTION * turns / max(speed, 1e-9) + 1.0
        out = _core.simulate(
            self.core,
            bound,
            rate_hz or 1.0,
            keep_samples=False,
            initial_state=dict(raw),
            stop_at_rotor_angle_rad=target_rad,
        )
        if out["status"] != "ok" or out["stats"]["stop_reason"] != "section":
            error: Mapping[str, Any] = out.get("error") or {}
            raise SimulationError(
                "the revolution map did not reach its section: "
                + str(error.get("message", out["stats"]["stop_reason"])),
                result=None,  # type: ignore[arg-type]
                kind=str(error.get("kind", "NoSection")),
                time_s=float(error.get("time_s", math.nan)),
            )
        self.simulated_s += out["summary"]["duration_s"]
        return out

    def enter(self, raw: Mapping[str, Any]) -> npt.NDArray[np.float64]:
        """Run from `raw` to the section's next crossing; it becomes the template, and its
        section state is returned."""
        out = self.reach(raw, self.next_crossing_rad(raw))
        self.template = out["final_state"]
        return self.vector(out["final_state"])

    def apply(self, s: npt.NDArray[np.float64], k: int) -> tuple[npt.NDArray[np.float64], Any]:
        """P_k(s), and the run; NaN where a tip ends in the air that began on the ground or
        the other way round (the section state's layout changed: no fixed point here). A tip
        may go from stick to slip: its component is its anchor either way."""
        try:
            out = self.run(self.state(s), k)
        except SimulationError:
            # a state far off the orbit (a flip, no section): a step too long
            return np.full_like(s, np.inf), None
        end = out["final_state"]
        assert self.template is not None
        if _airborne(end["modes"]) != _airborne(self.template["modes"]):
            return np.full_like(s, np.nan), out
        return self.vector(end), out

    def adopt_modes(self, out: Any) -> None:
        """Start the next evaluations in the modes this one ended in (the orbit's own)."""
        assert self.template is not None
        self.template = {**self.template, "modes": list(out["final_state"]["modes"])}


def steady_gait(
    *,
    preset: str | None = DEFAULT_PRESET,
    config: Any = None,
    overrides: Mapping[str, Any] | None = None,
    max_period: int = 16,
    warmup_s: float = 1.0,
    tolerance: float = 1e-9,
    max_iterations: int = 30,
    section_deg: float | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-14,
    guess: Gait | None = None,
    periods: Sequence[int] | None = None,
) -> Gait:
    """Find the robot's steady gait at constant drive on flat ground.

    Args:
        preset, config, overrides: the robot, as for `simulate`.
        max_period: the longest period tried (revolutions).
        warmup_s: the run before the search starts (s): past the start's transient.
        tolerance: Newton stops when every component of P_k(s) − s is below tolerance × its
            scale (1e-3 m, rad, m/s for the pose and speeds; see the module).
        max_iterations: Newton steps per period tried.
        section_deg: the section's rotor angle ψ₀ (deg); None: where the warm-up shows the
            fewest tips on the ground.
        rtol, atol: the integrator's tolerances for the map (tighter than a run's: the
            Jacobian is a difference of two maps).
        guess: a gait of a nearby robot (continuation): Newton starts from its orbit, at its
            section, without a warm-up.
        periods: the periods to try, in order (default 1, 2, …, max_period).

    Returns:
        A `Gait`: found or not; when not, the long-run mean speed and its standard error.

    Raises:
        ConfigError: on terrain, under a duty that changes in time, or with the motor off:
            there is no periodic gait to find (use a long run, or a Monte Carlo).
    """
    params = load_params(preset, config, overrides)
    check_periodic(params)
    tight = load_params(None, params, {"solver.rtol": rtol, "solver.atol": atol})
    direction = 1.0 if params.motor.supply_voltage_v * _duty(params) > 0 else -1.0
    if guess is not None and guess.orbit_state is not None:
        mapping = _Map(tight, math.radians(guess.section_deg), direction, 20_000.0)
        mapping.template = dict(guess.orbit_state.raw)
        start: Mapping[str, Any] = mapping.template
        s0 = mapping.vector(mapping.template)
        order = list(periods) if periods is not None else list(range(1, max_period + 1))
    else:
        mapping, start, s0 = _warm_up(tight, direction, warmup_s, section_deg)
        if periods is not None:
            order = list(periods)
        else:
            # The warm-up's own crossings rank the periods: where s_{n+k} comes nearest s_n.
            assert mapping.template is not None
            sections = poincare_sections(
                mapping.template,
                2 * max_period + 1,
                section_deg=math.degrees(mapping.section_rad),
                preset=None,
                config=tight,
                rtol=rtol,
                atol=atol,
            )
            mapping.simulated_s += float(sections.times_s[-1] - sections.times_s[0])
            last = sections.raw_states[-1]
            mapping.template = last
            s0 = mapping.vector(last)
            # the simplest gait first: where a period-1 orbit and a longer one coexist, a run
            # from rest usually settles to the first
            order = list(dict.fromkeys([1, *_candidate_periods(sections, max_period)]))

    tried: list[str] = []
    for attempt in range(2):
        for k in order:
            found = _newton(mapping, s0, k, tolerance, max_iterations)
            if found is None:
                tried.append(str(k))
                continue
            s, jacobian, iterations, residual = found
            shorter = _shortest_period(mapping, s, k, tolerance)
            if shorter < k:
                # a fixed point of P_k that P_d already returns: the gait's period is d
                refined = _newton(mapping, s, shorter, tolerance, max_iterations)
                if refined is not None:
                    k = shorter
                    s, jacobian, iterations, residual = refined
            multipliers = _multipliers(mapping, s, k, jacobian)
            stable = bool(np.all(np.abs(multipliers) < 1.0))
            flip = bool(np.any((multipliers.real < -1.0) & (np.abs(multipliers.imag) < 1e-9)))
            if not stable and flip and periods is None and 2 * k <= max_period:
                # past a period doubling: the observed gait has twice the period
                tried.append(f"{k} (unstable: a multiplier below −1)")
                continue
            return _gait(mapping, s, k, multipliers, stable, residual, iterations)
        if attempt == 0 and mapping.best is not None and section_deg is None:
            # The section the warm-up chose may be grazed by a tip on the orbit (the contacts
            # move with the slow mode): choose it again from the nearest approach to an orbit.
            mapping, s0 = _resection(mapping, mapping.best[1])
            tried.append("(the section moved)")
    return _no_gait(mapping, start, tried)


def _resection(mapping: _Map, near: dict[str, Any]) -> tuple[_Map, npt.NDArray[np.float64]]:
    """A map at the quietest phase of a short run from `near` (a state near the orbit)."""
    run = _core.simulate(
        mapping.core, 0.25, 20_000.0, True, keep_samples=True, initial_state=dict(near)
    )
    fresh = _Map(mapping.params, _quietest_phase(run["columns"]), mapping.direction, 20_000.0)
    fresh.simulated_s = mapping.simulated_s + 0.25
    return fresh, fresh.enter(run["final_state"])


def _warm_up(
    params: Params, direction: float, warmup_s: float, section_deg: float | None
) -> tuple[_Map, Mapping[str, Any], npt.NDArray[np.float64]]:
    """Run past the start, choose the section, and stop at its first crossing."""
    warm = _core.simulate(params.to_core_dict(), warmup_s, 20_000.0, True, keep_samples=True)
    if warm["status"] != "ok":
        failure: Mapping[str, Any] = warm["error"] or {}
        raise SimulationError(
            f"the warm-up run failed: {failure.get('message')}",
            result=None,  # type: ignore[arg-type]
            kind=str(failure.get("kind")),
            time_s=float(failure.get("time_s", math.nan)),
        )
    if section_deg is None:
        section_rad = _quietest_phase(warm["columns"])
    else:
        section_rad = math.radians(section_deg) % _REVOLUTION
    mapping = _Map(params, section_rad, direction, 20_000.0)
    mapping.simulated_s = warmup_s
    start = warm["final_state"]
    return mapping, start, mapping.enter(start)


def _gait(
    mapping: _Map,
    s: npt.NDArray[np.float64],
    k: int,
    multipliers: npt.NDArray[np.complex128],
    stable: bool,
    residual: float,
    iterations: int,
) -> Gait:
    """The figures of the orbit through s: one more period, sampled."""
    raw = mapping.state(s)
    out = mapping.run(raw, k, rate_hz=mapping.rate_hz)
    summary, end = out["summary"], out["final_state"]
    period = float(summary["duration_s"])
    advance = float(end["y"][_X])
    drawn = float(summary["energy_drawn_j"])
    voltage = mapping.params.motor.supply_voltage_v * _duty(mapping.params)
    # the largest modulus, real or a complex pair: the mode a run approaches the gait by last
    slow = float(np.max(np.abs(multipliers)))
    tau = -period / math.log(slow) if 0.0 < slow < 1.0 else math.inf
    return Gait(
        found=True,
        period_revs=k,
        period_s=period,
        steady_speed_m_s=advance / period,
        stable=stable,
        multipliers=multipliers,
        slow_time_constant_s=tau,
        residual=residual,
        hop_height_m=float(summary["max_hop_height_m"]),
        contact_fraction=float(summary["contact_fraction"]),
        mean_motor_speed_rad_s=float(end["y"][_ANGLE] - raw["y"][_ANGLE]) / period,
        mean_current_a=drawn / (voltage * period) if voltage else math.nan,
        energy_per_metre_j_m=drawn / abs(advance) if advance else math.nan,
        energy_per_revolution_j=drawn / k,
        energy_created_j=float(summary["energy_created_j"]),
        section_deg=math.degrees(mapping.section_rad),
        simulated_s=mapping.simulated_s,
        newton_iterations=iterations,
        orbit_state=HybridState(raw, mapping.params),
    )


def _no_gait(
    mapping: _Map, start: Mapping[str, Any], tried: Sequence[str], settle_s: float = 60.0
) -> Gait:
    """No period closed: the mean speed over the 20 s after `settle_s` more of running (past
    most of the slow transient) and its standard error from ten sub-windows."""
    window_s, parts = 20.0, 10
    settled = _core.simulate(
        mapping.core, settle_s, 1.0, keep_samples=False, initial_state=dict(start)
    )
    out = _core.simulate(
        mapping.core,
        window_s,
        100.0,
        keep_samples=True,
        initial_state=dict(settled["final_state"]),
    )
    mapping.simulated_s += settle_s + window_s
    t = np.asarray(out["columns"]["t_s"], dtype=float)
    x = np.asarray(out["columns"]["x_m"], dtype=float)
    edges = np.linspace(t[0], t[-1], parts + 1)
    speeds = np.diff(np.interp(edges, t, x)) / np.diff(edges)
    nan = math.nan
    return Gait(
        found=False,
        period_revs=0,
        period_s=nan,
        steady_speed_m_s=nan,
        stable=False,
        multipliers=np.zeros(0, complex),
        slow_time_constant_s=nan,
        residual=nan,
        hop_height_m=nan,
        contact_fraction=nan,
        mean_motor_speed_rad_s=nan,
        mean_current_a=nan,
        energy_per_metre_j_m=nan,
        energy_per_revolution_j=nan,
        energy_created_j=nan,
        section_deg=math.degrees(mapping.section_rad),
        simulated_s=mapping.simulated_s,
        newton_iterations=0,
        reason=(
            "no periodic gait found (quasi-periodic, chaotic, or an orbit too weakly attracting "
            f"for the warm-up to reach): no period of {', '.join(tried)} revolutions closed"
        ),
        long_run_speed_m_s=float(np.mean(speeds)),
        long_run_speed_stderr_m_s=float(np.std(speeds, ddof=1) / math.sqrt(parts)),
    )


def _newton(
    mapping: _Map, s0: npt.NDArray[np.float64], k: int, tolerance: float, max_iterations: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int, float] | None:
    """Newton on P_k(s) − s; None if it does not close.

    The Jacobian is taken by forward differences once, then kept up to date by Broyden's
    rank-one updates (one map a step instead of n + 1), and taken afresh when a step fails to
    halve the residual and at the orbit (for the multipliers). A step is halved while it
    makes the residual grow. Where a step lands in another contact layout (a tip on the ground
    at the section that was in the air, or the other way round), Newton starts again from
    that map's end in its layout: the section state of the orbit is the orbit's own.
    """
    assert mapping.template is not None
    for restarts in range(4):
        outcome = _newton_in_layout(mapping, s0, k, tolerance, max_iterations - restarts)
        if outcome is None:
            return None
        if isinstance(outcome, tuple):
            s, jacobian, used, residual = outcome
            return s, jacobian, restarts + used, residual
        mapping.template = outcome
        s0 = mapping.vector(outcome)
    return None


def _newton_in_layout(
    mapping: _Map, s0: npt.NDArray[np.float64], k: int, tolerance: float, max_iterations: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int, float] | dict[str, Any] | None:
    """Newton in one layout: the orbit, None, or the state that left the layout."""
    assert mapping.template is not None
    scale = np.asarray([_SCALES[name] for name in mapping.layout(mapping.template)])
    s = s0.copy()
    ps, out = mapping.apply(s, k)
    if out is None:
        return None
    if not np.all(np.isfinite(ps)):
        return dict(out["final_state"])
    mapping.adopt_modes(out)
    residual = float(np.max(np.abs(ps - s) / scale))
    mapping.note(residual, s)
    jacobian: npt.NDArray[np.float64] | None = None
    fresh = False
    for iteration in range(1, max_iterations + 1):
        if jacobian is None:
            jacobian = _jacobian(mapping, s, ps, k, scale)
            fresh = True
            if jacobian is None:
                return None
        try:
            step = np.linalg.solve(np.eye(len(s)) - jacobian, ps - s)
        except np.linalg.LinAlgError:
            return None
        for _ in range(6):
            trial = s + step
            p_trial, out = mapping.apply(trial, k)
            if out is None:
                step = step / 2.0
                continue
            if not np.all(np.isfinite(p_trial)):
                return dict(out["final_state"])
            r_trial = float(np.max(np.abs(p_trial - trial) / scale))
            if r_trial < residual or r_trial < tolerance:
                break
            step = step / 2.0
        else:
            if fresh:
                return None
            jacobian = None  # the updates went stale: take it afresh
            continue
        assert out is not None
        mapping.adopt_modes(out)
        # Broyden: the secant condition J Δs = ΔP on the step just taken.
        ds, dp = trial - s, p_trial - ps
        jacobian = jacobian + np.outer(dp - jacobian @ ds, ds) / float(ds @ ds)
        halved = r_trial < 0.5 * residual
        s, ps, residual = trial, p_trial, r_trial
        mapping.note(residual, s)
        fresh = False
        if residual < tolerance:
            final = _jacobian(mapping, s, ps, k, scale)
            return (s, final, iteration, residual) if final is not None else None
        if not halved:
            jacobian = None
    return None


def _multipliers(
    mapping: _Map, s: npt.NDArray[np.float64], k: int, jacobian: npt.NDArray[np.float64]
) -> npt.NDArray[np.complex128]:
    """The Floquet multipliers at the orbit through s, largest modulus first.

    Their moduli come from the Jacobian of P_k applied `_SPAN` times, their phases from
    `jacobian` (P_k's). The slow multipliers lie within 1e-3 of 1, and a difference of one
    period's maps resolves 1 − |λ| only to about 1e-4 (Table I: τ = 19.0 s where a
    perturbation from the orbit decays at 22.3 s); over `_SPAN` periods 1 − |λ|^N is N
    times larger against the same integration error (22.0 s). Ranked by modulus, the i-th
    of the span's eigenvalues gives the i-th of the period's its modulus. Where the span's
    map leaves the contact layout, the one-period multipliers stand."""
    one = np.linalg.eigvals(jacobian).astype(np.complex128)
    one = one[np.argsort(-np.abs(one))]
    assert mapping.template is not None
    scale = np.asarray([_SCALES[name] for name in mapping.layout(mapping.template)])
    spanned, _ = mapping.apply(s, k * _SPAN)
    if not np.all(np.isfinite(spanned)):
        return one
    span_jacobian = _jacobian(mapping, s, spanned, k * _SPAN, scale)
    if span_jacobian is None:
        return one
    moduli = np.sort(np.abs(np.linalg.eigvals(span_jacobian)))[::-1] ** (1.0 / _SPAN)
    magnitude = np.abs(one)
    phases = np.divide(one, magnitude, out=np.ones_like(one), where=magnitude > 0.0)
    return (moduli * phases).astype(np.complex128)


def _jacobian(
    mapping: _Map,
    s: npt.NDArray[np.float64],
    ps: npt.NDArray[np.float64],
    k: int,
    scale: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64] | None:
    """DP_k at s by forward differences, each component moved by 1e-6 of its scale."""
    n = len(s)
    jacobian = np.empty((n, n))
    for j in range(n):
        delta = 1e-6 * scale[j]
        moved = s.copy()
        moved[j] += delta
        p_moved, _ = mapping.apply(moved, k)
        if not np.all(np.isfinite(p_moved)):
            return None
        jacobian[:, j] = (p_moved - ps) / delta
    return jacobian


def _shortest_period(mapping: _Map, s: npt.NDArray[np.float64], k: int, tolerance: float) -> int:
    """The least divisor d of k whose map returns s to within 100 × tolerance."""
    assert mapping.template is not None
    scale = np.asarray([_SCALES[name] for name in mapping.layout(mapping.template)])
    for d in range(1, k):
        if k % d:
            continue
        pd, out = mapping.apply(s, d)
        returned = out is not None and bool(np.all(np.isfinite(pd)))
        if returned and float(np.max(np.abs(pd - s) / scale)) < 100.0 * tolerance:
            return d
    return k


def _candidate_periods(sections: Sections, max_period: int, tries: int = 3) -> list[int]:
    """The periods worth a Newton search, best first: those whose return gap at the last
    crossing is within a factor of 3 of the least (the slow mode's drift is in every gap), the
    shortest of them first; then the next best, up to `tries` in all."""
    last = len(sections.vectors) - 1
    gaps = []
    for k in range(1, max_period + 1):
        same = _airborne(sections.modes[last]) == _airborne(sections.modes[last - k])
        gap = float(
            np.max(np.abs(sections.vectors[last] - sections.vectors[last - k]) / sections.scale)
        )
        gaps.append((gap if same else math.inf, k))
    least = min(g for g, _ in gaps)
    near = sorted(k for g, k in gaps if g <= 3.0 * least)
    rest = [k for _, k in sorted(gaps) if k not in near]
    return (near + rest)[:tries]


def _airborne(modes: Sequence[int]) -> list[bool]:
    return [code == _AIR for code in modes]


def _quietest_phase(columns: Mapping[str, Any]) -> float:
    """The rotor angle (mod 2π) in the middle of the longest stretch with the fewest tips on
    the ground, over the warm-up's last half."""
    t = np.asarray(columns["t_s"])
    late = t >= t[-1] / 2
    psi = (np.asarray(columns["theta_rad"]) + np.asarray(columns["motor_angle_rad"]))[late]
    contacts = np.asarray(columns["contacts"])[late]
    bins = 72
    phase = np.floor((psi % _REVOLUTION) / _REVOLUTION * bins).astype(int) % bins
    worst = np.zeros(bins)
    np.maximum.at(worst, phase, contacts)
    quiet = worst == worst.min()
    # the longest circular run of quiet bins
    best, best_start, run, run_start = 0, 0, 0, 0
    for i in range(2 * bins):
        if quiet[i % bins]:
            if run == 0:
                run_start = i
            run += 1
            if run > best:
                best, best_start = min(run, bins), run_start
        else:
            run = 0
    middle = (best_start + best / 2) % bins
    return middle / bins * _REVOLUTION


def _duty(params: Params) -> float:
    duty = params.motor.duty
    return float(duty) if isinstance(duty, (int, float)) else math.nan


def check_periodic(params: Params) -> None:
    from .terrain import is_flat

    if not is_flat(params):
        raise ConfigError(
            "a steady gait needs flat ground: on terrain the motion is not periodic; use a long "
            'run (`ciliahop simulate`; in a design spec mode = "transient" with duration_s) or '
            "a Monte Carlo over the terrain's seed",
            key="terrain",
        )
    if not isinstance(params.motor.duty, (int, float)):
        raise ConfigError(
            "`motor.duty` is a schedule: a steady gait needs a constant drive; give a number, or "
            'use a long run (`ciliahop simulate`; in a design spec mode = "transient")',
            key="motor.duty",
        )
    if params.motor.supply_voltage_v * float(params.motor.duty) == 0.0:
        raise ConfigError(
            "the motor is off (`motor.supply_voltage_v` × `motor.duty` = 0): the robot rests, "
            "there is no gait to find",
            key="motor.duty",
        )


@dataclass
class Branch:
    """Gaits along one parameter (`continue_gait`): one row per point, and what was detected.

    Attributes:
        key: the config key followed.
        rows: per point, the key's value and its gait's figures (`Gait.as_dict`), with the
            smallest real part and the largest modulus of the multipliers.
        notes: the folds and period doublings detected between points, in words.
        gaits: the `Gait` of each point.
    """

    key: str
    rows: list[dict[str, Any]]
    notes: list[str]
    gaits: list[Gait] = field(repr=False)

    def as_dict(self) -> dict[str, Any]:
        """The branch as plain data: the key, one row per point, the notes."""
        return {"key": self.key, "rows": self.rows, "notes": self.notes}

    def frame(self) -> Any:
        """The rows as a pandas DataFrame, one row per point along the key."""
        import pandas as pd

        return pd.DataFrame(
            [{k: v for k, v in row.items() if k not in ("multipliers",)} for row in self.rows]
        )

    def write(self, path: str | os.PathLike[str]) -> Path:
        """The table as CSV or Parquet (by the extension), written atomically."""
        from ._io import atomic_path

        target = Path(path)
        frame = self.frame()
        frame["multiplier_moduli"] = frame["multiplier_moduli"].map(
            lambda m: " ".join(f"{x:.9g}" for x in m)
        )
        with atomic_path(target) as tmp:
            if target.suffix == ".parquet":
                frame.to_parquet(tmp, index=False)
            else:
                frame.to_csv(tmp, index=False)
        return target

    def plot(self, path: str | os.PathLike[str]) -> Path:
        """The bifurcation diagram: steady speed (mm/s) against the key, stable solid,
        unstable dashed, each point's period written beside it."""
        fig = new_figure(7.0, 4.2, dpi=120)
        ax = fig.add_subplot()
        x = np.asarray([row[self.key] for row in self.rows], dtype=float)
        v = np.asarray([row["steady_speed_m_s"] for row in self.rows], dtype=float) * 1e3
        stable = np.asarray([row["stable"] for row in self.rows], dtype=bool)
        for i in range(len(x) - 1):
            style = "-" if stable[i] and stable[i + 1] else "--"
            ax.plot(x[i : i + 2], v[i : i + 2], style, color="C0")
        ax.plot(x[stable], v[stable], "o", color="C0", label="stable")
        ax.plot(x[~stable], v[~stable], "o", mfc="white", color="C0", label="unstable")
        for xi, vi, row in zip(x, v, self.rows, strict=True):
            if row["found"]:
                ax.annotate(
                    f"k={row['period_revs']}",
                    (xi, vi),
                    textcoords="offset points",
                    xytext=(0, 6),
                    ha="center",
                    fontsize=7,
                )
        ax.set(xlabel=self.key, ylabel="steady speed (mm/s)", title="steady gaits")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return save_png(fig, path)

    def table(self) -> Any:
        """The rows as a rich table, as the CLI prints them."""
        from rich.table import Table

        table = Table(title=f"steady gaits along {self.key}")
        for name in (self.key, "period", "speed (mm/s)", "stable", "max |λ|", "min Re λ"):
            table.add_column(name, justify="right")
        for row in self.rows:
            table.add_row(
                f"{row[self.key]:.6g}",
                str(row["period_revs"]) if row["found"] else "none",
                f"{row['steady_speed_m_s'] * 1e3:.5g}",
                "yes" if row["stable"] else "no",
                f"{row['max_multiplier_modulus']:.6f}",
                f"{row['min_multiplier_real']:.6f}",
            )
        return table


def continue_gait(
    key: str,
    start: float,
    stop: float,
    *,
    steps: int = 17,
    preset: str | None = DEFAULT_PRESET,
    config: Any = None,
    overrides: Mapping[str, Any] | None = None,
    max_period: int = 16,
    warmup_s: float = 1.0,
    section_deg: float | None = None,
    tolerance: float = 1e-9,
) -> Branch:
    """Follow the steady gait along `key` from `start` to `stop` (natural continuation: each
    point's Newton starts from the last point's orbit). A real multiplier through −1 between
    two points is a period doubling: the branch goes on at twice the period, started from the
    orbit pushed along that multiplier's eigenvector; det(I − DP) changing sign is a fold.

    Raises:
        ConfigError: when `key` is not a numeric key, or the robot has no periodic gait to
            find (as `steady_gait`).
    """
    base = load_params(preset, config, overrides)
    value = base.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(
            f"`--continue` key `{key}` = {value!r}: continuation follows a numeric key "
            "(for example motor.supply_voltage_v=1:5)",
            key=key,
        )
    values = np.linspace(start, stop, steps)
    rows: list[dict[str, Any]] = []
    notes: list[str] = []
    gaits: list[Gait] = []
    previous: Gait | None = None
    period: int | None = None
    for v in values:
        point = load_params(None, base, {key: float(v)})
        options: dict[str, Any] = {
            "max_period": max_period,
            "warmup_s": warmup_s,
            "section_deg": section_deg,
            "tolerance": tolerance,
        }
        gait = None
        if previous is not None and previous.found and period is not None:
            gait = steady_gait(
                preset=None, config=point, guess=previous, periods=[period], **options
            )
            if not gait.found:
                gait = None
        if gait is None:
            gait = steady_gait(preset=None, config=point, **options)
        if previous is not None and previous.found and gait.found:
            notes.extend(_detected(key, values[len(gaits) - 1], v, previous, gait))
            if _through_minus_one(previous, gait) and gait.period_revs == previous.period_revs:
                doubled = steady_gait(
                    preset=None, config=point, periods=[2 * gait.period_revs], **options
                )
                if doubled.found:
                    gait = doubled
        gaits.append(gait)
        rows.append(_row(key, float(v), gait))
        previous, period = gait, gait.period_revs if gait.found else None
    return Branch(key, rows, notes, gaits)


def _row(key: str, value: float, gait: Gait) -> dict[str, Any]:
    row = {key: value, **gait.as_dict()}
    m = gait.multipliers
    row["max_multiplier_modulus"] = float(np.max(np.abs(m))) if len(m) else math.nan
    real = m[np.abs(m.imag) < 1e-9].real if len(m) else np.zeros(0)
    row["min_multiplier_real"] = float(np.min(real)) if len(real) else math.nan
    row.pop("multipliers")
    return row


def _through_minus_one(a: Gait, b: Gait) -> bool:
    def lowest(g: Gait) -> float:
        real = g.multipliers[np.abs(g.multipliers.imag) < 1e-9].real
        return float(np.min(real)) if len(real) else math.inf

    return lowest(a) > -1.0 >= lowest(b)


def _detected(key: str, a: float, b: float, before: Gait, after: Gait) -> list[str]:
    notes = []
    if _through_minus_one(before, after):
        notes.append(
            f"period doubling between {key} = {a:.6g} and {b:.6g}: a multiplier crossed −1"
        )

    def fold_sign(g: Gait) -> float:
        return float(np.prod(1.0 - g.multipliers).real)

    if before.period_revs == after.period_revs and fold_sign(before) * fold_sign(after) < 0:
        notes.append(f"fold between {key} = {a:.6g} and {b:.6g}: det(I − DP) changed sign")
    return notes


@dataclass
class Sections:
    """Successive crossings of a Poincaré section (`poincare_sections`).

    Attributes:
        vectors: one section state per crossing (Z, θ, Ẋ, Ż, θ̇, ω, then per cilium its bend
            in the air or its anchor − X on the ground).
        times_s: the crossings' times (s); x_m: X_G there (m).
        modes: the cilia's mode codes at each crossing.
        scale: each component's typical size, the yardstick of `period`.
        raw_states: the hybrid states at the crossings (the core's dicts).
    """

    vectors: npt.NDArray[np.float64]
    times_s: npt.NDArray[np.float64]
    x_m: npt.NDArray[np.float64]
    modes: list[list[int]]
    scale: npt.NDArray[np.float64]
    raw_states: list[dict[str, Any]] = field(repr=False, default_factory=list)

    def period(self, *, max_period: int = 16, tolerance: float = 1e-6) -> int:
        """The smallest k ≤ max_period with s_{n+k} = s_n at the last crossing (every
        component within tolerance × its scale) and the same modes; 0 when none repeats."""
        last = len(self.vectors) - 1
        for k in range(1, max_period + 1):
            if last - k < 0:
                break
            same_modes = self.modes[last] == self.modes[last - k]
            gap = np.abs(self.vectors[last] - self.vectors[last - k]) / self.scale
            if same_modes and np.all(gap <= tolerance):
                return k
        return 0

    def speed_m_s(self, period: int) -> float:
        """ΔX / Δt over the last `period` crossings."""
        return float(
            (self.x_m[-1] - self.x_m[-1 - period]) / (self.times_s[-1] - self.times_s[-1 - period])
        )


def poincare_sections(
    state: HybridState | Mapping[str, Any],
    count: int,
    *,
    section_deg: float,
    preset: str | None = DEFAULT_PRESET,
    config: Any = None,
    overrides: Mapping[str, Any] | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-14,
) -> Sections:
    """The first `count` crossings of ψ ≡ ψ₀ (mod 2π) of a run from `state`, each located as
    an event: sampled output aliases (the eccentric swings Ẋ by about ±2.3 mm/s within a
    revolution), the section itself does not."""
    params = load_params(preset, config, overrides)
    tight = load_params(None, params, {"solver.rtol": rtol, "solver.atol": atol})
    direction = 1.0 if params.motor.supply_voltage_v * _duty(params) > 0 else -1.0
    mapping = _Map(tight, math.radians(section_deg) % _REVOLUTION, direction, 1.0)
    raw = dict(state.raw) if isinstance(state, HybridState) else dict(state)
    target = mapping.next_crossing_rad(raw)
    vectors, times, xs, modes, states = [], [], [], [], []
    for _ in range(count):
        raw = mapping.reach(raw, target)["final_state"]
        vectors.append(mapping.vector(raw))
        times.append(float(raw["t_s"]))
        xs.append(float(raw["y"][_X]))
        modes.append(list(raw["modes"]))
        states.append(raw)
        target += direction * _REVOLUTION
    mapping.template = raw
    scale = np.asarray([_SCALES[name] for name in mapping.layout(raw)])
    return Sections(np.asarray(vectors), np.asarray(times), np.asarray(xs), modes, scale, states)
