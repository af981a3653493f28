"""Is the flat head's face pressure smooth, or has it an odd-even mode? A grid series.

Run: python benchmarks/face_pressure_mode.py [--m 10 --m 20 --m 40] [--velocity 100]
     [--depth 1.0] [--grading 1.05] [--friction 0.3] [--friction-regularization 0]
     [--time-integration hancock]
     [--marks 0.2,0.4,0.6,0.8,1.0] [--threads 1] [--tag TAG]

For each grid a reversed run (flat head; the identification's container and grid,
``identify.yield_curve.reversed_settings``) is stepped to ``--depth`` and at each mark H/d the
contact's nodes on the face are read: their normal forces N_k [N per radian] become pressures
``p_k = N_k / w_k`` with the node's share of the face as the solver's corner vectors weight it
(``RigidHeadContact.contact_pressure_Pa``: a uniform pressure gives a uniform p_k). A smooth
pressure has second differences ``p_k - (p_{k-1} + p_{k+1}) / 2`` of order (R / m)^2 p'': they
fall fourfold per doubling of m. A mode of period two cells (node k high, k + 1 low) keeps them
of the order of the pressure on every grid. Reported per mark: ``odd_even`` = the median over
the interior face nodes (the axis node and the three outermost left out: the rim's pressure is
singular) of the absolute second difference over the mean pressure there, the largest one
(``soilpen.analysis.forces.odd_even_ratio``), and the count of stuck and sliding nodes. The run
is the solver's own (``ReversedRun``), read between cycles, so the numbers are those of
``soilpen reversed`` on the same settings.
Writes benchmarks/results/face_pressure_mode[_TAG].json (and prints it).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

RIM_NODES_LEFT_OUT = 3


def face_profile(run) -> dict:
    """The face nodes' radii [m], pressures [Pa] and states (sliding: at mu N)."""
    import numpy as np

    c, s = run.contact, run.solver
    r, p = c.contact_pressure_Pa(s.nodes.r, s.nodes.z)
    k = np.flatnonzero(c.active)
    n = c.normal_force[k]
    t = np.hypot(c.friction_r[k], c.friction_z[k])
    sliding = (t >= run.settings.friction * n * (1.0 - 1e-9)) & (n > 0.0)
    return {"r_m": r, "pressure_Pa": p, "sliding": sliding}


def one(m: int, args) -> dict:
    import numpy as np

    from soilpen.analysis.forces import odd_even_ratio
    from soilpen.identify.yield_curve import reversed_settings
    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
    from soilpen.solver.stepper import set_threads

    set_threads(args.threads)
    kw = reversed_settings(args.velocity, cells_per_radius=m, grading=args.grading,
                           friction=args.friction, time_integration=args.time_integration,
                           cfl=args.cfl, final_depth_ratio=args.depth)
    kw["friction_regularization_m_s"] = args.friction_regularization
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
        med, big = odd_even_ratio(prof["pressure_Pa"], left_out_end=RIM_NODES_LEFT_OUT)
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
    parser.add_argument("--friction-regularization", type=float, default=0.0,
                        help="slip speed [m/s] of the regularised law; 0: exact Coulomb")
    parser.add_argument("--time-integration", default="hancock")
    parser.add_argument("--cfl", type=float, default=0.6)
    parser.add_argument("--marks", default="0.2,0.4,0.6,0.8,1.0")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--tag", default="")
    args = parser.parse_args()
    from _report import write_report

    report = {"velocity_m_s": args.velocity, "grading": args.grading,
              "friction": args.friction,
              "friction_regularization_m_s": args.friction_regularization,
              "time_integration": args.time_integration,
              "cfl": args.cfl, "rim_nodes_left_out": RIM_NODES_LEFT_OUT,
              "grids": [one(m, args) for m in (args.m or [10, 20, 40])]}
    write_report(f"face_pressure_mode{'_' + args.tag if args.tag else ''}.json", report)


if __name__ == "__main__":
    main()
