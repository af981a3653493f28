"""Geometric conservation of the Lagrangian solver (verification ladder, rung 1).

A Lagrangian scheme in r-z must keep exact volumes for a mesh in uniform motion and give
every cell the exact r-weighted volume of the polygon of its moved nodes (DESIGN section 4).
The exact volumes here are computed independently of the kernels: by Pappus' theorem on the
two triangles of each quadrilateral (area times the mean radius of its vertices), which is
another formula than the edge sum the kernel uses, and by the closed-form scaling of the volume
under an affine map.
"""

from __future__ import annotations

import numpy as np
import pytest

from soilpen.soil import get_preset
from soilpen.solver import kernels as kern
from soilpen.solver.mesh import BC_FIXED, StructuredGrid, rectangular_grid
from soilpen.solver.stepper import Boundary, Numerics, Solver

RHO0 = 1720.0  # dry_sand preset [kg/m^3]


def _sand() -> np.ndarray:
    m = get_preset("dry_sand")
    assert m.density_kg_m3 == RHO0
    return m.to_array()


def _quad_nodes(grid: StructuredGrid, r: np.ndarray, z: np.ndarray):
    """(n_cells, 4) arrays of the node coordinates of every cell, counter-clockwise."""
    q = grid.quads()
    return r[q], z[q]


