"""What the coupled eccentric drive changes, measured on the default robot (preset table1,
Table I at 3 V on flat ground) against the printed drive (eqs. 8 and 11,
`motor.eccentric = "centrifugal"`).

    python benchmarks/coupled_drive_figures.py [--duration 120] [--window 100:120] [--json]

One run of --duration seconds per drive (about 10 s of wall time each at the default
tolerances), plus 0.5 s of free flight (gravity 0, `body.z0_m = 1.0`, from rest) per drive.
Prints, for each drive:

- X(t) − X(0) at a few instants over the first 30 s and at 60 and 120 s, the lowest
  X − X(0) with its time (a negative value is the backward start of eq. 8's spin-up kick) and
  the highest Z − Z(0) over the first second;
- the mean speed over 0–30 s, 0–60 s and over the window (default 100–120 s);
- over the window: the energy drawn from the supply per metre travelled (a battery figure), the
  motor's mean speed (ΔΩ / window, against the no-load V / K_E) and its mean current
  (energy drawn / (V · window), against 0 at no load);
- in free flight, 0.5 s after a 3 V start from rest: the velocity of the carrier (X_G, Z_G)
  and of the system's centre of mass (`com_x_m`, `com_z_m`), each by a straight-line fit over
  0.25–0.5 s, and the momentum (M + m) v_com the drive created from nothing.

This is benchmark data (figures for docs/model.md), not a test.
"""

from __future__ import annotations

import argparse
import json
import time

import ciliahop
import numpy as np

DRIVES = ("coupled", "centrifugal")
INSTANTS_S = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0)
FREE_FLIGHT_S = 0.5
FREE_FLIGHT_FIT_S = (0.25, 0.5)


def _at(t: np.ndarray, y: np.ndarray, t_s: float) -> float:
    return float(np.interp(t_s, t, y))


