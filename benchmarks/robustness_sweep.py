"""Robustness sweep of the reversed experiment: flat and hemispherical heads, V = 50..450 m/s.

Run: python benchmarks/robustness_sweep.py --m 10 [--m 20 ...] [--depth 1.5]
Each run goes to H/d = --depth; the sweep records whether it completed, the depth reached, the
cycles, the plateau rule's force and window, the peak and the H/d where it came, and the wall
time, and writes benchmarks/results/robustness_m{m}.json, or
robustness_m{m}_{heads}.json when --heads is not both (so that two sweeps can run side by side,
one per core, with --threads 1). ``--grading G`` runs on the graded grid (square cells R/m
where the head works, docs/reversed.md "Graded grids"; the file name gets ``_graded``) and
``--min-dt-ratio`` sets the time-step floor of a run (default: the scenario's, 0.001 since
2026-12-18, 0.01 before); ``--time-integration hancock`` runs the one-step cycle (the file name
gets ``_one_step``); ``--tag T`` appends ``_T`` to the file's name.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")


def one(head: str, velocity: float, m: int, depth: float, threads: int | None = None,
        grading: float = 1.0, min_dt_ratio: float | None = None,
        time_integration: str = "midpoint") -> dict:
    from soilpen.errors import MeshFailureError
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    t0 = time.perf_counter()
    extra = {} if min_dt_ratio is None else {"min_dt_ratio": min_dt_ratio}
    if time_integration != "midpoint":
        extra["time_integration"] = time_integration
    settings = ReversedSettings(head=head, velocity_m_s=velocity, cells_per_radius=m,
                                final_depth_ratio=depth, threads=threads, grading=grading,
                                **extra)
    try:
        r = run_reversed(settings)
        ok, why, reached = True, "", r["max_depth_ratio_reached"]
        qs, peak = r["quasistationary_force_normalized"], r["peak_force_normalized"]
        plateau = r["plateau_found"]
        peak_depth = r["time_of_peak_s"] * velocity / settings.diameter_m
        window = r["plateau_depth_ratio"]
        cycles = r["cycles"]
        cells = r["cells"]
    except MeshFailureError as exc:
        ok, why, reached, qs, peak, cycles = False, str(exc), float("nan"), None, None, exc.cycle
        cells = None
        plateau = None
        peak_depth = window = None
    return {"head": head, "velocity_m_s": velocity, "cells_per_radius": m,
            "grading": grading, "min_dt_ratio": settings.min_dt_ratio,
            "time_integration": settings.time_integration, "completed": ok,
            "failure": why, "max_depth_ratio_reached": reached, "cycles": cycles, "cells": cells,
            "quasistationary_force_normalized": qs, "peak_force_normalized": peak,
            "plateau_found": plateau, "peak_depth_ratio": peak_depth,
            "plateau_depth_ratio": window,
            "wall_time_s": time.perf_counter() - t0}


def main() -> None:
    from _report import write_report
    from soilpen.io.results import to_jsonable

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", type=int, action="append", default=None)
    parser.add_argument("--depth", type=float, default=1.5)
    parser.add_argument("--velocities", default="50,100,200,335,450")
    parser.add_argument("--heads", default="flat,hemisphere")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--grading", type=float, default=1.0)
    parser.add_argument("--min-dt-ratio", type=float, default=None)
    parser.add_argument("--time-integration", default="midpoint")
    parser.add_argument("--tag", default="", help="appended to the result file's name, so that "
                        "a sweep of some cases does not replace an earlier one")
    args = parser.parse_args()
    for m in args.m or [10]:
        rows = []
        for head in args.heads.split(","):
            for v in (float(x) for x in args.velocities.split(",")):
                row = one(head, v, m, args.depth, args.threads, args.grading,
                          args.min_dt_ratio, args.time_integration)
                print(json.dumps(to_jsonable(row)), flush=True)
                rows.append(row)
        suffix = "" if args.heads == "flat,hemisphere" else "_" + args.heads.replace(",", "_")
        if args.grading != 1.0:
            suffix += "_graded"
        if args.time_integration != "midpoint":
            suffix += "_one_step"
        if args.tag:
            suffix += "_" + args.tag
        write_report(f"robustness_m{m}{suffix}.json", {"runs": rows})


if __name__ == "__main__":
    main()