def _pappus_volume(grid: StructuredGrid, r: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Volume per radian of each cell [m^3]: sum over the triangles (0, 1, 2) and (0, 2, 3) of
    area times centroid radius (Pappus), an independent check of the kernel's edge sum."""
    qr, qz = _quad_nodes(grid, r, z)
    vol = np.zeros(grid.n_cells)
    for a, b, c in ((0, 1, 2), (0, 2, 3)):
        area = 0.5 * ((qr[:, b] - qr[:, a]) * (qz[:, c] - qz[:, a])
                      - (qr[:, c] - qr[:, a]) * (qz[:, b] - qz[:, a]))
        vol += area * (qr[:, a] + qr[:, b] + qr[:, c]) / 3.0
    return vol


def _edge_sum_volume(grid: StructuredGrid, r: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The spec's formula ``V = 1/6 sum (r_i + r_k)(r_i z_k - r_k z_i)`` over the edges."""
    qr, qz = _quad_nodes(grid, r, z)
    rk, zk = np.roll(qr, -1, axis=1), np.roll(qz, -1, axis=1)
    return np.sum((qr + rk) * (qr * zk - rk * qz), axis=1) / 6.0


def _free_block(axisymmetric: bool) -> Solver:
    """6 x 8 cells of stress-free sand at rho0, r from 0 to R; the axis slips (r-z only)."""
    grid = rectangular_grid(0.0, 0.06, 0.0, 0.08, 6, 8)
    bc = Boundary.free(grid.n_nodes)
    if axisymmetric:
        bc.slip(grid.boundary_nodes("r_min"), (1.0, 0.0), 0.0)
    return Solver(grid=grid, material=_sand(), hydrodynamic=False, boundary=bc,
                  axisymmetric=axisymmetric)


@pytest.mark.parametrize(("axisymmetric", "u_r", "u_z"), [(True, 0.0, 50.0), (False, 50.0, 0.0),
                                                          (False, 30.0, -40.0)])
def test_uniform_translation_keeps_volumes_velocities_and_moves_nodes_by_u_t(axisymmetric, u_r,
                                                                             u_z):
    s = _free_block(axisymmetric)
    v0 = s.geometry.volume.copy()
    r0, z0 = s.nodes.r.copy(), s.nodes.z.copy()
    s.set_velocity(u_r, u_z)
    for _ in range(25):
        s.step()
    t = s.time_s
    assert t > 0.0 and s.cycle == 25
    # volumes (r-weighted in r-z) and densities exact to round-off
    np.testing.assert_allclose(s.geometry.volume, v0, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(s.cells.rho, RHO0, rtol=1e-12, atol=0.0)
    # velocities unchanged: no force acts on a stress-free block in uniform motion
    np.testing.assert_allclose(s.cells.u_r, u_r, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(s.cells.u_z, u_z, rtol=0.0, atol=1e-10)
    # every node translated by u t
    np.testing.assert_allclose(s.nodes.r, r0 + u_r * t, rtol=0.0, atol=1e-14)
    np.testing.assert_allclose(s.nodes.z, z0 + u_z * t, rtol=0.0, atol=1e-14)
    # stress free throughout, no internal energy made
    assert np.max(np.abs(s.cells.p)) < 1e-6
    e = s.energies()
    assert abs(e["internal_J"]) < 1e-12 * e["kinetic_J"]


def _affine_compression(k_r: float, k_z: float, shear: float, z_c: float):
    """A block whose every node has the BC_FIXED velocity u_r = -k_r r,
    u_z = -k_z (z - z_c) + shear r (an affine field; the axis nodes stay on the axis)."""
    grid = rectangular_grid(0.0, 0.06, 0.0, 0.08, 6, 8)
    bc = Boundary.free(grid.n_nodes)
    r, z = grid.node_r_m, grid.node_z_m
    bc.kind[:] = BC_FIXED
    bc.u_r[:] = -k_r * r
    bc.u_z[:] = -k_z * (z - z_c) + shear * r
    s = Solver(grid=grid, material=_sand(), hydrodynamic=False, boundary=bc, axisymmetric=True,
               numerics=Numerics(max_volume_change=0.2))
    return s, grid, bc


@pytest.mark.parametrize(("k_r", "k_z", "shear"), [(2.0e4, 2.0e4, 0.0), (1.5e4, -0.8e4, 3.0e4)])
def test_affine_motion_gives_exact_polygon_volumes_and_density(k_r, k_z, shear):
    z_c = 0.03  # the fixed point (0, z_c) lies on the axis
    s, grid, bc = _affine_compression(k_r, k_z, shear, z_c)
    v_init = s.geometry.volume.copy()
    mass = s.mass.copy()
    np.testing.assert_allclose(mass, RHO0 * v_init, rtol=1e-14)
    for _ in range(6):
        s.step()
    t = s.time_s
    # nodes move with their constant prescribed velocity
    r0, z0 = grid.node_r_m, grid.node_z_m
    np.testing.assert_allclose(s.nodes.r, r0 + bc.u_r * t, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(s.nodes.z, z0 + bc.u_z * t, rtol=0.0, atol=1e-15)
    s_r, s_z = 1.0 - k_r * t, 1.0 - k_z * t
    assert 0.8 < s_r < 0.95  # a real deformation, not round-off
    # each cell: the exact r-weighted volume of its moved polygon, by two independent formulas
    v_pappus = _pappus_volume(grid, s.nodes.r, s.nodes.z)
    np.testing.assert_allclose(s.geometry.volume, v_pappus, rtol=1e-12)
    np.testing.assert_allclose(_edge_sum_volume(grid, s.nodes.r, s.nodes.z), v_pappus,
                               rtol=1e-12)
    # the affine map r' = s_r r, z' = z_c + s_z (z - z_c) + c r scales dA by s_r s_z and r by
    # s_r, so V' = s_r^2 s_z V per radian (s^3 V for the isotropic compression)
    np.testing.assert_allclose(s.geometry.volume, s_r * s_r * s_z * v_init, rtol=1e-12)
    # density is mass over the exact volume
    np.testing.assert_allclose(s.cells.rho, mass / v_pappus, rtol=1e-12)
    if k_r == k_z and shear == 0.0:
        np.testing.assert_allclose(s.cells.rho, RHO0 / s_r**3, rtol=1e-12)


def _corner_vectors(grid: StructuredGrid, r: np.ndarray, z: np.ndarray,
                    axisymmetric: bool) -> np.ndarray:
    """Corner vectors C_pc (n_cells, 4, 2) read out of ``nodal_fluxes``: with zero impedance,
    zero velocity and the stress sigma = -1 Pa I, ``b_pc = M_pc U - sigma C_pc = C_pc``.
    (An elastic solid, so that no loading-shock impedance of the soil enters.)"""
    n = grid.n_cells
    zero = np.zeros(n)
    rho = np.full(n, 1000.0)
    corner = np.zeros((4, 5, n))  # the kernel's layout: (corner k, term, cell)
    nn = grid.n_nodes
    # the nodes (free, singular with zero impedance) are solved too, and not looked at
    kern.nodal_fluxes_serial(grid.ni, grid.nj, 1, r, z, axisymmetric, zero, zero, zero, zero,
                             zero, np.ones(n), zero, zero, zero, False, rho, rho,
                             get_preset("copper").to_array(), np.zeros(nn), np.zeros(nn),
                             corner, np.zeros(nn, dtype=np.int8),
                             *[np.zeros(nn) for _ in range(13)])
    assert np.all(corner[:, :3, :] == 0.0)
    return np.transpose(corner[:, 3:5, :], (2, 0, 1)).copy()


def _distorted_grid(r_min: float, h: float, ni: int = 3, nj: int = 2) -> StructuredGrid:
    """A small grid with irregular (but convex) quadrilaterals, starting at r_min."""
    g = rectangular_grid(r_min, r_min + ni * h, 0.0, nj * h, ni, nj)
    rng = np.random.default_rng(7)
    r = g.node_r_m + 0.2 * h * rng.uniform(-1.0, 1.0, g.n_nodes)
    z = g.node_z_m + 0.2 * h * rng.uniform(-1.0, 1.0, g.n_nodes)
    if r_min == 0.0:
        r[g.boundary_nodes("r_min")] = 0.0  # axis nodes stay on the axis
    return StructuredGrid(ni=ni, nj=nj, node_r_m=r, node_z_m=z)


def _volumes(grid: StructuredGrid, r: np.ndarray, z: np.ndarray, axisymmetric: bool):
    n = grid.n_cells
    out = [np.zeros(n) for _ in range(5)]
    kern.cell_geometry(r, z, grid.ni, n, axisymmetric, *out)
    return out[1]


@pytest.mark.parametrize("axisymmetric", [True, False])
@pytest.mark.parametrize("r_min", [0.0, 0.05])
def test_corner_vectors_are_the_volume_gradient(axisymmetric, r_min):
    """C_pc = dV_c/dx_p. V is at most quadratic in one node's coordinates, so a central
    difference is exact up to round-off; sum_p C_pc = (A_c, 0) in r-z (a shift in r by d adds
    d A to int r dA) and 0 in the plane."""
    h = 0.01
    g = _distorted_grid(r_min, h)
    r, z = g.node_r_m.copy(), g.node_z_m.copy()
    c_pc = _corner_vectors(g, r, z, axisymmetric)
    quads = g.quads()
    d = 1e-4 * h
    for c in range(g.n_cells):
        for k in range(4):
            nd = quads[c, k]
            grad = []
            for coord in (r, z):
                coord[nd] += d
                vp = _volumes(g, r, z, axisymmetric)[c]
                coord[nd] -= 2 * d
                vm = _volumes(g, r, z, axisymmetric)[c]
                coord[nd] += d
                grad.append((vp - vm) / (2 * d))
            scale = np.max(np.abs(c_pc[c]))
            np.testing.assert_allclose(c_pc[c, k], grad, rtol=0.0, atol=1e-7 * scale)
    areas = np.zeros(g.n_cells)
    rest = [np.zeros(g.n_cells) for _ in range(4)]
    kern.cell_geometry(r, z, g.ni, g.n_cells, False, areas, *rest)
    total = c_pc.sum(axis=1)
    scale = np.max(np.abs(c_pc))
    if axisymmetric:
        np.testing.assert_allclose(total[:, 0], areas, rtol=1e-12)
    else:
        np.testing.assert_allclose(total[:, 0], 0.0, atol=1e-13 * scale)
    np.testing.assert_allclose(total[:, 1], 0.0, atol=1e-13 * scale)


@pytest.mark.parametrize("ratio", [1e2, 1e4])
def test_far_from_the_axis_the_rz_cell_is_the_planar_cell_scaled_by_r(ratio):
    """Half-edge weights are (2 r_p + r_q)/6 against 1/2 in the plane, so C_rz / C_planar is
    r_p + (r_q - r_p)/3 edge by edge, within h/(3 r) of the cell's radius; the volume ratio is
    the centroid radius exactly (Pappus)."""
    h = 0.01
    g = _distorted_grid(ratio * h, h, ni=1, nj=1)
    r, z = g.node_r_m, g.node_z_m
    c_ax = _corner_vectors(g, r, z, True)[0]
    c_pl = _corner_vectors(g, r, z, False)[0]
    r_mean = float(np.mean(r))
    rel = np.abs(c_ax - r_mean * c_pl) / (r_mean * np.max(np.abs(c_pl)))
    assert np.max(rel) < 1.0 / ratio  # the bound: |r_p - r_mean| + h/3 < 1.5 h over r
    # and it is of that order, not round-off: the r-z cell is not exactly a planar one
    assert np.max(rel) > 0.01 / ratio
    v_ax = _volumes(g, r, z, True)[0]
    a = _volumes(g, r, z, False)[0]
    v_pappus = _pappus_volume(g, r, z)[0]
    assert v_ax == pytest.approx(v_pappus, rel=1e-12)
    assert v_ax / a == pytest.approx(r_mean, rel=1.0 / ratio)
