"""The two stage kernels cut the rows into blocks, one per thread (kernels.nodal_fluxes,
kernels.advance_cells). Every cell and node does the same operations whatever the blocks, so
any number of blocks must give the same state to the bit: one block (the serial copy), two
(two threads), an odd number, one block per row, more blocks than rows."""

from __future__ import annotations

import numpy as np
import pytest

from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
from soilpen.soil.presets import get_preset
from soilpen.solver import kernels as kern


@pytest.fixture(scope="module")
def captured():
    """Arguments of one call of each kernel in the middle of a short reversed run (the head
    in contact, plastic flow under it), captured from the stepper."""
    settings = ReversedSettings(head="hemisphere", velocity_m_s=300.0, cells_per_radius=4,
                                diameter_m=0.02, container_diameter_m=0.06,
                                container_length_m=0.03, final_depth_ratio=0.3)
    run = ReversedRun(settings)
    for _ in range(40):
        info = run.solver.step()
        run.contact.tip_z_m += settings.velocity_m_s * info.dt_s
    calls = {}
    originals = {name: getattr(kern, name) for name in ("nodal_fluxes_serial",
                                                        "advance_cells_serial")}

    def recorder(name):
        def record(*args):
            calls.setdefault(name, tuple(a.copy() if isinstance(a, np.ndarray) else a
                                         for a in args))
            return originals[name](*args)
        return record

    try:
        for name in originals:
            setattr(kern, name, recorder(name))
        run.solver.step()
    finally:
        for name, f in originals.items():
            setattr(kern, name, f)
    return run.grid, calls


def _outputs(kernel, args, n_blocks):
    """Run ``kernel`` on fresh copies of ``args`` with ``n_blocks`` (the third argument)."""
    fresh = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
    fresh[2] = n_blocks
    kernel(*fresh)
    return [a for a in fresh if isinstance(a, np.ndarray)]


@pytest.mark.parametrize("name", ["nodal_fluxes", "advance_cells"])
def test_any_number_of_blocks_gives_the_same_state(captured, name):
    grid, calls = captured
    args = calls[f"{name}_serial"]
    assert args[0] == grid.ni and args[1] == grid.nj and args[2] == 1
    reference = _outputs(getattr(kern, f"{name}_serial"), args, 1)
    for n_blocks in (2, 3, grid.nj, grid.nj + 5):
        for kernel in (getattr(kern, f"{name}_serial"), getattr(kern, name)):
            for ref, out in zip(reference, _outputs(kernel, args, n_blocks), strict=True):
                np.testing.assert_array_equal(out, ref, err_msg=f"{n_blocks} blocks")
    # and the kernel did write something: the outputs differ from its inputs
    assert any(not np.array_equal(a, b) for a, b in
               zip(reference, [a for a in args if isinstance(a, np.ndarray)], strict=True))


