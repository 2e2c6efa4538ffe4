"""On a small body, keep the peak speed under a fraction of the escape speed: the default robot
on Dimorphos (`environment.site = "dimorphos"`, g = 5.0e-5 m/s², v_esc = 8.7 cm/s). A sweep of
the duty gives the peak speed's ratio to v_esc; the largest duty under the bound becomes the
duty limit, of the feed-forward drive and of the speed controller (`control.duty_max`), and
X(t) shows what each does. Prints the tables of docs/control.md (docs figure).

Run: python docs/figures/escape_speed.py [OUT.png]
"""

import sys

import ciliahop
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

SITE = {"environment.site": "dimorphos"}
FRACTION = 0.01  # the bound: the peak speed under 1 % of the escape speed
SWEEP_S = 20.0
RUN_S = 60.0
DUTIES = np.round(np.arange(0.1, 1.01, 0.1), 2)


def main(out: str = "docs/figures/escape_speed.png") -> None:
    sweep = ciliahop.simulate_batch(
        [{**SITE, "motor.duty": float(d)} for d in DUTIES], SWEEP_S, keep_samples=False
    )
    ratios = np.array([r.summary["escape_speed_ratio"] for r in sweep])
    print(f"| duty | peak speed / v_esc over {SWEEP_S:g} s | mean speed (mm/s) |")
    print("|---|---|---|")
    for d, r in zip(DUTIES, sweep, strict=True):
        print(
            f"| {d:.1f} | {r.summary['escape_speed_ratio']:.4f} | "
            f"{r.summary['mean_velocity_m_s'] * 1e3:+.4f} |"
        )
    limit = float(DUTIES[ratios < FRACTION].max())
    print(f"duty limit: {limit:g}")
    runs = {
        "duty 1 (Table I)": {"motor.duty": 1.0},
        f"duty {limit:g} (the limit)": {"motor.duty": limit},
        f"speed PI to 1 mm/s, duty_max {limit:g}": {
            "control.kind": "speed",
            "control.duty_max": limit,
        },
    }
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.2))
    left.plot(DUTIES, ratios * 100, "o-", color="C0")
    left.axhline(FRACTION * 100, color="C3", lw=1, label=f"the bound: {FRACTION:.0%} of v_esc")
    left.axvline(limit, color="0.5", lw=0.8, ls="--", label=f"duty limit {limit:g}")
    left.set(
        xlabel="duty",
        ylabel="peak speed / v_esc (%)",
        title=f"Dimorphos: the peak speed over {SWEEP_S:g} s",
    )
    left.legend(fontsize=8)
    print(f"| drive ({RUN_S:g} s) | peak speed (mm/s) | peak / v_esc | X(60 s) − X(0) (mm) |")
    print("|---|---|---|---|")
    for (label, overrides), color in zip(runs.items(), ("C3", "C0", "C2"), strict=True):
        run = ciliahop.simulate(RUN_S, overrides={**SITE, **overrides}, rate_hz=20.0)
        moved = run["x_m"] - run["x_m"][0]
        print(
            f"| {label} | {run.summary['max_speed_m_s'] * 1e3:.3f} | "
            f"{run.summary['escape_speed_ratio']:.4f} | {moved[-1] * 1e3:+.2f} |"
        )
        right.plot(
            run["t_s"],
            moved * 1e3,
            color=color,
            label=f"{label}: peak {run.summary['escape_speed_ratio']:.2%} of v_esc",
        )
    right.set(xlabel="t (s)", ylabel="X − X(0) (mm)", title=f"{RUN_S:g} s on Dimorphos")
    right.legend(fontsize=8)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
