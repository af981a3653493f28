"""Rezoning and remapping: the arbitrary Lagrangian-Eulerian (ALE) option of the solver.

A pure Lagrangian grid spends most of a penetration run's cycles waiting for a few crushed
cells: the axis cell flattened ahead of a nose, soil that has flowed out past a flat head's rim
(docs/reversed.md, "Why a run slows down"). A rezone moves the interior nodes part of the way
towards a smoother grid and a remap carries the cell state onto the moved grid, conserving what
the Lagrangian step conserves (docs/solver.md, "Rezoning (ALE)"). Two kernels:

* :func:`relax_nodes` -- the rezone. Each movable node moves a fraction ``weight`` of the way
  to its Winslow (equipotential) position, the smoother that does not fold a grid round a
  convex body (Winslow 1967; Knupp and Steinberg, *Fundamentals of Grid Generation*, ch. 8),
  here with a reference correction: the move is towards ``W(x) - (W(x0) - x0)``, so that the
  initial grid (uniform or graded) is a fixed point and only the deformation is smoothed. The
  move is capped at ``max_move`` times the node's shortest edge, which keeps every swept region
  inside the two cells it lies between (the donor-cell remap needs that).
* :func:`remap_cells` -- the remap: donor-cell fluxes through the region each face sweeps as
  its two nodes move (Benson 1992, "Computational methods in Lagrangian and Eulerian
  hydrocodes", section 4; Margolin and Shashkov 2003), with the donor's values at the face from
  the solver's own limited linear reconstruction (second order; cell values at first order).
  The swept volumes are exact r-weighted polygon integrals, so the old volume plus the swept
  volumes is the new volume to round-off;
  mass, axial and radial momentum sums, total energy (kinetic plus internal: the kinetic energy
  the averaging of velocities removes goes to the internal energy, as in the ReALE scheme of
  Loubere, Maire, Shashkov et al. 2010), plastic work and the volume integral of the stress
  deviator are conserved exactly.

Node kinds for :func:`relax_nodes`: 0 fixed (free surfaces, contact candidates, moving
boundaries, corners), 1 free (interior), 2 slides along its logical boundary line of constant r
(the symmetry axis, a container's side wall: z moves, r is kept), 3 slides along its line of
constant z (a container's bottom). On a line the Winslow stencil mirrors the nodes inside across
it, and a face along a line sweeps no volume.
"""

from __future__ import annotations

import numba
import numpy as np

from soilpen.soil.kernels import update_max_density
from soilpen.solver.kernels import _ROW_JIT, _U, _U1, _quad_area_volume, _slopes

NODE_FIXED = 0
NODE_FREE = 1
NODE_ON_R_LINE = 2
NODE_ON_Z_LINE = 3


@numba.njit(cache=True, error_model="numpy", inline="always")
def _winslow(r_e, z_e, r_w, z_w, r_n, z_n, r_s, z_s, r_ne, z_ne, r_nw, z_nw, r_se, z_se,
             r_sw, z_sw):
    """Winslow position of a node from its eight neighbours: one Jacobi step of
    ``alpha x_xixi - 2 beta x_xieta + gamma x_etaeta = 0`` (Knupp-Steinberg eq. 8.20)."""
    r_xi = 0.5 * (r_e - r_w)
    z_xi = 0.5 * (z_e - z_w)
    r_eta = 0.5 * (r_n - r_s)
    z_eta = 0.5 * (z_n - z_s)
    alpha = r_eta * r_eta + z_eta * z_eta
    gamma = r_xi * r_xi + z_xi * z_xi
    beta = r_xi * r_eta + z_xi * z_eta
    den = 2.0 * (alpha + gamma)
    if not den > 0.0:
        return np.nan, np.nan
    r = (alpha * (r_e + r_w) + gamma * (r_n + r_s)
         - 0.5 * beta * (r_ne - r_se - r_nw + r_sw)) / den
    z = (alpha * (z_e + z_w) + gamma * (z_n + z_s)
         - 0.5 * beta * (z_ne - z_se - z_nw + z_sw)) / den
    return r, z


