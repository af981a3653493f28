"""The one-step (MUSCL-Hancock) cycle, ``Numerics(time_integration="hancock")``: the same
verification ladder as the midpoint cycle's, on the same references (soilpen.solver.hancock,
docs/solver.md "The one-step cycle").

* smooth elastic pulse (d'Alembert): second order, and more accurate than the midpoint cycle;
* plane impact into the sand: the model's own Rankine-Hugoniot shock; the copper piston of
  Maire et al. (2013): both fronts against the exact two-wave solution;
* energy: the total changes by the work of the boundary forces to round-off;
* the reversed experiment: the flat head's force over a fixed window and its entry peak against
  the midpoint cycle's, and the cost: one node solve a cycle instead of two;
* blocks: any number of row blocks gives the same state to the bit;
* bad input: a Courant number above the cycle's limit, an unknown cycle; a body of finite
  mass takes the cycle as one stage.
"""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from soilpen.errors import ConfigError, SimulationError
from soilpen.scenarios.plane_impact import PlaneImpactSettings, run_plane_impact
from soilpen.scenarios.reversed import ReversedRun, ReversedSettings, run_reversed
from soilpen.soil import get_preset
from soilpen.soil.exact import elastic_plastic_piston, uniaxial_shock
from soilpen.soil.model import material_from_dict
from soilpen.solver import hancock
from soilpen.solver.contact import RigidHeadContact
from soilpen.solver.stepper import CFL_MAX, Numerics
from test_solver_convergence import pulse_l1_error  # tests/ is on sys.path under pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "elastic_plastic_piston_copper.toml"


@functools.cache
def _pulse_errors(time_integration: str, cfl: float = 0.4) -> list[float]:
    return [pulse_l1_error(n, True, cfl=cfl, time_integration=time_integration)
            for n in (100, 200, 400)]


def test_second_order_on_the_smooth_pulse_and_more_accurate_than_the_midpoint_cycle():
    e = np.asarray(_pulse_errors("hancock"))
    orders = np.log2(e[:-1] / e[1:])
    # measured 2.12 and 2.16 (midpoint: 1.74 and 1.77): the slopes at t^n carry the
    # half-step state, as in MUSCL-Hancock, with no second node solve to smear it
    assert np.all(orders > 1.9), orders
    midpoint = np.asarray(_pulse_errors("midpoint"))
    # measured 0.0059 against 0.0179 on 400 cells
    assert np.all(e < 0.6 * midpoint), (e, midpoint)


def test_the_largest_accepted_courant_number_is_stable():
    """At CFL_MAX (0.6, the midpoint cycle's limit too) the pulse keeps its order and its
    accuracy in the r-z strip, whose cells all touch the axis. With the half-step hoop strain
    rate taken from the cell's own u_r / r instead of the node velocities, this blew up at 0.6
    on 400 cells (docs/solver.md, "The one-step cycle"); now 0.65 is still stable."""
    e = np.asarray(_pulse_errors("hancock", CFL_MAX))
    assert np.all(np.log2(e[:-1] / e[1:]) > 1.9), e
    assert e[-1] < 0.01
    with pytest.raises(ConfigError, match="cfl"):
        Numerics(cfl=0.8, time_integration="hancock")


def test_an_unknown_cycle_is_refused_by_name():
    with pytest.raises(ConfigError, match="time_integration"):
        Numerics(time_integration="rk4")
    with pytest.raises(ValueError, match="time_integration"):
        ReversedSettings(velocity_m_s=100.0, time_integration="rk4")


@functools.cache
def _plane(u: float, yield_form: str) -> dict:
    return run_plane_impact(PlaneImpactSettings(velocity_m_s=u, cells=150,
                                                yield_form=yield_form,
                                                time_integration="hancock"))


@pytest.mark.parametrize("u", [50.0, 200.0, 450.0])
@pytest.mark.parametrize("yield_form", ["none", "preset"])
def test_plane_impact_shock_speed_pressure_and_energy(u, yield_form):
    sand = get_preset("dry_sand")
    if yield_form == "none":
        sand = sand.with_yield({"form": "none"})
    exact = uniaxial_shock(sand, u)
    res = _plane(u, yield_form)
    assert res["shock_speed_m_s"] == pytest.approx(exact.shock_speed_m_s, rel=0.02)
    assert res["shock_pressure_Pa"] == pytest.approx(exact.pressure_Pa, rel=0.03)
    if yield_form == "none":
        # momentum: the plateau stress (the pressure, with no deviator) of a steady shock
        # from rest
        rho0 = sand.density_kg_m3
        assert res["shock_pressure_Pa"] == pytest.approx(rho0 * res["shock_speed_m_s"] * u,
                                                         rel=0.03)
    assert abs(res["energy_error_relative"]) < 1e-10


