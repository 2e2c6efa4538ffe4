"""X(t) of the paper's robot under both contact laws, motor off and at 3 V (docs figure).

Run: python docs/figures/laws.py [OUT.png]
"""

import sys

import ciliahop
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DURATION_S = 60.0


def main(out: str = "docs/figures/laws.png") -> None:
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    styles = {"table1": ("anchored (table1)", "C0"), "paper": ("printed (paper)", "C3")}
    for preset, (label, color) in styles.items():
        for duty, dash in [(1.0, "-"), (0.0, "--")]:
            r = ciliahop.simulate(
                DURATION_S, preset=preset, overrides={"motor.duty": duty}, rate_hz=20.0
            )
            created = r.summary["energy_created_j"]
            ax.plot(
                r["t_s"],
                (r["x_m"] - r["x_m"][0]) * 1e3,
                dash,
                color=color,
                label=f"{label}, {'3 V' if duty else 'motor off'} (created {created:.1e} J)",
            )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("X − X(0) (mm)")
    ax.set_title("Table I robot: the printed law creeps with the motor off")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
