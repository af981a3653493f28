"""Why a reversed run slows down: which cells set the time step, and how far it falls.

Run: python benchmarks/time_step_cells.py [--m 10] [--heads flat,hemisphere] [--velocity 335]
[--depth 1.5] [--threads 1]
Each run goes to H/d = --depth; from its history (``stable_time_step_s``, ``limiting_cell_i``,
``limiting_cell_j``) the script reports, at H/d = 0.1, 0.2, 0.4, ..., the smallest stable step
of the cells over the first one, the cell that has it (i, j) and where that cell's soil
started (its centre in the undeformed grid); for the end of the run, the summary's limiting
cell with its centre then, and the cycles the run would have needed at its first step. Writes
benchmarks/results/time_step_cells_m{m}.json (docs/reversed.md, "Why a run slows down").
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

MARKS = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)


def one(head: str, velocity: float, m: int, depth: float, threads: int | None) -> dict:
    import numpy as np

    from soilpen.io.results import read_history
    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings, run_reversed

    settings = ReversedSettings(head=head, velocity_m_s=velocity, cells_per_radius=m,
                                final_depth_ratio=depth, threads=threads)
    with tempfile.TemporaryDirectory() as tmp:
        res = run_reversed(settings, Path(tmp))
        ds = read_history(Path(tmp) / "history.nc")
        ratio = ds["depth_m"].values / settings.diameter_m
        steps = ds["stable_time_step_s"].values
        cell_i = ds["limiting_cell_i"].values.astype(int)
        cell_j = ds["limiting_cell_j"].values.astype(int)
        t = ds["time_s"].values
    start = ReversedRun(settings)  # the undeformed grid: where each cell's soil started
    grid, geometry = start.grid, start.solver.geometry
    rows = []
    for mark in MARKS:
        k = int(np.searchsorted(ratio, mark))
        if k >= ratio.size:
            break
        i, j = int(cell_i[k]), int(cell_j[k])
        c = grid.cell(i, j)
        rows.append({"depth_ratio": float(ratio[k]), "time_step_ratio": float(steps[k] / steps[0]),
                     "cell": [i, j],
                     "initial_centre_m": [float(geometry.centre_r[c]),
                                          float(geometry.centre_z[c])]})
    return {"head": head, "velocity_m_s": velocity, "cells_per_radius": m,
            "cycles": res["cycles"],
            "cycles_at_the_first_step": float(t[-1] / steps[0]),
            "time_step_ratio_final": res["time_step_ratio_final"],
            "limiting_cell_final": res["limiting_cell_final"],
            "max_depth_ratio_reached": res["max_depth_ratio_reached"], "marks": rows}


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", type=int, default=10)
    parser.add_argument("--heads", default="flat,hemisphere")
    parser.add_argument("--velocity", type=float, default=335.0)
    parser.add_argument("--depth", type=float, default=1.5)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args()
    runs = [one(head, args.velocity, args.m, args.depth, args.threads)
            for head in args.heads.split(",")]
    write_report(f"time_step_cells_m{args.m}.json", {"runs": runs})


if __name__ == "__main__":
    main()
