"""Mesh-order convergence of the Lagrangian solver on a smooth problem (ladder rung 3).

A small Gaussian velocity pulse in an elastic copper strip (yield stress so large that it
never yields; uniaxial strain between slip walls, r-z geometry on a strip along the axis). With
zero initial strain, linear acoustics gives d'Alembert's solution: two pulses of half the
amplitude travelling at ``+-c_L``, ``c_L = sqrt((K + 4/3 G) / rho0)`` with ``K = rho0 c0^2``
(``dp/drho`` of the Hugoniot pressure at rho0). The amplitude (0.01 m/s, strain 2e-6) keeps
the nonlinear steepening far below the discretisation error. The L1 error on 100, 200 and
400 cells gives the observed order. The full study (more grids, both orders, figure) is
``benchmarks/convergence_study.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from soilpen.soil import get_preset
from soilpen.solver.mesh import rectangular_grid
from soilpen.solver.stepper import Boundary, Numerics, Solver

AMPLITUDE_M_S = 0.01
WIDTH_M = 0.05
CENTRE_M = 0.5
LENGTH_M = 1.0
TRAVEL_M = 0.3  # each half-pulse ends 0.2 m from an end: e^-16 of its peak there


def _elastic_copper():
    m = get_preset("copper").with_yield({"form": "constant", "yield_stress_Pa": 1.0e15})
    k = m.density_kg_m3 * m.sound_speed_m_s**2
    c_l = math.sqrt((k + 4.0 / 3.0 * m.shear_modulus_Pa) / m.density_kg_m3)
    return m, c_l


def _pulse(z, t, c_l):
    """d'Alembert: u(z, t) = (v0(z - c t) + v0(z + c t)) / 2 for zero initial strain."""
    def v0(x):
        return AMPLITUDE_M_S * np.exp(-(((x - CENTRE_M) / WIDTH_M) ** 2))
    return 0.5 * (v0(z - c_l * t) + v0(z + c_l * t))


def pulse_l1_error(cells: int, second_order: bool, axisymmetric: bool = True,
                   cfl: float = 0.4, time_integration: str = "midpoint") -> float:
    """L1 error of u_z at T = 0.3 m / c_L, relative to A w [-]."""
    m, c_l = _elastic_copper()
    h = LENGTH_M / cells
    grid = rectangular_grid(0.0, h, 0.0, LENGTH_M, 1, cells)
    bc = Boundary.free(grid.n_nodes)
    for side, normal in (("r_min", (1.0, 0.0)), ("r_max", (1.0, 0.0)),
                         ("z_min", (0.0, 1.0)), ("z_max", (0.0, 1.0))):
        bc.slip(grid.boundary_nodes(side), normal, 0.0)
    s = Solver(grid=grid, material=m.to_array(), hydrodynamic=False, boundary=bc,
               axisymmetric=axisymmetric,
               numerics=Numerics(cfl=cfl, second_order=second_order,
                                 time_integration=time_integration))
    # Lagrangian coordinate: the initial cell centres (the displacement is ~1e-6 m)
    z = s.geometry.centre_z.copy()
    s.set_velocity(0.0, _pulse(z, 0.0, c_l))
    s.run_until(TRAVEL_M / c_l)
    assert s.time_s == pytest.approx(TRAVEL_M / c_l, rel=1e-12)
    assert np.max(np.abs(s.cells.s_zz)) < 1e-6 * 1.0e15  # far from the yield surface
    err = np.abs(s.cells.u_z - _pulse(z, s.time_s, c_l))
    return float(np.sum(err) * h / (AMPLITUDE_M_S * WIDTH_M))


@pytest.fixture(scope="module")
def errors():
    return {so: [pulse_l1_error(n, so) for n in (100, 200, 400)] for so in (True, False)}


def test_second_order_in_smooth_flow(errors):
    e = np.asarray(errors[True])
    orders = np.log2(e[:-1] / e[1:])
    # measured 1.84 and 1.80: Barth-Jespersen clips the slopes at the pulse peaks
    assert np.all(orders > 1.6), orders
    assert e[-1] < 0.03  # and the pulse is there: 1.4 % L1 error on 400 cells


def test_first_order_fluxes_converge_at_first_order(errors):
    e = np.asarray(errors[False])
    orders = np.log2(e[:-1] / e[1:])
    # pre-asymptotic on these grids: 0.55 and 0.69, tending to 1 from below (0.80 on 400 ->
    # 800 cells, benchmarks/convergence_study.py); never faster than first order
    assert np.all(orders < 1.3), orders
    assert np.all(orders > 0.45), orders
    assert np.all(np.diff(orders) > 0.0), orders  # approaching the asymptotic rate
    # the second-order scheme is the more accurate one on every grid
    assert np.all(np.asarray(errors[True]) < 0.5 * e)


def test_planar_strip_gives_the_same_one_dimensional_solution():
    """Uniaxial strain is the same in r-z and in the plane: the two strips must agree."""
    e_rz = pulse_l1_error(200, True, axisymmetric=True)
    e_pl = pulse_l1_error(200, True, axisymmetric=False)
    assert e_pl == pytest.approx(e_rz, rel=0.05)
