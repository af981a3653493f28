"""The quasistationary force against the slope of the yield curve above a node: is it monotone?

Run: python benchmarks/yield_slope_scan.py --head flat --m 20 [--velocity 100]
[--slopes 0,0.5,1,1.5,2] [--threads 1] [--rezone-every 5] [--friction 0.3]
[--time-integration hancock --cfl 0.6]
The sequential identification (docs/identification.md) assumes that a reversed run's force
rises with the slope of the segment it adjusts. This scan makes that segment's runs directly:
the dry_sand preset with the broken line sigma_y = 0.01 MPa at p = 0, 9.6 MPa at 7.93 MPa
(the first node of the m = 20 twin identification at 48 m/s), then the given slope; a 10 d
container, graded grid 1.05, to H/d 1.2, the force averaged over the fixed window H/d
0.5-1.2 (as the identification's searches do). It records, per slope, that force, the plateau
force, the mean face pressure over the window, and the part of the plateau force that the
outermost soil node in contact carries (``edge_force_share``, docs/reversed.md, "Why the flat
head's force rises"), and the force less that part. Writes
benchmarks/results/yield_slope_scan_{head}_m{m}_V{velocity}.json (``..._rezoned.json`` with
``--rezone-every``: the rezoning option, docs/solver.md "Rezoning (ALE)"; then
``_mu{friction}``, ``_{time_integration}`` and ``_cfl{cfl}`` for each of those options given).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

NODE_PRESSURE_PA = 7.93e6
NODE_YIELD_PA = 9.6e6
SIGMA0_PA = 1.0e4


def one(head: str, m: int, velocity: float, slope: float, threads: int | None,
        rezone_every: int = 0, numerics: dict | None = None) -> dict:
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed
    from soilpen.soil import get_preset

    material = get_preset("dry_sand").model_dump()
    material["yield_curve"] = {"form": "piecewise_linear",
                               "pressure_Pa": [0.0, NODE_PRESSURE_PA],
                               "yield_stress_Pa": [SIGMA0_PA, NODE_YIELD_PA],
                               "final_slope": slope}
    settings = ReversedSettings(head=head, velocity_m_s=velocity, cells_per_radius=m,
                                grading=1.05, container_diameter_m=0.2,
                                container_length_m=0.2, final_depth_ratio=1.2,
                                force_window_depth_ratio=(0.5, 1.2), material=material,
                                threads=threads, rezone_every=rezone_every, **(numerics or {}))
    t0 = time.perf_counter()
    r = run_reversed(settings)
    plateau = r["quasistationary_force_N"]
    return {"slope": slope, "window_force_N": r["window_force_N"],
            "quasistationary_force_N": plateau,
            "window_face_pressure_Pa": r["window_face_pressure_Pa"],
            "edge_force_share": r["edge_force_share"],
            "quasistationary_force_less_edge_node_N": plateau - r["quasistationary_edge_force_N"],
            "cycles": r["cycles"], "wall_time_s": time.perf_counter() - t0}


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--head", default="flat")
    parser.add_argument("--m", type=int, default=20)
    parser.add_argument("--velocity", type=float, default=100.0)
    parser.add_argument("--slopes", default="0,0.5,1,1.5,2")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--rezone-every", type=int, default=0)
    parser.add_argument("--friction", type=float, default=None,
                        help="Coulomb friction coefficient (default: the scenario's)")
    parser.add_argument("--time-integration", default=None, help="midpoint or hancock")
    parser.add_argument("--cfl", type=float, default=None)
    args = parser.parse_args()
    numerics = {k: v for k, v in (("friction", args.friction),
                                  ("time_integration", args.time_integration),
                                  ("cfl", args.cfl)) if v is not None}
    rows = [one(args.head, args.m, args.velocity, float(a), args.threads, args.rezone_every,
                numerics) for a in args.slopes.split(",")]
    suffix = "_rezoned" if args.rezone_every else ""
    suffix += f"_mu{args.friction:g}" if args.friction is not None else ""
    suffix += f"_{args.time_integration}" if args.time_integration is not None else ""
    suffix += f"_cfl{args.cfl:g}" if args.cfl is not None else ""
    write_report(f"yield_slope_scan_{args.head}_m{args.m}_V{args.velocity:g}{suffix}.json",
                 {"head": args.head, "cells_per_radius": args.m,
                  "rezone_every": args.rezone_every, "numerics": numerics,
                  "velocity_m_s": args.velocity, "node_pressure_Pa": NODE_PRESSURE_PA,
                  "node_yield_stress_Pa": NODE_YIELD_PA, "runs": rows})


if __name__ == "__main__":
    main()
