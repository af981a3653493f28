"""Rezoning and remapping (the ALE option, soilpen.solver.rezone; docs/solver.md).

What must hold whatever the smoother does: the remap conserves mass, momentum, total energy,
plastic work and the volume integral of the deviator to round-off; it keeps a uniform state
uniform; the swept volumes add up to the new cell volumes; an undeformed grid (uniform or
graded) is not moved; boundary nodes stay on their lines; contact candidates stay put. And the
physics: a rezoned run still balances energy, and a shock still moves at the Rankine-Hugoniot
speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from soilpen.scenarios import plane_impact
from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
from soilpen.soil import get_preset
from soilpen.soil.exact import uniaxial_shock
from soilpen.solver import kernels as kern
from soilpen.solver import rezone as rez
from soilpen.solver.mesh import graded_nodes, rectangular_grid, tensor_grid
from soilpen.solver.stepper import Numerics


def _geometry(grid, r, z, axisymmetric=True):
    n = grid.n_cells
    out = [np.zeros(n) for _ in range(5)]
    kern.cell_geometry(r, z, grid.ni, n, axisymmetric, *out)
    return out  # area, volume, centre_r, centre_z, size


def _distorted(grid, rng, amplitude):
    """Node positions of ``grid`` with its interior nodes moved at random (by up to
    ``amplitude`` cell sizes)."""
    r, z = grid.node_r_m.copy(), grid.node_z_m.copy()
    h = min(np.diff(np.unique(r)).min(), np.diff(np.unique(z)).min())
    nu = grid.ni + 1
    for j in range(1, grid.nj):
        for i in range(1, grid.ni):
            nd = j * nu + i
            r[nd] += amplitude * h * rng.uniform(-1, 1)
            z[nd] += amplitude * h * rng.uniform(-1, 1)
    return r, z


def _remap(grid, r0, z0, r1, z1, state, axisymmetric=True, second_order=True):
    v0 = _geometry(grid, r0, z0, axisymmetric)[1]
    v1 = _geometry(grid, r1, z1, axisymmetric)[1]
    n = grid.n_cells
    out = {k: np.zeros(n) for k in ("mass", "u_r", "u_z", "e_int", "s_rr", "s_zz", "s_rz", "rho",
                                     "rho_star", "w_plastic")}
    bad = rez.remap_cells(grid.ni, grid.nj, axisymmetric, second_order, r0, z0, r1, z1, v0, v1,
                          state["mass"], state["u_r"], state["u_z"], state["e_int"],
                          state["s_rr"], state["s_zz"], state["s_rz"], state["rho_star"],
                          state["w_plastic"], np.zeros((n, 10)), np.zeros(n), np.zeros(n),
                          out["mass"], out["u_r"],
                          out["u_z"], out["e_int"], out["s_rr"], out["s_zz"], out["s_rz"],
                          out["rho"], out["rho_star"], out["w_plastic"])
    return bad, v0, v1, out


def _random_state(grid, rng, v0):
    n = grid.n_cells
    rho = rng.uniform(1500.0, 2300.0, n)
    return {"mass": rho * v0, "u_r": rng.normal(0, 50, n), "u_z": rng.normal(0, 100, n),
            "e_int": rng.uniform(0, 1e4, n), "s_rr": rng.normal(0, 1e6, n),
            "s_zz": rng.normal(0, 1e6, n), "s_rz": rng.normal(0, 1e6, n),
            "rho_star": rho * rng.uniform(1.0, 1.1, n), "w_plastic": rng.uniform(0, 1e-3, n)}


@pytest.mark.parametrize("second_order", [True, False])
@pytest.mark.parametrize("axisymmetric", [True, False])
def test_remap_conserves_mass_momentum_energy_and_the_deviator_integral(axisymmetric,
                                                                       second_order):
    rng = np.random.default_rng(1)
    grid = rectangular_grid(0.0, 0.01, 0.0, 0.02, 10, 20)
    r0, z0 = _distorted(grid, rng, 0.2)
    # the moved grid: every interior node moved again by up to 0.1 of a cell, the axis nodes
    # along the axis
    r1, z1 = r0.copy(), z0.copy()
    nu = grid.ni + 1
    for j in range(1, grid.nj):
        z1[j * nu] += 1e-4 * rng.uniform(-1, 1)
        for i in range(1, grid.ni):
            r1[j * nu + i] += 1e-4 * rng.uniform(-1, 1)
            z1[j * nu + i] += 1e-4 * rng.uniform(-1, 1)
    v0 = _geometry(grid, r0, z0, axisymmetric)[1]
    st = _random_state(grid, rng, v0)
    bad, v0, v1, out = _remap(grid, r0, z0, r1, z1, st, axisymmetric, second_order)
    assert bad == -1
    assert not np.allclose(out["mass"], st["mass"])  # something was exchanged
    m0, m1 = st["mass"], out["mass"]

    def same(a, b):
        assert a == pytest.approx(b, rel=1e-13, abs=1e-13 * abs(b) + 1e-300)

    same(m1.sum(), m0.sum())
    same((m1 * out["u_r"]).sum(), (m0 * st["u_r"]).sum())
    same((m1 * out["u_z"]).sum(), (m0 * st["u_z"]).sum())
    energy0 = (m0 * (st["e_int"] + 0.5 * (st["u_r"] ** 2 + st["u_z"] ** 2))).sum()
    energy1 = (m1 * (out["e_int"] + 0.5 * (out["u_r"] ** 2 + out["u_z"] ** 2))).sum()
    same(energy1, energy0)
    for k in ("s_rr", "s_zz", "s_rz"):
        same((v1 * out[k]).sum(), (v0 * st[k]).sum())
    same(out["w_plastic"].sum(), st["w_plastic"].sum())
    # density is the new mass over the new volume; the loading memory is never below it
    np.testing.assert_allclose(out["rho"], m1 / v1, rtol=1e-15)
    assert np.all(out["rho_star"] >= out["rho"])
    if not second_order:
        # the averaging of velocities only ever takes kinetic energy (to the internal energy)
        assert (0.5 * m1 * (out["u_r"] ** 2 + out["u_z"] ** 2)).sum() <= \
            (0.5 * m0 * (st["u_r"] ** 2 + st["u_z"] ** 2)).sum()


def test_second_order_remap_of_a_linear_field_is_far_closer_than_first_order():
    """A planar grid whose every other column of interior nodes shifts by 0.1 of a cell in r
    (cells alternately grow and shrink) carries a linear field q = a + b r: the exact remapped
    cell means are the field at the new centroids. The first-order remap errs by b * shift / 2
    (a shrinking cell keeps its old mean); the limited linear one by the second-order
    remainder, b shift^2 / (2 (h - shift)), about a ninth of that here."""
    grid = rectangular_grid(0.0, 0.02, 0.0, 0.02, 20, 20)
    h = 1e-3
    r0, z0 = grid.node_r_m.copy(), grid.node_z_m.copy()
    nu = grid.ni + 1
    r1 = r0.copy()
    for j in range(1, grid.nj):
        for i in range(2, grid.ni, 2):
            r1[j * nu + i] += 0.1 * h
    _area0, v0, cr0, _, _ = _geometry(grid, r0, z0, axisymmetric=False)
    n = grid.n_cells
    st = {"mass": 1700.0 * v0, "u_r": 10.0 + 1e4 * cr0, "u_z": np.zeros(n),
          "e_int": np.zeros(n), "s_rr": np.zeros(n), "s_zz": np.zeros(n), "s_rz": np.zeros(n),
          "rho_star": np.full(n, 1700.0), "w_plastic": np.zeros(n)}
    ci, _cj = np.meshgrid(np.arange(grid.ni), np.arange(grid.nj))
    inner = ((ci >= 2) & (ci <= grid.ni - 3)).ravel()
    errors = {}
    for order in (True, False):
        bad, _, _v1, out = _remap(grid, r0, z0, r1, z1=z0, state=st, axisymmetric=False,
                                 second_order=order)
        assert bad == -1
        cr1 = _geometry(grid, r1, z0, axisymmetric=False)[2]
        errors[order] = np.max(np.abs(out["u_r"] - (10.0 + 1e4 * cr1))[inner])
    assert errors[False] == pytest.approx(1e4 * 0.05 * h, rel=0.02)
    assert errors[True] == pytest.approx(1e4 * (0.1 * h) ** 2 / (2 * 0.9 * h), rel=0.02)


def test_remap_keeps_a_uniform_state_uniform_and_volumes_add_up():
    rng = np.random.default_rng(2)
    grid = rectangular_grid(0.0, 0.01, 0.0, 0.01, 8, 8)
    r0, z0 = _distorted(grid, rng, 0.25)
    r1, z1 = _distorted(grid, rng, 0.25)  # a different distortion of the same grid
    v0 = _geometry(grid, r0, z0)[1]
    n = grid.n_cells
    st = {"mass": 1700.0 * v0, "u_r": np.full(n, 3.0), "u_z": np.full(n, -40.0),
          "e_int": np.full(n, 250.0), "s_rr": np.full(n, 1e5), "s_zz": np.full(n, -2e5),
          "s_rz": np.full(n, 5e4), "rho_star": np.full(n, 1750.0), "w_plastic": 1e3 * v0}
    bad, v0, v1, out = _remap(grid, r0, z0, r1, z1, st)
    assert bad == -1
    # the swept volumes add up to the new volumes, so a uniform density stays uniform
    np.testing.assert_allclose(out["rho"], 1700.0, rtol=1e-12)
    np.testing.assert_allclose(out["u_r"], 3.0, rtol=1e-12)
    np.testing.assert_allclose(out["u_z"], -40.0, rtol=1e-12)
    np.testing.assert_allclose(out["e_int"], 250.0, rtol=1e-12)  # no kinetic energy lost
    np.testing.assert_allclose(out["s_rr"], 1e5, rtol=1e-12)
    np.testing.assert_allclose(out["s_zz"], -2e5, rtol=1e-12)
    np.testing.assert_allclose(out["s_rz"], 5e4, rtol=1e-12)
    np.testing.assert_allclose(out["rho_star"], 1750.0, rtol=1e-12)
    np.testing.assert_allclose(out["w_plastic"] / v1, 1e3, rtol=1e-12)


@pytest.mark.parametrize("grading", [1.0, 1.1])
def test_an_undeformed_grid_is_not_moved(grading):
    if grading == 1.0:
        grid = rectangular_grid(0.0, 0.01, 0.0, 0.02, 10, 20)
    else:
        grid = tensor_grid(graded_nodes(0.02, 0.001, 0.005, grading),
                           graded_nodes(0.03, 0.001, 0.01, grading))
    nn = grid.n_nodes
    kind = np.full(nn, rez.NODE_FREE, dtype=np.int8)
    r0, z0 = grid.node_r_m, grid.node_z_m
    w_r, w_z = np.zeros(nn), np.zeros(nn)
    zero = np.zeros(nn)
    rez.winslow_positions(grid.ni, grid.nj, r0, z0, kind, zero, zero, w_r, w_z)
    if grading > 1.0:
        # the graded grid is not a Winslow grid: the correction is what keeps it
        assert np.max(np.abs(w_r - r0)) > 1e-5
    out_r, out_z = np.zeros(nn), np.zeros(nn)
    largest = rez.relax_nodes(grid.ni, grid.nj, r0, z0, kind, w_r - r0, w_z - z0,
                              np.ones(nn), 0.5, 5, np.zeros(nn), np.zeros(nn), out_r, out_z)
    assert largest < 1e-15
    np.testing.assert_array_equal(out_r, r0)
    np.testing.assert_array_equal(out_z, z0)


def test_the_smoother_mends_a_crushed_cell_and_keeps_boundary_nodes_on_their_lines():
    grid = rectangular_grid(0.0, 0.01, 0.0, 0.01, 10, 10)
    nu = grid.ni + 1
    r, z = grid.node_r_m.copy(), grid.node_z_m.copy()
    # crush row 3 of cells near the axis: node row 4 pushed down to 0.1 mm above row 3
    for i in range(4):
        z[4 * nu + i] = z[3 * nu + i] + 1e-4
    kind = np.zeros(grid.n_nodes, dtype=np.int8)
    nd = np.arange(grid.n_nodes)
    i, j = nd % nu, nd // nu
    kind[(i > 0) & (i < grid.ni) & (j > 0) & (j < grid.nj)] = rez.NODE_FREE
    kind[(i == 0) & (j > 0) & (j < grid.nj)] = rez.NODE_ON_R_LINE
    kind[(j == grid.nj) & (i > 0) & (i < grid.ni)] = rez.NODE_ON_Z_LINE
    size_before = _geometry(grid, r, z)[4]
    corr = np.zeros(grid.n_nodes)
    out_r, out_z = np.zeros(grid.n_nodes), np.zeros(grid.n_nodes)
    for _ in range(40):
        rez.relax_nodes(grid.ni, grid.nj, r, z, kind, corr, corr, np.ones(grid.n_nodes), 0.5,
                        4, np.zeros(grid.n_nodes), np.zeros(grid.n_nodes), out_r, out_z)
        r, z = out_r.copy(), out_z.copy()
    size_after = _geometry(grid, r, z)[4]
    crushed = [grid.cell(i, 3) for i in range(4)]
    assert size_before[crushed].max() < 0.11 * 1e-3
    assert size_after[crushed].min() > 0.6 * 1e-3  # mended
    assert np.all(_geometry(grid, r, z)[1] > 0.0)
    # the axis nodes stayed on the axis, the bottom's on the bottom, the fixed ones fixed
    np.testing.assert_array_equal(r[i == 0], 0.0)
    np.testing.assert_array_equal(z[j == grid.nj], grid.node_z_m[j == grid.nj])
    fixed = kind == rez.NODE_FIXED
    np.testing.assert_array_equal(r[fixed], grid.node_r_m[fixed])
    np.testing.assert_array_equal(z[fixed], grid.node_z_m[fixed])


def _rezoned(numerics: Numerics, **kw) -> Numerics:
    return dataclasses.replace(numerics, **kw)


def test_a_rezoned_reversed_run_balances_energy_and_keeps_the_contact_nodes():
    settings = ReversedSettings(head="hemisphere", velocity_m_s=335.0, cells_per_radius=5,
                                final_depth_ratio=0.8, container_diameter_m=0.06,
                                container_length_m=0.04)
    run = ReversedRun(settings)
    s = run.solver
    s.numerics = _rezoned(s.numerics, rezone_every=2, rezone_weight=1.0,
                          rezone_size_ratio=math.inf, rezone_sweeps=5)
    v = settings.velocity_m_s
    end = settings.final_depth_ratio * settings.diameter_m / v
    mass0 = s.mass.sum()
    while s.time_s < end * (1 - 1e-12):
        info = s.step(end - s.time_s)
        run.contact.tip_z_m += v * info.dt_s
    assert s.rezones > 0.4 * s.cycle
    assert s.mass.sum() == pytest.approx(mass0, rel=1e-12)
    e = s.energies()
    w = e["boundary_work_J"]
    assert w > 0.0
    # the Lagrangian step balances total energy to round-off and the remap conserves it
    assert abs(e["kinetic_J"] + e["internal_J"] - w) / w < 1e-6
    # the axis nodes are on the axis
    g = run.grid
    assert np.all(s.nodes.r[g.boundary_nodes("r_min")] == 0.0)
    # a rezone moves interior nodes, never the contact candidates (the surface the head
    # enters) nor the container's corners
    r, z = s.nodes.r.copy(), s.nodes.z.copy()
    assert s.rezone()
    c = run.contact.candidates
    np.testing.assert_array_equal(s.nodes.r[c], r[c])
    np.testing.assert_array_equal(s.nodes.z[c], z[c])
    assert np.max(np.hypot(s.nodes.r - r, s.nodes.z - z)) > 0.0
    corners = [g.node(0, g.nj), g.node(g.ni, g.nj), g.node(g.ni, 0)]
    np.testing.assert_array_equal(s.nodes.z[corners], z[corners])
    np.testing.assert_array_equal(s.nodes.r[corners], r[corners])


@pytest.mark.parametrize("u", [100.0, 335.0])
def test_a_rezoned_shock_moves_at_the_rankine_hugoniot_speed(u, monkeypatch):
    # every cell rezoned after every cycle: the Winslow smoother pulls the grid compressed
    # behind the shock back towards the initial spacing, so mass crosses the faces everywhere
    # behind the front; the jump conditions must still hold
    rezones = []

    class Rezoned(Numerics):
        def __init__(self, **kw):
            super().__init__(**kw, rezone_every=1, rezone_weight=1.0,
                             rezone_size_ratio=math.inf, rezone_sweeps=3)

    real_solver = plane_impact.Solver

    def solver(**kw):
        s = real_solver(**kw)
        rezones.append(s)
        return s

    monkeypatch.setattr(plane_impact, "Numerics", Rezoned)
    monkeypatch.setattr(plane_impact, "Solver", solver)
    sand = get_preset("dry_sand").with_yield({"form": "none"})
    res = plane_impact.run_plane_impact(plane_impact.PlaneImpactSettings(
        velocity_m_s=u, cells=120, width_cells=3, yield_form="none"))
    assert rezones[0].rezones > 0.9 * res["cycles"]
    exact = uniaxial_shock(sand, u)
    assert res["shock_speed_m_s"] == pytest.approx(exact.shock_speed_m_s, rel=0.02)
    assert abs(res["energy_error_relative"]) < 1e-6
