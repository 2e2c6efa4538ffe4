"""Wall time of ciliahop against the independent SciPy references on the Table I robot.

    python benchmarks/bench_vs_scipy.py [--law printed|anchored] [--duration 30]
                                        [--scipy-duration D] [--rtol R] [--atol A]
                                        [--method dop853 segmented]

`--law printed` (preset paper, tests/reference_model.py; rtol 1e-8, atol 1e-11 unless given)
or `--law anchored` (preset table1, tests/reference_anchored.py; rtol 1e-10, atol 1e-13). The
core runs `--duration` seconds; the reference (SciPy DOP853 with a NumPy right-hand side, the
same equations and events) runs `--scipy-duration` seconds (default: the same) on the core's
resolved parameters, and its time is scaled linearly to `--duration` when shorter. Under the
printed law a second SciPy run evaluates the cilia as NumPy arrays (`VectorisedRobot`), and
both ratios are printed. The core runs under the preset's `solver.method` (table1: segmented,
paper: dop853) unless `--method` names others; with several it runs under each (alternated,
best of five each) and every ratio is printed.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

import reference_anchored
import reference_model

LAWS = {
    # law: (preset, reference module, its simulate, default rtol, atol)
    "printed": ("paper", reference_model, reference_model.simulate_reference, 1e-8, 1e-11),
    "anchored": (
        "table1",
        reference_anchored,
        reference_anchored.simulate_anchored_reference,
        1e-10,
        1e-13,
    ),
}


class VectorisedRobot(reference_model._Robot):
    """The reference with its cilia terms (eqs. 4-7 and the stick group's sums) as NumPy array
    operations over the cilia in contact, through the reference's own `tip` and
    `cilium_force`, in place of its loop over cilia."""

    def __init__(self, params):
        super().__init__(params)
        for name in ("h", "phi", "rx", "rz", "kh", "ch", "kphi", "cphi", "mu_plus", "mu_minus"):
            setattr(self, name, np.asarray(getattr(self, name)))

    def cilia_terms(self, y, modes, Ax, Az, Ath, dissipated):
        rm = reference_model
        modes = np.asarray(modes)
        on = np.flatnonzero((modes != rm.AIR) & (modes != rm.UNLOADED))
        if on.size == 0:
            return Ax, Az, Ath, dissipated, 0.0, 0.0, 0.0
        mode = modes[on]
        th, thd = y[rm.ITH], y[rm.IW_BODY]
        a, b, pz, vpx, vpz = self.tip(on, y[rm.IX], y[rm.IZ], th, y[rm.IVX], y[rm.IVZ], thd, np)
        Fx, Fz, h_s_dot, phi_s_dot = self.cilium_force(on, th, thd, pz, vpz, np)
        # Eq. 7 by mode; the stuck cilia's friction is the group's ρ F_iz, added by the caller.
        mu_plus, mu_minus = self.mu_plus[on], self.mu_minus[on]
        f = np.zeros_like(Fz)
        f = np.where(mode == rm.SLIP_FWD, -mu_plus * Fz, f)
        f = np.where(mode == rm.SLIP_BWD, mu_minus * Fz, f)
        if np.any(mode == rm.SMOOTH):
            mu = np.where(vpx >= 0.0, mu_plus, mu_minus)
            f = np.where(mode == rm.SMOOTH, -np.tanh(vpx / self.vs) * mu * Fz, f)
        stick = mode == rm.STICK
        Ax += float(np.sum(Fx + f))
        Az += float(np.sum(Fz))
        Ath += float(np.sum(a * Fz - b * (Fx + f)))
        dissipated += float(np.sum(self.ch[on] * h_s_dot**2 + self.cphi[on] * phi_s_dot**2))
        dissipated += float(np.sum(np.abs(f * vpx)[~stick]))
        W, Wa, Wb = (float(np.sum(v[stick])) for v in (Fz, Fz * a, Fz * b))
        return Ax, Az, Ath, dissipated, W, Wa, Wb


def _column(result, name):
    return np.asarray(result[name])


def _value_at(t_s, values, t):
    """The sample at time t (the recorder samples at k / rate_hz)."""
    k = int(np.argmin(np.abs(t_s - t)))
    if abs(t_s[k] - t) > 1e-9 * max(1.0, t):
        raise ValueError(f"no sample at t = {t} s")
    return values[k]


def _param_differences(a, b, prefix=""):
    """Keys whose values differ between two nested parameter dicts."""
    out = []
    for key in sorted(set(a) | set(b)):
        name = f"{prefix}{key}"
        if key not in a or key not in b:
            out.append(name)
        elif isinstance(a[key], dict) and isinstance(b[key], dict):
            out += _param_differences(a[key], b[key], name + ".")
        elif a[key] != b[key] and not (
            isinstance(a[key], float)
            and isinstance(b[key], float)
            and math.isinf(a[key])
            and a[key] == b[key]
        ):
            out.append(name)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="simulated time (s)")
    parser.add_argument(
        "--scipy-duration",
        type=float,
        default=None,
        help="simulated time of the SciPy run (s), default: --duration",
    )
    parser.add_argument("--law", choices=sorted(LAWS), default="printed")
    parser.add_argument("--rtol", type=float, default=None)
    parser.add_argument("--atol", type=float, default=None)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument(
        "--method",
        nargs="+",
        default=None,
        help="the core's solver.method(s); default: the preset's",
    )
    args = parser.parse_args(argv)
    preset, reference, simulate_reference, rtol, atol = LAWS[args.law]
    args.rtol = rtol if args.rtol is None else args.rtol
    args.atol = atol if args.atol is None else args.atol
    T = args.duration
    T_ref = T if args.scipy_duration is None else min(args.scipy_duration, T)
    overrides = {"solver.rtol": args.rtol, "solver.atol": args.atol}

    print(
        f"{args.law} law (preset {preset}), rtol {args.rtol:g}, atol {args.atol:g}, "
        f"{args.rate_hz:g} Hz samples"
    )

    try:
        import ciliahop
    except ImportError as exc:
        ciliahop = None
        print(f"ciliahop: not importable ({exc}); running the SciPy reference only")

    params = reference.default_params()
    core = None
    cores: dict[str, tuple[float, object]] = {}
    if ciliahop is not None:
        if args.method is None:
            args.method = [ciliahop.load_params(preset).solver.method]
        ciliahop.simulate(0.01, preset=preset, overrides=overrides)  # warm-up
        # The best of a few runs: the core's run is short enough for scheduler noise to show.
        walls = dict.fromkeys(args.method, math.inf)
        for _ in range(5):
            for method in args.method:
                start = time.perf_counter()
                run = ciliahop.simulate(
                    T,
                    preset=preset,
                    overrides={**overrides, "solver.method": method},
                    rate_hz=args.rate_hz,
                )
                walls[method] = min(walls[method], time.perf_counter() - start)
                cores[method] = (walls[method], run)
        core = cores[args.method[0]][1]
        # The SciPy reference takes the tolerances, not the method: the first method's params.
        params = core.params.to_core_dict()
        differing = _param_differences(params, reference.default_params())
        if differing:
            print(
                f"  note: the preset differs from {reference.__name__}.default_params() in: "
                + ", ".join(differing)
            )

    # The reference as the tests use it, then (printed law) with its cilia vectorised.
    variants = [("SciPy ref ", None)]
    if args.law == "printed":
        variants.append(("vectorised", VectorisedRobot))
    runs = []
    for label, robot_class in variants:
        info = {}
        extra = {"method": "DOP853", "robot_class": robot_class} if args.law == "printed" else {}
        start = time.perf_counter()
        ref = simulate_reference(
            params, T_ref, rate_hz=args.rate_hz, rtol=args.rtol, atol=args.atol, info=info, **extra
        )
        runs.append((label, time.perf_counter() - start, info, ref))
    scaled = T_ref < T

    print()
    for method, (core_wall, run) in cores.items():
        stats = run.stats
        print(
            f"ciliahop  : {core_wall:10.3f} s wall for {T:g} s simulated "
            f"({1e3 * core_wall / T:.3f} ms per simulated s), {method}"
        )
        print(
            f"            steps {stats.get('steps')}, rhs evaluations "
            f"{stats.get('rhs_evaluations')} "
            f"({stats.get('rhs_evaluations', 0) / T:.0f} per simulated s)"
        )
    for label, ref_wall, info, _ in runs:
        print(
            f"{label}: {ref_wall:10.3f} s wall for {T_ref:g} s simulated "
            f"({1e3 * ref_wall / T_ref:.3f} ms per simulated s)"
        )
        print(
            f"            steps {info['steps']}, rhs evaluations {info['rhs_evaluations']} "
            f"({info['rhs_evaluations'] / T_ref:.0f} per simulated s), "
            f"mode changes {info.get('events')}"
        )
    if scaled:
        print(
            f"            SciPy times scaled linearly to {T:g} s (their runs covered {T_ref:g} s)"
        )
    for label, ref_wall, _, ref in runs:
        name = label.strip()
        for method, (core_wall, run) in cores.items():
            print(
                f"ratio     : {name} / ciliahop ({method}) = "
                f"{ref_wall * T / T_ref / core_wall:.1f}"
                + (" (with the scaled SciPy time)" if scaled else "")
            )
            x_core = _value_at(_column(run, "t_s"), _column(run, "x_m"), T_ref)
            x_ref = ref["x_m"][-1]
            print(
                f"final X at t = {T_ref:g} s: ciliahop ({method}) {x_core:.15g} m, "
                f"{name} {x_ref:.15g} m, difference {x_core - x_ref:.3e} m"
            )
        if not cores:
            print(f"final X at t = {T_ref:g} s: {name} {ref['x_m'][-1]:.15g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