def _slope(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    keep = (t >= lo - 1e-12) & (t <= hi + 1e-12)
    return float(np.polyfit(t[keep], y[keep], 1)[0])


def ground_figures(drive: str, duration_s: float, window: tuple[float, float]) -> dict:
    started = time.perf_counter()
    run = ciliahop.simulate(duration_s, overrides={"motor.eccentric": drive}, rate_hz=100.0)
    wall_s = time.perf_counter() - started
    t = np.asarray(run["t_s"])
    x = np.asarray(run["x_m"]) - run["x_m"][0]
    z = np.asarray(run["z_m"]) - run["z_m"][0]
    first = t <= 30.0 + 1e-12
    k_min = int(np.argmin(x[first]))
    first_second = t <= 1.0 + 1e-12
    lo, hi = window
    span = hi - lo
    params = run.params
    volts = float(params.get("motor.supply_voltage_v")) * float(params.get("motor.duty"))
    k_e = float(params.get("motor.back_emf_v_s_rad"))
    drawn = _at(t, np.asarray(run["energy_drawn_j"]), hi) - _at(
        t, np.asarray(run["energy_drawn_j"]), lo
    )
    travelled = _at(t, x, hi) - _at(t, x, lo)
    turned = _at(t, np.asarray(run["motor_angle_rad"]), hi) - _at(
        t, np.asarray(run["motor_angle_rad"]), lo
    )
    return {
        "drive": drive,
        "wall_s": wall_s,
        "x_mm": {f"{s:g}": 1e3 * _at(t, x, s) for s in INSTANTS_S if s <= duration_s},
        "min_x_mm_first_30s": 1e3 * float(x[first][k_min]),
        "min_x_at_s": float(t[first][k_min]),
        "max_z_rise_mm_first_1s": 1e3 * float(np.max(z[first_second])),
        "mean_speed_mm_s": {
            "0-30": 1e3 * _at(t, x, 30.0) / 30.0,
            "0-60": 1e3 * _at(t, x, 60.0) / 60.0,
            f"{lo:g}-{hi:g}": 1e3 * travelled / span,
        },
        "window_s": [lo, hi],
        "energy_drawn_window_j": drawn,
        "energy_per_metre_window_j_m": drawn / travelled,
        "mean_motor_speed_window_rad_s": turned / span,
        "no_load_speed_rad_s": volts / k_e,
        "mean_current_window_a": drawn / (volts * span),
        "energy_created_j": float(run.summary["energy_created_j"]),
    }


def free_flight_figures(drive: str) -> dict:
    overrides = {
        "motor.eccentric": drive,
        "environment.gravity_m_s2": 0.0,
        "body.z0_m": 1.0,
    }
    run = ciliahop.simulate(FREE_FLIGHT_S, overrides=overrides, rate_hz=20000.0)
    t = np.asarray(run["t_s"])
    lo, hi = FREE_FLIGHT_FIT_S
    v = {name: _slope(t, np.asarray(run[name]), lo, hi) for name in ("x_m", "z_m")}
    v_com = {name: _slope(t, np.asarray(run[name]), lo, hi) for name in ("com_x_m", "com_z_m")}
    params = run.params
    total_mass = float(params.get("body.mass_kg")) + float(params.get("motor.eccentric_mass_kg"))
    return {
        "carrier_velocity_mm_s": [1e3 * v["x_m"], 1e3 * v["z_m"]],
        "com_velocity_mm_s": [1e3 * v_com["com_x_m"], 1e3 * v_com["com_z_m"]],
        "momentum_kg_m_s": total_mass * float(np.hypot(v_com["com_x_m"], v_com["com_z_m"])),
    }


def _print(rows: list[dict]) -> None:
    width = 14

    def line(label: str, values: list[str]) -> None:
        print(f"{label:46s}" + "".join(f"{v:>{width}s}" for v in values))

    line("", [r["drive"] for r in rows])
    for s in (s for s in INSTANTS_S if f"{s:g}" in rows[0]["x_mm"]):
        line(f"X(t) - X(0) at t = {s:g} s (mm)", [f"{r['x_mm'][f'{s:g}']:.4f}" for r in rows])
    line("lowest X - X(0) over 0-30 s (mm)", [f"{r['min_x_mm_first_30s']:.4f}" for r in rows])
    line("  reached at t (s)", [f"{r['min_x_at_s']:.3f}" for r in rows])
    line("highest Z - Z(0) over 0-1 s (mm)", [f"{r['max_z_rise_mm_first_1s']:.4f}" for r in rows])
    for key in rows[0]["mean_speed_mm_s"]:
        line(f"mean speed over {key} s (mm/s)", [f"{r['mean_speed_mm_s'][key]:.4f}" for r in rows])
    lo, hi = rows[0]["window_s"]
    tag = f"over {lo:g}-{hi:g} s"
    line(f"energy drawn {tag} (J)", [f"{r['energy_drawn_window_j']:.4e}" for r in rows])
    line(f"energy per metre {tag} (J/m)", [f"{r['energy_per_metre_window_j_m']:.4g}" for r in rows])
    line(
        f"motor mean speed {tag} (rad/s)",
        [f"{r['mean_motor_speed_window_rad_s']:.6f}" for r in rows],
    )
    line("  no load, V / K_E (rad/s)", [f"{r['no_load_speed_rad_s']:.6f}" for r in rows])
    line(
        "  below no load (rad/s)",
        [f"{r['no_load_speed_rad_s'] - r['mean_motor_speed_window_rad_s']:.3e}" for r in rows],
    )
    line(
        f"motor mean current {tag} (uA)",
        [f"{1e6 * r['mean_current_window_a']:.4g}" for r in rows],
    )
    line("  no load (uA)", ["0" for r in rows])
    line("energy created over the run (J)", [f"{r['energy_created_j']:.2e}" for r in rows])
    for name, key in (("carrier", "carrier_velocity_mm_s"), ("system COM", "com_velocity_mm_s")):
        for axis, k in (("x", 0), ("z", 1)):
            line(
                f"free flight 0.5 s: {name} v_{axis} (mm/s)",
                [f"{r['free_flight'][key][k]:+.3e}" for r in rows],
            )
    line(
        "free flight: momentum created (kg m/s)",
        [f"{r['free_flight']['momentum_kg_m_s']:.2e}" for r in rows],
    )
    line("wall time of the ground run (s)", [f"{r['wall_s']:.1f}" for r in rows])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=120.0, help="ground run (s)")
    parser.add_argument("--window", default="100:120", help="LO:HI, the late window (s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    lo, hi = (float(v) for v in args.window.split(":"))
    if not (args.duration >= 60.0 and 0.0 <= lo < hi <= args.duration):
        parser.error("need --duration >= 60 and 0 <= LO < HI <= duration")
    rows = []
    for drive in DRIVES:
        row = ground_figures(drive, args.duration, (lo, hi))
        row["free_flight"] = free_flight_figures(drive)
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        _print(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
