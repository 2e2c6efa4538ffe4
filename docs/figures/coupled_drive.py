"""X(t) of the default robot (Table I at 3 V, flat ground) under both eccentric drives: the
coupled drive (the default) and eqs. 8 and 11 as printed (`motor.eccentric = "centrifugal"`),
over 120 s, with the first 2 s beside (docs figure).

Run: python docs/figures/coupled_drive.py [OUT.png]
"""

import sys

import ciliahop
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DURATION_S = 120.0
START_S = 2.0
STYLES = {
    "coupled": ("coupled drive (default)", "C0"),
    "centrifugal": ("eqs. 8 and 11 (centrifugal)", "C3"),
}


def main(out: str = "docs/figures/coupled_drive.png") -> None:
    fig, (whole, start) = plt.subplots(
        1, 2, figsize=(10, 4.2), gridspec_kw={"width_ratios": [1.6, 1]}
    )
    for drive, (label, color) in STYLES.items():
        overrides = {"motor.eccentric": drive}
        # the samples are read off the dense output, so both runs are one trajectory
        long_run = ciliahop.simulate(DURATION_S, overrides=overrides, rate_hz=20.0)
        x0 = long_run["x_m"][0]
        speed = (long_run["x_m"][-1] - long_run["x_m"][-401]) / 20.0  # the last 20 s
        whole.plot(
            long_run["t_s"],
            (long_run["x_m"] - x0) * 1e3,
            color=color,
            label=f"{label}: {speed * 1e3:.2f} mm/s over 100–120 s",
        )
        short = ciliahop.simulate(START_S, overrides=overrides, rate_hz=2000.0)
        start.plot(short["t_s"], (short["x_m"] - x0) * 1e3, color=color, lw=0.8, label=label)
    whole.set(xlabel="t (s)", ylabel="X − X(0) (mm)", title="Table I at 3 V: 120 s")
    whole.legend(fontsize=8, loc="upper left")
    start.axhline(0.0, color="0.5", lw=0.6)
    start.set(
        xlabel="t (s)",
        ylabel="X − X(0) (mm)",
        title=f"the first {START_S:g} s: eq. 8's kick sends it back",
    )
    start.legend(fontsize=8, loc="upper left")
    for ax in (whole, start):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
