"""Which cell the time step waits for (Solver.time_step_limit) and what a run records of it.

The step of the Lagrangian grid is the smallest stable step of its cells (CFL on the cell size
and the bound on the relative volume change, docs/solver.md): the solver names that cell, and
the reversed and inertia runs record it (docs/reversed.md, "Why a run slows down").
"""

from __future__ import annotations

import numpy as np
import pytest

from soilpen.io.results import read_summary
from soilpen.scenarios.reversed import ReversedSettings, run_reversed
from soilpen.soil import get_preset
from soilpen.solver.mesh import rectangular_grid, tensor_grid
from soilpen.solver.stepper import Boundary, Numerics, Solver

CFL = 0.4


def _solver(grid, piston_m_s: float = 0.0) -> Solver:
    bc = Boundary.free(grid.n_nodes)
    bc.slip(grid.boundary_nodes("r_min"), (1.0, 0.0))
    bc.slip(grid.boundary_nodes("r_max"), (1.0, 0.0))
    bc.slip(grid.boundary_nodes("z_max"), (0.0, 1.0))
    bc.slip(grid.boundary_nodes("z_min"), (0.0, 1.0), piston_m_s)
    return Solver(grid=grid, material=get_preset("dry_sand").to_array(), hydrodynamic=False,
                  boundary=bc, numerics=Numerics(cfl=CFL))


def test_the_thinnest_cell_sets_the_step_at_rest():
    # one row of four cells 1 mm high; the third is 0.3 mm wide, the others 1 mm or 0.7 mm
    r = np.array([0.0, 1.0, 2.0, 2.3, 3.0]) * 1e-3
    grid = tensor_grid(r, np.array([0.0, 1.0e-3]))
    s = _solver(grid)
    c_long = s.cells.c_long[0]
    dt, cell = s.time_step_limit()
    assert grid.cell_ij(cell) == (2, 0)
    assert dt == pytest.approx(CFL * 0.3e-3 / c_long, rel=1e-12)
    assert dt == pytest.approx(s.stable_dt(), rel=1e-12)
    # a cycle at rest moves nothing: the same cell, the same bound
    info = s.step()
    assert info.dt_s == pytest.approx(dt, rel=1e-12)
    dt1, cell1 = s.time_step_limit()
    assert cell1 == cell
    assert dt1 == pytest.approx(dt, rel=1e-9)


def test_the_cell_crushed_by_a_piston_sets_the_step():
    # a column of square cells; the piston at the bottom compresses the first cell at once
    grid = rectangular_grid(0.0, 1.0e-3, 0.0, 20.0e-3, 1, 20)
    s = _solver(grid, piston_m_s=200.0)
    dt0, _ = s.time_step_limit()
    for _ in range(5):
        s.step()
    dt, cell = s.time_step_limit()
    assert grid.cell_ij(cell) == (0, 0)
    assert dt < dt0
    # it is the smallest of the cells' bounds, none of them below it
    assert dt == pytest.approx(float(np.min(s._dt_cell)), rel=1e-15)


def test_reversed_run_records_the_limiting_cell(tmp_path):
    import xarray as xr

    settings = ReversedSettings(diameter_m=0.02, container_diameter_m=0.06,
                                container_length_m=0.03, final_depth_ratio=0.3,
                                cells_per_radius=4, velocity_m_s=300.0)
    res = run_reversed(settings, tmp_path)
    with xr.open_dataset(tmp_path / "history.nc") as h:
        steps = h["stable_time_step_s"].values
        cell_i = h["limiting_cell_i"].values
        cell_j = h["limiting_cell_j"].values
        assert h["stable_time_step_s"].attrs["units"] == "s"
    assert np.all(steps > 0.0)
    assert res["time_step_ratio_final"] == pytest.approx(steps[-1] / steps[0], rel=1e-12)
    assert res["time_step_ratio_min"] == pytest.approx(steps.min() / steps[0], rel=1e-12)
    assert res["time_step_ratio_final"] < 1.0  # the contact compresses the cells at once
    final = res["limiting_cell_final"]
    assert (final["i"], final["j"]) == (cell_i[-1], cell_j[-1])
    # the head squeezes the cells next to it: the limiting cell is within a diameter of the tip
    tip_z = 0.3 * 0.02
    assert final["centre_r_m"] < 0.02
    assert abs(final["centre_z_m"] - tip_z) < 0.02
    assert read_summary(tmp_path)["results"]["limiting_cell_final"] == final