def test_copper_piston_fronts():
    cfg = tomllib.loads(EXAMPLE.read_text())
    material = material_from_dict(cfg["material"])
    exact = elastic_plastic_piston(material, cfg["velocity_m_s"])
    e_exp, p_exp = exact.front_positions_m(cfg["end_time_s"])
    res = run_plane_impact(PlaneImpactSettings(
        velocity_m_s=cfg["velocity_m_s"], material=cfg["material"], cells=cfg["cells"],
        end_time_s=cfg["end_time_s"], length_m=cfg.get("length_m"),
        time_integration="hancock"))
    assert res["regime"] == "two_wave"
    assert res["elastic_front_m"] == pytest.approx(e_exp, rel=0.02)
    assert res["plastic_front_m"] == pytest.approx(p_exp, rel=0.02)
    assert abs(res["energy_error_relative"]) < 1e-10
    assert res["plastic_work_J"] > 0.0


@functools.cache
def _reversed(time_integration: str, m: int) -> dict:
    return run_reversed(ReversedSettings(head="flat", velocity_m_s=335.0, cells_per_radius=m,
                                         final_depth_ratio=1.0, threads=1,
                                         force_window_depth_ratio=(0.4, 1.0),
                                         time_integration=time_integration))


def test_reversed_flat_head_force_converges_to_the_midpoint_cycles():
    """The same physics, another time integration: the two cycles' forces differ by a
    time-discretisation error, which falls as the grid (and the step) is refined. The force
    over a fixed window: measured -0.5 % (m = 6) and -0.4 % (m = 10); the entry peak, which
    lasts a few cell-crossing times: -5.2 % and -2.6 % (the one-step cycle's nearer the 1-D
    shock force that both approach from above as m grows). Energy balances to round-off."""
    diffs = {}
    for m in (6, 10):
        one_step = _reversed("hancock", m)
        midpoint = _reversed("midpoint", m)
        assert abs(one_step["energy_error_relative"]) < 1e-10
        assert one_step["completed"]
        assert one_step["cycles"] == pytest.approx(midpoint["cycles"], rel=0.05)
        diffs[m] = [abs(one_step[k] / midpoint[k] - 1.0)
                    for k in ("window_force_N", "peak_force_N")]
    assert diffs[6][0] < 0.01 and diffs[10][0] < 0.01, diffs
    assert diffs[10][1] < diffs[6][1] and diffs[10][1] < 0.04, diffs


def test_one_node_solve_per_cycle(monkeypatch):
    from soilpen.solver import stepper

    run = ReversedRun(ReversedSettings(head="flat", velocity_m_s=100.0, cells_per_radius=4,
                                       time_integration="hancock", threads=1))
    calls = []
    original = stepper.hancock.one_step_fluxes_serial

    def counted(*args):
        calls.append("one_step")
        return original(*args)

    def refused(*args):
        raise AssertionError("the midpoint cycle's node solve was called")

    monkeypatch.setattr(stepper.hancock, "one_step_fluxes_serial", counted)
    monkeypatch.setattr(stepper.kern, "nodal_fluxes_serial", refused)
    for _ in range(5):
        run.solver.step()
    assert calls == ["one_step"] * 5


def _captured_one_step(settings: ReversedSettings, cycles: int):
    """The arguments of the one-step fluxes kernel in the cycle after ``cycles`` cycles."""
    run = ReversedRun(settings)
    for _ in range(cycles):
        info = run.solver.step()
        run.contact.tip_z_m += settings.velocity_m_s * info.dt_s
    captured = []
    original = hancock.one_step_fluxes_serial

    def record(*args):
        captured.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args))
        return original(*args)

    hancock.one_step_fluxes_serial = record
    try:
        run.solver.step()
    finally:
        hancock.one_step_fluxes_serial = original
    return run, captured[0]


def _outputs(kernel, args, n_blocks):
    fresh = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
    fresh[2] = n_blocks
    kernel(*fresh)
    return fresh


