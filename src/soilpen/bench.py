"""Benchmark of the full solver cycle: nanoseconds per cell per cycle.

The fixed problem is the reversed experiment itself: a flat head (d = 20 mm) entering the
paper's dry sand at 335 m/s in a rigid container of inner diameter and length 5 d, on a grid of
square cells. With the default 80 000 cells (m = 40 cells per head radius, 200 x 400 cells) every
part of a production cycle runs: the corner terms with limited reconstruction, the nodal solve
with boundaries and the rigid-head contact, the constitutive update (Grigoryan pressure,
Jaumann rotation, return map) and the time-step estimate, in both stages of the
predictor-corrector.

Timing: a warm-up (compilation and the first contact cycles) is excluded; then ``repeats``
blocks of ``cycles`` cycles each are timed with a wall clock, for each thread count, and the best
and the median of the blocks are reported. The threading layer is the one every soilpen run
gets: numba's choice (OpenMP here, with ``OMP_WAIT_POLICY=PASSIVE`` set by
:mod:`soilpen.solver.kernels` unless the user set it, so that it does not collapse when another
process shares the cores), or ``NUMBA_THREADING_LAYER`` if set; the report names the layer used.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time
from typing import Any

from soilpen.errors import ConfigError


def run_benchmark(cells: int = 80_000, repeats: int = 5, threads: list[int] | None = None,
                  cycles: int = 10, warmup_cycles: int = 20,
                  time_integration: str = "midpoint") -> dict[str, Any]:
    """Time the full solver cycle on the fixed reversed-experiment problem.

    Parameters
    ----------
    cells : int
        Approximate number of cells (the grid keeps the 1 : 2 aspect of the container).
    repeats : int
        Timed blocks per thread count (>= 1).
    threads : list of int
        Thread counts to time (default [1, 2]).
    cycles : int
        Cycles per timed block.
    warmup_cycles : int
        Untimed cycles before the first block (compilation, first contact).
    time_integration : str
        The solver's cycle, ``"midpoint"`` (default) or ``"hancock"``
        (:class:`soilpen.solver.stepper.Numerics`).

    Returns
    -------
    dict
        ``problem``, and per thread count the best and median ns per cell per cycle and the
        cycles per second, plus the speed-up of each thread count over the first one.
    """
    import numba

    from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
    from soilpen.solver.stepper import TIME_INTEGRATIONS, set_threads

    if cells < 200:
        raise ConfigError(f"cells: at least 200, got {cells}")
    if repeats < 1:
        raise ConfigError(f"repeats: at least 1, got {repeats}")
    if cycles < 1:
        raise ConfigError(f"cycles: at least 1, got {cycles}")
    threads = threads or [1, 2]
    available = numba.config.NUMBA_NUM_THREADS
    for t in threads:
        if t < 1:
            raise ConfigError(f"threads: must be >= 1, got {t}")
    # cells = ni * nj with nj = 2 ni and ni = 5 m (container radius 2.5 d = 5 R)
    m = max(2, round(math.sqrt(cells / 2.0) / 5.0))
    if time_integration not in TIME_INTEGRATIONS:
        raise ConfigError(f"time_integration: must be one of {', '.join(TIME_INTEGRATIONS)}, "
                          f"got {time_integration!r}")
    settings = ReversedSettings(head="flat", velocity_m_s=335.0, cells_per_radius=m,
                                final_depth_ratio=1.5, time_integration=time_integration)
    report: dict[str, Any] = {
        "problem": {
            "description": "reversed experiment, flat head d = 20 mm at 335 m/s into dry_sand, "
                           "container 5 d x 5 d, square cells",
            "cells_per_radius": m,
            "time_integration": time_integration,
            "threading_layer": None,  # known after the first parallel kernel
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "numba_max_threads": available,
            "cycles_per_block": cycles,
            "repeats": repeats,
            "warmup_cycles": warmup_cycles,
            "machine": platform.machine(),
            "processor": platform.processor() or platform.machine(),
        },
        "results": [],
    }
    for t in threads:
        used = set_threads(min(t, available))
        run = ReversedRun(settings)
        solver = run.solver
        n_cells = run.grid.n_cells
        report["problem"]["cells"] = n_cells

        def advance(k: int, run=run, solver=solver) -> None:
            for _ in range(k):
                info = solver.step()
                run.contact.tip_z_m += settings.velocity_m_s * info.dt_s

        advance(warmup_cycles)
        blocks = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            advance(cycles)
            blocks.append((time.perf_counter() - t0) / cycles / n_cells * 1e9)
        report["results"].append({
            "threads": used,
            # small grids run the serial kernels on any thread count (Solver.row_blocks)
            "parallel_kernels": solver.row_blocks() > 1,
            "ns_per_cell_cycle_best": min(blocks),
            "ns_per_cell_cycle_median": statistics.median(blocks),
            "ns_per_cell_cycle_blocks": blocks,
            "cycles_per_second_best": 1e9 / (min(blocks) * n_cells),
        })
    try:
        report["problem"]["threading_layer"] = numba.threading_layer()
    except ValueError:  # no parallel kernel ran (serial kernels only)
        report["problem"]["threading_layer"] = "none (serial kernels)"
    base = report["results"][0]["ns_per_cell_cycle_best"]
    for r in report["results"]:
        r["speedup_best"] = base / r["ns_per_cell_cycle_best"]
    return report
