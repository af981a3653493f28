"""Reversed experiment: early-time 1-D stress, friction, release, reproducibility, CLI.

Coarse grids (m = 4 to 16), small containers (3 d) and short depths keep every run to seconds.
Physical claims are checked against independent results: the Rankine-Hugoniot state of
:func:`soilpen.soil.exact.uniaxial_shock`, exact zeros of the contact law, a re-run.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from soilpen import cli
from soilpen.errors import MeshFailureError, RunInterruptedError
from soilpen.io.results import read_history, read_summary
from soilpen.scenarios.reversed import ReversedRun, ReversedSettings, run_reversed
from soilpen.soil import layout
from soilpen.soil.exact import uniaxial_shock

runner = CliRunner()

D = 0.02  # head diameter, m
# A small case: container 3 d wide and 1.5 d long, run to H/d = 0.3.
SMALL = dict(diameter_m=D, container_diameter_m=3 * D, container_length_m=1.5 * D,
             final_depth_ratio=0.3)


def _settings(**kw) -> ReversedSettings:
    return ReversedSettings(**{**SMALL, "cells_per_radius": 4, **kw})


def _advance(run: ReversedRun, velocity_m_s: float, dt_max: float = math.inf) -> float:
    """One cycle with the head moving at ``velocity_m_s``; returns dt [s]."""
    run.contact.velocity_m_s = velocity_m_s
    info = run.solver.step(dt_max)
    run.contact.tip_z_m += velocity_m_s * info.dt_s
    return info.dt_s


# --------------------------------------------------------------------------- early-time 1-D stress

def _near_axis_impulse_ratio(m: int, velocity_m_s: float) -> float:
    """Mean normal stress on the face near the axis over the time before any lateral release
    can reach it, divided by the 1-D uniaxial-strain shock stress rho0 D u.

    Nodes k = 0 .. K-1 (K = m/2) of the face carry the dual area up to r = (K - 1/2) h; their
    forces depend on cells up to r = K h. The release starts at the face edge r = R at t = 0 and
    no signal of the soil is faster than the unloading speed c_inf, so until
    t_w = (R - K h) / c_inf these nodes see the 1-D problem: a plane shock driven by the face at
    u = V. Momentum balance then says the impulse they receive is rho0 D u A t_w.
    """
    run = ReversedRun(ReversedSettings(**{**SMALL, "container_diameter_m": 2 * D,
                                          "cells_per_radius": m},
                                       velocity_m_s=velocity_m_s))
    exact = uniaxial_shock(run.material, velocity_m_s).normal_stress_Pa
    c_inf = math.sqrt(run.mat[layout.CINF2])
    h = run.cell_size_m
    k = m // 2
    t_w = (0.5 * D - k * h) / c_inf
    area_per_radian = 0.5 * ((k - 0.5) * h) ** 2
    near = np.arange(k)  # candidates are the surface nodes from the axis outwards
    assert np.all(run.grid.node_r_m[run.contact.candidates[near]] < (k - 0.5) * h)
    impulse = 0.0
    while run.solver.time_s < t_w * (1.0 - 1e-12):
        dt = _advance(run, velocity_m_s, t_w - run.solver.time_s)
        impulse += dt * float(np.sum(run.contact.normal_force[near] * run.contact._n_z[near]))
    return impulse / (area_per_radian * t_w) / exact


def test_early_face_stress_near_axis_is_the_uniaxial_shock_stress():
    """Before lateral release arrives, the face near the axis loads soil in uniaxial strain.

    What is measurable on a coarse grid is the impulse (time-mean stress) over the window, not
    the instantaneous stress: the shock has crossed only ~2 (m = 8) to ~4 cells before t_w,
    and the first cycle's impedance is the acoustic one (no node velocity yet), so the face
    stress starts low. That start-up error shrinks with refinement; measured
    (impulse / exact - 1) with the yield-limited shear impedance: V = 335 m/s: m = 8, 16, 24
    -> -19 %, -8 %, -5 %; V = 100 m/s: m = 8, 16, 24 -> -10 %, -4 %, -4 %. (With the elastic
    shear impedance used before, the neighbouring soil was dragged along elastically and the
    numbers were -7, -8, -4.5 % and +31, +4.5, -1.4 %, with an entry spike of twice the 1-D
    force.) Tolerance: 10 % at m = 16 at both velocities, and the error must shrink from m = 8
    to m = 16 (a start-up transient, not a bias).
    """
    for velocity in (335.0, 100.0):
        coarse = _near_axis_impulse_ratio(8, velocity)
        fine = _near_axis_impulse_ratio(16, velocity)
        assert fine == pytest.approx(1.0, abs=0.10), velocity
        assert abs(fine - 1.0) < abs(coarse - 1.0), velocity


# --------------------------------------------------------------------------- friction

def test_no_friction_gives_no_friction_force_to_round_off(tmp_path):
    """mu = 0: the tangential contact force vanishes; on a hemisphere the normal carries an
    axial part, so a friction force would show in friction_force_N (it does with mu = 0.3)."""
    histories = {}
    for mu in (0.0, 0.3):
        run_reversed(_settings(head="hemisphere", friction=mu, velocity_m_s=200.0,
                               final_depth_ratio=0.2), tmp_path / f"mu{mu}")
        histories[mu] = read_history(tmp_path / f"mu{mu}" / "history.nc")
    free = histories[0.0]
    scale = float(np.max(np.abs(free["force_N"].values)))
    assert scale > 0.0
    # round-off of the 2x2 nodal solve: 1e-12 of the total force (double precision, 16 digits)
    assert float(np.max(np.abs(free["friction_force_N"].values))) <= 1e-12 * scale
    np.testing.assert_allclose(free["normal_force_N"].values, free["force_N"].values,
                               rtol=0.0, atol=1e-12 * scale)
    rough = histories[0.3]
    assert float(np.max(rough["friction_force_N"].values)) > 1e-3 * scale


def test_no_friction_gives_exactly_zero_friction_force(tmp_path):
    run_reversed(_settings(head="hemisphere", friction=0.0, velocity_m_s=200.0,
                           final_depth_ratio=0.1), tmp_path)
    history = read_history(tmp_path / "history.nc")
    assert np.all(history["friction_force_N"].values == 0.0)


def test_large_friction_stops_the_slip_of_the_face_nodes():
    """mu = 10: the face nodes (all but the one at the edge) stick to the head (the radial
    velocity of a flat face is 0), so their radial displacement stays 0; with mu = 0 the same
    nodes slide outwards."""
    slip = {}
    for mu in (0.0, 10.0):
        run = ReversedRun(_settings(friction=mu, velocity_m_s=200.0))
        h = run.cell_size_m
        face = run.contact.candidates[run.grid.node_r_m[run.contact.candidates] < 0.5 * D - 0.5 * h]
        r0 = run.grid.node_r_m[face]
        worst = 0.0
        while run.depth_m < 0.3 * D:
            _advance(run, 200.0)
            assert np.all(run.contact.active[: face.size] == 1)  # they stay in contact
            worst = max(worst, float(np.max(np.abs(run.solver.nodes.r[face] - r0))))
        slip[mu] = worst / h
    assert slip[0.0] > 0.05  # sliding is visible (about 0.17 h at this depth)
    assert slip[10.0] <= 1e-12  # sticking: r stays at its initial value to round-off


def test_edge_force_is_the_axial_force_on_the_outermost_contact_node():
    """edge_force_N is the axial force the head puts on the last candidate in contact (the one
    farthest from the axis), the node force the nodal solver applied (2 pi force_z); it is part
    of force_N, and 0 before any contact."""
    run = ReversedRun(_settings(velocity_m_s=200.0))
    assert run.contact.edge_force_N() == 0.0
    while run.depth_m < 0.2 * D:
        _advance(run, 200.0)
        on = np.flatnonzero(run.contact.active)
        outer = run.contact.candidates[on[-1]]
        assert run.solver.nodes.r[outer] == np.max(run.solver.nodes.r[run.contact.candidates[on]])
        expected = 2.0 * math.pi * float(run.solver.nodes.force_z[outer])
        edge = run.contact.edge_force_N()
        assert edge == pytest.approx(expected, rel=1e-12, abs=1e-12 * abs(expected))
        total = run.contact.forces_N()["force_N"]
        assert 0.0 < edge < total


def test_summary_gives_the_edge_node_part_of_the_plateau(tmp_path):
    """quasistationary_edge_force_N is the time mean of edge_force_N over the plateau window
    (trapezoids with the window's ends interpolated, done here with numpy), and
    edge_force_share its ratio to the plateau force; on a flat head the edge node carries a
    real part of it, less than all."""
    res = run_reversed(_settings(velocity_m_s=300.0, final_depth_ratio=0.8), tmp_path)
    h = read_history(tmp_path / "history.nc")
    t, edge = h["time_s"].values, h["edge_force_N"].values
    t0, t1 = res["plateau_time_s"]
    inside = (t > t0) & (t < t1)
    tt = np.concatenate([[t0], t[inside], [t1]])
    ee = np.concatenate([[np.interp(t0, t, edge)], edge[inside], [np.interp(t1, t, edge)]])
    expected = float(np.trapezoid(ee, tt) / (t1 - t0))
    assert res["quasistationary_edge_force_N"] == pytest.approx(expected, rel=1e-9)
    share = res["edge_force_share"]
    assert share == pytest.approx(expected / res["quasistationary_force_N"], rel=1e-12)
    assert 0.05 < share < 0.95


def test_force_does_not_depend_on_the_last_bit_of_the_node_on_the_edge(monkeypatch):
    """The grid's node column at r = R sits on the flat head's corner; built one unit in the
    last place further out (as some m and diameters give it from linspace, e.g. m = 41, 47, 82
    for d = 20 mm), the run gives the same force history to round-off. It was 10-20 % lower:
    the corner node went to the side instead of the face."""
    import soilpen.solver.mesh as mesh

    plain = mesh.rectangular_grid

    def nudged(*args):
        g = plain(*args)
        column = np.isclose(g.node_r_m, 0.5 * D, rtol=0.0, atol=1e-15)
        g.node_r_m[column] = np.nextafter(0.5 * D, 1.0)
        return g

    forces = []
    for grid in (plain, nudged):
        monkeypatch.setattr(mesh, "rectangular_grid", grid)
        run = ReversedRun(_settings(velocity_m_s=335.0))
        history = []
        while run.depth_m < 0.1 * D:
            _advance(run, 335.0)
            history.append(run.contact.forces_N()["force_N"])
        forces.append(np.array(history))
    assert forces[0].size == forces[1].size > 10
    np.testing.assert_allclose(forces[1], forces[0], rtol=1e-6)


# --------------------------------------------------------------------------- release

def test_withdrawing_head_releases_the_soil_without_tension():
    """A head that stops, then withdraws, never pulls on the soil: every nodal normal force is
    >= 0 at every cycle, and once the head moves away the contact releases completely."""
    run = ReversedRun(_settings(velocity_m_s=200.0))
    c = run.contact
    while run.depth_m < 0.1 * D:
        _advance(run, 200.0)
        assert np.all(c.normal_force >= 0.0)
    loaded = c.forces_N()["normal_force_N"]
    assert loaded > 0.0 and np.count_nonzero(c.active) >= 3
    for _ in range(20):  # stopped: the soil relaxes, still no tension
        _advance(run, 0.0)
        assert np.all(c.normal_force >= 0.0)
    released_at = None
    for cycle in range(400):  # withdrawing at 50 m/s
        _advance(run, -50.0)
        assert np.all(c.normal_force >= 0.0)
        assert c.forces_N()["normal_force_N"] >= 0.0
        if not np.any(c.active):
            released_at = cycle
            break
    assert released_at is not None, "the contact never released"
    for _ in range(20):  # and stays released while the head moves away
        _advance(run, -50.0)
        assert not np.any(c.active)
        assert c.forces_N()["force_N"] == 0.0


# --------------------------------------------------------------------------- reproducibility

def test_force_history_is_reproducible(tmp_path):
    """Same input twice -> the same history, bit for bit (one numba thread, so that no
    reduction order can change between the runs)."""
    settings = _settings(velocity_m_s=300.0, threads=1, final_depth_ratio=0.2)
    run_reversed(settings, tmp_path / "a")
    run_reversed(settings, tmp_path / "b")
    a = read_history(tmp_path / "a" / "history.nc")
    b = read_history(tmp_path / "b" / "history.nc")
    for name in ("time_s", "force_N", "normal_force_N", "face_pressure_Pa", "depth_m"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert read_summary(tmp_path / "a")["digest"] == read_summary(tmp_path / "b")["digest"]


def test_fixed_force_window_gives_the_mean_over_it(tmp_path):
    """``force_window_depth_ratio``: the summary's window force and face pressure are the
    time means of the recorded history over that H/d window (checked against the history
    itself), and the plateau rule's own window gives back its quasistationary force."""
    settings = _settings(velocity_m_s=300.0, threads=1, force_window_depth_ratio=(0.1, 0.3))
    res = run_reversed(settings, tmp_path / "a")
    hist = read_history(tmp_path / "a" / "history.nc")
    t = hist["time_s"].values
    h = hist["depth_m"].values / D
    for key, name in (("window_force_N", "force_N"), ("window_face_pressure_Pa",
                                                        "face_pressure_Pa")):
        y = hist[name].values
        # the samples inside the window, with its ends interpolated (H = V t exactly)
        t0, t1 = 0.1 * D / 300.0, 0.3 * D / 300.0
        inside = (t > t0) & (t < t1)
        tw = np.concatenate(([t0], t[inside], [t1]))
        yw = np.concatenate(([np.interp(t0, t, y)], y[inside], [np.interp(t1, t, y)]))
        assert res[key] == pytest.approx(np.trapezoid(yw, tw) / (t1 - t0), rel=1e-9)
    assert res["force_window_depth_ratio"] == [0.1, 0.3]
    assert h[-1] == pytest.approx(0.3)
    # the plateau rule's window as the fixed one: the same force
    h0, h1 = res["plateau_depth_ratio"]
    again = run_reversed(_settings(velocity_m_s=300.0, threads=1,
                                   force_window_depth_ratio=(h0, h1)), tmp_path / "b")
    assert again["window_force_N"] == pytest.approx(res["quasistationary_force_N"], rel=1e-6)


def test_fixed_force_window_of_a_run_that_broke_inside_it():
    """A record that stops inside the fixed window (a trial whose grid broke late: the full
    reproduction's identification met one at 335 m/s, window H/d 1.16-2.0, stopped at 1.77)
    is averaged over the part it covers when that is at least half the window; a shorter one
    gives NaN (the identification then reports the run instead of reading a number)."""
    from soilpen.scenarios.reversed import WINDOW_MIN_COVERED, _window_means

    v = 300.0
    t = np.linspace(0.0, 2.0 * D / v, 401)
    h = v * t / D
    force = 1e3 * (1.0 + h)  # rises with depth: a truncated window gives a lower mean
    face = 2e6 * (1.0 + h)

    def means(window, reached):
        keep = h <= reached + 1e-12
        return _window_means(t[keep], h[keep], window, force[keep], face[keep])

    f, p, span = means((1.0, 2.0), 2.0)
    assert f == pytest.approx(1e3 * 2.5, rel=1e-9)
    assert p == pytest.approx(2e6 * 2.5, rel=1e-9)
    assert span == (1.0, 2.0)
    # stopped at H/d 1.75 (75 % of the window): the mean over H/d 1.0-1.75
    f, p, span = means((1.0, 2.0), 1.75)
    assert f == pytest.approx(1e3 * (1.0 + 1.375), rel=1e-9)
    assert p == pytest.approx(2e6 * (1.0 + 1.375), rel=1e-9)
    assert span == pytest.approx((1.0, 1.75))
    # less than WINDOW_MIN_COVERED of the window, or not reached at all: no number
    reached = 1.0 + 0.9 * WINDOW_MIN_COVERED
    f, p, span = means((1.0, 2.0), reached)
    assert np.isnan(f) and np.isnan(p) and span is None
    f, p, span = means((1.0, 2.0), 0.8)
    assert np.isnan(f) and span is None


@pytest.mark.parametrize("window, message", [
    ((0.2, 0.1), "0 <= start < end"),
    ((-0.1, 0.2), "0 <= start < end"),
    ((0.1, 0.5), "beyond final_depth_ratio"),
])
def test_bad_force_window_is_rejected_by_name(window, message):
    with pytest.raises(ValueError, match="force_window_depth_ratio") as err:
        _settings(velocity_m_s=300.0, force_window_depth_ratio=window)
    assert message in str(err.value)


def test_parallel_kernels_give_the_serial_results(tmp_path, monkeypatch):
    """The parallel kernels (rows in parallel) and their serial copies do the same operations
    per cell: the same history to the bit. Grids this small run serially by default
    (stepper.PARALLEL_MIN_CELLS), so the threshold is lowered to reach the parallel ones."""
    import numba

    from soilpen.solver import stepper

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    monkeypatch.setattr(stepper, "PARALLEL_MIN_CELLS", 0)
    calls = []
    parallel = stepper.kern.nodal_fluxes

    def counted(*args):
        calls.append(1)
        return parallel(*args)

    monkeypatch.setattr(stepper.kern, "nodal_fluxes", counted)
    run_reversed(_settings(velocity_m_s=300.0, threads=1, final_depth_ratio=0.2), tmp_path / "a")
    assert not calls
    run_reversed(_settings(velocity_m_s=300.0, threads=2, final_depth_ratio=0.2), tmp_path / "b")
    assert calls  # the second run did take the parallel kernels
    a = read_history(tmp_path / "a" / "history.nc")
    b = read_history(tmp_path / "b" / "history.nc")
    for name in ("time_s", "force_N", "face_pressure_Pa", "kinetic_J", "internal_J"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_a_run_follows_its_thread_source_mid_run_to_the_same_bits(tmp_path, monkeypatch):
    """Elastic threads (docs/runner.md): under stepper.follow_thread_source a stepping solver
    asks its source every THREAD_POLL_CYCLES cycles and changes its numba threads from that
    cycle on (one to two here, serial to parallel kernels), and the history is the one of a
    run on one thread to the bit."""
    import numba

    from soilpen.solver import stepper

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread here")
    monkeypatch.setattr(stepper, "PARALLEL_MIN_CELLS", 0)
    monkeypatch.setattr(stepper, "THREAD_POLL_CYCLES", 8)  # a short run: ask often
    settings = _settings(velocity_m_s=300.0, threads=1, final_depth_ratio=0.2)
    run_reversed(settings, tmp_path / "a")
    asked = []

    def source():
        asked.append(numba.get_num_threads())
        return 1 if len(asked) < 3 else 2  # two threads from the third question on

    numba.set_num_threads(1)
    try:
        with stepper.follow_thread_source(source):
            run_reversed(settings.model_copy(update={"threads": None}), tmp_path / "b")
        threads_after = numba.get_num_threads()
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert asked[:3] == [1, 1, 1] and set(asked[3:]) == {2}
    assert threads_after == 2
    a = read_history(tmp_path / "a" / "history.nc")
    b = read_history(tmp_path / "b" / "history.nc")
    assert len(asked) >= (a["time_s"].size - 1) // stepper.THREAD_POLL_CYCLES
    for name in ("time_s", "force_N", "face_pressure_Pa", "kinetic_J", "internal_J"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_the_recorded_values_are_those_of_the_single_queries():
    """ReversedRun.recorded_values (one compiled call a cycle) gives, to the bit, what the
    contact's, the run's and the solver's own queries give; its names are the history's."""
    from soilpen.scenarios._record import RECORDED
    from soilpen.scenarios._time_step import TIME_STEP_HISTORY
    from soilpen.scenarios.reversed import _HISTORY

    assert set(_HISTORY) == {"depth_m", *RECORDED, *TIME_STEP_HISTORY}
    run = ReversedRun(_settings(head="hemisphere", velocity_m_s=300.0))
    for cycle in range(60):
        _advance(run, 300.0)
        if cycle % 20 != 19:
            continue
        f = run.contact.forces_N()
        p_face, sn_face = run.face_pressure()
        side, bottom = run.wall_forces_N()
        e = run.solver.energies()
        single = (f["force_N"], f["normal_force_N"], f["friction_force_N"], p_face, sn_face,
                  float(np.count_nonzero(run.contact.active)), run.contact.edge_force_N(),
                  side, bottom, e["kinetic_J"], e["internal_J"], e["boundary_work_J"])
        values = run.recorded_values()
        assert len(values) == len(RECORDED)
        assert values == single
    assert values[0] > 0.0 and values[5] > 0.0  # the head is in contact, pushing


# --------------------------------------------------------------------------- scenario registry

def test_reversed_is_a_registered_scenario():
    from soilpen.scenarios import get_scenario, scenario_names

    assert "reversed" in scenario_names()
    settings_cls, run = get_scenario("reversed")
    assert settings_cls is ReversedSettings and run is run_reversed


# --------------------------------------------------------------------------- command line

SUMMARY_KEYS = ("peak_force_N", "quasistationary_force_N", "peak_force_normalized",
                "quasistationary_force_normalized", "plateau_depth_ratio",
                "mean_face_pressure_Pa", "max_depth_ratio_reached", "cells", "cycles",
                "wall_time_s", "ns_per_cell_cycle", "energy_error_relative")
HISTORY_VARIABLES = ("depth_m", "force_N", "normal_force_N", "friction_force_N",
                     "face_pressure_Pa")
TINY = ["--velocity", "250", "--cells-per-radius", "4", "--container-diameter", "0.06",
        "--container-length", "0.03", "--final-depth", "0.3"]


def test_reversed_help_lists_the_options():
    result = runner.invoke(cli.app, ["reversed", "--help"])
    assert result.exit_code == 0
    for option in ("--head", "--velocity", "--cells-per-radius", "--out", "--diameter",
                   "--friction", "--soil", "--yield-form", "--container-diameter",
                   "--container-length", "--final-depth", "--snapshots", "--threads",
                   "--cfl", "--grading"):
        assert option in result.output


def test_tiny_cli_run_writes_summary_and_history(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli.app, ["reversed", *TINY, "--snapshots", "0.3", "--out",
                                     str(out)])
    assert result.exit_code == 0, result.output
    assert "quasistationary_force_N" in result.output
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary["results"], key
    assert summary["results"]["max_depth_ratio_reached"] == pytest.approx(0.3)
    assert summary["inputs"]["settings"]["snapshot_depth_ratios"] == [0.3]
    assert (out / "snapshot_H0.30d.vtu").is_file()
    history = read_history(out / "history.nc")
    assert "time_s" in history.coords
    for name in HISTORY_VARIABLES:
        assert name in history.variables, name
    assert history["depth_m"].values[-1] == pytest.approx(0.3 * D)


def test_cli_rezoning_option_reaches_the_run_and_its_digest(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli.app, ["reversed", *TINY, "--head", "hemisphere",
                                     "--rezone-every", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["results"]["rezones"] > 0
    settings = summary["inputs"]["settings"]
    assert settings["rezone_every"] == 2
    # with the option on, all its parameters are in the inputs (and so in the digest)
    assert {"rezone_weight", "rezone_size_ratio", "rezone_sweeps"} <= set(settings)
    bad = runner.invoke(cli.app, ["reversed", *TINY, "--rezone-every", "-1", "--out",
                                  str(tmp_path / "bad")])
    assert bad.exit_code == 2
    assert "rezone-every" in bad.output


def test_cli_time_step_floor_reaches_the_run(tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli.app, ["reversed", *TINY, "--min-dt-ratio",
                                     "0.999", "--out", str(out)])
    assert result.exit_code == 2
    message = " ".join(result.stderr.split())
    assert "time step collapsed" in message and "a lower min_dt_ratio" in message
    assert json.loads((out / "summary.json").read_text())["inputs"]["settings"][
        "min_dt_ratio"] == 0.999


@pytest.mark.parametrize(("args", "field"), [
    (["--head", "square"], "head"),
    (["--velocity", "0"], "velocity_m_s"),
    (["--velocity", "-5"], "velocity_m_s"),
    (["--diameter", "0"], "diameter_m"),
    (["--diameter", "-0.02"], "diameter_m"),
    (["--container-diameter", "0.015"], "container_diameter_m"),
    (["--friction", "-0.1"], "friction"),
    (["--snapshots", "0.5,x"], "--snapshots"),
    (["--grading", "0.9"], "grading"),
    (["--min-dt-ratio", "1.5"], "min_dt_ratio"),
])
def test_bad_input_is_one_line_exit_2_before_any_computation(tmp_path, monkeypatch, args,
                                                             field):
    calls = []
    real_api = cli._api

    def api(module, name):
        if name == "run_reversed":
            return lambda *a, **k: calls.append(a)
        return real_api(module, name)

    monkeypatch.setattr(cli, "_api", api)
    out = tmp_path / "never"
    base = ["--velocity", "100"]
    result = runner.invoke(cli.app, ["reversed", *base, *args, "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert field in lines[0]
    assert calls == [] and not out.exists()


def test_mesh_failure_is_reported_with_exit_2(tmp_path, monkeypatch):
    real_api = cli._api

    def failing_run(settings, out_dir, progress):
        out_dir.mkdir(parents=True)
        (out_dir / "history.nc").write_bytes(b"partial")
        raise MeshFailureError("cell (i=3, j=0) inverted at t = 1e-05 s", cycle=12,
                               time_s=1e-5)

    monkeypatch.setattr(cli, "_api", lambda module, name: failing_run
                        if name == "run_reversed" else real_api(module, name))
    out = tmp_path / "broken"
    result = runner.invoke(cli.app, ["reversed", "--velocity", "100", "--out", str(out)])
    assert result.exit_code == 2
    assert "error: cell (i=3, j=0) inverted" in result.output
    assert "partial results in" in result.output


def test_time_step_collapse_stops_the_run_with_where_and_when(tmp_path):
    """A run whose time step falls below min_dt_ratio of the initial one stops with a
    MeshFailureError naming the cell and the time, and its result folder says so."""
    # a ratio just below 1: the first cycle whose step is shorter than the initial CFL step
    # (the contact compresses the first cells at once) triggers the stop
    settings = _settings(velocity_m_s=335.0, min_dt_ratio=0.999, final_depth_ratio=0.3)
    with pytest.raises(MeshFailureError, match=r"time step collapsed.*cell \(i=\d+, j=\d+\)"):
        run_reversed(settings, tmp_path / "run")
    res = read_summary(tmp_path / "run")["results"]
    assert res["completed"] is False
    assert "time step collapsed" in res["failure"]
    assert (tmp_path / "run" / "last_good_state.vtu").is_file()


def test_ctrl_c_stops_between_cycles_and_writes_the_record(tmp_path, ctrl_c_in_cycle):
    """The first Ctrl-C (SIGINT), arriving inside a cycle, stops the run at the next cycle
    boundary: the folder holds the history of every finished cycle, a summary with
    completed = false and the last state, and the run raises RunInterruptedError saying where
    it stopped."""
    import signal

    ctrl_c_in_cycle(20)
    with pytest.raises(RunInterruptedError, match=r"interrupted by the user at t = .*cycle 20"):
        run_reversed(_settings(velocity_m_s=200.0), tmp_path / "run")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    res = read_summary(tmp_path / "run")["results"]
    assert res["completed"] is False
    assert res["failure"].startswith("interrupted by the user")
    hist = read_history(tmp_path / "run" / "history.nc")
    assert hist.sizes["time_s"] == 21  # t = 0 and the 20 finished cycles
    depth = np.asarray(hist["depth_m"])
    assert 0.0 < depth[-1] < 0.3 * D
    assert res["max_depth_ratio_reached"] == pytest.approx(depth[-1] / D)
    assert (tmp_path / "run" / "last_good_state.vtu").is_file()


def test_cli_interrupted_run_exits_130_and_names_its_folder(tmp_path, monkeypatch):
    def interrupted(settings, out, progress):
        raise RunInterruptedError("interrupted by the user at t = 1e-05 s, H/d = 0.263, "
                                  "cycle 631", cycle=631, time_s=1e-5)

    api = cli._api
    monkeypatch.setattr(cli, "_api", lambda module, name: interrupted
                        if name == "run_reversed" else api(module, name))
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    result = runner.invoke(cli.app, ["reversed", "--velocity", "335", "--out",
                                     str(tmp_path / "r")])
    assert result.exit_code == 130
    assert ("interrupted: interrupted by the user at t = 1e-05 s, H/d = 0.263, cycle 631; "
            f"partial results in {tmp_path / 'r'}") in " ".join(result.stderr.split())
