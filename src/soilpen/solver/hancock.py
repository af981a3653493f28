"""The half-step state of the one-step (MUSCL-Hancock) cycle: compiled kernels.

The midpoint cycle (:mod:`soilpen.solver.stepper`) solves the nodes twice a cycle: at t^n for a
predictor that advances every cell by dt/2, then at t^{n+1/2}. The one-step cycle
(``Numerics(time_integration="hancock")``) solves them once. Its half-step state comes from each
cell alone, as in van Leer's MUSCL-Hancock scheme (Toro, *Riemann Solvers and Numerical Methods
for Fluid Dynamics*, section 14.4; for cell-centred Lagrangian schemes the same idea is Maire's
one-step predictor): the limited slopes of the cell's velocity and stress give their gradients,
and the equations of motion and the constitutive law, written for those gradients, give the
values at t^{n+1/2}:

* momentum: ``rho du/dt = div sigma`` in r-z, ``(d sigma_rr/dr + d sigma_rz/dz + (sigma_rr -
  sigma_tt)/r, d sigma_rz/dr + d sigma_zz/dz + sigma_rz/r)``, with the cell's r = V/A (the same
  hoop terms as the control-volume update: a uniform stress gives the same force);
* pressure: ``dp/dt = -K div u`` (the planar part of ``div u`` from the slopes, the hoop
  strain rate from the last cycle's node velocities, as the cell update takes it: the cell's
  own ``u_r / r`` made the cells next to the axis unstable from cfl 0.6) with the tangent bulk
  modulus of the branch the cell is on
  (loading curve when a loading soil cell is compressed, the unloading slope c_inf^2 when it
  expands; the reversible curve of a solid), never below 0 for the soil (no tension);
* deviator: the Jaumann rate, ``2 G dev(D)`` plus the rotation by the spin (to first order in
  the angle), returned radially to the yield surface of the cell's present yield stress.

Where the slopes vanish (at a shock, at an extremum) the half-step state is the state at t^n and
the fluxes are those of the first-order scheme in time, as in MUSCL-Hancock. The node positions
at t^{n+1/2} are extrapolated with the last cycle's node velocities, ``x + dt/2 U^{n-1/2}``
(second order: the error is dt/2 times an O(dt) change of velocity). The corner terms and the
node solve are then the midpoint cycle's corrector, on this state and geometry; the impedances
are those of t^n (they only weight the upwinding).

One pass computes all of it: for each cell the slopes, the half-step state and, from them, the
corner terms (``kernels._corner_terms``, the midpoint cycle's own arithmetic), then the node
solve (``kernels._gather_rows``). Writing the half-step state and the slopes out for a second
pass to read cost 37 ns per cell of the 185 of a cycle (m = 40, one thread). Pure kernels:
arrays in, arrays out, the same structure as ``kernels._corner_run`` (one run of cells per row
with constant neighbour offsets, so that LLVM vectorises it).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import prange

from soilpen.soil.layout import ADIABAT_INTERCEPT, ADIABAT_SLOPE, CINF2, EOS_GRIGORYAN, EOS_KIND
from soilpen.solver.kernels import (
    _ROW_JIT,
    _U,
    _U0,
    _U1,
    _cell_slopes,
    _corner_terms,
    _edge_row_runs,
    _gather_rows,
    _hoop_strain_rate,
    _neighbour_offsets,
    _quad_area_volume,
    _quad_values,
    _serial_twin,
    _split_rows,
    _stencil,
    _vector_runs,
    _velocity_gradient,
)

_SQRT3 = np.sqrt(3.0)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def one_step_fluxes(ni, nj, n_blocks, half_dt, axisymmetric, second_order, mat, hydrodynamic,
                    node_r, node_z, prev_vel_r, prev_vel_z, area, volume, u_r, u_z, s_rr, s_zz,
                    s_rz, p, rho, rho_star, z_long, z_shear, shear_strength, corner, bc_kind,
                    bc_nr, bc_nz, bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z,
                    force_r, force_z, o_r, o_z, o_area, o_volume, o_s_rr, o_s_zz, o_p):
    """The fluxes of the one-step cycle (module docstring): corner terms at t^{n+1/2} and the
    node solve, as ``kernels.nodal_fluxes`` gives them for the midpoint cycle's corrector.

    Inputs: the nodes at t^n and the node velocities ``prev_vel_*`` the impedances are judged
    with and the half-step nodes extrapolated with [m, m/s]; the cells at t^n (``area``
    [m^2], ``volume`` [m^3 per radian, or the area if planar], velocity, stress deviator,
    pressure, densities, impedances, yield stress in shear: ``soilpen.solver.stepper.CellState``);
    the boundary conditions. Outputs: ``corner`` and the node systems, velocities and
    boundary forces (``kernels.nodal_fluxes``); the half-step nodes ``o_r``, ``o_z`` and their
    cells' area and volume; each cell's half-step deviator and pressure where the cell update
    needs them (``o_s_rr``, ``o_s_zz``, ``o_p`` [Pa]: the hoop stress). Rows are cut into
    ``n_blocks`` blocks, one per thread; the results do not depend on the blocks.
    """
    nu = _U(ni)
    nb = min(max(n_blocks, 1), nj)
    soil = mat[EOS_KIND] == EOS_GRIGORYAN
    # tuples: a call with more than ~30 arguments is compiled to CALL_FUNCTION_EX, which
    # numba cannot inline (kernels._corner_run)
    opts = (half_dt, axisymmetric, second_order, soil, mat[CINF2], hydrodynamic,
            mat[ADIABAT_INTERCEPT], mat[ADIABAT_SLOPE])
    nodes = (node_r, node_z, prev_vel_r, prev_vel_z)
    cells = (u_r, u_z, s_rr, s_zz, s_rz, p, rho, rho_star, z_long, z_shear, shear_strength,
             area, volume)
    outs = (o_area, o_volume, o_s_rr, o_s_zz, o_p)
    for blk in prange(nb):
        j0 = blk * nj // nb
        j1 = (blk + 1) * nj // nb
        for j in range(j0, j1 + 1 if j1 == nj else j1):
            row = _U(j) * (nu + _U1)
            for i in range(nu + _U1):
                nd = row + i
                o_r[nd] = node_r[nd] + half_dt * prev_vel_r[nd]
                o_z[nd] = node_z[nd] + half_dt * prev_vel_z[nd]
        _one_step_rows(j0, j1, ni, nj, opts, nodes, cells, outs, corner)
        # the node rows whose cells are all in this block (kernels.nodal_fluxes)
        _gather_rows(j0 if j0 == 0 else j0 + 1, j1 + 1 if j1 == nj else j1, ni, nj, corner,
                     bc_kind, bc_nr, bc_nz, bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r,
                     vel_z, force_r, force_z)
    for blk in prange(1, nb):
        j = blk * nj // nb
        _gather_rows(j, j + 1, ni, nj, corner, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                     m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)


@numba.njit(cache=True, error_model="numpy")
def _one_step_rows(j0, j1, ni, nj, opts, nodes, cells, outs, corner):
    """The cell rows ``j0 <= j < j1`` of :func:`one_step_fluxes`: the grid's first and last
    rows one by one (:func:`_one_step_row`), the rows between them in one call of the row
    function (``kernels._corner_rows`` says why)."""
    first, ja, jb, last = _split_rows(j0, j1, nj)
    if first:
        _one_step_row(0, ni, nj, opts, nodes, cells, outs, corner)
    if jb > ja:
        nu = _U(ni)
        _one_step_call((_U(ja), _U(jb), nu, _vector_runs(_U0, nu), True, True, True, True),
                       opts, nodes, cells, outs, corner)
    if last:
        _one_step_row(nj - 1, ni, nj, opts, nodes, cells, outs, corner)


@numba.njit(cache=True, error_model="numpy")
def _one_step_row(j, ni, nj, opts, nodes, cells, outs, corner):
    """Row ``j`` of :func:`one_step_fluxes`, any row, cut into runs as ``kernels._corner_row``
    cuts it (one run whose first and last cells read across the row's end and ignore what they
    read; the grid's first and last cells alone)."""
    ju = _U(j)
    for runs, read_l, read_r in _edge_row_runs(j, ni, nj):
        if runs[0][0] < runs[0][1]:
            _one_step_call((ju, ju + _U1, _U(ni), runs, read_l, read_r, j > 0, j < nj - 1),
                           opts, nodes, cells, outs, corner)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _one_step_call(run, opts, nodes, cells, outs, corner):
    """:func:`_one_step_run` with the arrays out of their tuples (inlined by numba)."""
    node_r, node_z, prev_vel_r, prev_vel_z = nodes
    (u_r, u_z, s_rr, s_zz, s_rz, p, rho, rho_star, z_long, z_shear, shear_strength, area,
     volume) = cells
    o_area, o_volume, o_s_rr, o_s_zz, o_p = outs
    _one_step_run(run, opts, node_r, node_z, prev_vel_r, prev_vel_z, u_r, u_z, s_rr, s_zz, s_rz,
                  p, rho, rho_star, z_long, z_shear, shear_strength, area, volume, o_area,
                  o_volume, o_s_rr, o_s_zz, o_p, corner)


@numba.njit(**_ROW_JIT)
def _one_step_run(run, opts, node_r, node_z, prev_vel_r, prev_vel_z, u_r, u_z, s_rr, s_zz,
                  s_rz, p, rho, rho_star, z_long, z_shear, shear_strength, area, volume, o_area,
                  o_volume, o_s_rr, o_s_zz, o_p, corner):
    """Cells ``start <= i < end`` of each run of ``runs`` (two) of the rows
    ``j_lo <= ju < j_hi`` (:func:`_one_step_row`), ``run`` =
    (j_lo, j_hi, nu, runs, read_l, read_r, has_d, has_u). The arrays are arguments of their
    own, not in tuples, so that they are declared ``noalias`` (kernels._row_jit_options): in a
    tuple they are not, and LLVM guards the loop with run-time overlap checks that keep rows
    shorter than about 100 cells scalar."""
    j_lo, j_hi, nu, runs, read_l, read_r, has_d, has_u = run
    half_dt, axisymmetric, second_order, soil, cinf2, hydrodynamic, a_ad, b_ad = opts
    offsets = _neighbour_offsets(nu, read_l, read_r, has_d, has_u)
    for ju in range(j_lo, j_hi):
        for i_start, i_end in runs:
            for i in range(i_start, i_end):
                c, has_l, has_r, cl, cr_, cd, cu, n0, n1, n2, n3 = _stencil(ju, nu, i, offsets)
                r0, r1, r2, r3, z0, z1, z2, z3 = _quad_values(node_r, node_z, n0, n1, n2, n3)
                v0r, v1r, v2r, v3r, v0z, v1z, v2z, v3z = _quad_values(prev_vel_r, prev_vel_z,
                                                                      n0, n1, n2, n3)
                pc = p[c]
                srr0 = s_rr[c]
                szz0 = s_zz[c]
                srz0 = s_rz[c]
                ur0 = u_r[c]
                uz0 = u_z[c]
                # the limited logical slopes the midpoint cycle's corner terms take
                slopes = _cell_slopes(
                    has_l, has_r, has_d, has_u, second_order,
                    (ur0, u_r[cl], u_r[cr_], u_r[cd], u_r[cu]),
                    (uz0, u_z[cl], u_z[cr_], u_z[cd], u_z[cu]),
                    (srr0, s_rr[cl], s_rr[cr_], s_rr[cd], s_rr[cu]),
                    (szz0, s_zz[cl], s_zz[cr_], s_zz[cd], s_zz[cu]),
                    (srz0, s_rz[cl], s_rz[cr_], s_rz[cd], s_rz[cu]),
                    (pc, p[cl], p[cr_], p[cd], p[cu]))
                rc = rho[c]
                zl = z_long[c]
                zs = z_shear[c]
                tau = shear_strength[c]
                # the hoop strain rate as the cell update takes it: the r-weighted volume
                # rate of the node velocities less their planar divergence (docs/solver.md,
                # "The one-step cycle": the cell's own u_r / r made the cells next to the axis
                # unstable from cfl 0.6)
                a_n = area[c]
                v_n = volume[c]
                g_rr, _, _, g_zz = _velocity_gradient(r0, r1, r2, r3, z0, z1, z2, z3, v0r, v1r, v2r,
                                                      v3r, v0z, v1z, v2z, v3z, a_n)
                hoop_rate = (_hoop_strain_rate(r0, r1, r2, r3, z0, z1, z2, z3, v0r, v1r, v2r, v3r,
                                               v0z, v1z, v2z, v3z, v_n, g_rr, g_zz)
                             if axisymmetric else 0.0)
                ph, hrr, hzz, hrz, hur, huz = _half_step_cell(
                    half_dt, axisymmetric, soil, cinf2, hydrodynamic,
                    (ur0, uz0, srr0, szz0, srz0, pc, rc, zl, zs, tau, a_n / v_n, hoop_rate),
                    slopes, (r0, r1, r2, r3, z0, z1, z2, z3))
                o_s_rr[c] = hrr
                o_s_zz[c] = hzz
                o_p[c] = ph
                # the cell at the half-step nodes: the flux geometry of the cycle
                r0h = r0 + half_dt * v0r
                r1h = r1 + half_dt * v1r
                r2h = r2 + half_dt * v2r
                r3h = r3 + half_dt * v3r
                z0h = z0 + half_dt * v0z
                z1h = z1 + half_dt * v1z
                z2h = z2 + half_dt * v2z
                z3h = z3 + half_dt * v3z
                a_h, v_h = _quad_area_volume(r0h, r1h, r2h, r3h, z0h, z1h, z2h, z3h, axisymmetric)
                o_area[c] = a_h
                o_volume[c] = v_h
                res = _corner_terms(
                    axisymmetric, soil, a_ad, b_ad, hur, huz, hrr - ph, hzz - ph, hrz,
                    slopes, (zl, zs, rc, rho_star[c], tau), (r0h, r1h, r2h, r3h),
                    (z0h, z1h, z2h, z3h),
                    (v0r, v0z, v1r, v1z, v2r, v2z, v3r, v3z))
                for k in range(4):
                    for q in range(5):
                        corner[k, q, c] = res[5 * k + q]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _half_step_cell(half_dt, axisymmetric, soil, cinf2, hydrodynamic, cell, slopes, geometry):
    """(p, s_rr, s_zz, s_rz, u_r, u_z) of one cell half a step on, from its state
    ``cell`` = (u_r, u_z, s_rr, s_zz, s_rz, p, rho, z_long, z_shear, shear strength, A / V,
    hoop strain rate [1/s]: from the last cycle's node velocities, :func:`_one_step_run`),
    the logical slopes of u_r, u_z, sigma_rr, sigma_zz, sigma_rz (each in i then j) and its
    nodes at t^n (r0..r3, z0..z3): the module docstring's equations."""
    ur0, uz0, srr0, szz0, srz0, pc, rc, zl, zs, tau, inv_rc, hoop_rate = cell
    ur_i, ur_j, uz_i, uz_j, grr_i, grr_j, gzz_i, gzz_j, grz_i, grz_j = slopes
    r0, r1, r2, r3, z0, z1, z2, z3 = geometry
    # logical -> physical gradients: q_i = grad q . x_i, q_j = grad q . x_j, with the cell's
    # logical axes x_i = (x1 + x2 - x0 - x3) / 2, x_j = (x2 + x3 - x0 - x1) / 2
    ri = 0.5 * (r1 + r2 - r0 - r3)
    zi = 0.5 * (z1 + z2 - z0 - z3)
    rj = 0.5 * (r2 + r3 - r0 - r1)
    zj = 0.5 * (z2 + z3 - z0 - z1)
    inv_det = 1.0 / (ri * zj - zi * rj)
    dur_dr = (ur_i * zj - ur_j * zi) * inv_det
    dur_dz = (ri * ur_j - rj * ur_i) * inv_det
    duz_dr = (uz_i * zj - uz_j * zi) * inv_det
    duz_dz = (ri * uz_j - rj * uz_i) * inv_det
    dsrr_dr = (grr_i * zj - grr_j * zi) * inv_det
    dszz_dz = (ri * gzz_j - rj * gzz_i) * inv_det
    dsrz_dr = (grz_i * zj - grz_j * zi) * inv_det
    dsrz_dz = (ri * grz_j - rj * grz_i) * inv_det
    # momentum, with the hoop terms at the cell's r = V / A (those of the control-volume
    # update for a uniform stress: sigma_rr - sigma_tt = 2 s_rr + s_zz)
    inv_rc = inv_rc if axisymmetric else 0.0
    f_r = dsrr_dr + dsrz_dz + (2.0 * srr0 + szz0) * inv_rc
    f_z = dsrz_dr + dszz_dz + srz0 * inv_rc
    hur = ur0 + half_dt * f_r / rc
    huz = uz0 + half_dt * f_z / rc
    # pressure: the tangent bulk modulus of the branch (kernels: z_long = rho c_L,
    # z_shear = sqrt(rho G), c_L^2 = c_b^2 + 4/3 G / rho); the soil unloads along c_inf^2
    div = dur_dr + duz_dz + hoop_rate
    g_mod = zs * zs / rc
    k_tan = (zl * zl - 4.0 / 3.0 * zs * zs) / rc
    k_bulk = rc * cinf2 if (soil and div > 0.0) else k_tan
    ph = pc - half_dt * k_bulk * div
    ph = (0.0 if ph < 0.0 else ph) if soil else ph
    # deviator: Jaumann rate to first order in the rotation angle, elastic trial, radial
    # return to the present yield stress (soil.kernels.deviator_update_rotated)
    theta = half_dt * 0.5 * (dur_dz - duz_dr)
    third = div / 3.0
    g2dt = 2.0 * g_mod * half_dt
    t_rr = srr0 + 2.0 * theta * srz0 + g2dt * (dur_dr - third)
    t_zz = szz0 - 2.0 * theta * srz0 + g2dt * (duz_dz - third)
    t_rz = srz0 + theta * (szz0 - srr0) + g2dt * 0.5 * (dur_dz + duz_dr)
    t_tt = -(t_rr + t_zz)
    norm2 = t_rr * t_rr + t_zz * t_zz + t_tt * t_tt + 2.0 * t_rz * t_rz
    sy = tau * _SQRT3
    limit2 = (2.0 / 3.0) * sy * sy
    k = np.sqrt(limit2 / norm2) if norm2 > limit2 else 1.0
    k = 0.0 if hydrodynamic else k
    return ph, k * t_rr, k * t_zz, k * t_rz, hur, huz


one_step_fluxes_serial = _serial_twin(one_step_fluxes, "one_step_fluxes_serial")
