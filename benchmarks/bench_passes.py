"""Where a solver cycle's time goes: ns per cell of each pass of one stage, at several grids.

Run: python benchmarks/bench_passes.py [--m 10,20,40] [--repeats 20]
Writes benchmarks/results/solver_passes.json (and prints it).

The problem is the one of ``soilpen bench`` (flat head, 335 m/s, rigid 5 d container, square
cells; m = 40 is its 80 000 cells). After 30 cycles the arguments of the corrector's two serial
kernels (``nodal_fluxes_serial``, ``advance_cells_serial``) are captured, and each kernel and
each of its passes over the rows is timed on them alone, one thread, ``repeats`` times (best and
median). A cycle is two such stages plus the contact and the stepper's checks, so a cycle's ns per
cell is about twice the sum of the two kernels.

Two questions it answers (docs/solver.md, "Performance"):

* is the cycle bound by memory bandwidth or by arithmetic? At m = 10 (5 000 cells, about 3 MB of
  state, inside the 16 MB third-level cache) against m = 40 (80 000 cells, about 50 MB);
* what do the limited slopes cost? ``corner_pass_first_order`` is the corner pass compiled with
  ``second_order = False`` as a constant (the slopes and the neighbours' loads are then gone from
  the loop; passing ``False`` at run time does not remove them, both sides of the select run).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import types

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def _first_order_corner_run(kern):
    """``kern._corner_run`` compiled again with ``second_order`` a constant False: a copy of
    the function whose ``_corner_cell`` is a wrapper that passes False on (inlined in numba's
    IR, so LLVM folds the branch)."""
    import numba

    inner = kern._corner_cell

    @numba.njit(cache=False, error_model="numpy", inline="always")
    def corner_cell_first_order(has_l, has_r, has_d, has_u, axisymmetric, second_order, soil,
                                a_ad, b_ad, ur5, uz5, rr5, zz5, rz5, p5, cell, rn, zn, vel):
        return inner(has_l, has_r, has_d, has_u, axisymmetric, False, soil, a_ad, b_ad,
                     ur5, uz5, rr5, zz5, rz5, p5, cell, rn, zn, vel)

    f = kern._corner_run.py_func
    glb = dict(f.__globals__, _corner_cell=corner_cell_first_order)
    g = types.FunctionType(f.__code__, glb, "corner_run_first_order", f.__defaults__,
                           f.__closure__)
    return numba.njit(cache=False, error_model="numpy", **kern._ROW_NOALIAS)(g)


def _drivers(kern):
    """Loops over the rows that call one pass of a stage kernel (the same row functions)."""
    import numba

    u = kern._U
    corner_run_fo = _first_order_corner_run(kern)

    @numba.njit(cache=False)
    def corner_pass(ni, nj, *a):
        kern._corner_rows(0, nj, ni, nj, *a)

    def interior_corner_pass(corner_run):
        """The interior cells of the interior rows (the loop LLVM vectorises) through
        ``corner_run``."""

        @numba.njit(cache=False)
        def drive(ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz, p, z_long,
                  z_shear, shear_strength, second_order, rho, rho_star, mat, pvr, pvz, corner):
            soil = mat[kern.EOS_KIND] == kern.EOS_GRIGORYAN
            a_ad = mat[kern.ADIABAT_INTERCEPT]
            b_ad = mat[kern.ADIABAT_SLOPE]
            nu = u(ni)
            corner_run(u(1), u(nj - 1), nu, kern._vector_runs(kern._U1, nu - kern._U1), True,
                       True, True, True, axisymmetric, second_order, soil, a_ad, b_ad, node_r,
                       node_z, u_r, u_z, s_rr, s_zz, s_rz, p, z_long, z_shear, shear_strength,
                       rho, rho_star, pvr, pvz, corner)

        return drive

    corner_pass_interior = interior_corner_pass(kern._corner_run)
    corner_pass_first_order = interior_corner_pass(corner_run_fo)

    @numba.njit(cache=False)
    def gather_pass(ni, nj, *a):
        kern._gather_rows(0, nj + 1, ni, nj, *a)

    @numba.njit(cache=False)
    def move_pass(ni, nj, *a):
        kern._move_rows(kern._U0, u(nj + 1), u(nj), u(ni), *a)

    @numba.njit(cache=False)
    def kinematics_pass(ni, nj, *a):
        kern._kinematics_run(kern._U0, u(nj), u(ni), kern._vector_runs(kern._U0, u(ni)), *a)

    @numba.njit(cache=False)
    def state_pass(ni, nj, *a):
        kern._state_run(kern._U0, u(nj), u(ni), *a)

    @numba.njit(cache=False)
    def response_pass(ni, nj, *a):
        kern._response_run(kern._U0, u(nj), u(ni), *a)

    return {"corner": corner_pass, "corner_interior": corner_pass_interior,
            "corner_first_order": corner_pass_first_order, "gather": gather_pass,
            "move": move_pass, "kinematics": kinematics_pass, "state": state_pass,
            "response": response_pass}


def _time(f, args, n_cells, repeats):
    f(*args)  # compile / warm
    blocks = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f(*args)
        blocks.append((time.perf_counter() - t0) / n_cells * 1e9)
    return {"best": min(blocks), "median": statistics.median(blocks)}


def measure(m: int, repeats: int, drivers, kern) -> dict:
    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings

    settings = ReversedSettings(head="flat", velocity_m_s=335.0, cells_per_radius=m,
                                final_depth_ratio=1.5)
    run = ReversedRun(settings)
    solver = run.solver
    for _ in range(30):
        info = solver.step()
        run.contact.tip_z_m += settings.velocity_m_s * info.dt_s
    captured = {}
    fluxes, advance = kern.nodal_fluxes_serial, kern.advance_cells_serial

    def grab_fluxes(*a):
        captured["fluxes"] = a
        return fluxes(*a)

    def grab_advance(*a):
        captured["advance"] = a
        return advance(*a)

    kern.nodal_fluxes_serial, kern.advance_cells_serial = grab_fluxes, grab_advance
    try:
        solver.step()  # the corrector's arguments are the last captured
    finally:
        kern.nodal_fluxes_serial, kern.advance_cells_serial = fluxes, advance
    fa = captured["fluxes"]
    aa = captured["advance"]
    ni, nj = fa[0], fa[1]
    n = ni * nj
    flux_args = fa[3:]  # after ni, nj, n_blocks
    corner_args, gather_args = flux_args[:19], flux_args[18:]
    (_, _, _, axisymmetric, dt, mat, hydrodynamic, cfl, mvc, node_r, node_z, area, volume,
     f_s_rr, f_s_zz, f_p, corner, vel_r, vel_z, start_r, start_z, mass, u_r, u_z, s_rr, s_zz,
     s_rz, rho_star, e_int, w_plastic, start_volume, rate_rr, rate_zz, rate_tt, rate_rz,
     spin_rz, rot_cos, rot_sin, o_r, o_z, o_area, o_volume, o_centre_r, o_centre_z, o_size,
     o_u_r, o_u_z, o_s_rr, o_s_zz, o_s_rz, o_rho, o_rho_star, o_e_int, o_w_plastic, o_p,
     o_z_long, o_z_shear, o_c_long, o_shear_strength, o_dt, o_bad) = aa
    passes = {
        "nodal_fluxes": (fluxes, fa),
        "corner_pass": (drivers["corner"], (ni, nj, *corner_args)),
        "corner_pass_interior": (drivers["corner_interior"], (ni, nj, *corner_args)),
        "corner_pass_interior_first_order": (drivers["corner_first_order"],
                                             (ni, nj, *corner_args)),
        "gather_pass": (drivers["gather"], (ni, nj, *gather_args)),
        "advance_cells": (advance, aa),
        "move_pass": (drivers["move"], (ni, nj, start_r, start_z, vel_r, vel_z, dt,
                                        axisymmetric, o_r, o_z, o_area, o_volume, o_centre_r,
                                        o_centre_z, o_size)),
        "kinematics_pass": (drivers["kinematics"],
                            (ni, nj, axisymmetric, dt, node_r, node_z, area, volume, f_s_rr,
                             f_s_zz, f_p, corner, vel_r, vel_z, mass, u_r, u_z, e_int, o_volume,
                             o_u_r, o_u_z, o_e_int, o_rho, rate_rr, rate_zz, rate_tt, rate_rz,
                             spin_rz)),
        "state_pass": (drivers["state"], (ni, nj, hydrodynamic, dt, mat, rho_star, o_volume,
                                          spin_rz, o_rho, o_rho_star, o_p, o_c_long,
                                          o_shear_strength, rot_cos, rot_sin)),
        "response_pass": (drivers["response"],
                          (ni, nj, hydrodynamic, dt, mat, cfl, mvc, s_rr, s_zz, s_rz,
                           w_plastic, start_volume, o_volume, o_size, rate_rr, rate_zz,
                           rate_tt, rate_rz, rot_cos, rot_sin, o_u_r, o_u_z, o_s_rr, o_s_zz,
                           o_s_rz, o_rho, o_rho_star, o_w_plastic, o_p, o_z_long, o_z_shear,
                           o_c_long, o_shear_strength, o_dt, o_bad)),
    }
    # the interior passes divide by the interior cells they cover; every pass writes the
    # corrector's outputs again from the same inputs (the solver is not stepped afterwards)
    interior = (nj - 2) * (ni - 2)
    out = {"cells_per_radius": m, "cells": n}
    for name, (f, args) in passes.items():
        out[name + "_ns_per_cell"] = _time(f, args, interior if "interior" in name else n,
                                           repeats)
    return out


def main() -> None:
    from _report import write_report
    from soilpen.solver import kernels as kern
    from soilpen.solver.stepper import set_threads

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", default="10,20,40", help="cells per head radius, comma-separated")
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    set_threads(1)
    drivers = _drivers(kern)
    grids = [measure(int(m), args.repeats, drivers, kern) for m in args.m.split(",")]
    write_report("solver_passes.json", {
        "problem": "soilpen bench's (flat head, 335 m/s, 5 d x 5 d rigid container), "
                   "the corrector stage after 31 cycles, one thread, serial kernels",
        "repeats": args.repeats, "grids": grids})


if __name__ == "__main__":
    main()
