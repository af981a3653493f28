"""Compiled kernels of the cell-centred Lagrangian Godunov scheme in r-z (DESIGN section 4).

Pure functions over flat arrays (structure of arrays): they read arrays and numbers and write
into preallocated output arrays. No configuration, no I/O, no printing; the stepper
(``soilpen.solver.stepper``) owns time-step control, boundary data and failure handling.

The scheme (a nodal-solver scheme in the family of Maire's EUCCLHYD and Despres' GLACE,
extended to a full stress tensor and to the control-volume form of r-z geometry):

* Volumes are per radian, ``V = int r dA`` (axisymmetric) or ``V = A`` (planar); masses are
  fixed per cell, density is ``m / V(x)``: geometric conservation holds by construction.
* The corner vector of cell c at node p is ``C_pc = dV_c/dx_p = L- n- + L+ n+``, the sum over the
  two half-edges of c that meet at p of their r-weighted length ``L`` times their outward unit
  normal ``n`` (for an edge p-q: ``L = |pq| (2 r_p + r_q) / 6``, the integral of the nodal hat
  function times r along the edge).
* At each node an approximate Riemann solver: the traction on a half-edge seen from cell c is
  ``sigma_c n + Z_c (U_p - U_c)`` with the impedance matrix ``Z_c = Z_L n n^T + Z_S (I - n n^T)``
  (longitudinal and shear impedances of the cell). The node is massless, so the corner forces
  ``F_pc = sigma_c C_pc + M_pc (U_p - U_c)`` sum to the boundary force at p; in the interior to
  zero, which gives ``M_p U_p = sum_c (M_pc U_c - sigma_c C_pc)``. Boundary constraints (axis,
  walls, pistons) are applied to that 2x2 system, so their reaction forces come out of it.
* Cell momentum: ``m dU_c/dt = sum_p F_pc - sigma_tt A_c e_r`` (the hoop term of the r-z
  divergence in control-volume form; it balances ``sum_p sigma C_pc`` for a hydrostatic state).
  Internal energy: ``m de/dt = sum_p F_pc.(U_p - U_c*) + sigma_tt A_c U_r*``: with the
  time-centred cell velocity ``U*`` the total energy changes exactly by the work of the boundary
  forces, so energy bookkeeping is a real check of every other term.
* Second order in smooth flow: cell velocities and stresses are reconstructed linearly to the
  nodes (least-squares gradients limited by Barth-Jespersen, so the scheme falls back to the
  first-order Godunov fluxes at discontinuities) and time is advanced by a midpoint
  predictor-corrector (see the stepper).

Stresses are total Cauchy stresses, tension positive: ``sigma = s - p I``.
"""

from __future__ import annotations

import math
import os
import types

import llvmlite.binding as llvm
import numba
import numpy as np
from numba import prange

from soilpen.soil.kernels import (
    deviator_update_rotated,
    eos_state,
    rotation_cos_sin,
    shear_modulus,
    update_max_density,
    yield_stress,
)
from soilpen.soil.layout import ADIABAT_INTERCEPT, ADIABAT_SLOPE, EOS_GRIGORYAN, EOS_KIND

_INV_SQRT3 = 1.0 / np.sqrt(3.0)

# Threads of the OpenMP layer (numba's when TBB is absent, GNU libgomp) wait passively between
# parallel regions unless the user says otherwise. Spinning, libgomp's default, slows runs that
# share the cores (two 2-thread runs on 2 cores: medians 902 and 532 ns per cell and cycle
# against 552 and 382 passive); passive waiting was also the fastest choice measured alone,
# faster than the workqueue layer (2 threads, 20 000 cells: 160-195 against 170-410 ns; a whole
# m = 20 run 41 against 54 s: docs/solver.md, "Performance"). libgomp reads the variable when
# numba first loads it, at the first parallel kernel, so setting it here is in time unless the
# process has used OpenMP already.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# LLVM's loop vectorizer gives up on a loop whose arrays it cannot prove disjoint with at most
# a handful of run-time address checks (8 by default): the cell loops read and write some forty
# arrays, so without this they stay scalar. With it the corner terms run about four times faster
# (AVX2/AVX-512). The checks are exact (a failed one takes the scalar loop) and no
# floating-point reassociation is allowed, so results do not change. The option is global to
# LLVM in this process: it lets other numba code vectorise more too, and nothing else.
llvm.set_option("soilpen", "-runtime-memory-check-threshold=4096")
llvm.set_option("soilpen", "-vectorize-memory-check-threshold=4096")

# The row functions (``_corner_run``, ``_gather_run``, ``_kinematics_run``, ...) hold the hot
# loops. Their array arguments are declared ``noalias``, the C ``restrict``: without it LLVM
# guards each vectorised loop with run-time overlap checks of every written array against every
# other one (hundreds for the corner loop, paid once per row), and for rows shorter than about
# 60 to 100 cells its cost model then keeps the scalar loop: at m = 10 (50 cells per row) a
# full cycle took 1120 ns per cell instead of 620 (Zen 2; m = 20: 700 instead of 520; no
# change at 200 cells per row). The contract that makes it valid: no array a row function
# writes is also passed to it as another argument (the stepper's buffers are all distinct;
# tests/test_solver_vectorised.py checks the attribute). numba applies the same flag to its own
# parallel-loop functions when its alias analysis finds no aliases; for user functions it has
# no public option, so the flag's option is registered here, and where a numba version lacks
# the flag the kernels compile without it (correct, slower on short rows).
def _row_jit_options() -> dict:
    try:
        from numba.core import compiler, cpu, options
        if not hasattr(compiler.Flags, "noalias"):
            return {}
        if not isinstance(getattr(cpu.CPUTargetOptions, "_soilpen_noalias", None),
                          options.TargetOptions.Mapping):
            cpu.CPUTargetOptions._soilpen_noalias = options.TargetOptions.Mapping("noalias")
        return {"_soilpen_noalias": True}
    except (ImportError, AttributeError):  # pragma: no cover - other numba internals
        return {}


_ROW_NOALIAS = _row_jit_options()
_ROW_JIT = {"cache": True, "error_model": "numpy", **_ROW_NOALIAS}

# Array indices are unsigned: numba wraps a negative signed index around (a compare and a
# select on every access), which also keeps LLVM from seeing contiguous loads.
_U = np.uint64
_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U2 = np.uint64(2)



_PROBE_LOOP_IR = r"""
define void @soilpen_vector_width_probe(ptr noalias nocapture readonly %a,
                                        ptr noalias nocapture %b, i64 %n) {
entry:
  %any = icmp sgt i64 %n, 0
  br i1 %any, label %loop, label %exit
loop:
  %i = phi i64 [0, %entry], [%next, %loop]
  %pa = getelementptr inbounds double, ptr %a, i64 %i
  %x = load double, ptr %pa, align 8
  %y = fmul double %x, 3.0
  %pb = getelementptr inbounds double, ptr %b, i64 %i
  store double %y, ptr %pb, align 8
  %next = add nuw nsw i64 %i, 1
  %more = icmp slt i64 %next, %n
  br i1 %more, label %loop, label %exit
exit:
  ret void
}
"""


def _loop_vector_width() -> int:
    """Doubles per vector in numba's vectorised loops on this machine: 8 where LLVM's tuning
    for the target CPU uses 512-bit registers (AVX-512 on Zen 4 and 5), else 4 (AVX2; also
    Intel's AVX-512 CPUs, which LLVM tunes to prefer 256 bits). Found by compiling a one-line
    loop with numba's own target machine (16 ms): the width is a property of LLVM's tuning,
    which the CPU's feature list does not show. It sets only how rows are cut into runs
    (:func:`_vector_runs`), never a result."""
    try:
        from numba.core.registry import cpu_target

        machine = cpu_target.target_context.codegen()._tm
        module = llvm.parse_assembly(_PROBE_LOOP_IR)
        tuning = llvm.create_pipeline_tuning_options(3)
        tuning.loop_vectorization = True
        builder = llvm.create_pass_builder(machine, tuning)
        builder.getModulePassManager().run(module, builder)
        return 8 if "zmm" in machine.emit_assembly(module) else 4
    except Exception:  # pragma: no cover - other numba or llvmlite internals, other targets
        return 4


# Whole vectors of a row loop, and the shortest remainder worth a second run of one whole
# vector (the overlap computed twice, :func:`_vector_runs`): two cells on either width. On Zen 5
# (AVX-512) a remainder cell costs about 80 ns in LLVM's scalar epilogue and one vector of eight
# about 140 ns inside a row function's loop (2026-12-24: in-process A/B of the one-step cycle on
# the identification's grid, a threshold of two cells 0.90 times the time with five); on Zen 2
# (AVX2), runs of one to four cells cost 226, 375, 565 and 328 ns, the last one vector.
_VECTOR_WIDTH = _loop_vector_width()
_VW = np.uint64(_VECTOR_WIDTH)
_VW_REMAINDER = _U2