@numba.njit(cache=True, error_model="numpy", inline="always")
def _neighbour(ii, jj, ni, nj, r, z, r_line, z_line):
    """Position of logical node (ii, jj); one beyond a boundary line is the mirror image of the
    node inside, across that line (r = ``r_line`` or z = ``z_line``)."""
    mi = ii
    mj = jj
    if ii < 0:
        mi = -ii
    elif ii > ni:
        mi = 2 * ni - ii
    if jj < 0:
        mj = -jj
    elif jj > nj:
        mj = 2 * nj - jj
    q = mj * (ni + 1) + mi
    rq = r[q] if mi == ii else 2.0 * r_line - r[q]
    zq = z[q] if mj == jj else 2.0 * z_line - z[q]
    return rq, zq


@numba.njit(cache=True, error_model="numpy")
def _line_node(i, j, ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z):
    """:func:`winslow_positions` at a node of a logical boundary line (mirrored stencil)."""
    nd = j * (ni + 1) + i
    k = kind[nd]
    if k == NODE_FIXED:
        return
    rc = r[nd]
    zc = z[nd]
    r_e, z_e = _neighbour(i + 1, j, ni, nj, r, z, rc, zc)
    r_w, z_w = _neighbour(i - 1, j, ni, nj, r, z, rc, zc)
    r_n, z_n = _neighbour(i, j + 1, ni, nj, r, z, rc, zc)
    r_s, z_s = _neighbour(i, j - 1, ni, nj, r, z, rc, zc)
    r_ne, z_ne = _neighbour(i + 1, j + 1, ni, nj, r, z, rc, zc)
    r_nw, z_nw = _neighbour(i - 1, j + 1, ni, nj, r, z, rc, zc)
    r_se, z_se = _neighbour(i + 1, j - 1, ni, nj, r, z, rc, zc)
    r_sw, z_sw = _neighbour(i - 1, j - 1, ni, nj, r, z, rc, zc)
    wr, wz = _winslow(r_e, z_e, r_w, z_w, r_n, z_n, r_s, z_s, r_ne, z_ne, r_nw, z_nw,
                      r_se, z_se, r_sw, z_sw)
    if k != NODE_ON_R_LINE:
        out_r[nd] = wr - corr_r[nd]
    if k != NODE_ON_Z_LINE:
        out_z[nd] = wz - corr_z[nd]


@numba.njit(**_ROW_JIT)
def _winslow_row(ju, nu_cells, i_start, i_end, r, z, kind, corr_r, corr_z, out_r, out_z):
    """The interior nodes of node row ``ju`` in :func:`winslow_positions`: a loop with affine
    unsigned addresses and no calls or branches (``noalias`` arrays: the outputs are never the
    inputs), which LLVM vectorises (as the solver's row kernels, soilpen.solver.kernels); nodes
    ``i_start`` to ``i_end - 1``, within 1 to ``nu_cells - 1``."""
    nu = nu_cells + _U1
    row = ju * nu
    for i in range(i_start, i_end):
        nd = row + i
        n = nd + nu
        s = nd - nu
        r_xi = 0.5 * (r[nd + _U1] - r[nd - _U1])
        z_xi = 0.5 * (z[nd + _U1] - z[nd - _U1])
        r_eta = 0.5 * (r[n] - r[s])
        z_eta = 0.5 * (z[n] - z[s])
        alpha = r_eta * r_eta + z_eta * z_eta
        gamma = r_xi * r_xi + z_xi * z_xi
        beta = r_xi * r_eta + z_xi * z_eta
        inv = 0.5 / (alpha + gamma)
        wr = (alpha * (r[nd + _U1] + r[nd - _U1]) + gamma * (r[n] + r[s])
              - 0.5 * beta * (r[n + _U1] - r[s + _U1] - r[n - _U1] + r[s - _U1])) * inv
        wz = (alpha * (z[nd + _U1] + z[nd - _U1]) + gamma * (z[n] + z[s])
              - 0.5 * beta * (z[n + _U1] - z[s + _U1] - z[n - _U1] + z[s - _U1])) * inv
        free = kind[nd] == NODE_FREE
        out_r[nd] = wr - corr_r[nd] if free else r[nd]
        out_z[nd] = wz - corr_z[nd] if free else z[nd]


