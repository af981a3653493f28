"""Benchmark: the issue's penetration by inertia (hemisphere, 250 m/s, m = 20, 0.1 kg).

A rigid body of 0.1 kg with a hemispherical head of 20 mm diameter hits dry sand (the paper's
preset) at 250 m/s; square cells R/20. The run ends when the body stops, at the domain's
final depth, or when the Lagrangian grid fails; the script writes the wall time, the depth
reached and why the run stopped to ``benchmarks/results/inertia_hemisphere_250.json`` (and the
result folder ``benchmarks/results/inertia_hemisphere_250/``).

    python benchmarks/inertia_hemisphere_250.py [--cells-per-radius 20] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

KEYS = ("depth_m", "depth_ratio", "final_velocity_m_s", "time_s", "stopped_reason",
        "failure", "failure_where", "peak_force_N", "peak_force_normalized",
        "depth_of_peak_m", "final_force_N", "reflection_time_s", "reflection_depth_ratio",
        "reflections_before_end", "energy_balance_relative", "interface_dissipation_J",
        "initial_kinetic_energy_J", "cells", "cycles", "ns_per_cell_cycle")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells-per-radius", type=int, default=20)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--name", default="inertia_hemisphere_250")
    args = parser.parse_args()

    from _report import write_report
    from soilpen.depth import predict_depth
    from soilpen.scenarios.inertia import InertiaSettings, run_inertia

    settings = InertiaSettings(head="hemisphere", diameter_m=0.02, mass_kg=0.1,
                               velocity_m_s=250.0, cells_per_radius=args.cells_per_radius,
                               threads=args.threads)
    RESULTS.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = run_inertia(settings, RESULTS / args.name)
    wall = time.perf_counter() - t0
    law = predict_depth("hemisphere", 0.02, 0.1, 250.0, "sand_poncelet_demo")
    report = {
        "case": "hemisphere, d = 0.02 m, m = 0.1 kg, V0 = 250 m/s, dry_sand, "
                f"{args.cells_per_radius} cells per radius",
        "wall_time_s": wall,
        **{k: results.get(k) for k in KEYS},
        "demo_law_depth_m": law.depth_m,
        "demo_law_note": "sand_poncelet_demo is illustrative, not the paper's law",
        "settings": settings.model_dump(),
    }
    write_report(f"{args.name}.json", report)


if __name__ == "__main__":
    main()
