"""Rezoning (ALE) against the pure Lagrangian grid in the reversed experiment: cycles, wall time
and the forces, grid by grid.

Run: python benchmarks/rezone_study.py --m 10 --m 20 [--heads flat,hemisphere]
     [--velocity 335] [--grading 1.0] [--threads 1] [--modes lagrangian,ale]
     [--every 5] [--weight 1.0] [--size-ratio 0.5] [--sweeps 30] [--name FILE.json]

For each head, grid m and mode, one reversed run to H/d 1.5 in the default 5 d container.
Reported per run: cycles, wall time, nanoseconds per cell and cycle, rezones, the step at the
end over the first and the cell that sets it, the peak and quasistationary force normalised by
rho0 V Vk S (the plateau rule's, docs/reversed.md), and the mean force over the fixed window
H/d 0.5-1.4 (the same depths in every run, so that runs compare at the same stage). Writes
benchmarks/results/NAME (default rezone_study.json).
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

WINDOW = (0.5, 1.4)


def one(head: str, m: int, mode: str, args: argparse.Namespace) -> dict:
    from soilpen.errors import MeshFailureError
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    rezone = {}
    if mode == "ale":
        rezone = {"rezone_every": args.every, "rezone_weight": args.weight,
                  "rezone_size_ratio": args.size_ratio, "rezone_sweeps": args.sweeps}
    settings = ReversedSettings(head=head, velocity_m_s=args.velocity, cells_per_radius=m,
                                grading=args.grading, threads=args.threads,
                                force_window_depth_ratio=WINDOW, **rezone)
    try:
        r = run_reversed(settings)
        failure = None
    except MeshFailureError as exc:
        return {"head": head, "cells_per_radius": m, "mode": mode, "failure": str(exc)}
    keys = ("cells", "cycles", "wall_time_s", "ns_per_cell_cycle", "peak_force_normalized",
            "quasistationary_force_normalized", "plateau_found", "window_force_N",
            "time_step_ratio_final", "limiting_cell_final", "max_depth_ratio_reached",
            "quasistationary_edge_force_N", "quasistationary_force_N")
    out = {"head": head, "cells_per_radius": m, "mode": mode, "grading": args.grading,
           **rezone, **{k: r[k] for k in keys}, "failure": failure}
    out["window_force_normalized"] = r["window_force_N"] / (
        r["quasistationary_force_N"] / r["quasistationary_force_normalized"])
    return out


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", type=int, action="append", default=None)
    parser.add_argument("--heads", default="flat,hemisphere")
    parser.add_argument("--velocity", type=float, default=335.0)
    parser.add_argument("--grading", type=float, default=1.0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--modes", default="lagrangian,ale")
    parser.add_argument("--every", type=int, default=5)
    parser.add_argument("--weight", type=float, default=1.0)
    parser.add_argument("--size-ratio", type=float, default=0.5)
    parser.add_argument("--sweeps", type=int, default=30)
    parser.add_argument("--name", default="rezone_study.json")
    args = parser.parse_args()
    runs = []
    for head in args.heads.split(","):
        for m in args.m or [10, 20]:
            for mode in args.modes.split(","):
                row = one(head, m, mode, args)
                runs.append(row)
                print({k: row.get(k) for k in ("head", "cells_per_radius", "mode", "cycles",
                                               "wall_time_s", "quasistationary_force_normalized",
                                               "window_force_normalized", "failure")},
                      flush=True)
    write_report(args.name, {"velocity_m_s": args.velocity, "window_depth_ratio": WINDOW,
                             "runs": runs})


if __name__ == "__main__":
    main()
