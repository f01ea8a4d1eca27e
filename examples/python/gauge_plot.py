#!/usr/bin/env python3
"""Runs the built-in flood (or another scene with gauges) through the rivulet module and
plots its gauges' depth over time with matplotlib.

    PYTHONPATH=build/release/python python3 examples/python/gauge_plot.py --steps 3000 --out out/py_flood
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

import rivulet  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="flood")
    ap.add_argument("--steps", type=int, default=-1, help="steps to run (default: the scene's duration)")
    ap.add_argument("--out", default="out/py_flood")
    ap.add_argument("--png", default=None, help="the chart (default OUT/gauge_depth.png)")
    a = ap.parse_args()

    sim = rivulet.Simulation.load(a.scene)
    summary = sim.run(a.out, steps=a.steps)
    print(f"{a.scene}: {summary['steps']} steps, {summary['sim_time_s']:.1f} s simulated in {summary['wall_s']:.1f} s")
    for p in summary.get("flood", {}).get("places", []):
        when = f"first wet at {p['first_arrival_s']:.1f} s" if p["reached"] else "stayed dry"
        print(f"  {p['name']}: {when}, {p['max_depth_m']:.2f} m deep at most")

    with open(os.path.join(a.out, "flood", "gauges.csv")) as f:
        rows = list(csv.reader(f))
    head, data = rows[0], [[float(v) for v in r] for r in rows[1:]]
    t = [r[0] for r in data]
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    for c, name in enumerate(head):
        if name.endswith("_depth_m"):
            ax.plot(t, [r[c] for r in data], label=name[: -len("_depth_m")].replace("_", " "), linewidth=2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("depth (m)")
    ax.set_title(f"{a.scene}: depth at the gauges (rivulet {rivulet.__version__})")
    ax.grid(alpha=0.3)
    ax.legend()
    png = a.png or os.path.join(a.out, "gauge_depth.png")
    fig.tight_layout()
    fig.savefig(png)
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