@numba.njit(cache=True, error_model="numpy")
def winslow_box(ni, nj, i0, i1, j0, j1, r, z, kind, corr_r, corr_z, out_r, out_z):
    """Winslow position minus ``corr`` of the movable nodes (``kind`` != 0) in the box of
    logical nodes i0 <= i <= i1, j0 <= j <= j1, from the positions ``r``, ``z``; the fixed ones
    in the box are copied, nothing outside it is written. A node of kind 2 (3) lies on a
    logical boundary line of constant r (z) and keeps its r (z); its stencil mirrors the nodes
    inside across the line. Interior nodes take a branch-free loop (most of the cost), the
    lines a mirrored one."""
    nu = ni + 1
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            nd = j * nu + i
            out_r[nd] = r[nd]
            out_z[nd] = z[nd]
    for j in range(max(j0, 1), min(j1, nj - 1) + 1):
        _winslow_row(_U(j), _U(ni), _U(max(i0, 1)), _U(min(i1, ni - 1) + 1), r, z, kind,
                     corr_r, corr_z, out_r, out_z)
    for j in range(max(j0, 1), min(j1, nj - 1) + 1):
        if i0 == 0:
            _line_node(0, j, ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z)
        if i1 == ni:
            _line_node(ni, j, ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z)
    for i in range(max(i0, 1), min(i1, ni - 1) + 1):
        if j0 == 0:
            _line_node(i, 0, ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z)
        if j1 == nj:
            _line_node(i, nj, ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z)


@numba.njit(cache=True, error_model="numpy")
def winslow_positions(ni, nj, r, z, kind, corr_r, corr_z, out_r, out_z):
    """:func:`winslow_box` over the whole grid."""
    winslow_box(ni, nj, 0, ni, 0, nj, r, z, kind, corr_r, corr_z, out_r, out_z)


@numba.njit(cache=True, error_model="numpy")
def rezone_weights(ni, nj, size, size0, size_ratio, weight, flags, out_weight):
    """Weights of the nodes in a rezone: ``weight`` for the nodes of the cells whose size
    (:func:`soilpen.solver.kernels.cell_geometry`) fell below ``size_ratio`` times their initial
    size ``size0``, and of the ring of cells around them; 0 elsewhere (Lagrangian). ``flags`` is
    int8 scratch over the cells. Returns the number of cells flagged."""
    nu = ni + 1
    n_flagged = 0
    for c in range(ni * nj):
        bad = size[c] < size_ratio * size0[c]
        flags[c] = 1 if bad else 0
        n_flagged += 1 if bad else 0
    for nd in range(nu * (nj + 1)):
        out_weight[nd] = 0.0
    if n_flagged == 0:
        return 0
    # the nodes of the flagged cells, then the cells touching those nodes (the ring)
    for j in range(nj):
        for i in range(ni):
            if flags[j * ni + i] == 1:
                n0 = j * nu + i
                out_weight[n0] = 1.0
                out_weight[n0 + 1] = 1.0
                out_weight[n0 + nu] = 1.0
                out_weight[n0 + nu + 1] = 1.0
    for j in range(nj):
        for i in range(ni):
            n0 = j * nu + i
            if (out_weight[n0] + out_weight[n0 + 1] + out_weight[n0 + nu]
                    + out_weight[n0 + nu + 1]) > 0.0:
                flags[j * ni + i] = 1
    for j in range(nj):
        for i in range(ni):
            if flags[j * ni + i] == 1:
                n0 = j * nu + i
                out_weight[n0] = weight
                out_weight[n0 + 1] = weight
                out_weight[n0 + nu] = weight
                out_weight[n0 + nu + 1] = weight
    return n_flagged


