"""Draw a walk of the default scenario with matplotlib: hip height and
stance-toe position over time, and the foothold costs per step.

    pip install . matplotlib
    python examples/python/walk_plot.py [out.png]

matplotlib is optional: without it the script says so and exits 0.
"""

import sys

import numpy as np

import stepwise


def main() -> int:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: skipping the plot (pip install matplotlib)")
        return 0
    out = sys.argv[1] if len(sys.argv) > 1 else "walk.png"
    res = stepwise.walk(stepwise.Scenario.default())
    tr, st = res.trajectory, res.steps
    params = stepwise.CompassGait().params  # the default scenario's model: Drake's, 3°
    slope, l = params["slope"], params["l"]
    # World coordinates: the stance toe at ramp distance s, the hip l up the stance leg.
    toe_x, toe_y = tr["foothold_m"] * np.cos(slope), -tr["foothold_m"] * np.sin(slope)
    hip_x, hip_y = toe_x + l * np.sin(tr["theta_st_rad"]), toe_y + l * np.cos(tr["theta_st_rad"])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6))
    ax1.plot(hip_x, hip_y - toe_y, label="hip height above the stance toe [m]")
    ax1.set_xlabel("hip x [m]")
    ax1.legend()
    ax2.bar(st["step"], st["foothold_cost"])
    ax2.set_xlabel("step")
    ax2.set_ylabel("foothold cost")
    run = res.summary["runs"][0]
    fig.suptitle(f"{res.summary['scenario']}: {run['steps_walked']} steps, {run['outcome']}")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
