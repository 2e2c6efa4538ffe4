"""Does reversing the motor reverse the robot? X(t) at duty +1 and −1 (the sign the motor's
direction) for the paper's equations as printed (preset "paper": eqs. 8 and 11, the printed
contact law) and for the default robot (preset "table1": the coupled drive, the anchored law),
20 s each on the test bed; prints the table of docs/control.md (docs figure).

Run: python docs/figures/motor_reversal.py [OUT.png]
"""

import sys

import ciliahop
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DURATION_S = 20.0
RATE_HZ = 50.0
SPEED_FROM_S = 10.0  # the mean speed over the run's second half
PRESETS = {
    "paper": "eqs. 8 and 11 as printed (preset paper)",
    "table1": "the default robot (preset table1)",
}
DUTIES = {1.0: "C0", -1.0: "C3"}


def main(out: str = "docs/figures/motor_reversal.png") -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=False)
    print(
        "| robot | duty | rotor ω 10–20 s (rad/s) | X(20 s) − X(0) (mm) | "
        "mean speed 10–20 s (mm/s) | energy drawn (J) |"
    )
    print("|---|---|---|---|---|---|")
    for ax, (preset, title) in zip(axes, PRESETS.items(), strict=True):
        for duty, color in DUTIES.items():
            # the sign of a controller's duty is the motor's direction (motor.duty is ≥ 0)
            run = ciliahop.simulate(
                DURATION_S, preset=preset, rate_hz=RATE_HZ, controller=lambda _t, _o, d=duty: d
            )
            t, x = run["t_s"], run["x_m"]
            half = round(SPEED_FROM_S * RATE_HZ)
            speed = (x[-1] - x[half]) / (t[-1] - t[half])
            moved = x[-1] - x[0]
            omega = run["motor_speed_rad_s"][half:].mean()
            print(
                f"| {preset} | {duty:+g} | {omega:+.0f} | {moved * 1e3:+.2f} | "
                f"{speed * 1e3:+.3f} | "
                f"{run.summary['energy_drawn_j']:.3g} |"
            )
            ax.plot(
                t,
                (x - x[0]) * 1e3,
                color=color,
                label=f"duty {duty:+g}: {speed * 1e3:+.2f} mm/s over 10–20 s",
            )
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set(xlabel="t (s)", ylabel="X − X(0) (mm)", title=title)
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
    fig.suptitle("Reversing the motor (Table I, 3 V, test bed)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
