"""How a small change of the yield slope grows in a reversed run: two runs stepped together.

Run: python benchmarks/slope_perturbation.py [--eps 1e-9,1e-3] [--slope 1.7808] [--m 20]
     [--depth 1.0] [--friction 0.3]
An identification's trial (flat head, 100 m/s, 10 d container, graded 1.05, one-step cycle at
cfl 0.6, docs/identification.md) with the broken line of the 2026-12-21 bundled
identification's mean series at its 100 m/s node: 0.01 MPa at p = 0, 13.365 MPa at
10.033 MPa, slope ``--slope`` beyond, and that identification's adiabat (A = 468.95 m/s,
b = 2.3153). A second run has the slope times (1 + eps). Both take the same time step each
cycle (the smaller of their stable steps), so their states can be compared cell by cell at the
same instant. Every 0.05 d of depth: the relative difference of the force on the head, the
largest pressure difference over the grid relative to the largest pressure, where it is
(r / R, depth ahead of the face / R), and the fraction of cells whose pressures differ by more
than 1e-3 of the largest. One thread; writes
benchmarks/results/slope_perturbation_m{m}_a{slope}.json (``_mu{friction}`` when
``--friction`` is given).

What it answers (docs/identification.md, "Honest limits"): is the searches' force a smooth
function of the slope that round-off cannot move (differences that stay of the order of eps),
or does the flow amplify small changes?
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

NODE_PRESSURE_PA = 10033103.640283586
NODE_YIELD_PA = 13364696.11567401
SIGMA0_PA = 1.0e4
ADIABAT = (468.9474427586515, 2.3152900930025906)


def make_run(m: int, slope: float, depth: float, friction: float | None):
    from soilpen.identify.yield_curve import reversed_settings
    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
    from soilpen.soil.presets import get_preset

    st = reversed_settings(100.0, cells_per_radius=m, grading=1.05, cfl=0.6,
                           time_integration="hancock")
    st["final_depth_ratio"] = depth
    material = get_preset("dry_sand").model_dump()
    material["adiabat_intercept_m_s"], material["adiabat_slope"] = ADIABAT
    material["yield_curve"] = {"form": "piecewise_linear",
                               "pressure_Pa": [0.0, NODE_PRESSURE_PA],
                               "yield_stress_Pa": [SIGMA0_PA, NODE_YIELD_PA],
                               "final_slope": slope}
    st["material"] = material
    st["threads"] = 1
    if friction is not None:
        st["friction"] = friction
    return ReversedRun(ReversedSettings(**st))


def pair(m: int, slope: float, eps: float, depth: float, friction: float | None) -> dict:
    import numpy as np

    a = make_run(m, slope, depth, friction)
    b = make_run(m, slope * (1.0 + eps), depth, friction)
    d = a.settings.diameter_m
    radius = 0.5 * d
    v = a.settings.velocity_m_s
    rows = []
    next_depth = 0.0
    t0 = time.perf_counter()
    while a.depth_m / d < depth:
        dt = min(a.solver.stable_dt(), b.solver.stable_dt())
        ia = a.solver.step(dt)
        ib = b.solver.step(dt)
        if ia.dt_s != ib.dt_s:
            raise RuntimeError(f"the runs took different steps ({ia.dt_s} and {ib.dt_s} s)")
        a.contact.tip_z_m += v * ia.dt_s
        b.contact.tip_z_m += v * ib.dt_s
        h = a.depth_m / d
        if h + 1e-12 < next_depth:
            continue
        next_depth += 0.05
        fa, fb = a.recorded_values()[0], b.recorded_values()[0]
        pa, pb = a.solver.cells.p, b.solver.cells.p
        dp = np.abs(pa - pb)
        k = int(np.argmax(dp))
        pmax = float(pa.max())
        rows.append({"depth_ratio": h, "cycle": a.solver.cycle, "force_N": fa,
                     "force_difference_relative": abs(fa - fb) / abs(fa) if fa else 0.0,
                     "pressure_difference_max_relative": float(dp[k]) / pmax if pmax else 0.0,
                     "at_r_over_R": float(a.solver.geometry.centre_r[k]) / radius,
                     "at_ahead_of_face_over_R":
                         (float(a.solver.geometry.centre_z[k]) - a.depth_m) / radius,
                     "cells_differing_fraction": float(np.mean(dp > 1e-3 * pmax))})
    return {"eps": eps, "slope": slope, "wall_time_s": time.perf_counter() - t0, "rows": rows}


def main() -> None:
    from _report import write_report
    from soilpen.solver.stepper import set_threads

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eps", default="1e-9,1e-3")
    parser.add_argument("--slope", type=float, default=1.7808)
    parser.add_argument("--m", type=int, default=20)
    parser.add_argument("--depth", type=float, default=1.0)
    parser.add_argument("--friction", type=float, default=None)
    args = parser.parse_args()
    set_threads(1)
    pairs = []
    for e in args.eps.split(","):
        p = pair(args.m, args.slope, float(e), args.depth, args.friction)
        last = max(p["rows"], key=lambda r: r["force_difference_relative"])
        print(f"eps {float(e):g}: largest force difference {last['force_difference_relative']:.2e}"
              f" at H/d {last['depth_ratio']:.2f}", flush=True)
        pairs.append(p)
    suffix = f"_mu{args.friction:g}" if args.friction is not None else ""
    write_report(f"slope_perturbation_m{args.m}_a{args.slope:g}{suffix}.json",
                 {"cells_per_radius": args.m, "velocity_m_s": 100.0,
                  "node_pressure_Pa": NODE_PRESSURE_PA, "node_yield_stress_Pa": NODE_YIELD_PA,
                  "adiabat": {"intercept_m_s": ADIABAT[0], "slope": ADIABAT[1]},
                  "friction": args.friction, "pairs": pairs})


if __name__ == "__main__":
    main()