@numba.njit(cache=True, error_model="numpy")
def relax_nodes(ni, nj, r, z, kind, corr_r, corr_z, weight, max_move, sweeps, tmp_r, tmp_z,
                out_r, out_z):
    """The rezone: node positions ``out`` a fraction ``weight[node]`` of the way from ``r``,
    ``z`` towards the corrected Winslow positions: ``sweeps`` Jacobi steps of
    ``x <- W(x) - corr`` (``corr = W(x0) - x0`` of the initial grid,
    :func:`winslow_positions`), each move capped at ``max_move`` times the node's shortest edge
    to its logical neighbours. ``tmp_r``, ``tmp_z``: scratch over the nodes. Returns the largest
    move [m].

    The sweeps run over the box of the nodes with a weight, widened by ``sweeps`` nodes: a
    Jacobi sweep carries information one node further, so the targets of those nodes are the
    same as from sweeps over the whole grid, at a fraction of the cost."""
    nu = ni + 1
    i0, i1, j0, j1 = ni + 1, -1, nj + 1, -1
    for j in range(nj + 1):
        for i in range(nu):
            if weight[j * nu + i] != 0.0:
                i0 = min(i0, i)
                i1 = max(i1, i)
                j0 = min(j0, j)
                j1 = max(j1, j)
    for nd in range(nu * (nj + 1)):
        out_r[nd] = r[nd]
        out_z[nd] = z[nd]
        tmp_r[nd] = r[nd]
        tmp_z[nd] = z[nd]
    if i1 < 0:
        return 0.0
    i0 = max(i0 - sweeps, 0)
    i1 = min(i1 + sweeps, ni)
    j0 = max(j0 - sweeps, 0)
    j1 = min(j1 + sweeps, nj)
    src_r = r
    src_z = z
    for sweep in range(sweeps):
        dst_r = out_r if (sweeps - sweep) % 2 == 1 else tmp_r
        dst_z = out_z if (sweeps - sweep) % 2 == 1 else tmp_z
        winslow_box(ni, nj, i0, i1, j0, j1, src_r, src_z, kind, corr_r, corr_z, dst_r, dst_z)
        src_r = dst_r
        src_z = dst_z
    largest = 0.0
    for j in range(nj + 1):
        for i in range(nu):
            nd = j * nu + i
            k = kind[nd]
            w = weight[nd]
            if k == NODE_FIXED or w == 0.0:
                out_r[nd] = r[nd]
                out_z[nd] = z[nd]
                continue
            dr = 0.0 if k == NODE_ON_R_LINE else w * (out_r[nd] - r[nd])
            dz = 0.0 if k == NODE_ON_Z_LINE else w * (out_z[nd] - z[nd])
            h2 = np.inf
            if i + 1 <= ni:
                h2 = min(h2, (r[nd + 1] - r[nd]) ** 2 + (z[nd + 1] - z[nd]) ** 2)
            if i >= 1:
                h2 = min(h2, (r[nd - 1] - r[nd]) ** 2 + (z[nd - 1] - z[nd]) ** 2)
            if j + 1 <= nj:
                h2 = min(h2, (r[nd + nu] - r[nd]) ** 2 + (z[nd + nu] - z[nd]) ** 2)
            if j >= 1:
                h2 = min(h2, (r[nd - nu] - r[nd]) ** 2 + (z[nd - nu] - z[nd]) ** 2)
            move = np.sqrt(dr * dr + dz * dz)
            cap = max_move * np.sqrt(h2)
            if move > cap:
                f = cap / move
                dr *= f
                dz *= f
                move = cap
            if not (np.isfinite(dr) and np.isfinite(dz)):
                dr = 0.0
                dz = 0.0
                move = 0.0
            out_r[nd] = r[nd] + dr
            out_z[nd] = z[nd] + dz
            largest = max(largest, move)
    return largest


