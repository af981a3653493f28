"""The hot loops of the solver compile to packed (SIMD) arithmetic on x86-64 with AVX2.

docs/solver.md ("Vectorisation") says what keeps LLVM from vectorising them: too many run-time
alias checks, a neighbour index chosen per cell, calls in the loop, a switch. A change that
brings one of these back leaves the results right and makes the cycle about three times slower;
this test notices it. Each loop is compiled afresh (not from numba's cache, whose assembly
cannot be inspected) and its assembly must contain packed double-precision divisions.
"""

from __future__ import annotations

import platform

import numba
import numpy as np
import pytest

from soilpen.soil.presets import get_preset
from soilpen.solver import kernels as kern

pytestmark = pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                                reason="the packed-instruction check is written for x86-64")


def _has_avx2() -> bool:
    import llvmlite.binding as llvm

    return "+avx2" in llvm.get_host_cpu_features().flatten().split(",")


def _packed_divisions(py_func, *args) -> int:
    """Packed double divisions in the assembly of ``py_func`` compiled for these arguments
    (0 means LLVM kept the loop scalar: see docs/solver.md for the usual reasons)."""
    fresh = _compiled_afresh(py_func, *args)
    return fresh.inspect_asm(fresh.signatures[0]).count("vdivpd")


def _compiled_afresh(py_func, *args):
    """``py_func`` compiled with the row functions' options, off the on-disk cache, for these
    arguments."""
    fresh = numba.njit(**{**kern._ROW_JIT, "cache": False})(py_func)
    fresh(*args)
    return fresh


def _move_rows_args(s):
    nn, n = s["nn"], s["n"]
    return (U(0), U(2), U(1), U(s["ni"]), np.ones(nn), np.ones(nn), np.zeros(nn), np.zeros(nn),
            1e-7,
            True, np.zeros(nn), np.zeros(nn), *[np.zeros(n) for _ in range(5)])


U = np.uint64


def _runs(start, end):
    """The two runs ``(start, end)`` a row function takes (kernels._vector_runs): one here."""
    return (U(start), U(end)), (U(end), U(end))


@pytest.fixture(scope="module")
def small():
    ni, nj = 6, 4
    n, nn = ni * nj, (ni + 1) * (nj + 1)
    one = np.ones(n)
    return {"ni": ni, "nj": nj, "n": n, "nn": nn, "one": one,
            "mat": get_preset("dry_sand").to_array()}


def test_corner_run_is_vectorised(small):
    if not _has_avx2():
        pytest.skip("no AVX2 on this machine")
    s = small
    one, nn = s["one"], s["nn"]
    args = (U(1), U(2), U(s["ni"]), _runs(1, s["ni"] - 1), True, True, True, True, True, True,
            True,
            455.0, 2.3, np.ones(nn), np.ones(nn), one, one, one, one, one, one, one, one, one,
            one, one, np.zeros(nn), np.zeros(nn), np.zeros((4, 5, s["n"])))
    assert _packed_divisions(kern._corner_run.py_func, *args) > 0


def test_one_step_fluxes_run_is_vectorised(small):
    """The one-step cycle's fused pass (slopes, half-step state, corner terms:
    soilpen.solver.hancock) vectorises as the corner terms do."""
    if not _has_avx2():
        pytest.skip("no AVX2 on this machine")
    from soilpen.solver import hancock

    s = small
    one, nn, n = s["one"], s["nn"], s["n"]
    run = (U(1), U(2), U(s["ni"]), _runs(1, s["ni"] - 1), True, True, True, True)
    opts = (1e-7, True, True, True, 7.5e6, False, 455.0, 2.3)
    args = (run, opts, np.ones(nn), np.ones(nn), np.zeros(nn), np.zeros(nn),
            *[one] * 13, *[np.zeros(n) for _ in range(5)], np.zeros((4, 5, n)))
    assert _packed_divisions(hancock._one_step_run.py_func, *args) > 0


def test_cell_kinematics_pass_is_vectorised(small):
    if not _has_avx2():
        pytest.skip("no AVX2 on this machine")
    s = small
    one, nn, n = s["one"], s["nn"], s["n"]
    kin = (U(1), U(2), U(s["ni"]), _runs(0, s["ni"]), True, 1e-7, np.ones(nn), np.ones(nn), one,
           one, one, one, one, np.ones((4, 5, n)), np.zeros(nn), np.zeros(nn), one, one, one,
           one, one, *[np.zeros(n) for _ in range(9)])
    assert _packed_divisions(kern._kinematics_run.py_func, *kin) > 0
    # The third pass (_response_run: deviator, wave speeds, time step) is vectorised on
    # Sapphire Rapids and Zen 4, but LLVM's cost model declines it for Zen 3 and generic
    # x86-64-v3 (NUMBA_CPU_NAME=znver3): its speed, not its correctness, depends on the CPU,
    # so it is not asserted here.


def test_node_and_geometry_loops_are_vectorised(small):
    if not _has_avx2():
        pytest.skip("no AVX2 on this machine")
    s = small
    nn, n = s["nn"], s["n"]
    gather = (U(1), U(2), U(s["ni"]), _runs(1, s["ni"]), np.ones((4, 5, n)),
              np.zeros(nn, dtype=np.int8), *[np.zeros(nn) for _ in range(13)])
    assert _packed_divisions(kern._gather_interior_run.py_func, *gather) > 0
    assert _packed_divisions(kern._move_rows.py_func, *_move_rows_args(s)) > 0


def test_row_functions_declare_their_arrays_noalias(small):
    """The row functions take their arrays as ``noalias`` (kernels._row_jit_options says why:
    without it rows shorter than about 60 to 100 cells run the scalar loop)."""
    if not kern._ROW_NOALIAS:
        pytest.skip("this numba has no noalias flag: the kernels run without it")
    fresh = _compiled_afresh(kern._move_rows.py_func, *_move_rows_args(small))
    ir = fresh.inspect_llvm(fresh.signatures[0])
    define = next(line for line in ir.splitlines()
                  if line.startswith("define") and "_move_rows" in line)
    # the data pointers of the eleven arrays (besides the return and exception pointers)
    assert define.count("noalias") >= 2 + 11