@pytest.mark.parametrize(("given", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_openmp_threads_wait_passively_unless_the_user_says_otherwise(given, expected):
    """Spinning OpenMP threads (libgomp's default) make a run collapse when another process
    shares the cores: importing the kernels sets passive waiting, and keeps a user's choice."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    out = subprocess.run([sys.executable, "-c", "import os, soilpen.solver.kernels; "
                          "print(os.environ['OMP_WAIT_POLICY'])"], env=env, check=True,
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == expected


@pytest.mark.parametrize("nj", [1, 2, 3, 5])
@pytest.mark.parametrize("ni", [1, 2, 3, 4, 5, 6, 7, 9, 13, 14, 15, 17])
def test_rows_cut_into_runs_give_what_each_cell_alone_gives(ni, nj):
    """A row of corner terms is one vectorised run (its first and last cells included) cut
    into whole vectors (four or eight doubles, the machine's: kernels._VECTOR_WIDTH) plus the
    last vector again (kernels._vector_runs), the rows between the grid's first and last in
    one call, and the interior nodes of a row likewise: every cell and node must come out as
    when it is computed alone, for row lengths with every remainder of either width."""
    rng = np.random.default_rng(ni * 10 + nj)
    n, nn = ni * nj, (ni + 1) * (nj + 1)
    i, j = np.arange(nn) % (ni + 1), np.arange(nn) // (ni + 1)
    node_r = 1e-3 * (i + 0.2 * rng.random(nn))
    node_z = 1e-3 * (j + 0.2 * rng.random(nn))
    mat = get_preset("dry_sand").to_array()
    rho = 1720.0 * (1.0 + 0.05 * rng.random(n))
    cells = [rng.normal(size=n) * 10.0, rng.normal(size=n) * 10.0,       # u_r, u_z
             rng.normal(size=n) * 1e5, rng.normal(size=n) * 1e5,         # s_rr, s_zz
             rng.normal(size=n) * 1e5, 1e6 * rng.random(n),              # s_rz, p
             3e6 * (1.0 + rng.random(n)), 1e6 * (1.0 + rng.random(n)),  # z_long, z_shear
             1e5 * rng.random(n)]                                        # shear_strength
    rho_star = rho * (1.0 + 0.02 * (rng.random(n) - 0.5))
    prev = [rng.normal(size=nn) * 10.0, rng.normal(size=nn) * 10.0]
    bc = [np.zeros(nn, dtype=np.int8), np.zeros(nn), np.zeros(nn), np.zeros(nn), np.zeros(nn)]
    bc[0][j == 0] = kern.BC_SLIP
    bc[2][j == 0] = -1.0
    outs = [np.zeros(nn) for _ in range(9)]
    corner = np.zeros((4, 5, n))
    kern.nodal_fluxes_serial(ni, nj, 1, node_r, node_z, True, *cells[:9], True, rho, rho_star,
                             mat, *prev, corner, *bc, *outs)
    expected = np.zeros((4, 5, n))
    U = np.uint64
    soil = mat[kern.EOS_KIND] == kern.EOS_GRIGORYAN
    for c in range(n):
        ci, cj = c % ni, c // ni
        kern._corner_run(U(cj), U(cj + 1), U(ni), ((U(ci), U(ci + 1)), (U(ci + 1), U(ci + 1))),
                         c > 0, c < n - 1, cj > 0, cj < nj - 1, True, True, soil,
                         mat[kern.ADIABAT_INTERCEPT],
                         mat[kern.ADIABAT_SLOPE], node_r, node_z, *cells[:6], *cells[6:9],
                         rho, rho_star, *prev, expected)
    np.testing.assert_array_equal(corner, expected)
    nodes = [np.zeros(nn) for _ in range(9)]
    for nd in range(nn):
        ndi, ndj = nd % (ni + 1), nd // (ni + 1)
        kern._gather_run(U(ndj), U(ndj + 1), U(ni), U(nj), U(ndi), U(ndi + 1), U(1), expected,
                         *bc, *nodes)
    for got, want in zip(outs, nodes, strict=True):
        np.testing.assert_array_equal(got, want)
    assert np.all(np.isfinite(corner)) and np.any(corner != 0.0)


def test_a_solver_takes_a_new_thread_count_within_the_poll_cycles(monkeypatch):
    """Solver.row_blocks asks numba for its thread count every THREAD_POLL_CYCLES cycles (the
    query takes a process lock): a numba.set_num_threads between cycles is followed from the
    next cycle that is a multiple of the poll interval, not before, and not later."""
    import numba

    from soilpen.solver import stepper

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    monkeypatch.setattr(stepper, "PARALLEL_MIN_CELLS", 0)
    monkeypatch.setattr(stepper, "THREAD_POLL_CYCLES", 4)
    settings = ReversedSettings(head="flat", velocity_m_s=200.0, cells_per_radius=4,
                                diameter_m=0.02, container_diameter_m=0.06,
                                container_length_m=0.03, final_depth_ratio=0.3)
    numba.set_num_threads(2)
    try:
        run = ReversedRun(settings)
        blocks = []
        for cycle in range(10):
            if cycle == 1:
                numba.set_num_threads(1)
            blocks.append(run.solver.row_blocks())
            info = run.solver.step()
            run.contact.tip_z_m += settings.velocity_m_s * info.dt_s
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert blocks == [2, 2, 2, 2, 1, 1, 1, 1, 1, 1]