@numba.njit(cache=True, error_model="numpy", inline="always")
def _vector_runs(lo, hi):
    """The run ``lo <= i < hi`` of a vectorised row loop as two runs ``(start, end)``: whole
    vectors (``_VW`` cells, the loops' vector width on this machine), then the last whole
    vector again where the remainder is at least ``_VW_REMAINDER`` cells (otherwise the second
    run is empty and the first keeps LLVM's scalar remainder). The cells of the overlap are
    computed twice with the same numbers, which is cheaper than the scalar remainder. A run of
    fewer cells than a vector stays one scalar run. Only for loops whose writes do not feed
    their own reads. The width changes how a row is cut, never a result
    (tests/test_solver_blocks.py)."""
    body = (hi - lo) // _VW * _VW
    if body == _U0 or hi - lo - body < _VW_REMAINDER:
        return (lo, hi), (hi, hi)
    return (lo, lo + body), (hi - _VW, hi)

BC_FREE = 0
BC_SLIP = 1
BC_FIXED = 2

@numba.njit(cache=True, error_model="numpy", inline="always")
def _quad_area_volume(r0, r1, r2, r3, z0, z1, z2, z3, axisymmetric):
    """(signed area [m^2], signed volume per radian [m^3], or the area if planar) of the
    quadrilateral 0-1-2-3, positive counter-clockwise: the exact r-weighted polygon integral
    of :func:`cell_geometry` (also the remap's swept volumes, soilpen.solver.rezone)."""
    x01 = r0 * z1 - r1 * z0
    x12 = r1 * z2 - r2 * z1
    x23 = r2 * z3 - r3 * z2
    x30 = r3 * z0 - r0 * z3
    a = 0.5 * (x01 + x12 + x23 + x30)
    if axisymmetric:
        vol = ((r0 + r1) * x01 + (r1 + r2) * x12 + (r2 + r3) * x23 + (r3 + r0) * x30) / 6.0
    else:
        vol = a
    return a, vol


@numba.njit(cache=True, error_model="numpy", inline="always")
def _quad_geometry(r0, r1, r2, r3, z0, z1, z2, z3, axisymmetric):
    """(area [m^2], volume per radian [m^3] (or the area if planar), centre r, centre z [m],
    size [m]) of the quadrilateral 0-1-2-3 (counter-clockwise); see :func:`cell_geometry`."""
    a, vol = _quad_area_volume(r0, r1, r2, r3, z0, z1, z2, z3, axisymmetric)
    cr = 0.25 * (r0 + r1 + r2 + r3)
    cz = 0.25 * (z0 + z1 + z2 + z3)
    # smallest edge, and area / longest diagonal (small for sheared or flattened cells)
    e0 = np.sqrt((r1 - r0) ** 2 + (z1 - z0) ** 2)
    e1 = np.sqrt((r2 - r1) ** 2 + (z2 - z1) ** 2)
    e2 = np.sqrt((r3 - r2) ** 2 + (z3 - z2) ** 2)
    e3 = np.sqrt((r0 - r3) ** 2 + (z0 - z3) ** 2)
    d0 = np.sqrt((r2 - r0) ** 2 + (z2 - z0) ** 2)
    d1 = np.sqrt((r3 - r1) ** 2 + (z3 - z1) ** 2)
    h = min(min(e0, e1), min(e2, e3))
    dmax = max(d0, d1)
    if dmax > 0.0:
        h = min(h, 2.0 * a / dmax)
    return a, vol, cr, cz, h


@numba.njit(parallel=True, cache=True, error_model="numpy")
def cell_geometry(node_r, node_z, ni, n_cells, axisymmetric,
                  area, volume, centre_r, centre_z, size):
    """Planar area A [m^2], volume V per radian [m^3] (or A if planar), node-average centre
    [m] and a length scale (the smallest edge or height, for the CFL condition) of each cell.

    The r-weighted volume of a polygon is exact: ``V = 1/6 sum (r_i + r_k)(r_i z_k - r_k z_i)``
    over its edges i -> k (counter-clockwise).
    """
    nj = n_cells // ni
    for j in prange(nj):
        for i in range(ni):
            c = j * ni + i
            n0 = j * (ni + 1) + i
            n1 = n0 + 1
            n2 = n0 + ni + 2
            n3 = n0 + ni + 1
            a, vol, cr, cz, h = _quad_geometry(node_r[n0], node_r[n1], node_r[n2], node_r[n3],
                                               node_z[n0], node_z[n1], node_z[n2], node_z[n3],
                                               axisymmetric)
            area[c] = a
            volume[c] = vol
            centre_r[c] = cr
            centre_z[c] = cz
            size[c] = h


@numba.njit(**_ROW_JIT)
def _move_rows(j_lo, j_hi, j_cells, nu, r0, z0, vel_r, vel_z, dt, axisymmetric, r_out, z_out,
               area, volume, centre_r, centre_z, size):
    """Move the node rows ``j_lo <= ju < j_hi`` (``x = x0 + dt U``) and compute the
    :func:`cell_geometry` of the cell rows ``ju < j_cells`` among them at the moved nodes;
    loops with affine addresses and no calls, which LLVM vectorises.

    The cells take the moved positions of their four nodes recomputed with the same operation
    (``x0 + dt U``, bit-identical) rather than reading node row ``ju + 1``, which another thread
    may be moving (:func:`advance_cells`)."""
    for ju in range(j_lo, j_hi):
        row = ju * (nu + _U1)
        for i in range(nu + _U1):
            nd = row + i
            r_out[nd] = r0[nd] + dt * vel_r[nd]
            z_out[nd] = z0[nd] + dt * vel_z[nd]
        if ju >= j_cells:
            continue
        for i in range(nu):
            c = ju * nu + i
            n0 = row + i
            n1 = n0 + _U1
            n2 = n0 + nu + _U2
            n3 = n0 + nu + _U1
            a, vol, cr, cz, h = _quad_geometry(
                r0[n0] + dt * vel_r[n0], r0[n1] + dt * vel_r[n1], r0[n2] + dt * vel_r[n2],
                r0[n3] + dt * vel_r[n3], z0[n0] + dt * vel_z[n0], z0[n1] + dt * vel_z[n1],
                z0[n2] + dt * vel_z[n2], z0[n3] + dt * vel_z[n3], axisymmetric)
            area[c] = a
            volume[c] = vol
            centre_r[c] = cr
            centre_z[c] = cz
            size[c] = h


@numba.njit(parallel=True, cache=True, error_model="numpy")
def material_response(rho, rho_star, mat, n_cells, hydrodynamic,
                      p, z_long, z_shear, c_long, shear_strength):
    """Pressure [Pa], longitudinal and shear impedances [kg/(m^2 s)], the longitudinal
    wave speed [m/s] and the yield stress in shear [Pa] of each cell from its density and
    maximum density.

    The bulk wave speed is the larger of the loading and unloading ones (DESIGN section 4);
    the longitudinal speed adds 4/3 G / rho. A hydrodynamic material (no yield) gets no shear
    impedance, so no artificial tangential coupling is introduced.
    """
    for c in prange(n_cells):
        r = rho[c]
        rs = rho_star[c]
        pc, cb2 = eos_state(r, rs, mat)
        p[c] = pc
        if hydrodynamic:
            cl2 = cb2
            z_shear[c] = 0.0
            shear_strength[c] = 0.0
        else:
            g = shear_modulus(r, rs, mat)
            cl2 = cb2 + 4.0 / 3.0 * g / r
            z_shear[c] = np.sqrt(r * g)
            shear_strength[c] = yield_stress(pc, mat) * _INV_SQRT3
        cl = np.sqrt(cl2)
        c_long[c] = cl
        z_long[c] = r * cl


