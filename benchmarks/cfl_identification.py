"""Courant number of the identification's runs: what a larger one changes, and what it saves.

Run: python benchmarks/cfl_identification.py [--summary PATH] [--cfl 0.4,0.5,0.6]
[--schemes midpoint:0.6,hancock:0.6] [--workers 2] [--out NAME.json]

An identification's time is the time of its reversed runs, and a run's cycles go as 1 / cfl.
docs/solver.md ("Time step, failure and retry") measured at m = 6-10 that cfl 0.5 and 0.6
moved the plateau forces by less than 0.4 % and the entry peaks by up to 8 %. This study asks
the same of the runs an identification actually makes, at its own grid: it reads the
``summary.json`` of an identification (default the m = 20 graded one of the bundled data,
benchmarks/results/identify_demo_m20_graded_20261218_summary.json) and, for each node of
its mean series, makes again

- the node's converged run (its yield curve, read over its H/d window and ending at the
  window's end, as every trial after the first at that velocity is read), and
- the first trial at that velocity (the slope it started from, no window: the plateau rule
  chooses the window that the later trials share),

at each Courant number given (``--cfl``, the midpoint cycle) or each cycle and Courant number
given (``--schemes``, e.g. ``midpoint:0.6,hancock:0.6``: the one-step cycle of docs/solver.md
against the midpoint one), with the identification's soil (the refined adiabat) and run
settings. It records the forces, the node pressure, the plateau window the rule found, the
cycles and the wall time (one numba thread per process, ``--workers`` processes). Writes
benchmarks/results/cfl_identification.json (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

DEFAULT_SUMMARY = (Path(__file__).parent / "results"
                   / "identify_demo_m20_graded_20261218_summary.json")


def one(job: dict) -> dict:
    import tempfile

    from soilpen.config import validate_model
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    settings = validate_model(ReversedSettings, job["settings"], source="job")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        r = run_reversed(settings, Path(tmp), None)
    windowed = settings.force_window_depth_ratio is not None
    return {"kind": job["kind"], "velocity_m_s": settings.velocity_m_s, "cfl": settings.cfl,
            "time_integration": settings.time_integration, "slope": job["slope"],
            "force_N": r["window_force_N"] if windowed else r["quasistationary_force_N"],
            "pressure_Pa": (r["window_face_pressure_Pa"] if windowed
                            else r["mean_face_pressure_Pa"]),
            "peak_force_N": r["peak_force_N"], "plateau_found": r["plateau_found"],
            "plateau_depth_ratio": r["plateau_depth_ratio"], "cycles": r["cycles"],
            "completed": r["completed"], "failure": r["failure"],
            "wall_time_s": time.perf_counter() - t0}


def jobs_of(summary: dict, schemes: list[tuple[str, float]]) -> list[dict]:
    res = summary["results"]
    material = res["material"]
    jobs = []
    for k, node in enumerate(res["nodes"]["mean"]):
        v = node["velocity_m_s"]
        base = dict(res["run_settings"][k])
        mean_runs = [r for r in res["runs"] if r["stage"].endswith(": mean")
                     and r["velocity_m_s"] == v]
        first, final = mean_runs[0], next(r for r in mean_runs
                                          if r["yield_curve"]["final_slope"] == node["slope"])
        for cycle, cfl in schemes:
            for kind, run, window in (("first trial", first, None),
                                      ("node", final, node["window_depth_ratio"])):
                settings = {**base, "cfl": cfl, "time_integration": cycle,
                            "material": {**material, "yield_curve": run["yield_curve"]}}
                if window is not None:
                    settings["force_window_depth_ratio"] = list(window)
                    settings["final_depth_ratio"] = window[1]
                jobs.append({"kind": kind, "slope": run["yield_curve"]["final_slope"],
                             "settings": settings})
    return jobs


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--summary", type=Path, default=DEFAULT_SUMMARY)
    parser.add_argument("--cfl", default="0.4,0.5,0.6")
    parser.add_argument("--schemes", default=None,
                        help="cycle:cfl pairs, comma-separated (instead of --cfl)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="cfl_identification.json")
    args = parser.parse_args()
    summary = json.loads(args.summary.read_text())
    if args.schemes:
        schemes = [(part.split(":")[0], float(part.split(":")[1]))
                   for part in args.schemes.split(",")]
    else:
        schemes = [("midpoint", float(c)) for c in args.cfl.split(",")]
    jobs = jobs_of(summary, schemes)
    # longest first, so that the two processes end together
    jobs.sort(key=lambda j: -j["settings"]["final_depth_ratio"] / j["settings"]["velocity_m_s"])
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    rows.sort(key=lambda r: (r["velocity_m_s"], r["kind"], r["time_integration"], r["cfl"]))
    write_report(args.out, {"summary": str(args.summary),
                            "schemes": [list(sc) for sc in schemes],
                            "cells_per_radius": summary["results"]["cells_per_radius"],
                            "workers": args.workers,
                            "wall_time_s": time.perf_counter() - t0, "runs": rows})


if __name__ == "__main__":
    main()