def test_any_number_of_blocks_gives_the_same_state():
    settings = ReversedSettings(head="hemisphere", velocity_m_s=300.0, cells_per_radius=4,
                                container_diameter_m=0.06, container_length_m=0.03,
                                final_depth_ratio=0.3, time_integration="hancock")
    run, args = _captured_one_step(settings, 40)
    serial, parallel = hancock.one_step_fluxes_serial, hancock.one_step_fluxes
    reference = _outputs(serial, args, 1)
    arrays = [k for k, a in enumerate(args) if isinstance(a, np.ndarray)]
    for n_blocks in (2, 3, run.grid.nj + 5):
        for kernel in (serial, parallel):
            out = _outputs(kernel, args, n_blocks)
            for k in arrays:
                np.testing.assert_array_equal(out[k], reference[k],
                                              err_msg=f"argument {k}, {n_blocks} blocks")
    # the kernel wrote the corner terms, the half-step state and the nodes
    for name, k in (("corner", 25), ("o_r", 40), ("o_p", 46)):
        assert not np.array_equal(reference[k], args[k]), name


def test_a_uniform_state_at_rest_stays_at_rest():
    """No slopes, no hoop imbalance: the half-step state of a uniform hydrostatic state at
    rest is that state (the hoop term balances the r-weighted divergence, as in the cell
    update), and its nodes stay at rest."""
    settings = ReversedSettings(head="flat", velocity_m_s=100.0, cells_per_radius=4,
                                time_integration="hancock", threads=1)
    run = ReversedRun(settings)
    s = run.solver
    s.cells.rho[:] *= 1.01
    s.cells.rho_star[:] = s.cells.rho
    s._respond(s.cells)
    p0 = s.cells.p.copy()
    assert np.all(p0 > 0.0)
    s.contacts = []  # no head
    captured = []
    original = hancock.one_step_fluxes_serial

    def record(*a):
        captured.append(a)
        return original(*a)

    hancock.one_step_fluxes_serial = record
    try:
        s.step()
    finally:
        hancock.one_step_fluxes_serial = original
    a = captured[0]
    np.testing.assert_array_equal(a[40], s.nodes.r)  # half-step nodes: at rest
    np.testing.assert_allclose(a[46], p0, rtol=1e-14)  # half-step pressure
    np.testing.assert_allclose(a[44], 0.0, atol=1e-9)  # half-step s_rr
    # below the free surface (node row 0, which the pressure pushes out) the nodes stay at
    # rest
    below = slice(run.grid.ni + 1, None)
    assert np.max(np.abs(a[36][below])) < 1e-9 and np.max(np.abs(a[37][below])) < 1e-9
    assert np.min(a[37][: run.grid.ni]) < -0.1  # the surface does move (towards -z)


def test_a_body_of_finite_mass_takes_the_one_step_cycle_as_one_stage():
    """After anticipate() (the one-step cycle) a body of finite mass moves at
    V^n - (dt/2) F^{n-1/2} / m, the axial force of the last accepted cycle (none before the
    first), one apply() completes the cycle for advance_body, and a second one is refused."""
    from soilpen.heads import make_head

    contact = RigidHeadContact(head=make_head("flat", 0.02), candidates=np.arange(3),
                               on_axis=np.array([True, False, False]), friction=0.3,
                               mass_kg=0.1, velocity_m_s=100.0)
    zeros = [np.zeros(3) for _ in range(5)]
    node_r, node_z = np.array([0.0, 0.005, 0.01]), np.zeros(3)
    dt = 1.0e-7
    contact.prepare(node_r, node_z)
    contact.anticipate(dt, (np.zeros(3), np.zeros(3)))
    assert contact.stage_velocity_m_s(dt) == 100.0  # no force yet
    contact.apply(dt, zeros, (np.zeros(3), np.zeros(3)), (np.zeros(3), np.zeros(3)))
    with pytest.raises(SimulationError, match="more stages"):
        contact.apply(dt, zeros, (np.zeros(3), np.zeros(3)), (np.zeros(3), np.zeros(3)))
    contact._force_corrector_N = 2.0e4  # as if the solve had pushed on the head
    v1, tip = contact.advance_body(dt)
    assert v1 == pytest.approx(100.0 - dt * 2.0e4 / 0.1, rel=1e-15)
    assert tip == pytest.approx(dt * 100.0, rel=1e-15)
    # the next cycle's single stage takes that force: V^n - (dt/2) F^{n-1/2} / m
    contact.prepare(node_r, node_z)
    contact.anticipate(dt, (np.zeros(3), np.zeros(3)))
    assert contact.stage_velocity_m_s(dt) == pytest.approx(v1 - 0.5 * dt * 2.0e4 / 0.1,
                                                           rel=1e-15)
    # the midpoint cycle (no anticipate) keeps its two stages: predictor at V^n
    contact.prepare(node_r, node_z)
    assert contact.stage_velocity_m_s(0.5 * dt) == v1
    assert math.isfinite(contact.velocity_m_s)