@numba.njit(cache=True, error_model="numpy", inline="always")
def _slopes(qc, has_l, ql, has_r, qr, has_d, qd, has_u, qu, second_order):
    """Limited logical slopes (per cell width in i and in j) of one quantity.

    Van Leer (harmonic-mean) slopes in each logical direction (one-sided next to a boundary),
    then one Barth-Jespersen factor so that the values reconstructed at the four nodes,
    ``qc + (+-di +- dj) / 2``, stay within the range of the cell and its face neighbours:
    monotone at shocks, second order where the solution and the grid are smooth. Central
    slopes (monotonised by Barth-Jespersen alone, in effect the MC limiter) let odd-even
    density oscillations behind a loading shock in the soil raise the maximum density
    rho_star, so the plateau sat on an unloading line and the shock ran 1.5 % slow at
    200 m/s; minmod cut that to 0.2 % but fell below order 1.6 on a smooth pulse; van Leer
    gives 0.8 % and order 1.8 (tests/test_solver_plane_impact.py, test_solver_convergence.py).
    """
    if not second_order:
        return 0.0, 0.0
    qmin = qc
    qmax = qc
    if has_l:
        qmin = min(qmin, ql)
        qmax = max(qmax, ql)
    if has_r:
        qmin = min(qmin, qr)
        qmax = max(qmax, qr)
    if has_d:
        qmin = min(qmin, qd)
        qmax = max(qmax, qd)
    if has_u:
        qmin = min(qmin, qu)
        qmax = max(qmax, qu)
    # each slope as numerator / denominator: van Leer 2 a b / (a + b) (0 where a b <= 0), or
    # one-sided (denominator 1) next to a boundary
    if has_l and has_r:
        dl = qc - ql
        dr_ = qr - qc
        vl = dl * dr_ > 0.0
        num_i = 2.0 * dl * dr_ if vl else 0.0
        den_i = dl + dr_ if vl else 1.0
    elif has_r:
        num_i = qr - qc
        den_i = 1.0
    elif has_l:
        num_i = qc - ql
        den_i = 1.0
    else:
        num_i = 0.0
        den_i = 1.0
    if has_d and has_u:
        dd = qc - qd
        du = qu - qc
        vl = dd * du > 0.0
        num_j = 2.0 * dd * du if vl else 0.0
        den_j = dd + du if vl else 1.0
    elif has_u:
        num_j = qu - qc
        den_j = 1.0
    elif has_d:
        num_j = qc - qd
        den_j = 1.0
    else:
        num_j = 0.0
        den_j = 1.0
    # Barth-Jespersen: di = X / P, dj = Y / P with P = den_i den_j; their extent at the nodes,
    # (|di| + |dj|) / 2 = S / (2 |P|), may be at most m = min(qmax - qc, qc - qmin), so
    # phi = min(1, 2 m |P| / S) and the limited slopes are X g, Y g with one division,
    # g = 1 / P (unlimited) or 2 m sign(P) / S (limited).
    x = num_i * den_j
    y = num_j * den_i
    prod = den_i * den_j
    half_s = 0.5 * (abs(x) + abs(y))
    m = min(qmax - qc, qc - qmin)
    limited = half_s > m * abs(prod)
    # one division, the select on its operands (a select between two quotients makes LLVM
    # compute both in the vectorised loop: 2 % of a cycle at m = 20)
    g = (math.copysign(m, prod) if limited else 1.0) / (half_s if limited else prod)
    return x * g, y * g


@numba.njit(cache=True, error_model="numpy", inline="always")
def _edge_impedance(zl_unload, loading, rho, a, b, vr, vz, ur, uz, dr, dz, il):
    """Longitudinal impedance of a half-edge [kg/(m^2 s)].

    A soil cell on its loading branch that the node compresses (``(U_p - U_c).n < 0`` with the
    node velocity of the previous stage) sends a loading shock into itself: its impedance is
    the shock impedance of the adiabat, ``rho (a + b w)`` with the compression velocity ``w``
    (Dukowicz's two-shock form; w = 0 gives the acoustic limit ``rho a``). Any other wave
    (unloading, reloading, an elastic solid) travels at the unloading/elastic speed. Using the
    stiff unloading impedance for a loading shock would make the first contact force
    ``rho c_L V S`` instead of ``rho (a + b V) V S``: about three times the peak of the paper's
    sand (Fig. 1).
    """
    if not loading:
        return zl_unload
    w = -((vr - ur) * dr + (vz - uz) * dz) * il
    if w <= 0.0:
        return zl_unload
    z = rho * (a + b * w)
    return z if z < zl_unload else zl_unload


@numba.njit(cache=True, error_model="numpy", inline="always")
def _edge_shear_impedance(zs_elastic, tau_max, vr, vz, ur, uz, dr, dz, il):
    """Tangential impedance of a half-edge [kg/(m^2 s)], limited by the yield stress.

    An elastic shear wave carries the traction ``rho c_s w`` for a tangential velocity jump
    ``w`` (previous stage); a material cannot carry more than its yield stress in shear,
    ``tau_max = sigma_y / sqrt(3)``, so the impedance is ``min(rho c_s, tau_max / w)``. For the
    soil, whose yield stress near zero pressure is a few kPa against a shear modulus of GPa,
    the elastic shear impedance would otherwise let a flat head drag the neighbouring soil
    along at first contact and double the entry peak.
    """
    w = abs(-(vr - ur) * dz + (vz - uz) * dr) * il
    if zs_elastic * w > tau_max:
        return tau_max / w
    return zs_elastic


@numba.njit(cache=True, error_model="numpy", inline="always")
def _corner_matrix_b(w1, d1r, d1z, len1, il1, zl1, zs1, w2, d2r, d2z, len2, il2, zl2, zs2, ur, uz,
                     srr, szz, srz):
    """(M_rr, M_rz, M_zz, b_r, b_z) of one corner: M_pc and
    b_pc = M_pc U_c(x_p) - sigma_c(x_p) C_pc.

    The half-edges are given as weight ``w`` (r-weighted half length over the length), the
    edge vector rotated outward ``d = (dz, -dr)``, its length ``len`` and inverse ``il``, and the
    longitudinal and tangential impedances ``zl``, ``zs``, so that ``L n = w d`` and
    ``L n n^T = w d d^T il``.
    """
    a1 = w1 * il1 * (zl1 - zs1)
    a2 = w2 * il2 * (zl2 - zs2)
    t_sum = w1 * len1 * zs1 + w2 * len2 * zs2
    mrr = t_sum + a1 * d1r * d1r + a2 * d2r * d2r
    mrz = a1 * d1r * d1z + a2 * d2r * d2z
    mzz = t_sum + a1 * d1z * d1z + a2 * d2z * d2z
    cr = w1 * d1r + w2 * d2r
    cz = w1 * d1z + w2 * d2z
    return (mrr, mrz, mzz, mrr * ur + mrz * uz - (srr * cr + srz * cz),
            mrz * ur + mzz * uz - (srz * cr + szz * cz))


