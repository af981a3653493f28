"""Mesh-convergence study of the Lagrangian solver (the full version of
tests/test_solver_convergence.py), plus the grid series of a loading shock in sand.

Run: python benchmarks/convergence_study.py [--cells 50,100,200,400,800,1600] [--no-shock]

1. Smooth problem: a Gaussian velocity pulse (A = 0.01 m/s, w = 0.05 m) in an elastic copper
   strip (yield stress 1e15 Pa), uniaxial strain between slip walls, r-z geometry; at
   T = 0.3 m / c_L the L1 error against d'Alembert's solution (two half pulses at +-c_L,
   c_L = sqrt((K + 4/3 G)/rho0)), for second-order and first-order fluxes, in r-z and planar.
2. Shock: the hydrodynamic plane impact at 200 m/s into dry sand on 100, 200, 400 cells, both
   orders: the relative error of the measured shock speed against the exact Rankine-Hugoniot
   speed (a non-smooth problem: first order at best; the second-order scheme keeps a bias).

Writes benchmarks/results/convergence_study.json and convergence_study.png (error vs h).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

import numpy as np

AMPLITUDE_M_S = 0.01
WIDTH_M = 0.05
CENTRE_M = 0.5
LENGTH_M = 1.0
TRAVEL_M = 0.3


def pulse_error(cells: int, second_order: bool, axisymmetric: bool) -> dict:
    """L1 and max error of the pulse on ``cells`` cells, relative to A w and to A."""
    from soilpen.soil import get_preset
    from soilpen.solver.mesh import rectangular_grid
    from soilpen.solver.stepper import Boundary, Numerics, Solver

    m = get_preset("copper").with_yield({"form": "constant", "yield_stress_Pa": 1.0e15})
    c_l = math.sqrt((m.density_kg_m3 * m.sound_speed_m_s**2 + 4.0 / 3.0 * m.shear_modulus_Pa)
                    / m.density_kg_m3)

    def exact(z, t):
        def v0(x):
            return AMPLITUDE_M_S * np.exp(-(((x - CENTRE_M) / WIDTH_M) ** 2))
        return 0.5 * (v0(z - c_l * t) + v0(z + c_l * t))

    h = LENGTH_M / cells
    grid = rectangular_grid(0.0, h, 0.0, LENGTH_M, 1, cells)
    bc = Boundary.free(grid.n_nodes)
    for side, normal in (("r_min", (1.0, 0.0)), ("r_max", (1.0, 0.0)),
                         ("z_min", (0.0, 1.0)), ("z_max", (0.0, 1.0))):
        bc.slip(grid.boundary_nodes(side), normal, 0.0)
    s = Solver(grid=grid, material=m.to_array(), hydrodynamic=False, boundary=bc,
               axisymmetric=axisymmetric, numerics=Numerics(second_order=second_order))
    z = s.geometry.centre_z.copy()
    s.set_velocity(0.0, exact(z, 0.0))
    t0 = time.perf_counter()
    s.run_until(TRAVEL_M / c_l)
    err = np.abs(s.cells.u_z - exact(z, s.time_s))
    return {"cells": cells, "h_m": h, "second_order": second_order,
            "axisymmetric": axisymmetric, "l1_error_relative": float(err.sum() * h
                                                                     / (AMPLITUDE_M_S * WIDTH_M)),
            "max_error_relative": float(err.max() / AMPLITUDE_M_S), "cycles": s.cycle,
            "wall_time_s": time.perf_counter() - t0, "wave_speed_m_s": c_l}


def shock_error(cells: int, second_order: bool, velocity_m_s: float = 200.0) -> dict:
    from soilpen.scenarios.plane_impact import PlaneImpactSettings, run_plane_impact

    r = run_plane_impact(PlaneImpactSettings(velocity_m_s=velocity_m_s, cells=cells,
                                             yield_form="none", second_order=second_order))
    return {"cells": cells, "h_m": r["length_m"] / cells, "second_order": second_order,
            "velocity_m_s": velocity_m_s, "shock_speed_m_s": r["shock_speed_m_s"],
            "shock_speed_expected_m_s": r["shock_speed_expected_m_s"],
            "shock_speed_error_relative": r["shock_speed_m_s"] / r["shock_speed_expected_m_s"]
            - 1.0, "shock_density_kg_m3": r["shock_density_kg_m3"],
            "shock_density_expected_kg_m3": r["shock_density_expected_kg_m3"],
            "wall_time_s": r["wall_time_s"]}


def orders(rows: list[dict], key: str) -> list[float]:
    """Observed orders log2(e_k / e_k+1) between successive grids (each twice as fine)."""
    e = np.array([row[key] for row in rows])
    h = np.array([row["h_m"] for row in rows])
    return [float(x) for x in np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])]


def figure(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2 if result["shock"] else 1, figsize=(10, 4), squeeze=False)
    ax = axes[0, 0]
    for series in result["pulse"]:
        h = [row["h_m"] for row in series["rows"]]
        e = [row["l1_error_relative"] for row in series["rows"]]
        ax.loglog(h, e, "o-", label=series["label"])
    h = np.array([row["h_m"] for row in result["pulse"][0]["rows"]])
    e0 = result["pulse"][0]["rows"][-1]["l1_error_relative"]
    ax.loglog(h, e0 * (h / h[-1]) ** 2, "k--", lw=0.8, label="slope 2")
    ax.loglog(h, e0 * 20 * (h / h[-1]), "k:", lw=0.8, label="slope 1")
    ax.set_xlabel("cell size h [m]")
    ax.set_ylabel("L1 error of u_z / (A w) [-]")
    ax.set_title("smooth elastic pulse (copper)")
    ax.legend(fontsize=8)
    if result["shock"]:
        ax = axes[0, 1]
        for series in result["shock"]:
            h = [row["h_m"] for row in series["rows"]]
            e = [abs(row["shock_speed_error_relative"]) for row in series["rows"]]
            ax.loglog(h, e, "o-", label=series["label"])
        ax.set_xlabel("cell size h [m]")
        ax.set_ylabel("|D / D_exact - 1| [-]")
        ax.set_title("hydrodynamic shock in sand, 200 m/s")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    from _report import RESULTS, write_report

    parser = argparse.ArgumentParser()
    parser.add_argument("--cells", default="50,100,200,400,800,1600")
    parser.add_argument("--shock-cells", default="100,200,400")
    parser.add_argument("--no-shock", action="store_true")
    args = parser.parse_args()
    cells = [int(x) for x in args.cells.split(",")]
    result: dict = {"pulse": [], "shock": []}
    for second_order, axisymmetric in ((True, True), (False, True), (True, False)):
        label = (f"{'second' if second_order else 'first'} order, "
                 f"{'r-z' if axisymmetric else 'planar'}")
        rows = [pulse_error(n, second_order, axisymmetric) for n in cells]
        series = {"label": label, "rows": rows,
                  "observed_orders": orders(rows, "l1_error_relative")}
        print(label, [f"{r['l1_error_relative']:.3e}" for r in rows],
              "orders", [f"{p:.2f}" for p in series["observed_orders"]], flush=True)
        result["pulse"].append(series)
    if not args.no_shock:
        shock_cells = [int(x) for x in args.shock_cells.split(",")]
        for second_order in (True, False):
            label = f"{'second' if second_order else 'first'} order"
            rows = [shock_error(n, second_order) for n in shock_cells]
            print("shock", label, [f"{r['shock_speed_error_relative']:+.4f}" for r in rows],
                  flush=True)
            result["shock"].append({"label": label, "rows": rows})
    write_report("convergence_study.json", result)
    figure(result, RESULTS / "convergence_study.png")


if __name__ == "__main__":
    main()
