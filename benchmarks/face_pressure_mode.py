"""Is the flat head's face pressure smooth, or has it an odd-even mode? A grid series.

Run: python benchmarks/face_pressure_mode.py [--m 10 --m 20 --m 40] [--velocity 100]
     [--depth 1.0] [--grading 1.05] [--friction 0.3] [--time-integration hancock]
     [--marks 0.2,0.4,0.6,0.8,1.0] [--threads 1] [--tag TAG]

For each grid a reversed run (flat head; the identification's container and grid,
``identify.yield_curve.reversed_settings``) is stepped to ``--depth`` and at each mark H/d the
contact's nodes on the face are read: their normal forces N_k [N per radian] become pressures
``p_k = N_k / w_k`` with the node's share of the face as the solver's corner vectors weight
it, ``w_k = sum_q |r_q - r_k| (2 r_k + r_q) / 6`` over its neighbours q on the face (a
uniform pressure gives a uniform p_k). A smooth pressure has second differences
``p_k - (p_{k-1} + p_{k+1}) / 2`` of order (R / m)^2 p'': they fall fourfold per doubling of
m. A mode of period two cells (node k high, k + 1 low) keeps them of the order of the
pressure on every grid. Reported per mark: ``odd_even`` = the median over the interior face
nodes (the axis node and the three outermost left out: the rim's pressure is singular) of the
absolute second difference over the mean pressure there, the largest one, and the count of
stuck and sliding nodes. The run is the solver's own (``ReversedRun``), read between cycles,
so the numbers are those of ``soilpen reversed`` on the same settings.
Writes benchmarks/results/face_pressure_mode[_TAG].json (and prints it).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

RIM_NODES_LEFT_OUT = 3


def face_profile(run) -> dict:
    """The face nodes' radii [m], normal forces [N per radian], pressures [Pa] and states."""
    import numpy as np

    c, s = run.contact, run.solver
    act = c.active.astype(bool) & (c.normal_force > 0.0)
    k = np.flatnonzero(act)
    nodes = c.candidates[k]
    r = s.nodes.r[nodes]
    order = np.argsort(r)
    k, r = k[order], r[order]
    n = c.normal_force[k]
    # the node's share of the face as the solver weights it: the r-weighted half-edges,
    # (r_q - r_p)(2 r_p + r_q) / 6 towards each neighbour q (kernels._corner_terms), so that
    # a uniform pressure gives p_k = p on every node, the axis node included
    inner = np.abs(np.diff(r)) * (2.0 * r[1:] + r[:-1]) / 6.0  # towards k - 1
    outer = np.abs(np.diff(r)) * (2.0 * r[:-1] + r[1:]) / 6.0  # towards k + 1
    share = np.zeros_like(r)
    share[1:] += inner
    share[:-1] += outer
    p = n / share
    t = np.hypot(c.friction_r[k], c.friction_z[k])
    sliding = t >= run.settings.friction * n * (1.0 - 1e-9)
    return {"r_m": r, "normal_force_N": n, "pressure_Pa": p, "sliding": sliding}


def odd_even(p) -> tuple[float, float]:
    """(median, largest) |p_k - (p_{k-1} + p_{k+1}) / 2| / mean p over the interior nodes."""
    import numpy as np

    inner = p[: len(p) - RIM_NODES_LEFT_OUT]
    if inner.size < 4:
        return float("nan"), float("nan")
    second = np.abs(inner[1:-1] - 0.5 * (inner[:-2] + inner[2:]))
    scale = float(np.mean(inner[1:-1]))
    return float(np.median(second) / scale), float(np.max(second) / scale)


def one(m: int, args) -> dict:
    import numpy as np

    from soilpen.identify.yield_curve import reversed_settings
    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
    from soilpen.solver.stepper import set_threads

    set_threads(args.threads)
    kw = reversed_settings(args.velocity, cells_per_radius=m, grading=args.grading,
                           friction=args.friction, time_integration=args.time_integration,
                           cfl=args.cfl, final_depth_ratio=args.depth)
    run = ReversedRun(ReversedSettings(**kw))
    d = run.settings.diameter_m
    v = run.settings.velocity_m_s
    marks = sorted(float(x) for x in args.marks.split(","))
    out = []
    t0 = time.perf_counter()
    cycles = 0
    while marks:
        info = run.solver.step()
        run.contact.tip_z_m += v * info.dt_s
        cycles += 1
        h = run.depth_m / d
        if h < marks[0]:
            continue
        marks.pop(0)
        prof = face_profile(run)
        med, big = odd_even(prof["pressure_Pa"])
        out.append({
            "depth_ratio": round(h, 4), "face_nodes": int(prof["r_m"].size),
            "odd_even_median": med, "odd_even_max": big,
            "sliding_nodes": int(prof["sliding"].sum()),
            "stuck_nodes": int((~prof["sliding"]).sum()),
            "states": "".join("x" if sl else "s" for sl in prof["sliding"]),
            "pressure_MPa": np.round(prof["pressure_Pa"] / 1e6, 2).tolist(),
        })
        print(f"m = {m}, H/d {h:.3f}: odd-even {med:.3f} (max {big:.3f}), "
              f"{out[-1]['states']}", flush=True)
    return {"m": m, "cycles": cycles, "wall_s": round(time.perf_counter() - t0, 1),
            "marks": out}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, action="append")
    parser.add_argument("--velocity", type=float, default=100.0)
    parser.add_argument("--depth", type=float, default=1.0)
    parser.add_argument("--grading", type=float, default=1.05)
    parser.add_argument("--friction", type=float, default=0.3)
    parser.add_argument("--time-integration", default="hancock")
    parser.add_argument("--cfl", type=float, default=0.6)
    parser.add_argument("--marks", default="0.2,0.4,0.6,0.8,1.0")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--tag", default="")
    args = parser.parse_args()
    from _report import write_report

    report = {"velocity_m_s": args.velocity, "grading": args.grading,
              "friction": args.friction, "time_integration": args.time_integration,
              "cfl": args.cfl, "rim_nodes_left_out": RIM_NODES_LEFT_OUT,
              "grids": [one(m, args) for m in (args.m or [10, 20, 40])]}
    write_report(f"face_pressure_mode{'_' + args.tag if args.tag else ''}.json", report)

if __name__ == "__main__":
    main()