@numba.njit(parallel=True, cache=True, error_model="numpy")
def nodal_fluxes(ni, nj, n_blocks, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz, p,
                 z_long, z_shear, shear_strength, second_order, rho, rho_star, mat, prev_vel_r,
                 prev_vel_z, corner, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                 m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z):
    """The corner terms of every cell (:func:`_corner_rows`) and, from them, the solution of
    every node (:func:`_gather_rows`).

    For corner k of cell c, ``corner[k, :, c] = (M_rr, M_rz, M_zz, b_r, b_z)`` with the corner
    impedance matrix ``M_pc`` and ``b_pc = M_pc U_c(x_p) - sigma_c(x_p) C_pc``; the velocity and
    stress of the cell are reconstructed at the node with limited logical slopes. The corner
    force on the cell is then ``F_pc = M_pc U_p - b_pc``. The longitudinal impedance of each
    half-edge follows the wave it carries (:func:`_edge_impedance`), judged with the node
    velocities ``prev_vel`` of the previous stage (``prev`` and ``vel`` must be different
    arrays: some nodes are solved before all of ``prev`` has been read).

    Each node sums the corner terms of its (up to four) cells and is solved: the nodal systems
    ``M_p U_p = b_p`` (kept in ``m_*``, ``b_*`` for the contact constraints), node velocities
    [m/s] (:func:`_solve_node`) and boundary forces ``M_p U_p - b_p`` [N per radian].

    The rows are cut into ``n_blocks`` blocks of consecutive rows, one per thread (1 for the
    serial copy): a block computes the corner terms of its cell rows, then solves the node
    rows whose cells are all its own; the node rows between two blocks are solved after all
    blocks. So a parallel stage synchronises its threads twice here, not once per loop, and
    each thread streams through long runs of its arrays (interleaving the corner and node
    rows one by one was slower on one thread: many short streams). The sums are the same
    whatever the blocks, so are the results.
    """
    nb = min(max(n_blocks, 1), nj)
    for blk in prange(nb):
        j0 = blk * nj // nb
        j1 = (blk + 1) * nj // nb
        _corner_rows(j0, j1, ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz,
                     s_rz, p, z_long, z_shear, shear_strength, second_order, rho, rho_star,
                     mat, prev_vel_r, prev_vel_z, corner)
        # the node rows whose cells are all in this block
        _gather_rows(j0 if j0 == 0 else j0 + 1, j1 + 1 if j1 == nj else j1, ni, nj, corner,
                     bc_kind, bc_nr, bc_nz, bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r,
                     vel_z, force_r, force_z)
    # the node rows between two blocks
    for blk in prange(1, nb):
        j = blk * nj // nb
        _gather_rows(j, j + 1, ni, nj, corner, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                     m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _neighbour_offsets(nu, read_l, read_r, has_d, has_u):
    """Index offsets of a cell's left, right, lower and upper neighbours in a run: 1, 1, ni, ni
    where the neighbour is read, 0 (the cell itself) where it does not exist
    (:func:`_corner_run`)."""
    return (_U1 if read_l else _U0, _U1 if read_r else _U0, nu if has_d else _U0,
            nu if has_u else _U0)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _stencil(ju, nu, i, offsets):
    """Cell ``(i, ju)`` of a run: its index, whether its left and right neighbours are in the
    row, the indices its four neighbours are read at (``offsets``:
    :func:`_neighbour_offsets`) and its four nodes (counter-clockwise from the lower left)."""
    off_l, off_r, off_d, off_u = offsets
    c = ju * nu + i
    n0 = ju * (nu + _U1) + i
    return (c, i > _U0, i < nu - _U1, c - off_l, c + off_r, c - off_d, c + off_u, n0, n0 + _U1,
            n0 + nu + _U2, n0 + nu + _U1)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _quad_values(a, b, n0, n1, n2, n3):
    """``a`` and ``b`` (node positions or velocities) at a cell's four nodes: a0..a3, b0..b3."""
    return a[n0], a[n1], a[n2], a[n3], b[n0], b[n1], b[n2], b[n3]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _split_rows(j0, j1, n_rows):
    """The rows ``j0 <= j < j1`` of a block as (first, ja, jb, last): whether it holds the grid's
    first row (0) and its last (``n_rows - 1``), which have runs of their own, and the rows
    ``ja <= j < jb`` between them, one call of a row function (:func:`_corner_rows`)."""
    first = j0 == 0 and j1 > 0
    ja = 1 if first else j0
    last = j1 == n_rows and j1 > ja
    return first, ja, n_rows - 1 if last else j1, last


@numba.njit(cache=True, error_model="numpy", inline="always")
def _edge_row_runs(j, ni, nj):
    """The runs of cell row ``j`` as three ``(runs, read_l, read_r)``: the grid's first cell
    alone, the row's run whose first and last cells read across the row's end (its two runs,
    :func:`_vector_runs`), the grid's last cell alone; ``runs`` starts empty where there is
    none. Where the neighbour is read, see :func:`_corner_row`."""
    nu = _U(ni)
    lo = _U1 if j == 0 else _U0  # cells before lo: offset 0 to the left
    hi = nu - _U1 if j == nj - 1 else nu  # cells from hi on: offset 0 to the right
    empty = ((nu, nu), (nu, nu))
    first_cell = ((_U0, _U1), (_U1, _U1)) if lo > _U0 else empty
    row = _vector_runs(lo, hi) if lo < hi else empty
    last_cell = ((hi, nu), (nu, nu)) if hi < nu and hi >= lo else empty
    return ((first_cell, False, ni > 1 or nj > 1), (row, True, True),
            (last_cell, _U(j) * nu + hi > _U0, False))


@numba.njit(cache=True, error_model="numpy")
def _corner_rows(j0, j1, ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz, p,
                 z_long, z_shear, shear_strength, second_order, rho, rho_star, mat, prev_vel_r,
                 prev_vel_z, corner):
    """Corner terms of the cell rows ``j0 <= j < j1`` (:func:`nodal_fluxes`): the grid's first
    and last rows one by one (:func:`_corner_row`), the rows between them in one call of the
    row function. A call costs about 180 ns before its first cell (Zen 5; its two hundred
    arguments), as much as two cells: one call a row and run cost 4-6 ns per cell at 50-100
    cells a row (docs/solver.md, "Performance")."""
    first, ja, jb, last = _split_rows(j0, j1, nj)
    if first:
        _corner_row(0, ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz, p,
                    z_long, z_shear, shear_strength, second_order, rho, rho_star, mat,
                    prev_vel_r, prev_vel_z, corner)
    if jb > ja:
        nu = _U(ni)
        _corner_run(_U(ja), _U(jb), nu, _vector_runs(_U0, nu), True, True, True, True,
                    axisymmetric, second_order, mat[EOS_KIND] == EOS_GRIGORYAN,
                    mat[ADIABAT_INTERCEPT], mat[ADIABAT_SLOPE], node_r, node_z, u_r, u_z,
                    s_rr, s_zz, s_rz, p, z_long, z_shear, shear_strength, rho, rho_star,
                    prev_vel_r, prev_vel_z, corner)
    if last:
        _corner_row(nj - 1, ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz,
                    p, z_long, z_shear, shear_strength, second_order, rho, rho_star, mat,
                    prev_vel_r, prev_vel_z, corner)


@numba.njit(cache=True, error_model="numpy")
def _corner_row(j, ni, nj, node_r, node_z, axisymmetric, u_r, u_z, s_rr, s_zz, s_rz, p,
                z_long, z_shear, shear_strength, second_order, rho, rho_star, mat, prev_vel_r,
                prev_vel_z, corner):
    """Corner terms of the cells of row ``j`` (:func:`nodal_fluxes`), any row."""
    soil = mat[EOS_KIND] == EOS_GRIGORYAN
    a_ad = mat[ADIABAT_INTERCEPT]
    b_ad = mat[ADIABAT_SLOPE]
    # The row in one run of cells whose neighbour offsets are constant (every address affine
    # in i, so LLVM vectorises it: a select between c - 1 and c per cell keeps it scalar,
    # "cannot identify array bounds"), the first and last cells of the row included: their
    # left or right neighbour is read at c - 1 or c + 1 all the same (the last cell of the row
    # below, the first of the row above) and ignored (the flags i > 0, i < ni - 1). Only the
    # grid's first and last cells, where c - 1 or c + 1 does not exist, are runs of their own,
    # with the offset 0 (:func:`_edge_row_runs`). Three runs a row, as before, cost 13 ns per
    # cell at m = 20 (the first and last cells scalar, 200 ns each, and two more calls).
    ju = _U(j)
    for runs, read_l, read_r in _edge_row_runs(j, ni, nj):
        if runs[0][0] < runs[0][1]:
            _corner_run(ju, ju + _U1, _U(ni), runs, read_l, read_r, j > 0, j < nj - 1,
                        axisymmetric, second_order, soil, a_ad, b_ad, node_r, node_z, u_r, u_z,
                        s_rr, s_zz, s_rz, p, z_long, z_shear, shear_strength, rho, rho_star,
                        prev_vel_r, prev_vel_z, corner)


@numba.njit(**_ROW_JIT)
def _corner_run(j_lo, j_hi, nu, runs, read_l, read_r, has_d, has_u, axisymmetric,
                second_order, soil, a_ad, b_ad, node_r, node_z, u_r, u_z, s_rr, s_zz, s_rz, p,
                z_long, z_shear, shear_strength, rho, rho_star, prev_vel_r, prev_vel_z, corner):
    """Corner terms of the cells ``start <= i < end`` of each run ``(start, end)`` of
    ``runs`` (two) of the rows ``j_lo <= ju < j_hi``. The left and right neighbours are read
    at c - 1 and c + 1 where ``read_l`` and ``read_r`` (the run does not hold the grid's first
    or last cell; otherwise at c), and used where they are in the row (i > 0, i < ni - 1). All
    array reads and writes are here and the per-cell arithmetic (:func:`_corner_cell`) takes
    and returns numbers only."""
    offsets = _neighbour_offsets(nu, read_l, read_r, has_d, has_u)
    for ju in range(j_lo, j_hi):
        for i_start, i_end in runs:
            for i in range(i_start, i_end):
                c, has_l, has_r, cl, cr_, cd, cu, n0, n1, n2, n3 = _stencil(ju, nu, i, offsets)
                # tuples: a call with more than ~30 arguments is compiled to CALL_FUNCTION_EX,
                # which numba cannot inline
                res = _corner_cell(
                    has_l, has_r, has_d, has_u, axisymmetric, second_order, soil, a_ad, b_ad,
                    (u_r[c], u_r[cl], u_r[cr_], u_r[cd], u_r[cu]),
                    (u_z[c], u_z[cl], u_z[cr_], u_z[cd], u_z[cu]),
                    (s_rr[c], s_rr[cl], s_rr[cr_], s_rr[cd], s_rr[cu]),
                    (s_zz[c], s_zz[cl], s_zz[cr_], s_zz[cd], s_zz[cu]),
                    (s_rz[c], s_rz[cl], s_rz[cr_], s_rz[cd], s_rz[cu]),
                    (p[c], p[cl], p[cr_], p[cd], p[cu]),
                    (z_long[c], z_shear[c], rho[c], rho_star[c], shear_strength[c]),
                    (node_r[n0], node_r[n1], node_r[n2], node_r[n3]),
                    (node_z[n0], node_z[n1], node_z[n2], node_z[n3]),
                    (prev_vel_r[n0], prev_vel_z[n0], prev_vel_r[n1], prev_vel_z[n1],
                     prev_vel_r[n2], prev_vel_z[n2], prev_vel_r[n3], prev_vel_z[n3]))
                for k in range(4):
                    for q in range(5):
                        corner[k, q, c] = res[5 * k + q]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _corner_cell(has_l, has_r, has_d, has_u, axisymmetric, second_order, soil, a_ad, b_ad,
                 ur5, uz5, rr5, zz5, rz5, p5, cell, rn, zn, vel):
    """Corner terms of one cell: ``corner[k, q]`` of :func:`nodal_fluxes` as a 20-tuple
    (index 5 k + q).

    ``ur5 ... p5``: u_r, u_z, s_rr, s_zz, s_rz, p of the cell and of its left, right, down and
    up neighbours (the cell's own where there is none); ``cell``: its z_long, z_shear, rho,
    rho_star; ``rn``, ``zn``: its node positions; ``vel``: the previous node velocities
    (r, z of nodes 0..3).
    """
    slopes = _cell_slopes(has_l, has_r, has_d, has_u, second_order, ur5, uz5, rr5, zz5, rz5, p5)
    pc = p5[0]
    return _corner_terms(axisymmetric, soil, a_ad, b_ad, ur5[0], uz5[0], rr5[0] - pc,
                         zz5[0] - pc, rz5[0], slopes, cell, rn, zn, vel)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _cell_slopes(has_l, has_r, has_d, has_u, second_order, ur5, uz5, rr5, zz5, rz5, p5):
    """The limited logical slopes of u_r, u_z, sigma_rr, sigma_zz, sigma_rz of one cell, each
    in i then j (a 10-tuple, :func:`_slopes`), from the values of the cell and of its left,
    right, down and up neighbours (``ur5 ... p5`` as in :func:`_corner_cell`; the stresses as
    deviator and pressure). The midpoint cycle's corner terms and the one-step cycle's
    half-step state (soilpen.solver.hancock) take the same slopes."""
    ur0, ur_l, ur_r, ur_d, ur_u = ur5
    uz0, uz_l, uz_r, uz_d, uz_u = uz5
    rr0, rr_l, rr_r, rr_d, rr_u = rr5
    zz0, zz_l, zz_r, zz_d, zz_u = zz5
    srz0, rz_l, rz_r, rz_d, rz_u = rz5
    pc, p_l, p_r, p_d, p_u = p5
    ur_i, ur_j = _slopes(ur0, has_l, ur_l, has_r, ur_r, has_d, ur_d, has_u, ur_u, second_order)
    uz_i, uz_j = _slopes(uz0, has_l, uz_l, has_r, uz_r, has_d, uz_d, has_u, uz_u, second_order)
    srr_i, srr_j = _slopes(rr0 - pc, has_l, rr_l - p_l, has_r, rr_r - p_r,
                           has_d, rr_d - p_d, has_u, rr_u - p_u, second_order)
    szz_i, szz_j = _slopes(zz0 - pc, has_l, zz_l - p_l, has_r, zz_r - p_r,
                           has_d, zz_d - p_d, has_u, zz_u - p_u, second_order)
    srz_i, srz_j = _slopes(srz0, has_l, rz_l, has_r, rz_r, has_d, rz_d, has_u, rz_u,
                           second_order)
    return (ur_i, ur_j, uz_i, uz_j, srr_i, srr_j, szz_i, szz_j, srz_i, srz_j)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _corner_terms(axisymmetric, soil, a_ad, b_ad, ur0, uz0, srr0, szz0, srz0, slopes, cell, rn,
                  zn, vel):
    """Corner terms of one cell (:func:`_corner_cell`) from its velocity and total stress at
    the centre, ``ur0 ... srz0``, and their logical slopes ``slopes`` = (u_r i, u_r j, u_z i,
    u_z j, sigma_rr i, sigma_rr j, sigma_zz i, sigma_zz j, sigma_rz i, sigma_rz j)."""
    ur_i, ur_j, uz_i, uz_j, srr_i, srr_j, szz_i, szz_j, srz_i, srz_j = slopes
    zl, zs, rc, rsc, tau = cell
    r0, r1, r2, r3 = rn
    z0, z1, z2, z3 = zn
    v0r, v0z, v1r, v1z, v2r, v2z, v3r, v3z = vel
    # edges e: node e -> node e+1, outward (dz, -dr), inverse lengths
    d0r = z1 - z0
    d0z = r0 - r1
    d1r = z2 - z1
    d1z = r1 - r2
    d2r = z3 - z2
    d2z = r2 - r3
    d3r = z0 - z3
    d3z = r3 - r0
    len0 = np.sqrt(d0r * d0r + d0z * d0z)
    il0 = 1.0 / len0
    len1 = np.sqrt(d1r * d1r + d1z * d1z)
    il1 = 1.0 / len1
    len2 = np.sqrt(d2r * d2r + d2z * d2z)
    il2 = 1.0 / len2
    len3 = np.sqrt(d3r * d3r + d3z * d3z)
    il3 = 1.0 / len3
    # r-weights of the half-edges: start half (2 r_a + r_b)/6, end half (2 r_b + r_a)/6
    if axisymmetric:
        w0s = (2.0 * r0 + r1) / 6.0
        w0e = (2.0 * r1 + r0) / 6.0
        w1s = (2.0 * r1 + r2) / 6.0
        w1e = (2.0 * r2 + r1) / 6.0
        w2s = (2.0 * r2 + r3) / 6.0
        w2e = (2.0 * r3 + r2) / 6.0
        w3s = (2.0 * r3 + r0) / 6.0
        w3e = (2.0 * r0 + r3) / 6.0
    else:
        w0s = w0e = w1s = w1e = w2s = w2e = w3s = w3e = 0.5
    loading = soil and rc >= rsc
    # longitudinal impedances of the eight half-edges (start/end of edges 0..3)
    z0s = _edge_impedance(zl, loading, rc, a_ad, b_ad, v0r, v0z, ur0, uz0, d0r, d0z, il0)
    z0e = _edge_impedance(zl, loading, rc, a_ad, b_ad, v1r, v1z, ur0, uz0, d0r, d0z, il0)
    z1s = _edge_impedance(zl, loading, rc, a_ad, b_ad, v1r, v1z, ur0, uz0, d1r, d1z, il1)
    z1e = _edge_impedance(zl, loading, rc, a_ad, b_ad, v2r, v2z, ur0, uz0, d1r, d1z, il1)
    z2s = _edge_impedance(zl, loading, rc, a_ad, b_ad, v2r, v2z, ur0, uz0, d2r, d2z, il2)
    z2e = _edge_impedance(zl, loading, rc, a_ad, b_ad, v3r, v3z, ur0, uz0, d2r, d2z, il2)
    z3s = _edge_impedance(zl, loading, rc, a_ad, b_ad, v3r, v3z, ur0, uz0, d3r, d3z, il3)
    z3e = _edge_impedance(zl, loading, rc, a_ad, b_ad, v0r, v0z, ur0, uz0, d3r, d3z, il3)
    # tangential impedances, limited by the yield stress in shear
    t0s = _edge_shear_impedance(zs, tau, v0r, v0z, ur0, uz0, d0r, d0z, il0)
    t0e = _edge_shear_impedance(zs, tau, v1r, v1z, ur0, uz0, d0r, d0z, il0)
    t1s = _edge_shear_impedance(zs, tau, v1r, v1z, ur0, uz0, d1r, d1z, il1)
    t1e = _edge_shear_impedance(zs, tau, v2r, v2z, ur0, uz0, d1r, d1z, il1)
    t2s = _edge_shear_impedance(zs, tau, v2r, v2z, ur0, uz0, d2r, d2z, il2)
    t2e = _edge_shear_impedance(zs, tau, v3r, v3z, ur0, uz0, d2r, d2z, il2)
    t3s = _edge_shear_impedance(zs, tau, v3r, v3z, ur0, uz0, d3r, d3z, il3)
    t3e = _edge_shear_impedance(zs, tau, v0r, v0z, ur0, uz0, d3r, d3z, il3)
    k0 = _corner_matrix_b(w0s, d0r, d0z, len0, il0, z0s, t0s, w3e, d3r, d3z, len3, il3, z3e, t3e,
                          ur0 - 0.5 * (ur_i + ur_j), uz0 - 0.5 * (uz_i + uz_j),
                          srr0 - 0.5 * (srr_i + srr_j), szz0 - 0.5 * (szz_i + szz_j),
                          srz0 - 0.5 * (srz_i + srz_j))
    k1 = _corner_matrix_b(w1s, d1r, d1z, len1, il1, z1s, t1s, w0e, d0r, d0z, len0, il0, z0e, t0e,
                          ur0 + 0.5 * (ur_i - ur_j), uz0 + 0.5 * (uz_i - uz_j),
                          srr0 + 0.5 * (srr_i - srr_j), szz0 + 0.5 * (szz_i - szz_j),
                          srz0 + 0.5 * (srz_i - srz_j))
    k2 = _corner_matrix_b(w2s, d2r, d2z, len2, il2, z2s, t2s, w1e, d1r, d1z, len1, il1, z1e, t1e,
                          ur0 + 0.5 * (ur_i + ur_j), uz0 + 0.5 * (uz_i + uz_j),
                          srr0 + 0.5 * (srr_i + srr_j), szz0 + 0.5 * (szz_i + szz_j),
                          srz0 + 0.5 * (srz_i + srz_j))
    k3 = _corner_matrix_b(w3s, d3r, d3z, len3, il3, z3s, t3s, w2e, d2r, d2z, len2, il2, z2e, t2e,
                          ur0 + 0.5 * (-ur_i + ur_j), uz0 + 0.5 * (-uz_i + uz_j),
                          srr0 + 0.5 * (-srr_i + srr_j), szz0 + 0.5 * (-szz_i + szz_j),
                          srz0 + 0.5 * (-srz_i + srz_j))
    return k0 + k1 + k2 + k3


@numba.njit(cache=True, error_model="numpy", inline="always")
def _solve_node(mrr, mrz, mzz, br, bz, kind, nr, nz, bur, buz):
    """Velocity (u_r, u_z) [m/s] of one node from ``M_p U_p = b_p`` and its boundary condition
    (``BC_FREE``: solve the 2x2 system; ``BC_SLIP``: the normal velocity is prescribed, the
    tangential equation solved; ``BC_FIXED``: the velocity is prescribed).

    All three are computed and one is selected, without branches, so that the loops over the
    nodes vectorise (a switch on ``kind`` keeps them scalar)."""
    # free: the 2x2 system (NaN if it is singular: the stepper rejects the step)
    det = mrr * mzz - mrz * mrz
    ok = det > 0.0
    ur_free = (mzz * br - mrz * bz) / det if ok else np.nan
    uz_free = (mrr * bz - mrz * br) / det if ok else np.nan
    # slip: normal part imposed, residual of the tangential equation solved
    un = bur * nr + buz * nz
    tr = -nz
    tz = nr
    rr_ = br - un * (mrr * nr + mrz * nz)
    rz_ = bz - un * (mrz * nr + mzz * nz)
    mtt = tr * (mrr * tr + mrz * tz) + tz * (mrz * tr + mzz * tz)
    ut = (tr * rr_ + tz * rz_) / mtt if mtt > 0.0 else 0.0
    ur_slip = un * nr + ut * tr
    uz_slip = un * nz + ut * tz
    fixed = kind == BC_FIXED
    slip = kind == BC_SLIP
    ur = bur if fixed else (ur_slip if slip else ur_free)
    uz = buz if fixed else (uz_slip if slip else uz_free)
    return ur, uz


@numba.njit(cache=True, error_model="numpy")
def _gather_rows(j_lo, j_hi, ni, nj, corner, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                 m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z):
    """Sum the corner terms around each node of the node rows ``j_lo <= j < j_hi`` and solve
    the nodes (:func:`nodal_fluxes`). The interior nodes of the rows between the grid's first
    and last node rows, which have all four cells, go through a loop without conditional loads
    (vectorised); the nodes on the edges of the grid through the general one. Each kind of
    node is one call for all the rows (:func:`_corner_rows` says why)."""
    nu = _U(ni)
    nju = _U(nj)
    first, ja, jb, last = _split_rows(j_lo, j_hi, nj + 1)
    if first:
        _gather_run(_U0, _U1, nu, nju, _U0, nu + _U1, _U1, corner, bc_kind, bc_nr, bc_nz,
                    bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)
    if jb > ja:
        # the first and last node of each row (nu apart), then the nodes between them
        _gather_run(_U(ja), _U(jb), nu, nju, _U0, nu + _U1, nu, corner, bc_kind, bc_nr, bc_nz,
                    bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)
        if ni > 1:
            _gather_interior_run(_U(ja), _U(jb), nu, _vector_runs(_U1, nu), corner, bc_kind,
                                 bc_nr, bc_nz, bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r,
                                 vel_z, force_r, force_z)
    if last:
        _gather_run(nju, nju + _U1, nu, nju, _U0, nu + _U1, _U1, corner, bc_kind, bc_nr,
                    bc_nz, bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r,
                    force_z)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _store_node(nd, a0, a1, a2, a3, a4, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z):
    """Keep the nodal system of node ``nd`` (the contact constraints use it), solve it, store
    its velocity and boundary force (inlined by numba: no call in the vectorised loop)."""
    m_rr[nd] = a0
    m_rz[nd] = a1
    m_zz[nd] = a2
    b_r[nd] = a3
    b_z[nd] = a4
    ur, uz = _solve_node(a0, a1, a2, a3, a4, bc_kind[nd], bc_nr[nd], bc_nz[nd],
                         bc_ur[nd], bc_uz[nd])
    vel_r[nd] = ur
    vel_z[nd] = uz
    force_r[nd] = a0 * ur + a1 * uz - a3
    force_z[nd] = a1 * ur + a2 * uz - a4


@numba.njit(**_ROW_JIT)
def _gather_interior_run(j_lo, j_hi, nu, runs, corner, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                         m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z):
    """Node solve of the nodes ``start <= i < end`` (within 1 <= i < ni) of each run of
    ``runs`` of the interior node rows ``j_lo <= ju < j_hi``: the cells (i, j), (i-1, j),
    (i-1, j-1), (i, j-1) meet there at their local nodes 0, 1, 2, 3; the sums are taken in the
    same order as in :func:`_gather_run`, so the results are the same."""
    for ju in range(j_lo, j_hi):
        row = ju * (nu + _U1)
        for i_start, i_end in runs:
            for i in range(i_start, i_end):
                nd = row + i
                c0 = ju * nu + i
                c1 = c0 - _U1
                c2 = c0 - nu - _U1
                c3 = c0 - nu
                a0 = (0.0 + corner[0, 0, c0] + corner[1, 0, c1] + corner[2, 0, c2]
                      + corner[3, 0, c3])
                a1 = (0.0 + corner[0, 1, c0] + corner[1, 1, c1] + corner[2, 1, c2]
                      + corner[3, 1, c3])
                a2 = (0.0 + corner[0, 2, c0] + corner[1, 2, c1] + corner[2, 2, c2]
                      + corner[3, 2, c3])
                a3 = (0.0 + corner[0, 3, c0] + corner[1, 3, c1] + corner[2, 3, c2]
                      + corner[3, 3, c3])
                a4 = (0.0 + corner[0, 4, c0] + corner[1, 4, c1] + corner[2, 4, c2]
                      + corner[3, 4, c3])
                _store_node(nd, a0, a1, a2, a3, a4, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                            m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)


@numba.njit(**_ROW_JIT)
def _gather_run(j_lo, j_hi, nu, nju, i_start, i_end, i_step, corner, bc_kind, bc_nr, bc_nz,
                bc_ur, bc_uz, m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z):
    """Node solve of the nodes ``i_start, i_start + i_step, ... < i_end`` of the node rows
    ``j_lo <= ju < j_hi`` (of ``nju + 1``), any of whose four cells may be missing."""
    for ju in range(j_lo, j_hi):
        for i in range(i_start, i_end, i_step):
            nd = ju * (nu + _U1) + i
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            a3 = 0.0
            a4 = 0.0
            if i < nu and ju < nju:  # cell (i, j), local node 0
                c = ju * nu + i
                a0 += corner[0, 0, c]
                a1 += corner[0, 1, c]
                a2 += corner[0, 2, c]
                a3 += corner[0, 3, c]
                a4 += corner[0, 4, c]
            if i > _U0 and ju < nju:  # cell (i-1, j), local node 1
                c = ju * nu + i - _U1
                a0 += corner[1, 0, c]
                a1 += corner[1, 1, c]
                a2 += corner[1, 2, c]
                a3 += corner[1, 3, c]
                a4 += corner[1, 4, c]
            if i > _U0 and ju > _U0:  # cell (i-1, j-1), local node 2
                c = (ju - _U1) * nu + i - _U1
                a0 += corner[2, 0, c]
                a1 += corner[2, 1, c]
                a2 += corner[2, 2, c]
                a3 += corner[2, 3, c]
                a4 += corner[2, 4, c]
            if i < nu and ju > _U0:  # cell (i, j-1), local node 3
                c = (ju - _U1) * nu + i
                a0 += corner[3, 0, c]
                a1 += corner[3, 1, c]
                a2 += corner[3, 2, c]
                a3 += corner[3, 3, c]
                a4 += corner[3, 4, c]
            _store_node(nd, a0, a1, a2, a3, a4, bc_kind, bc_nr, bc_nz, bc_ur, bc_uz,
                        m_rr, m_rz, m_zz, b_r, b_z, vel_r, vel_z, force_r, force_z)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def advance_cells(ni, nj, n_blocks, axisymmetric, dt, mat, hydrodynamic, cfl, max_volume_change,
                  # geometry at which the fluxes are evaluated, corner terms, node velocities
                  node_r, node_z, area, volume, f_s_rr, f_s_zz, f_p, corner, vel_r, vel_z,
                  # state at the start of the step (nodes, cells)
                  start_r, start_z, mass, u_r, u_z, s_rr, s_zz, s_rz, rho_star, e_int,
                  w_plastic, start_volume,
                  # scratch: strain rates d_rr, d_zz, d_tt, d_rz and spin w_rz [1/s], cosine and
                  # sine of the rotation angle w_rz dt
                  rate_rr, rate_zz, rate_tt, rate_rz, spin_rz, rot_cos, rot_sin,
                  # outputs: moved nodes and their cells' geometry
                  o_r, o_z, o_area, o_volume, o_centre_r, o_centre_z, o_size,
                  # outputs: new state
                  o_u_r, o_u_z, o_s_rr, o_s_zz, o_s_rz, o_rho, o_rho_star, o_e_int, o_w_plastic,
                  o_p, o_z_long, o_z_shear, o_c_long, o_shear_strength, o_dt, o_bad):
    """Advance the nodes and every cell from the start-of-step state by ``dt`` with the fluxes
    of the flux state (node velocities ``vel``, corner terms ``corner``:
    ``F_pc = M_pc U_p - b_pc``), and evaluate the constitutive response at the new state.
    Writes the moved nodes ``o_r``, ``o_z`` and their cells' geometry, the largest stable next
    time step of each cell to ``o_dt``, and flags (``o_bad = 1``) a cell whose new volume is
    not positive or whose state is not finite, so that the stepper can reject the step.

    The rows are cut into ``n_blocks`` blocks of consecutive rows, one per thread (1 for the
    serial copy), so a parallel stage synchronises its threads once here rather than four
    times. Each block makes four passes over its rows: the moved nodes and cell geometry
    (:func:`_move_rows`: a cell row needs only its own node rows, which it recomputes); the
    kinematics (forces, momentum, energy, density, strain rates), pure arithmetic that LLVM
    vectorises (:func:`_kinematics_run`); the equation of state and the yield stress, whose soil
    functions (branches on the loading curve, powers, the rotation angle's sine and cosine)
    stay scalar (:func:`_state_run`); the deviator, wave speeds and time step, vectorised
    again (:func:`_response_run`).
    """
    nu = _U(ni)
    nb = min(max(n_blocks, 1), nj)
    for blk in prange(nb):
        j0 = blk * nj // nb
        j1 = (blk + 1) * nj // nb
        # one call of each pass for the block's rows (_corner_rows says why); the last block
        # also moves the top node row, which has no cells
        ju0 = _U(j0)
        ju1 = _U(j1)
        _move_rows(ju0, _U(j1 + 1) if j1 == nj else ju1, ju1, nu, start_r, start_z, vel_r,
                   vel_z, dt, axisymmetric, o_r, o_z, o_area, o_volume, o_centre_r, o_centre_z,
                   o_size)
        if j1 > j0:
            _kinematics_run(ju0, ju1, nu, _vector_runs(_U0, nu), axisymmetric, dt, node_r,
                            node_z, area, volume, f_s_rr, f_s_zz, f_p, corner, vel_r, vel_z,
                            mass, u_r, u_z, e_int, o_volume, o_u_r, o_u_z, o_e_int, o_rho,
                            rate_rr, rate_zz, rate_tt, rate_rz, spin_rz)
        _state_run(ju0, ju1, nu, hydrodynamic, dt, mat, rho_star, o_volume, spin_rz, o_rho,
                   o_rho_star, o_p, o_c_long, o_shear_strength, rot_cos, rot_sin)
        _response_run(ju0, ju1, nu, hydrodynamic, dt, mat, cfl, max_volume_change, s_rr, s_zz,
                      s_rz, w_plastic, start_volume, o_volume, o_size, rate_rr, rate_zz,
                      rate_tt, rate_rz, rot_cos, rot_sin, o_u_r, o_u_z, o_s_rr, o_s_zz, o_s_rz,
                      o_rho, o_rho_star, o_w_plastic, o_p, o_z_long, o_z_shear, o_c_long,
                      o_shear_strength, o_dt, o_bad)


@numba.njit(cache=True, error_model="numpy")
def _state_run(j_lo, j_hi, nu, hydrodynamic, dt, mat, rho_star, new_volume, spin_rz, o_rho,
               o_rho_star, o_p, o_c_long, o_shear_strength, rot_cos, rot_sin):
    """Scalar pass of :func:`advance_cells` over the cells of the rows ``j_lo <= ju < j_hi``:
    maximum density, pressure, squared bulk wave speed (in ``o_c_long`` for now), yield
    stress (in ``o_shear_strength`` for now) and the cosine and sine of the rotation angle."""
    for c in range(j_lo * nu, j_hi * nu):
        if not (new_volume[c] > 0.0):
            continue
        rho = o_rho[c]
        rs = update_max_density(rho, rho_star[c], mat)
        o_rho_star[c] = rs
        pn, cb2 = eos_state(rho, rs, mat)
        o_p[c] = pn
        o_c_long[c] = cb2  # c_long^2 minus the shear part, for now
        if not hydrodynamic:
            o_shear_strength[c] = yield_stress(pn, mat)  # sigma_y, for now
            rot_cos[c], rot_sin[c] = rotation_cos_sin(spin_rz[c] * dt)


@numba.njit(**_ROW_JIT)
def _response_run(j_lo, j_hi, nu, hydrodynamic, dt, mat, cfl, max_volume_change, s_rr, s_zz,
                  s_rz,
                  w_plastic, start_volume, new_volume, new_size, rate_rr, rate_zz, rate_tt,
                  rate_rz, rot_cos, rot_sin, o_u_r, o_u_z, o_s_rr, o_s_zz, o_s_rz, o_rho,
                  o_rho_star, o_w_plastic, o_p, o_z_long, o_z_shear, o_c_long, o_shear_strength,
                  o_dt, o_bad):
    """Last pass of :func:`advance_cells` over the cells of the rows ``j_lo <= ju < j_hi``
    (``o_c_long`` holds the squared bulk wave speed and ``o_shear_strength`` the yield stress
    from :func:`_state_run`). A cell whose new volume is not positive gets ``o_bad = 1``,
    ``o_dt = 0``, ``o_rho = NaN``.
    """
    for c in range(j_lo * nu, j_hi * nu):
        v_new = new_volume[c]
        vol_ok = v_new > 0.0
        rho = o_rho[c]
        cb2 = o_c_long[c]
        if hydrodynamic:
            nrr = 0.0
            nzz = 0.0
            nrz = 0.0
            wp = 0.0
            cl2 = cb2
            zs = 0.0
            tau = 0.0
        else:
            g = shear_modulus(rho, o_rho_star[c], mat)
            sy = o_shear_strength[c]
            nrr, nzz, nrz, wp = deviator_update_rotated(
                s_rr[c], s_zz[c], s_rz[c], rot_cos[c], rot_sin[c], rate_rr[c], rate_zz[c],
                rate_tt[c], rate_rz[c], dt, g, sy)
            cl2 = cb2 + 4.0 / 3.0 * g / rho
            zs = np.sqrt(rho * g)
            tau = sy * _INV_SQRT3
        o_s_rr[c] = nrr
        o_s_zz[c] = nzz
        o_s_rz[c] = nrz
        o_w_plastic[c] = w_plastic[c] + wp * v_new
        o_z_shear[c] = zs
        o_shear_strength[c] = tau
        cl = np.sqrt(cl2)
        o_c_long[c] = cl
        o_z_long[c] = rho * cl
        # next time step: CFL on the new cell size, and a bound on the relative volume change
        rate = abs(v_new - start_volume[c]) / (dt * v_new) if dt > 0.0 else 0.0
        dt_c = cfl * new_size[c] / cl
        dt_c = min(dt_c, max_volume_change / rate) if rate > 0.0 else dt_c
        o_dt[c] = dt_c if vol_ok else 0.0
        ok = (np.isfinite(o_u_r[c]) and np.isfinite(o_u_z[c]) and np.isfinite(o_p[c])
              and np.isfinite(nrr) and np.isfinite(nzz) and np.isfinite(nrz)
              and new_size[c] > 0.0 and vol_ok)
        o_bad[c] = 0 if ok else 1
        o_rho[c] = rho if vol_ok else np.nan


@numba.njit(cache=True, error_model="numpy", inline="always")
def _corner_force(m_rr, m_rz, m_zz, b_r, b_z, vr, vz):
    """(F_r, F_z, F . U_p) of one corner, ``F_pc = M_pc U_p - b_pc``."""
    fr = m_rr * vr + m_rz * vz - b_r
    fz = m_rz * vr + m_zz * vz - b_z
    return fr, fz, fr * vr + fz * vz


@numba.njit(**_ROW_JIT)
def _kinematics_run(j_lo, j_hi, nu, runs, axisymmetric, dt, node_r, node_z, area, volume,
                    f_s_rr, f_s_zz, f_p, corner, vel_r, vel_z, mass, u_r, u_z, e_int, new_volume,
                    o_u_r, o_u_z, o_e_int, o_rho, rate_rr, rate_zz, rate_tt, rate_rz, spin_rz):
    """Second pass of :func:`advance_cells` over the cells ``start <= i < end`` of each run
    of ``runs`` of the rows ``j_lo <= ju < j_hi``: momentum, energy, density and the strain
    rates and spin of the step (every address affine in i, no calls: LLVM vectorises it)."""
    for ju in range(j_lo, j_hi):
        for i_start, i_end in runs:
            for i in range(i_start, i_end):
                c = ju * nu + i
                n0 = ju * (nu + _U1) + i
                n1 = n0 + _U1
                n2 = n0 + nu + _U2
                n3 = n0 + nu + _U1
                r0, r1, r2, r3, z0, z1, z2, z3 = _quad_values(node_r, node_z, n0, n1, n2, n3)
                v0r, v1r, v2r, v3r, v0z, v1z, v2z, v3z = _quad_values(vel_r, vel_z, n0, n1, n2,
                                                                      n3)
                f0r, f0z, w0 = _corner_force(corner[0, 0, c], corner[0, 1, c], corner[0, 2, c],
                                             corner[0, 3, c], corner[0, 4, c], v0r, v0z)
                f1r, f1z, w1 = _corner_force(corner[1, 0, c], corner[1, 1, c], corner[1, 2, c],
                                             corner[1, 3, c], corner[1, 4, c], v1r, v1z)
                f2r, f2z, w2 = _corner_force(corner[2, 0, c], corner[2, 1, c], corner[2, 2, c],
                                             corner[2, 3, c], corner[2, 4, c], v2r, v2z)
                f3r, f3z, w3 = _corner_force(corner[3, 0, c], corner[3, 1, c], corner[3, 2, c],
                                             corner[3, 3, c], corner[3, 4, c], v3r, v3z)
                f_r = f0r + f1r + f2r + f3r
                f_z = f0z + f1z + f2z + f3z
                work = w0 + w1 + w2 + w3  # sum_p F_pc . U_p
                # planar corner vectors (half the sum of the two adjacent edges' outward
                # normals times their lengths): the mean velocity gradient over the
                # quadrilateral is (1/A) sum_p U_p (x) c_p, with
                # c_p = ((z_next - z_prev), -(r_next - r_prev)) / 2
                a = area[c]
                g_rr, g_rz, g_zr, g_zz = _velocity_gradient(r0, r1, r2, r3, z0, z1, z2, z3,
                                                            v0r, v1r, v2r, v3r, v0z, v1z, v2z,
                                                            v3z, a)
                # hoop stress of the flux state: sigma_tt = s_tt - p, s_tt = -(s_rr + s_zz)
                sig_tt = -(f_s_rr[c] + f_s_zz[c]) - f_p[c]
                hoop_r = -sig_tt * a if axisymmetric else 0.0
                m = mass[c]
                nur = u_r[c] + dt * (f_r + hoop_r) / m
                nuz = u_z[c] + dt * f_z / m
                o_u_r[c] = nur
                o_u_z[c] = nuz
                ur_mid = 0.5 * (u_r[c] + nur)
                uz_mid = 0.5 * (u_z[c] + nuz)
                o_e_int[c] = e_int[c] + dt * (work - f_r * ur_mid - f_z * uz_mid
                                              + (sig_tt * a * ur_mid if axisymmetric else 0.0)) / m
                # new density (a cell whose volume is not positive is flagged by the second pass)
                o_rho[c] = m / new_volume[c]
                # strain rate and spin; the hoop rate makes the trace equal to the volume rate
                rate_rr[c] = g_rr
                rate_zz[c] = g_zz
                rate_rz[c] = 0.5 * (g_rz + g_zr)
                spin_rz[c] = 0.5 * (g_rz - g_zr)
                rate_tt[c] = (_hoop_strain_rate(r0, r1, r2, r3, z0, z1, z2, z3, v0r, v1r, v2r, v3r,
                                                v0z, v1z, v2z, v3z, volume[c], g_rr, g_zz)
                              if axisymmetric else 0.0)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _velocity_gradient(r0, r1, r2, r3, z0, z1, z2, z3, v0r, v1r, v2r, v3r, v0z, v1z, v2z, v3z,
                       area):
    """(du_r/dr, du_r/dz, du_z/dr, du_z/dz) [1/s], the mean planar velocity gradient over a
    quadrilateral of ``area`` from its node velocities: (1/A) sum_p U_p (x) c_p, with the
    planar corner vectors c_p = ((z_next - z_prev), -(r_next - r_prev)) / 2."""
    h = 0.5 / area
    g_rr = h * (v0r * (z1 - z3) + v1r * (z2 - z0) + v2r * (z3 - z1) + v3r * (z0 - z2))
    g_rz = -h * (v0r * (r1 - r3) + v1r * (r2 - r0) + v2r * (r3 - r1) + v3r * (r0 - r2))
    g_zr = h * (v0z * (z1 - z3) + v1z * (z2 - z0) + v2z * (z3 - z1) + v3z * (z0 - z2))
    g_zz = -h * (v0z * (r1 - r3) + v1z * (r2 - r0) + v2z * (r3 - r1) + v3z * (r0 - r2))
    return g_rr, g_rz, g_zr, g_zz


@numba.njit(cache=True, error_model="numpy", inline="always")
def _hoop_strain_rate(r0, r1, r2, r3, z0, z1, z2, z3, v0r, v1r, v2r, v3r, v0z, v1z, v2z, v3z,
                      volume, g_rr, g_zz):
    """Hoop strain rate d_tt [1/s] of an axisymmetric cell from its node velocities: the
    volume rate dV/dt = sum_p C_pc . U_p (r-weighted corner vectors) over V, less the planar
    divergence g_rr + g_zz (:func:`_velocity_gradient`), so that the trace of the strain rate
    is the volume rate. The cell update and the one-step cycle's half step take it."""
    dvol = (_corner_c_dot(r0, z0, r1, z1, r3, z3, v0r, v0z)
            + _corner_c_dot(r1, z1, r2, z2, r0, z0, v1r, v1z)
            + _corner_c_dot(r2, z2, r3, z3, r1, z1, v2r, v2z)
            + _corner_c_dot(r3, z3, r0, z0, r2, z2, v3r, v3z))
    return dvol / volume - g_rr - g_zz


@numba.njit(cache=True, error_model="numpy", inline="always")
def _corner_c_dot(rp, zp, rn, zn, rv, zv, vr, vz):
    """C_pc . U_p for the corner at p between the next node n and the previous node v
    (axisymmetric r-weights of the two half-edges)."""
    wn = (2.0 * rp + rn) / 6.0
    wv = (2.0 * rp + rv) / 6.0
    cr = wn * (zn - zp) + wv * (zp - zv)
    cz = -(wn * (rn - rp) + wv * (rp - rv))
    return cr * vr + cz * vz


@numba.njit(cache=True, error_model="numpy")
def first_bad(flags):
    """Index of the first flagged entry, or -1.

    First a count of the flags, which LLVM vectorises (an integer sum); the search, a loop
    with an early exit that stays scalar, runs only when the count is not zero. The stepper
    asks this after every stage, of arrays just evicted from the first two cache levels by
    the stage's kernels: 13 us a cycle on the identification's m = 20 grid before."""
    n = 0
    for k in range(flags.shape[0]):
        n += flags[k] != 0
    if n == 0:
        return -1
    for k in range(flags.shape[0]):
        if flags[k] != 0:
            return k
    return -1


@numba.njit(cache=True, error_model="numpy")
def first_nonfinite(a, b):
    """Index of the first node whose velocity is not finite, or -1 (counted first, as in
    :func:`first_bad`: ``abs(x) < inf`` is false exactly for infinities and NaN)."""
    n = 0
    for k in range(a.shape[0]):
        n += (not (abs(a[k]) < np.inf)) | (not (abs(b[k]) < np.inf))
    if n == 0:
        return -1
    for k in range(a.shape[0]):
        if not (np.isfinite(a[k]) and np.isfinite(b[k])):
            return k
    return -1


@numba.njit(cache=True, error_model="numpy")
def sums_at(a, b, index):
    """(sum of a[index], sum of b[index]) in one pass, without the gathered copies (the
    scenarios record the wall forces every cycle)."""
    sa = 0.0
    sb = 0.0
    for k in range(index.shape[0]):
        sa += a[index[k]]
        sb += b[index[k]]
    return sa, sb


@numba.njit(cache=True, error_model="numpy")
def power_and_min_dt(force_r, force_z, vel_r, vel_z, dt_cell):
    """(sum_p F_p . U_p [W per radian], smallest cell time step [s], the cell that has it,
    -1 if none is finite) after a cycle."""
    power = 0.0
    for nd in range(force_r.shape[0]):
        power += force_r[nd] * vel_r[nd] + force_z[nd] * vel_z[nd]
    dt_min = np.inf
    cell = -1
    for c in range(dt_cell.shape[0]):
        if dt_cell[c] < dt_min:
            dt_min = dt_cell[c]
            cell = c
    return power, dt_min, cell


@numba.njit(cache=True, error_model="numpy")
def energies(mass, u_r, u_z, e_int, w_plastic):
    """(kinetic, internal, plastic work) sums [J per radian]."""
    ke = 0.0
    ie = 0.0
    wp = 0.0
    for c in range(mass.shape[0]):
        ke += 0.5 * mass[c] * (u_r[c] * u_r[c] + u_z[c] * u_z[c])
        ie += mass[c] * e_int[c]
        wp += w_plastic[c]
    return ke, ie, wp


def _serial_twin(kernel, name):
    """The parallel ``kernel`` compiled again without ``parallel=True`` (``prange`` is then
    ``range``): the same operations, so the same results to the bit.

    With one thread numba's workqueue layer still hands every parallel loop to a worker thread;
    that costs 20-60 us of CPU per call, as much as the whole of a small kernel on a grid of a
    few thousand cells. The copy of the function gets its own name so that numba's on-disk
    cache (keyed by the qualified name, not by the compilation flags) keeps both versions.
    """
    f = kernel.py_func
    g = types.FunctionType(f.__code__.replace(co_name=name, co_qualname=name), f.__globals__,
                           name, f.__defaults__, f.__closure__)
    g.__qualname__ = name
    g.__doc__ = f.__doc__
    return numba.njit(cache=True, error_model="numpy")(g)


nodal_fluxes_serial = _serial_twin(nodal_fluxes, "nodal_fluxes_serial")
advance_cells_serial = _serial_twin(advance_cells, "advance_cells_serial")
