"""What the time step of a run with a rigid head waits for: the history columns and the
summary block shared by the reversed experiment and the penetration by inertia.

A Lagrangian grid's step is the smallest stable step of its cells (CFL on the cell size, or
the bound on the relative volume change). Around a head the cells that flow past the flat
head's edge, or sit at the hemisphere's stagnation point on the axis, thin out, and the step
falls with them: 8 to 34 times by H/d 1.5 (335 m/s, m = 10 and 20; docs/reversed.md, "Why a
run slows down"). The records say which cell sets the step, and when.
"""

from __future__ import annotations

from typing import Any

TIME_STEP_HISTORY = {
    "stable_time_step_s": ("s", "smallest stable time step of the cells after the cycle "
                                "(it bounds the next step)"),
    "limiting_cell_i": ("1", "radial index i of the cell that has that step"),
    "limiting_cell_j": ("1", "axial index j of the cell that has that step"),
}


def record_time_step(series: dict[str, list[float]], solver, grid) -> None:
    """Append the solver's current time-step limit and its cell to ``series``."""
    dt, cell = solver.time_step_limit()
    i, j = grid.cell_ij(cell)
    series["stable_time_step_s"].append(dt)
    series["limiting_cell_i"].append(float(i))
    series["limiting_cell_j"].append(float(j))


def time_step_summary(series: dict[str, list[float]], solver, grid) -> dict[str, Any]:
    """Summary fields: the smallest and the last stable step over the first one, and the
    cell that limits the step at the end (indices and centre [m]). ``series`` holds the
    record of the initial state at least (both scenarios record it before the first cycle)."""
    steps = series["stable_time_step_s"]
    cell = solver.time_step_limit()[1]
    i, j = grid.cell_ij(cell)
    return {
        "time_step_ratio_min": min(steps) / steps[0],
        "time_step_ratio_final": steps[-1] / steps[0],
        "limiting_cell_final": {"i": int(i), "j": int(j),
                                "centre_r_m": float(solver.geometry.centre_r[cell]),
                                "centre_z_m": float(solver.geometry.centre_z[cell])},
    }
