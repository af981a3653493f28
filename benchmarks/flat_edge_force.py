"""Where the flat head's rising force comes from: the soil node next to the edge.

Run: python benchmarks/flat_edge_force.py [--m 10 --m 20] [--velocity 335] [--depth 1.4]

For each grid a reversed run (flat head, default container 5 d) records the axial force on the
outermost soil node in contact (``edge_force_N`` of the history) beside the total. The report
gives both, normalised F / (rho0 V Vk S), averaged over bins of 0.1 d, and the rest of the face
(total minus edge): docs/reversed.md ("Why the flat head's force rises") reads them. Writes
benchmarks/results/flat_edge_force.json and flat_edge_force.png.
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")


def one(m: int, velocity: float, depth: float, threads: int | None) -> dict:
    import numpy as np

    from soilpen.analysis.forces import normalized_force
    from soilpen.io.results import read_history
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    settings = ReversedSettings(head="flat", velocity_m_s=velocity, cells_per_radius=m,
                                final_depth_ratio=depth, threads=threads)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        summary = run_reversed(settings, out_dir=tmp)
        with read_history(f"{tmp}/history.nc") as ds:
            h = ds["depth_m"].values / settings.diameter_m
            total = ds["force_N"].values
            edge = ds["edge_force_N"].values
    rho0 = settings.resolved_material().density_kg_m3
    area = settings.make_head().reference_area_m2

    def norm(f):
        return normalized_force(f, rho0, velocity, area)

    edges = np.round(np.arange(0.1, depth + 1e-9, 0.1), 3)
    rows = []
    for lo, hi in itertools.pairwise(edges):
        sel = (h > lo) & (h <= hi)
        if not np.any(sel):
            continue
        ft, fe = float(np.mean(norm(total[sel]))), float(np.mean(norm(edge[sel])))
        rows.append({"depth_ratio_lo": float(lo), "depth_ratio_hi": float(hi),
                     "force_normalized": ft, "edge_force_normalized": fe,
                     "rest_force_normalized": ft - fe})
    return {"cells_per_radius": m, "velocity_m_s": velocity, "bins": rows,
            "quasistationary_force_normalized": summary["quasistationary_force_normalized"],
            "wall_time_s": time.perf_counter() - t0}


def figure(report: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for run, colour in zip(report["runs"], ("C0", "C1", "C2", "C3"), strict=False):
        hd = [0.5 * (b["depth_ratio_lo"] + b["depth_ratio_hi"]) for b in run["bins"]]
        m = run["cells_per_radius"]
        ax.plot(hd, [b["force_normalized"] for b in run["bins"]], "-o", ms=3, color=colour,
                label=f"m = {m}: whole face")
        ax.plot(hd, [b["rest_force_normalized"] for b in run["bins"]], "--", color=colour,
                label=f"m = {m}: face without the edge node")
        ax.plot(hd, [b["edge_force_normalized"] for b in run["bins"]], ":", color=colour,
                label=f"m = {m}: edge node")
    ax.set_xlabel("penetration depth H/d")
    ax.set_ylabel(r"F / ($\rho_0$ V V$_k$ S)")
    ax.set_title(f"Flat head, V = {report['runs'][0]['velocity_m_s']:g} m/s: force on the "
                 "outermost contact node")
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=7, ncols=2)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    from _report import RESULTS, write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--m", type=int, action="append", default=None)
    parser.add_argument("--velocity", type=float, default=335.0)
    parser.add_argument("--depth", type=float, default=1.4)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args()
    runs = [one(m, args.velocity, args.depth, args.threads) for m in (args.m or [10, 20])]
    report = {"command": "python benchmarks/flat_edge_force.py "
                         + " ".join(f"--m {r['cells_per_radius']}" for r in runs)
                         + f" --velocity {args.velocity:g} --depth {args.depth:g}",
              "runs": runs}
    write_report("flat_edge_force.json", report)
    figure(report, RESULTS / "flat_edge_force.png")


if __name__ == "__main__":
    main()
