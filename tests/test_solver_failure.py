"""Failure handling of the solver and of its inputs (DESIGN sections 4 and 9).

A cycle that inverts a cell stops the run with a MeshFailureError that says where and when,
and the solver keeps the last accepted state; bad input raises errors that name the field.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from pydantic import ValidationError

from soilpen.errors import ConfigError, MeshFailureError
from soilpen.scenarios import run_config_file
from soilpen.scenarios.plane_impact import PlaneImpactSettings
from soilpen.soil import get_preset
from soilpen.solver.mesh import StructuredGrid, rectangular_grid
from soilpen.solver.stepper import Boundary, Numerics, Solver

H_M = 1.0e-3
CELLS = 20
GOOD_CYCLES = 5


class _RampedPiston(Solver):
    """A piston at 100 m/s for the first cycles, then at an absurd 1e5 m/s: with cfl = 0.6 the
    piston node crosses the next node within one time step."""

    def prescribe(self, time_s: float) -> None:
        speed = 100.0 if self.cycle < GOOD_CYCLES else 1.0e5
        self.boundary.u_z[self.grid.boundary_nodes("z_min")] = speed


def _short_column(max_retries: int = 0) -> Solver:
    grid = rectangular_grid(0.0, H_M, 0.0, CELLS * H_M, 1, CELLS)
    bc = Boundary.free(grid.n_nodes)
    bc.slip(grid.boundary_nodes("r_min"), (1.0, 0.0))
    bc.slip(grid.boundary_nodes("r_max"), (1.0, 0.0))
    bc.slip(grid.boundary_nodes("z_max"), (0.0, 1.0))
    bc.slip(grid.boundary_nodes("z_min"), (0.0, 1.0), 100.0)
    return _RampedPiston(grid=grid, material=get_preset("dry_sand").to_array(),
                         hydrodynamic=False, boundary=bc,
                         numerics=Numerics(cfl=0.6, max_retries=max_retries))


def _snapshot(s: Solver) -> dict:
    return {"time_s": s.time_s, "cycle": s.cycle, "rho": s.cells.rho.copy(),
            "u_z": s.cells.u_z.copy(), "e_int": s.cells.e_int.copy(), "r": s.nodes.r.copy(),
            "z": s.nodes.z.copy(), "volume": s.geometry.volume.copy(),
            "vel_z": s.nodes.vel_z.copy(), "force_z": s.nodes.force_z.copy(),
            "energies": s.energies()}


def _fail(s: Solver) -> tuple[MeshFailureError, dict]:
    last = {}

    def keep(solver, info):
        last.update(_snapshot(solver))

    with pytest.raises(MeshFailureError) as info:
        s.run_until(1.0e-3, keep)
    return info.value, last


@pytest.mark.parametrize("max_retries", [0, 3])
def test_inverting_cell_raises_mesh_failure_naming_cell_position_and_time(max_retries):
    s = _short_column(max_retries)
    err, last = _fail(s)
    assert last["cycle"] == GOOD_CYCLES  # the failure comes at the first absurd cycle
    msg = str(err)
    # the cell next to the piston inverts
    assert "i=0, j=0" in msg
    assert err.cell == (0, 0)
    # a position and the time, in the message and as attributes
    found = re.search(r"t = ([0-9.e+-]+) s", msg)
    assert found is not None, msg
    assert float(found.group(1)) == pytest.approx(last["time_s"], rel=1e-6)
    assert re.search(r"r = [0-9.e+-]+ m, z = [0-9.e+-]+ m", msg), msg
    assert err.time_s == last["time_s"]
    assert err.cycle == GOOD_CYCLES
    r, z = err.position_m
    i, j = err.cell
    n0 = s.grid.node(i, j)
    assert (r, z) == (s.nodes.r[n0], s.nodes.z[n0])


def test_the_last_good_state_is_kept():
    s = _short_column()
    _, last = _fail(s)
    assert s.time_s == last["time_s"]
    assert s.cycle == last["cycle"]
    assert np.all(np.isfinite(s.cells.rho))
    now = _snapshot(s)
    for key in ("rho", "u_z", "e_int", "r", "z", "volume"):
        np.testing.assert_array_equal(now[key], last[key], err_msg=key)
    assert s.energies() == last["energies"]
    # and the kept state is a physical one: still compressed by the 100 m/s piston
    assert np.all(s.geometry.volume > 0.0)
    assert s.cells.rho[0] > get_preset("dry_sand").density_kg_m3


def test_node_velocities_and_forces_are_those_of_the_last_good_cycle():
    s = _short_column()
    _, last = _fail(s)
    np.testing.assert_array_equal(s.nodes.vel_z, last["vel_z"])
    np.testing.assert_array_equal(s.nodes.force_z, last["force_z"])


def test_inverted_initial_grid_raises_config_error():
    g = rectangular_grid(0.0, 0.03, 0.0, 0.02, 3, 2)
    # cell (1, 0) turned inside out: its top-right node pulled below its bottom edge
    r, z = g.node_r_m.copy(), g.node_z_m.copy()
    nd = g.node(2, 1)
    r[nd], z[nd] = 0.015, -0.008
    bad = StructuredGrid(ni=3, nj=2, node_r_m=r, node_z_m=z)
    with pytest.raises(ConfigError, match=r"grid: cell \(1, 0\) has a non-positive volume"):
        Solver(grid=bad, material=get_preset("dry_sand").to_array(), hydrodynamic=False,
               boundary=Boundary.free(bad.n_nodes))
    # a mirrored grid (every cell clockwise) is refused too
    mirrored = StructuredGrid(ni=3, nj=2, node_r_m=0.03 - g.node_r_m, node_z_m=g.node_z_m)
    with pytest.raises(ConfigError, match="non-positive volume"):
        Solver(grid=mirrored, material=get_preset("dry_sand").to_array(), hydrodynamic=False,
               boundary=Boundary.free(mirrored.n_nodes))


@pytest.mark.parametrize("cfl", [0.0, -0.1, 1.5])
def test_cfl_outside_zero_one_raises_config_error_naming_cfl(cfl):
    with pytest.raises(ConfigError, match="cfl"):
        Numerics(cfl=cfl)


def test_negative_velocity_is_rejected_naming_the_field():
    with pytest.raises(ValidationError, match="velocity_m_s"):
        PlaneImpactSettings(velocity_m_s=-1.0)


def test_unknown_preset_is_named():
    with pytest.raises(ConfigError, match="'wet_clay'"):
        get_preset("wet_clay")
    with pytest.raises(ValidationError, match="wet_clay"):
        PlaneImpactSettings(velocity_m_s=100.0, soil="wet_clay")


def test_unknown_key_in_a_scenario_file_is_named(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text('scenario = "plane_impact"\nvelocity_m_s = 100.0\nvelocity_ms = 5.0\n')
    out = tmp_path / "out"
    with pytest.raises(ConfigError, match="velocity_ms") as info:
        run_config_file(path, out)
    assert "scenario.toml" in str(info.value)
    assert not out.exists()  # nothing is half-written


@pytest.mark.parametrize("n", [1, 3, 4, 5, 17, 1000])
def test_the_finders_of_a_bad_cell_and_node_give_the_first_one(n):
    """kernels.first_bad and first_nonfinite count first (a vectorised pass) and search only
    when the count is not zero; they must give the first flagged cell and the first node with
    an infinite or NaN velocity component, or -1, as numpy's flatnonzero does."""
    from soilpen.solver import kernels as kern

    rng = np.random.default_rng(n)
    flags = np.zeros(n, dtype=np.int8)
    vr, vz = rng.normal(size=n), rng.normal(size=n)
    assert kern.first_bad(flags) == -1 and kern.first_nonfinite(vr, vz) == -1
    for trial in range(6):
        picks = rng.choice(n, size=min(n, 1 + trial % 3), replace=False)
        flags[:] = 0
        flags[picks] = 1
        assert kern.first_bad(flags) == np.flatnonzero(flags)[0]
        vr, vz = rng.normal(size=n), rng.normal(size=n)
        for k, value in zip(picks, (np.nan, np.inf, -np.inf), strict=False):
            (vr if k % 2 else vz)[k] = value
        expected = np.flatnonzero(~(np.isfinite(vr) & np.isfinite(vz)))[0]
        assert kern.first_nonfinite(vr, vz) == expected
    vr[:] = 1.0e308  # large but finite
    vz[:] = -1.0e308
    assert kern.first_nonfinite(vr, vz) == -1
