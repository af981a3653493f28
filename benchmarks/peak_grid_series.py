"""The first-contact peak of a flat head on a grid series, both cycles, against the plane shock.

Run: python benchmarks/peak_grid_series.py [--m 10,20,40,80,160] [--velocities 48,100,180,275,335]
     [--time-integrations midpoint,hancock] [--name peak_grid_series.json]

The short runs of the adiabat's refinement (docs/identification.md): the dry_sand preset, a
flat head of 20 mm in a 5 d container, graded 1.05, cfl 0.4, to H/d = max(0.015, 0.6 / m) (the
peak comes within 0.5 / m). Reported per run: the peak force, the H/d where it came, the
cycles and wall time, and two references that no grid enters: the paper's 1D formula
rho0 (A + b V) V S and the plane elastic-plastic shock's force sigma_zz S (the deviator of the
yield curve included; soilpen.soil.exact.uniaxial_shock), which is the force on the face at
the instant of contact. One thread; writes benchmarks/results/NAME.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

DIAMETER_M = 0.02


def one(m: int, velocity: float, time_integration: str) -> dict:
    from soilpen.identify.adiabat import uniaxial_peak_force_N
    from soilpen.identify.yield_curve import reversed_settings, reversed_spec
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed
    from soilpen.soil.exact import peak_force_1d_estimate
    from soilpen.soil.presets import get_preset

    sand = get_preset("dry_sand")
    depth = max(0.015, 0.6 / m)
    base = reversed_settings(velocity, cells_per_radius=m, diameter_m=DIAMETER_M,
                             container_diameter_ratio=5.0, final_depth_ratio=depth,
                             grading=1.05, time_integration=time_integration)
    settings = ReversedSettings.model_validate({**reversed_spec(base, sand)["settings"],
                                                "threads": 1})
    t0 = time.perf_counter()
    r = run_reversed(settings)
    wall = time.perf_counter() - t0
    area = math.pi * DIAMETER_M**2 / 4.0
    plane = float(uniaxial_peak_force_N(sand, sand.adiabat_intercept_m_s, sand.adiabat_slope,
                                        velocity, area)[0])
    formula = float(peak_force_1d_estimate(sand.density_kg_m3, sand.adiabat_intercept_m_s,
                                           sand.adiabat_slope, velocity, area))
    peak_depth = r["time_of_peak_s"] * velocity / DIAMETER_M
    return {"cells_per_radius": m, "velocity_m_s": velocity,
            "time_integration": time_integration, "final_depth_ratio": depth,
            "cells": r["cells"], "cycles": r["cycles"], "wall_time_s": wall,
            "peak_force_N": r["peak_force_N"], "peak_depth_ratio": peak_depth,
            "plane_shock_force_N": plane, "one_d_formula_force_N": formula,
            "peak_over_plane_shock": r["peak_force_N"] / plane}


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", default="10,20,40,80,160")
    parser.add_argument("--velocities", default="48,100,180,275,335")
    parser.add_argument("--time-integrations", default="midpoint,hancock")
    parser.add_argument("--name", default="peak_grid_series.json", help="report file name")
    args = parser.parse_args()
    rows = []
    for m in (int(x) for x in args.m.split(",")):
        for v in (float(x) for x in args.velocities.split(",")):
            for ti in args.time_integrations.split(","):
                row = one(m, v, ti)
                print(row, flush=True)
                rows.append(row)
    write_report(args.name, {
        "command": f"python benchmarks/peak_grid_series.py --m {args.m} --velocities "
                   f"{args.velocities} --time-integrations {args.time_integrations}",
        "runs": rows})


if __name__ == "__main__":
    main()