@numba.njit(cache=True, error_model="numpy", inline="always")
def _swept_volume(ra0, za0, ra1, za1, rb1, zb1, rb0, zb0, axisymmetric):
    """Signed volume [m^3 per radian] (area if planar) of the quadrilateral a0-a1-b1-b0: the
    volume a face a-b (counter-clockwise in its cell) sweeps into that cell as a moves
    a0 -> a1 and b moves b0 -> b1; the cells' own polygon integral."""
    return _quad_area_volume(ra0, ra1, rb1, rb0, za0, za1, zb1, zb0, axisymmetric)[1]


@numba.njit(cache=True, error_model="numpy")
def _face_value(q, c, i, j, ni, nj, along_j, sign, second_order):
    """Value of ``q`` at the middle of a face of cell c = (i, j): the limited linear
    reconstruction of the solver (:func:`soilpen.solver.kernels._slopes`, van Leer slopes and
    Barth-Jespersen) at logical offset ``sign / 2`` along i (``along_j`` False) or j; the cell
    value at first order. A called function, not inlined (nor is :func:`_exchange`): the
    remap's twenty uses inlined took a minute to compile, against 5 s."""
    qc = q[c]
    if not second_order:
        return qc
    has_l = i > 0
    has_r = i < ni - 1
    has_d = j > 0
    has_u = j < nj - 1
    di, dj = _slopes(qc, has_l, q[c - 1] if has_l else qc, has_r, q[c + 1] if has_r else qc,
                     has_d, q[c - ni] if has_d else qc, has_u, q[c + ni] if has_u else qc, True)
    return qc + 0.5 * sign * (dj if along_j else di)


@numba.njit(cache=True, error_model="numpy")
def _exchange(dv, low, high, i, j, ni, nj, along_j, second_order, u_r, u_z, e_int, s_rr, s_zz,
              s_rz, rho_star, rho, w_density, acc):
    """Move the content of the volume ``dv`` swept by the face between cell ``low`` = (i, j)
    and ``high`` (its neighbour up in i, or in j if ``along_j``): dv > 0 goes from ``high``
    to ``low``, dv < 0 the other way, with the donor's values at the face (upwind; limited
    linear reconstruction at second order)."""
    if dv > 0.0:
        donor = high
        di = i if along_j else i + 1
        dj = j + 1 if along_j else j
        sign = -1.0
    else:
        donor = low
        di = i
        dj = j
        sign = 1.0
    rho_f = _face_value(rho, donor, di, dj, ni, nj, along_j, sign, second_order)
    ur = _face_value(u_r, donor, di, dj, ni, nj, along_j, sign, second_order)
    uz = _face_value(u_z, donor, di, dj, ni, nj, along_j, sign, second_order)
    m = rho_f * dv
    q = (m, m * ur, m * uz,
         m * _face_value(e_int, donor, di, dj, ni, nj, along_j, sign, second_order),
         0.5 * m * (ur * ur + uz * uz),
         dv * _face_value(s_rr, donor, di, dj, ni, nj, along_j, sign, second_order),
         dv * _face_value(s_zz, donor, di, dj, ni, nj, along_j, sign, second_order),
         dv * _face_value(s_rz, donor, di, dj, ni, nj, along_j, sign, second_order),
         m * _face_value(rho_star, donor, di, dj, ni, nj, along_j, sign, second_order),
         dv * _face_value(w_density, donor, di, dj, ni, nj, along_j, sign, second_order))
    for k in range(10):
        acc[low, k] += q[k]
        acc[high, k] -= q[k]


