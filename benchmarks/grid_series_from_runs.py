"""Grid convergence of the reversed experiment from finished result folders (up to m = 80).

Run: python benchmarks/grid_series_from_runs.py DIR_m10 DIR_m20 DIR_m40 DIR_m80 [--window 1.0,1.35]
     [--name grid_series_flat_335_graded.json]

`soilpen convergence` runs its own series; the m = 80 run (an hour or more on this machine) is
run once with `soilpen reversed` or `soilpen simulate`, and this script reads its folder with
the others'. For each folder it takes, from the files only: the grid m, the plateau rule's
quasistationary force and window (summary.json), and the mean force over one fixed H/d window,
the same for every grid (history.nc; the plateau rule's window moves with the grid, so the
fixed window is the cleaner series). It fits both series linearly in R/m
(:func:`soilpen.analysis.convergence.linear_extrapolation`, the paper's section 2: m = 80
within 3 % of m = infinity) and writes benchmarks/results/NAME. The runs must share every
setting but the grid (checked).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

# settings that may differ between the runs of one series
_GRID_KEYS = {"cells_per_radius", "threads", "snapshot_depth_ratios", "min_dt_ratio"}


def read_run(folder: Path, window: tuple[float, float]) -> dict:
    import numpy as np

    from soilpen.analysis.forces import mean_over_window
    from soilpen.io.results import read_history, read_summary

    summary = read_summary(folder)
    settings = summary["inputs"]["settings"]
    res = summary["results"]
    hist = read_history(folder / "history.nc")
    t = np.asarray(hist["time_s"])
    depth_ratio = np.asarray(hist["depth_m"]) / settings["diameter_m"]
    force = np.asarray(hist["force_N"])
    if depth_ratio[-1] < window[1] - 1e-9:
        raise SystemExit(f"{folder}: the record ends at H/d {depth_ratio[-1]:.3f}, before the "
                         f"window's end {window[1]}")
    t0, t1 = (float(np.interp(x, depth_ratio, t)) for x in window)
    scale = res["quasistationary_force_N"] / res["quasistationary_force_normalized"]
    return {"folder": str(folder), "cells_per_radius": settings["cells_per_radius"],
            "settings": settings, "cells": res["cells"], "cycles": res["cycles"],
            "wall_time_s": res["wall_time_s"], "threads": settings.get("threads"),
            "completed": res["completed"],
            "max_depth_ratio_reached": res["max_depth_ratio_reached"],
            "peak_force_normalized": res["peak_force_normalized"],
            "quasistationary_force_normalized": res["quasistationary_force_normalized"],
            "plateau_found": res["plateau_found"],
            "plateau_depth_ratio": res["plateau_depth_ratio"],
            "window_force_normalized": mean_over_window(t, force, t0, t1) / scale}


def main() -> None:
    from _report import write_report
    from soilpen.analysis.convergence import linear_extrapolation

    parser = argparse.ArgumentParser()
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--window", default="1.0,1.35", help="fixed H/d window, start,end")
    parser.add_argument("--name", default="grid_series_from_runs.json")
    args = parser.parse_args()
    window = tuple(float(x) for x in args.window.split(","))
    runs = sorted((read_run(f, window) for f in args.folders),
                  key=lambda r: r["cells_per_radius"])
    base = {k: v for k, v in runs[0]["settings"].items() if k not in _GRID_KEYS}
    for r in runs[1:]:
        other = {k: v for k, v in r.pop("settings").items() if k not in _GRID_KEYS}
        if other != base:
            diff = sorted(k for k in set(base) | set(other) if base.get(k) != other.get(k))
            raise SystemExit(f"{r['folder']}: settings differ from the first run's in {diff}")
    runs[0].pop("settings")
    m = [r["cells_per_radius"] for r in runs]
    fits = {}
    for key in ("quasistationary_force_normalized", "window_force_normalized",
                "peak_force_normalized"):
        fit = linear_extrapolation(m, [r[key] for r in runs])
        fits[key] = {"limit": fit.limit, "slope": fit.slope, "r_squared": fit.r_squared,
                     "limit_ci95": fit.limit_ci95,
                     "relative_difference": {f"m{k}": v for k, v in
                                                 zip(m, fit.relative_difference, strict=True)}}
    write_report(args.name, {"settings": base, "window_depth_ratio": window, "runs": runs,
                             "fits": fits})


if __name__ == "__main__":
    main()
