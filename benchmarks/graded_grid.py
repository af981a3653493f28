"""Graded against uniform grids in the reversed experiment: same force, fewer cells.

Run: python benchmarks/graded_grid.py [--m 10 --m 20] [--heads flat,hemisphere]
     [--gradings 1.05,1.1] [--velocity 335] [--threads 1] [--roundoff] [--name FILE.json]

For each grid m and head, the run on the paper's uniform grid (grading 1) and on graded grids
(square cells R/m for r <= d and to one diameter below the final depth, growing by the ratio
beyond). Reported per run: cells, cycles, wall time, peak and quasistationary force
(normalised), the plateau window and the reflection depth the rule found, and against the
uniform run the largest difference of the force history (interpolated to the uniform run's
times, up to the earlier of the two reflection times) relative to the uniform run's peak, cycle
by cycle and of the means over bins of 0.1 d.
Writes benchmarks/results/graded_grid.json.
"""

from __future__ import annotations

import argparse
import os
import tempfile

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")


def one(head: str, m: int, grading: float, velocity: float, threads: int | None) -> dict:
    from soilpen.io.results import read_history
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    settings = ReversedSettings(head=head, velocity_m_s=velocity, cells_per_radius=m,
                                grading=grading, threads=threads)
    with tempfile.TemporaryDirectory() as tmp:
        r = run_reversed(settings, out_dir=tmp)
        h = read_history(f"{tmp}/history.nc")
    return {"head": head, "cells_per_radius": m, "grading": grading, "cells": r["cells"],
            "cycles": r["cycles"], "wall_time_s": r["wall_time_s"],
            "ns_per_cell_cycle": r["ns_per_cell_cycle"],
            "peak_force_normalized": r["peak_force_normalized"],
            "quasistationary_force_normalized": r["quasistationary_force_normalized"],
            "plateau_found": r["plateau_found"],
            "plateau_depth_ratio": r["plateau_depth_ratio"],
            "reflection_time_s": r["reflection_time_s"],
            "reflection_depth_ratio": r["reflection_depth_ratio"],
            "_time_s": h["time_s"].values, "_force_N": h["force_N"].values,
            "_diameter_m": settings.diameter_m}


def compare(uniform: dict, graded: dict, velocity: float) -> tuple[float, float]:
    """Largest difference before the earlier reflection time, over the uniform run's peak:
    cycle by cycle (the graded history interpolated to the uniform run's times), and of the
    means over bins of 0.1 d (which the contact's node events, a cycle early or late, do not
    dominate)."""
    import numpy as np

    t_end = min(uniform["reflection_time_s"], graded["reflection_time_s"])
    t0, f0 = uniform["_time_s"], uniform["_force_N"]
    sel = t0 <= t_end
    f1 = np.interp(t0[sel], graded["_time_s"], graded["_force_N"])
    peak = float(np.max(f0))
    cycle = float(np.max(np.abs(f1 - f0[sel])) / peak)
    bin_s = 0.1 * uniform["_diameter_m"] / velocity
    worst = 0.0
    for k in range(int(t_end / bin_s)):
        b = (t0[sel] > k * bin_s) & (t0[sel] <= (k + 1) * bin_s)
        if np.any(b):
            worst = max(worst, abs(float(np.mean(f1[b]) - np.mean(f0[sel][b]))) / peak)
    return cycle, worst


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", type=int, action="append", default=None)
    parser.add_argument("--heads", default="flat,hemisphere")
    parser.add_argument("--gradings", default="1.05,1.1")
    parser.add_argument("--velocity", type=float, default=335.0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--name", default="graded_grid.json", help="report file name")
    parser.add_argument("--roundoff", action="store_true",
                        help="also the uniform run with V (1 + 1e-12)")
    args = parser.parse_args()
    rows = []
    gradings = [float(x) for x in args.gradings.split(",")]
    for m in args.m or [10]:
        for head in args.heads.split(","):
            uniform = one(head, m, 1.0, args.velocity, args.threads)
            runs = [uniform]
            if args.roundoff:
                # the uniform run with the velocity changed by 1e-12: the differences no grid
                # change can be judged below (the hemisphere's force is made of node events)
                runs.append({**one(head, m, 1.0, args.velocity * (1.0 + 1e-12), args.threads),
                             "grading": "round-off"})
            runs += [one(head, m, g, args.velocity, args.threads) for g in gradings]
            for run in runs:
                cycle, binned = compare(uniform, run, args.velocity)
                run["max_force_difference_before_reflection_over_peak"] = cycle
                run["max_binned_force_difference_before_reflection_over_peak"] = binned
                print({k: v for k, v in run.items() if not k.startswith("_")}, flush=True)
                rows.append({k: v for k, v in run.items() if not k.startswith("_")})
    grids = " ".join(f"--m {m}" for m in args.m or [10])
    write_report(args.name, {
        "command": f"python benchmarks/graded_grid.py {grids}"
                   f" --heads {args.heads} --gradings {args.gradings} --velocity {args.velocity:g}"
                   f" --threads {args.threads}",
        "runs": rows})


if __name__ == "__main__":
    main()