@numba.njit(cache=True, error_model="numpy")
def remap_cells(ni, nj, axisymmetric, second_order, r_old, z_old, r_new, z_new, vol_old,
                vol_new, mass, u_r, u_z, e_int, s_rr, s_zz, s_rz, rho_star, w_plastic, acc,
                rho, w_density, o_mass, o_u_r, o_u_z, o_e_int, o_s_rr, o_s_zz, o_s_rz, o_rho,
                o_rho_star, o_w_plastic):
    """The remap of the cell state from the grid (``r_old``, ``z_old``) to (``r_new``,
    ``z_new``) (same topology, boundary nodes unmoved or sliding along their lines).

    Each face's swept volume carries the donor cell's density, velocity, specific energy,
    deviator, maximum density and plastic work per volume, taken at the face from the limited
    linear reconstruction (``second_order``) or as the cell values (first order). Conserved
    exactly (to round-off): the sums of mass, of ``m u_r`` and ``m u_z``, of
    ``m e + m |u|^2 / 2`` (the kinetic energy the averaging of velocities removes goes to the
    internal energy of the cell), of ``V s`` and of the plastic work; the maximum density
    ``rho_star`` is mass-averaged, then at least the new density (the loading memory,
    :func:`soilpen.soil.kernels.update_max_density`). ``acc`` is (n_cells, 10) scratch,
    ``rho`` and ``w_density`` scratch over the cells. Returns the index of the first cell whose
    new mass is not positive, or -1.
    """
    n = ni * nj
    nu = ni + 1
    for c in range(n):
        for k in range(10):
            acc[c, k] = 0.0
        rho[c] = mass[c] / vol_old[c]
        w_density[c] = w_plastic[c] / vol_old[c]
    for j in range(nj):
        for i in range(ni):
            c = j * ni + i
            if i + 1 < ni:
                # face between c and its right neighbour: nodes (i+1, j) -> (i+1, j+1)
                a = j * nu + i + 1
                b = a + nu
                dv = _swept_volume(r_old[a], z_old[a], r_new[a], z_new[a], r_new[b], z_new[b],
                                   r_old[b], z_old[b], axisymmetric)
                if dv != 0.0:
                    _exchange(dv, c, c + 1, i, j, ni, nj, False, second_order, u_r, u_z, e_int,
                              s_rr, s_zz, s_rz, rho_star, rho, w_density, acc)
            if j + 1 < nj:
                # face between c and the cell above: nodes (i+1, j+1) -> (i, j+1)
                a = (j + 1) * nu + i + 1
                b = a - 1
                dv = _swept_volume(r_old[a], z_old[a], r_new[a], z_new[a], r_new[b], z_new[b],
                                   r_old[b], z_old[b], axisymmetric)
                if dv != 0.0:
                    _exchange(dv, c, c + ni, i, j, ni, nj, True, second_order, u_r, u_z, e_int,
                              s_rr, s_zz, s_rz, rho_star, rho, w_density, acc)
    bad = -1
    for c in range(n):
        m0 = mass[c]
        m1 = m0 + acc[c, 0]
        if not (m1 > 0.0 and vol_new[c] > 0.0):
            if bad < 0:
                bad = c
            m1 = m0
        ur = (m0 * u_r[c] + acc[c, 1]) / m1
        uz = (m0 * u_z[c] + acc[c, 2]) / m1
        kinetic = 0.5 * m0 * (u_r[c] ** 2 + u_z[c] ** 2) + acc[c, 4]
        o_mass[c] = m1
        o_u_r[c] = ur
        o_u_z[c] = uz
        o_e_int[c] = (m0 * e_int[c] + acc[c, 3] + kinetic - 0.5 * m1 * (ur * ur + uz * uz)) / m1
        v1 = vol_new[c]
        o_s_rr[c] = (vol_old[c] * s_rr[c] + acc[c, 5]) / v1
        o_s_zz[c] = (vol_old[c] * s_zz[c] + acc[c, 6]) / v1
        o_s_rz[c] = (vol_old[c] * s_rz[c] + acc[c, 7]) / v1
        rho = m1 / v1
        o_rho[c] = rho
        o_rho_star[c] = update_max_density(rho, (m0 * rho_star[c] + acc[c, 8]) / m1, None)
        o_w_plastic[c] = w_plastic[c] + acc[c, 9]
    return bad
