"""Identification: slope search, sequential procedure, fits, adiabat, pipeline, cache, CLI.

Most tests use an analytic stand-in for the reversed run (``fake_worker``) whose answers are
known exactly, so that the algorithm is checked against an independent result in milliseconds;
``test_identify_twin.py`` does the twin experiment with the real solver.
"""

from __future__ import annotations

import json
import math
import sys
import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from soilpen import cli
from soilpen.errors import ConfigError, SimulationError
from soilpen.experiments.data import load_dataset
from soilpen.identify.adiabat import (
    estimate_adiabat_1d,
    estimate_adiabat_uniaxial,
    refine_adiabat,
    uniaxial_peak_force_N,
)
from soilpen.identify.pipeline import identify_dataset, peak_run_depth_ratio, plot_identification
from soilpen.identify.runner import run_adaptive, run_many
from soilpen.identify.synthetic import make_synthetic_dataset, write_dataset
from soilpen.identify.yield_curve import (
    IDENTIFICATION_CFL,
    IDENTIFICATION_TIME_INTEGRATION,
    SequentialIdentification,
    SlopeSearch,
    evaluate_yield,
    fit_linear,
    fit_saturating,
    fit_two_link,
    guided_start,
    identify_yield_curves,
    objective,
    reversed_settings,
    reversed_spec,
)
from soilpen.soil.exact import peak_force_1d_estimate
from soilpen.soil.model import (
    GrigoryanSoil,
    LinearYield,
    PiecewiseLinearYield,
    SaturatingYield,
    yield_from_config,
)
from soilpen.soil.presets import get_preset

# --------------------------------------------------------------------------- analytic stand-in

#: Yield part factor and "grid" factor of the stand-in model (arbitrary, fixed).
K_YIELD = 2.0
#: Final H/d of the adiabat's short runs on the tests' m = 4 grids.
PEAK_DEPTH_RATIO = peak_run_depth_ratio(4)
PEAK_FACTOR = 1.3
CALLS: list[float] = []
#: Settings of every stand-in run, in order.
SPECS: list[dict] = []
#: The stand-in's plateau window, H/d (inside every velocity's final depth).
WINDOW = (0.3, 0.6)
#: The stand-in's force over a fixed window is this factor times its plateau force.
WINDOW_FACTOR = 1.0


def face_pressure(rho0, v):
    """Face pressure of the stand-in [Pa]: increasing in V, independent of the yield curve."""
    return rho0 * 250.0 * v


def fake_worker(spec, run_dir):
    """F = S (p_face + K sigma_y(p_face)); peak = PEAK_FACTOR x the plane shock's force (the
    uniaxial estimate, with the run's own yield curve)."""
    s = spec["settings"]
    mat = s["material"]
    v = s["velocity_m_s"]
    area = math.pi * s["diameter_m"] ** 2 / 4.0
    p = face_pressure(mat["density_kg_m3"], v)
    sig = float(evaluate_yield(yield_from_config(mat["yield_curve"]), p))
    CALLS.append(v)
    SPECS.append(s)
    force = area * (p + K_YIELD * sig)
    window = s.get("force_window_depth_ratio")
    return {"quasistationary_force_N": force,
            "peak_force_N": PEAK_FACTOR * float(uniaxial_peak_force_N(
                GrigoryanSoil.model_validate(mat), mat["adiabat_intercept_m_s"],
                mat["adiabat_slope"], v, area)[0]),
            "mean_face_pressure_Pa": p, "plateau_found": True,
            "plateau_depth_ratio": list(WINDOW), "force_window_depth_ratio": window,
            # a different number over a fixed window, to see which one is used
            "window_force_N": None if window is None else WINDOW_FACTOR * force,
            "window_face_pressure_Pa": None if window is None else p}


class Interrupt(KeyboardInterrupt):
    pass


def interrupting_worker(limit):
    def worker(spec, run_dir):
        if len(CALLS) >= limit:
            raise Interrupt
        return fake_worker(spec, run_dir)
    return worker


TRUE_YIELD = SaturatingYield(sigma0_Pa=0.01e6, mu=1.14, sigma_max_Pa=275e6)
VELOCITIES = (48.0, 100.0, 180.0, 275.0, 335.0)
D = 0.02
AREA = math.pi * D * D / 4.0


def true_force(v):
    p = face_pressure(1720.0, v)
    return AREA * (p + K_YIELD * float(evaluate_yield(TRUE_YIELD, p)))


PIPELINE_VELOCITIES = (60.0, 180.0, 335.0)


def make_dataset(tmp_path, pattern=(-0.01, 0.0, 0.01), velocities=PIPELINE_VELOCITIES):
    """Dataset of the stand-in at the true curve, shots symmetric about it: exact means."""
    truth = []
    sand = get_preset("dry_sand")
    # the peaks with the yield curve the adiabat's runs take (the identification's initial
    # linear one): then A, b are recoverable exactly, as a constant grid factor is removed
    initial = sand.with_yield(LinearYield(sigma0_Pa=0.01e6, mu=1.0))
    for v in velocities:
        res = fake_worker({"settings": {"velocity_m_s": v, "diameter_m": D, "material": {
            **sand.model_dump(mode="json")}}}, None)
        res["peak_force_N"] = fake_worker({"settings": {"velocity_m_s": v, "diameter_m": D,
                                                        "material": initial.model_dump(
                                                            mode="json")}}, None)["peak_force_N"]
        truth.append({"velocity_m_s": v, "settings": {"diameter_m": D}, "results": res})
    rows = []
    for item in truth:
        for k, e in enumerate(pattern):
            rows.append({"shot_id": f"S{item['velocity_m_s']:g}-{k}", "head": "flat",
                         "diameter_m": D, "velocity_m_s": item["velocity_m_s"],
                         "peak_force_N": item["results"]["peak_force_N"] * (1 + e),
                         "quasistationary_force_N":
                             item["results"]["quasistationary_force_N"] * (1 + e),
                         "notes": "synthetic"})
    path = tmp_path / "data.csv"
    write_dataset(path, rows, truth=truth, material=get_preset("dry_sand"), cells_per_radius=4,
                  scatter=0.01, seed=0, command="test")
    CALLS.clear()
    return path


def sync_run(cache_dir, worker=fake_worker):
    def run(specs, label):
        return run_many(specs, worker, cache_dir=cache_dir, scheduler_address="synchronous")
    return run


def sync_stream(cache_dir, worker=fake_worker):
    def run(jobs, on_result, label, priority):
        return run_adaptive(jobs, on_result, worker, cache_dir=cache_dir,
                            scheduler_address="synchronous", label=label, priority=priority)
    return run


# --------------------------------------------------------------------------- slope search

@pytest.mark.parametrize("target", [3.0, 50.0, 1.05])
def test_slope_search_converges_on_monotone_function(target):
    f = lambda a: 1.0 + a**3  # noqa: E731
    search = SlopeSearch(target_N=target, alpha_start=1.0, delta=1e-6, max_evaluations=60)
    while (a := search.propose()) is not None:
        search.feed(a, f(a))
    assert search.converged
    a, force = search.points[-1]
    assert abs(force - target) / target < 1e-6
    assert a == pytest.approx((target - 1.0) ** (1 / 3), rel=1e-5)


@pytest.mark.parametrize("root", [0.4, 1.37, 3.0])
def test_slope_search_on_a_power_law_needs_few_runs(root):
    """The force of a reversed run is close to a power of the slope (about the fourth at 48
    m/s, docs/identification.md): the log-log secant lands within delta in a few runs, and
    fewer still when the second trial knows the sensitivity (as from the previous node)."""
    f = lambda a: 4700.0 * (a / root) ** 4  # noqa: E731
    counts = []
    for sensitivity in (None, 3.0):
        search = SlopeSearch(target_N=4700.0, alpha_start=1.0, delta=0.02,
                             log_sensitivity=sensitivity)
        while (a := search.propose()) is not None:
            search.feed(a, f(a))
        assert search.converged
        assert search.points[-1][0] == pytest.approx(root, rel=0.02 / 4)
        counts.append(len(search.points))
    assert counts[0] <= 4
    assert counts[1] <= 3
    assert search.local_log_sensitivity() == pytest.approx(4.0, rel=1e-9)


def test_slope_search_survives_a_nearly_flat_secant():
    """A secant of slope 1e-9 in ln F against ln alpha aims at a root far away: the step is
    capped at max_step (it once overflowed exp)."""
    search = SlopeSearch(target_N=2.0, alpha_start=1.0, delta=0.01)
    search.feed(1.0, 1.0)
    search.feed(search.propose(), 1.0 + 1e-9)
    assert search.propose() == pytest.approx(1.3 * 4.0)


def test_slope_search_goes_to_the_end_of_the_range_when_the_force_stalls():
    """As in the m = 20 identification of m = 10 data at 180 m/s: below alpha = 1 the force
    stays flat as the slope falls, above a target it never reaches. Two steps that bring it
    no closer send the search to alpha = 0, which shows the target out of reach. Where it
    rises again as the slope falls (as it did there), by more than delta, the search ends
    without that probe."""
    for below_one, status, runs in ((lambda a: 50.0 - 0.2 * a, "zero slope", 5),
                                    (lambda a: 52.0 - 2.0 * a, "rises as the slope falls", 3)):
        search = SlopeSearch(target_N=40.0, alpha_start=1.36, delta=0.02)
        while (a := search.propose()) is not None:
            search.feed(a, 45.0 + 5.0 * a if a >= 1.0 else below_one(a))
        assert not search.converged
        assert status in search.status
        # flat: 1.36, the secant's 1.05, two stalled steps, 0; rising: 1.36, 1.05, then a
        # bold step down that raised the force by 2.5 %
        assert len(search.points) == runs
        assert (search.points[-1][0] == 0.0) == (status == "zero slope")
    assert search.best == search.points[1]


def test_slope_search_stops_where_a_lower_slope_raises_the_force():
    """Above the target with no bracket, a lower slope that raises the force by more than
    delta ends the search (the best trial kept): in the identifications on record no search
    reached its target after that. A rise within delta (the grid's scatter) does not."""
    search = SlopeSearch(target_N=40.0, alpha_start=1.36, delta=0.02)
    while (a := search.propose()) is not None:
        search.feed(a, 60.0 - 10.0 * a)  # falls as the slope rises
    assert not search.converged
    assert "rises as the slope falls" in search.status
    assert len(search.points) == 2 and search.best == search.points[0]
    scatter = SlopeSearch(target_N=40.0, alpha_start=1.36, delta=0.02)
    scatter.feed(1.36, 46.0)
    scatter.feed(scatter.propose(), 46.0 * 1.015)
    assert not scatter.finished
    # below the target the search goes on (a bracket may still come: lower series, 335 m/s)
    below = SlopeSearch(target_N=40.0, alpha_start=1.36, delta=0.02)
    below.feed(1.36, 30.0)
    below.feed(below.propose(), 28.0)
    assert not below.finished


def test_slope_search_takes_a_geometric_step_where_the_force_scatters():
    """At 100 m/s on m = 20 the force scatters by about 1 % between neighbouring slopes: a
    step aimed along a steep prior sensitivity moved the force the wrong way by 0.2 %. The next
    step is geometric (1.3), not a bold factor 4 into a slope that breaks the grid."""
    target = 16400.0

    def f(a):  # the aimed second trial (alpha = 1.385) came out 24 N low
        return 15506.0 if abs(a - 1.385) < 0.005 else 15530.0 * (a / 1.355)

    search = SlopeSearch(target_N=target, alpha_start=1.355, delta=0.02, log_sensitivity=2.5)
    while (a := search.propose()) is not None:
        search.feed(a, f(a))
    assert search.converged
    slopes = [a for a, _ in search.points]
    assert slopes[1] == pytest.approx(1.385, abs=0.005)
    assert slopes[2] == pytest.approx(slopes[1] * 1.3)
    assert max(slopes) < 1.355 * 1.3 * 1.3
    assert len(slopes) <= 5


def test_slope_search_stops_where_the_force_jumps_across_the_target():
    """As in the full reproduction's identification (m = 10, lower series, 100 m/s): the force
    flipped between -6.6 % and +8.2 % of the target for slopes 0.788 to 0.798 and the search
    halved that bracket until its 14 runs were spent. A bracket steeper than any continuous
    force of the grid (d ln F / d ln alpha > max_log_sensitivity = 8) now ends it, the best
    point kept; a steep but continuous force (a sixth power) still converges."""
    target = 17000.0

    def jump(a):
        if a < 0.7975:
            return target * (0.934 + 0.01 * (a - 0.79))
        return target * (1.082 + 0.01 * (a - 0.80))

    search = SlopeSearch(target_N=target, alpha_start=1.035, delta=0.02)
    while (a := search.propose()) is not None:
        search.feed(a, jump(a))
    assert not search.converged
    assert "jumps across the target" in search.status
    assert len(search.points) <= 9
    # the trial kept is the one nearest the target: below it, by 6.6 %, not the +8 % above
    assert search.best[1] < target
    assert abs(search.best[1] / target - 1.0) == pytest.approx(0.066, abs=0.002)
    steep = SlopeSearch(target_N=target, alpha_start=1.0, delta=0.02)
    while (a := steep.propose()) is not None:
        steep.feed(a, target * (a / 0.8) ** 6)
    assert steep.converged


def test_slope_search_reports_unreachable_targets():
    search = SlopeSearch(target_N=0.5, alpha_start=1.0, delta=0.01)
    while (a := search.propose()) is not None:
        search.feed(a, 1.0 + a)  # F(0) = 1 > target: zero slope is the best
    assert not search.converged
    assert "zero slope" in search.status
    assert search.best[0] == 0.0
    flat = SlopeSearch(target_N=2.0, alpha_start=1.0, delta=0.01, max_evaluations=5)
    while (a := flat.propose()) is not None:
        flat.feed(a, 1.0)
    assert not flat.converged and len(flat.points) <= 5


def steps_of(search, f, width):
    """Run ``search`` on ``f`` ``width`` slopes a step; the number of steps."""
    steps = 0
    while alphas := search.propose_step(width):
        search.feed_step([(a, f(a)) for a in alphas])
        steps += 1
    return steps


def flat_then_steep(a):
    """Like the flat head's force at 100 m/s on m = 20 (the mean series' trials, 2026-12-18):
    nearly flat in the slope from 1.35 to 1.75 (15.5 to 16.2 kN), then steep (17.2 kN at
    1.785, 19.1 at 1.811)."""
    if a < 1.75:
        return 15500.0 + 1750.0 * max(a - 1.35, 0.0)
    return 16200.0 + 40000.0 * (a - 1.75)


@pytest.mark.parametrize(("f", "target", "start", "sensitivity", "fewer"), [
    (flat_then_steep, 16615.0, 1.355, 2.2, True),
    (lambda a: 4700.0 * (a / 1.37) ** 4, 4700.0, 1.0, None, False),
    (lambda a: 4700.0 * (a / 3.0) ** 4, 4700.0, 1.0, 3.0, False),
    (lambda a: 4700.0 * (a / 0.4) ** 4, 4700.0, 1.0, None, False),
    (lambda a: 1.0 + a**3, 50.0, 1.0, None, False),
    (lambda a: 1.0 + a**3, 3.0, 1.0, None, False),
    (lambda a: 90000.0 * (a / 1.2) ** 0.3, 101000.0, 1.18, 1.0, False),
])
def test_two_slopes_a_step_take_no_more_steps_than_one(f, target, start, sensitivity, fewer):
    """Two slopes a step (for two workers): the same tolerance met in no more steps than the
    one-at-a-time search needs runs, and in far fewer on the flat-then-steep force (11 runs
    one at a time, creeping up from one side as the identification's search did, against 4
    steps); never more runs than twice the steps."""
    delta = 0.02
    one = SlopeSearch(target_N=target, alpha_start=start, delta=delta,
                      log_sensitivity=sensitivity)
    two = SlopeSearch(target_N=target, alpha_start=start, delta=delta,
                      log_sensitivity=sensitivity)
    runs_one = steps_of(one, f, 1)
    steps_two = steps_of(two, f, 2)
    assert one.converged and two.converged
    assert abs(f(two.points[-1][0]) / target - 1.0) < delta
    assert steps_two <= runs_one, (steps_two, runs_one)
    if fewer:
        assert steps_two <= runs_one / 2, (steps_two, runs_one)
    assert len(two.points) <= 2 * steps_two


def test_two_slopes_a_step_keep_the_tightest_bracket():
    """Both slopes of a step on one side of the root: the bracket ends on the nearer one
    (below: the larger slope; above: the smaller), whichever order they are given in."""
    f = lambda a: 10.0 * a**2  # noqa: E731
    for pair in ([(1.2, f(1.2)), (1.4, f(1.4))], [(1.4, f(1.4)), (1.2, f(1.2))]):
        search = SlopeSearch(target_N=f(1.5), alpha_start=1.0, delta=1e-3)
        search.feed(2.0, f(2.0))
        search.feed_step(pair)
        assert search._lo[0] == 1.4 and search._hi[0] == 2.0
    for pair in ([(1.6, f(1.6)), (1.8, f(1.8))], [(1.8, f(1.8)), (1.6, f(1.6))]):
        search = SlopeSearch(target_N=f(1.5), alpha_start=1.0, delta=1e-3)
        search.feed(1.0, f(1.0))
        search.feed_step(pair)
        assert search._lo[0] == 1.0 and search._hi[0] == 1.6
    # a step with a slope within the tolerance ends the search on it, the other kept
    search = SlopeSearch(target_N=f(1.5), alpha_start=1.0, delta=1e-3)
    search.feed_step([(1.5, f(1.5)), (1.7, f(1.7))])
    assert search.converged and search.points[-1][0] == 1.5 and len(search.points) == 2
    # the first trial and the ends of the range are alone in their step
    fresh = SlopeSearch(target_N=5.0, alpha_start=1.0, delta=1e-3)
    assert fresh.propose_step(2) == [1.0]


def search_with_breaks(search, f, breaks_above, width=1):
    """Run ``search`` on ``f``, whose runs break the grid (no force) above ``breaks_above``."""
    while alphas := search.propose_step(width):
        search.feed_step([(a, f(a)) for a in alphas if a <= breaks_above],
                         [a for a in alphas if a > breaks_above])


@pytest.mark.parametrize("width", [1, 2])
def test_slope_search_keeps_short_of_slopes_that_broke_the_grid(width):
    """As in the m = 20 identification of 2026-12-18 (275 m/s, slope 2.34: the time step
    collapsed at H/d 1.79 in the window 1.71-2.0): a trial that gives no force is not the end
    of the identification. The next slopes stay short of it, and the root below it is found;
    a root beyond it ends the search after three broken trials, the best slope kept."""
    f = lambda a: 1000.0 * a**2  # noqa: E731
    # a sensitivity that underestimates the force's sends the second trial to 4 x 1.0
    search = SlopeSearch(target_N=f(1.9), alpha_start=1.0, delta=0.01, log_sensitivity=0.5)
    search_with_breaks(search, f, 2.0, width)
    assert search.converged and abs(search.points[-1][0] / 1.9 - 1.0) < 0.01
    assert search.broken and all(b > 2.0 for b in search.broken)
    # after the first broken slope, no proposal reached it again
    first_broken = search.broken[0]
    assert all(a < first_broken for a, _ in search.points)
    beyond = SlopeSearch(target_N=f(3.0), alpha_start=1.0, delta=0.01, log_sensitivity=0.5)
    search_with_breaks(beyond, f, 2.0, width)
    assert not beyond.converged and "broke the grid" in beyond.status
    assert len(beyond.broken) == 3 and beyond.best[0] <= 2.0
    # the very first trial broke: the next is a step down from it
    fresh = SlopeSearch(target_N=f(1.0), alpha_start=2.5, delta=0.01)
    fresh.feed_broken(2.5)
    assert fresh.propose() == pytest.approx(2.5 / fresh.min_step)


def test_slope_search_rejects_bad_input():
    with pytest.raises(ConfigError, match="delta"):
        SlopeSearch(target_N=1.0, alpha_start=1.0, delta=1.5)
    with pytest.raises(ConfigError, match="initial_slope"):
        SlopeSearch(target_N=1.0, alpha_start=0.0, delta=0.1)


# --------------------------------------------------------------------------- sequential

def test_sequential_identification_recovers_nodes_of_stand_in(tmp_path):
    """The stand-in samples sigma_y only at p_face(V_i): the broken line through the true
    values reproduces the forces exactly, so each node must match sigma_true(p_i) to within
    the force tolerance, |d sigma| <= delta F* / (K S)."""
    delta = 1e-4
    mat = get_preset("dry_sand")
    base = [reversed_settings(v, cells_per_radius=4) for v in VELOCITIES]
    targets = [true_force(v) for v in VELOCITIES]
    ident = SequentialIdentification(VELOCITIES, targets, base, mat, sigma0_Pa=0.01e6,
                                     initial_slope=1.0, delta=delta)
    SPECS.clear()
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache"))["mean"]
    assert out.all_converged
    for node, target in zip(out.nodes, targets, strict=True):
        p = face_pressure(1720.0, node.velocity_m_s)
        assert node.pressure_Pa == pytest.approx(p, rel=1e-12)
        tol = delta * target / (K_YIELD * AREA)
        assert abs(node.yield_stress_Pa - float(evaluate_yield(TRUE_YIELD, p))) <= tol
        assert 2 <= node.runs <= 14
    # the first trial of each velocity runs the plateau rule to its final depth; the later
    # ones are averaged over its window and end there
    for v in VELOCITIES:
        runs = [s for s in SPECS if s["velocity_m_s"] == v]
        assert runs[0]["force_window_depth_ratio"] is None
        assert runs[0]["final_depth_ratio"] == reversed_settings(v, cells_per_radius=4)[
            "final_depth_ratio"]
        for later in runs[1:]:
            assert tuple(later["force_window_depth_ratio"]) == WINDOW
            assert later["final_depth_ratio"] == WINDOW[1]
    curve = out.curve()
    assert curve.pressure_Pa[0] == 0.0 and curve.yield_stress_Pa[0] == 0.01e6


def test_sequential_trials_share_the_first_trials_window(tmp_path, monkeypatch):
    """After the first trial of a velocity the search is fed the force over that trial's
    plateau window (``window_force_N``), not the later runs' own plateau rule: here the
    stand-in's windowed force is 3 % above its plateau force, so the node must sit where
    1.03 F(alpha) = F*."""
    monkeypatch.setattr(sys.modules[__name__], "WINDOW_FACTOR", 1.03)
    delta = 1e-4
    velocities = (100.0, 275.0)
    base = [reversed_settings(v, cells_per_radius=4) for v in velocities]
    targets = [true_force(v) for v in velocities]
    ident = SequentialIdentification(velocities, targets, base, get_preset("dry_sand"),
                                     sigma0_Pa=0.01e6, initial_slope=1.0, delta=delta)
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache"))["mean"]
    assert out.all_converged
    for node, target in zip(out.nodes, targets, strict=True):
        assert node.runs >= 2
        p = face_pressure(1720.0, node.velocity_m_s)
        sigma = (target / 1.03 / AREA - p) / K_YIELD
        assert node.force_N == pytest.approx(target, rel=delta)
        assert abs(node.yield_stress_Pa - sigma) <= delta * target / (K_YIELD * AREA)
    # without the fixed window every trial is read by its own plateau rule
    SPECS.clear()
    ident = SequentialIdentification(velocities, targets, base, get_preset("dry_sand"),
                                     sigma0_Pa=0.01e6, initial_slope=1.0, delta=delta,
                                     fixed_window=False)
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache2"))["mean"]
    assert all(s["force_window_depth_ratio"] is None for s in SPECS)
    for node in out.nodes:
        p = face_pressure(1720.0, node.velocity_m_s)
        assert node.yield_stress_Pa == pytest.approx(float(evaluate_yield(TRUE_YIELD, p)),
                                                     rel=1e-3)


def test_sequential_with_two_trials_a_step_recovers_the_nodes(tmp_path):
    """trials_per_step = 2: the same nodes to the tolerance, each velocity's first trial
    alone and unwindowed (it chooses the window), later steps of two windowed trials; a
    result fed twice, or for a run not pending, is an error."""
    delta = 1e-4
    mat = get_preset("dry_sand")
    base = [reversed_settings(v, cells_per_radius=4) for v in VELOCITIES]
    targets = [true_force(v) for v in VELOCITIES]
    ident = SequentialIdentification(VELOCITIES, targets, base, mat, sigma0_Pa=0.01e6,
                                     initial_slope=1.0, delta=delta, trials_per_step=2)
    assert len(ident.pending_specs()) == 1
    SPECS.clear()
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache"))["mean"]
    assert out.all_converged
    for node, target in zip(out.nodes, targets, strict=True):
        p = face_pressure(1720.0, node.velocity_m_s)
        tol = delta * target / (K_YIELD * AREA)
        assert abs(node.yield_stress_Pa - float(evaluate_yield(TRUE_YIELD, p))) <= tol
    for v in VELOCITIES:
        runs = [s for s in SPECS if s["velocity_m_s"] == v]
        assert runs[0]["force_window_depth_ratio"] is None
        assert all(tuple(r["force_window_depth_ratio"]) == WINDOW for r in runs[1:])
    assert any(len(n.trials) > 2 and len(n.trials) % 2 == 1 for n in out.nodes)
    fresh = SequentialIdentification(VELOCITIES, targets, base, mat, sigma0_Pa=0.01e6,
                                     initial_slope=1.0, delta=delta, trials_per_step=2)
    fresh.pending_specs()
    with pytest.raises(SimulationError, match="not pending"):
        fresh.feed({}, 1)
    with pytest.raises(ConfigError, match="trials_per_step"):
        SequentialIdentification(VELOCITIES, targets, base, mat, sigma0_Pa=0.01e6,
                                 initial_slope=1.0, delta=delta, trials_per_step=3)


def test_sequential_goes_on_past_a_trial_that_broke_the_grid(tmp_path):
    """A windowed trial with no force (its run broke before half its window) is recorded as
    broken, the search keeps short of its slope, and the node is found; the node lists it."""
    delta = 1e-3
    velocities = (100.0, 275.0)
    base = [reversed_settings(v, cells_per_radius=4) for v in velocities]
    p100 = face_pressure(1720.0, 100.0)
    # the first node's root at slope 1.5 (sigma = sigma0 + 1.5 p): above the start, 1.0
    targets = [AREA * (p100 + K_YIELD * (0.01e6 + 1.5 * p100)), true_force(275.0)]

    def worker(spec, run_dir):
        res = fake_worker(spec, run_dir)
        curve = spec["settings"]["material"]["yield_curve"]
        if res["window_force_N"] is not None and curve.get("final_slope", 0.0) > 1.8:
            res.update(window_force_N=None, window_face_pressure_Pa=None,
                       failure="time step collapsed (stand-in)")
        return res

    ident = SequentialIdentification(velocities, targets, base, get_preset("dry_sand"),
                                     sigma0_Pa=0.01e6, initial_slope=1.0, delta=delta)
    ident._current_search().log_sensitivity = 0.3  # the second trial overshoots to 4 x 1.0
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache", worker))
    first = out["mean"].nodes[0]
    assert first.converged and first.broken_slopes and min(first.broken_slopes) > 1.8
    assert first.runs == len(first.trials) + len(first.broken_slopes)
    assert first.to_dict()["broken_trial_slopes"] == list(first.broken_slopes)
    assert first.slope == pytest.approx(1.5, rel=delta)
    assert all(a <= 1.8 for a, _ in first.trials)


def test_a_node_takes_the_best_trial_whose_face_pressure_is_above_the_last_node(tmp_path):
    """The node pressures of the broken line must increase. When the trial that meets the
    target has a mean face pressure not above the previous node's (the face pressure of the
    real runs scatters with the slope), the node is the best trial above it, marked not
    converged and saying why."""
    delta = 1e-3
    velocities = (100.0, 275.0)
    base = [reversed_settings(v, cells_per_radius=4) for v in velocities]
    targets = [true_force(v) for v in velocities]
    p100 = face_pressure(1720.0, 100.0)

    def worker(spec, run_dir):
        res = fake_worker(spec, run_dir)
        s = spec["settings"]
        slope = s["material"]["yield_curve"].get("final_slope", 1.0)
        if s["velocity_m_s"] == 275.0 and slope < 0.95:  # the root is near 0.8: below p100
            key = ("window_face_pressure_Pa" if res["window_face_pressure_Pa"] is not None
                   else "mean_face_pressure_Pa")
            res[key] = 0.9 * p100
        return res

    ident = SequentialIdentification(velocities, targets, base, get_preset("dry_sand"),
                                     sigma0_Pa=0.01e6, initial_slope=1.0, delta=delta)
    out = identify_yield_curves({"mean": ident}, sync_stream(tmp_path / "cache", worker))
    node = out["mean"].nodes[1]
    assert out["mean"].stopped is None
    assert node.pressure_Pa > out["mean"].nodes[0].pressure_Pa
    assert node.slope >= 0.95 and not node.converged
    assert "the best of those above kept" in node.status
    assert any(a < 0.95 and abs(f / targets[1] - 1) < abs(node.relative_error)
               for a, f in node.trials)  # a better trial existed, below the previous node


def test_a_series_with_no_trial_above_the_last_node_stops_there(tmp_path):
    """No trial at a velocity gives a mean face pressure above the previous node's: the
    series ends at the node before (instead of the whole identification failing), the
    corridor goes on alone past the mean's end and stops too, a warning and the summary say
    so, the fitted forms still run at every velocity, and every file is written."""
    data = make_dataset(tmp_path)
    p180 = face_pressure(1720.0, 180.0)

    def worker(spec, run_dir):
        res = fake_worker(spec, run_dir)
        if spec["settings"]["velocity_m_s"] == 335.0:
            res["mean_face_pressure_Pa"] = 0.8 * p180
            if res["window_face_pressure_Pa"] is not None:
                res["window_face_pressure_Pa"] = 0.8 * p180
        return res

    summary = identify_dataset(data, tmp_path / "out", cells_per_radius=4, delta=1e-2,
                               scheduler_address="synchronous", worker=worker)
    for name in ("mean", "lower", "upper"):
        assert [n["velocity_m_s"] for n in summary["nodes"][name]] == [60.0, 180.0]
        assert "335 m/s" in summary["series_stopped"][name]
        assert any(w.startswith(f"{name} series stopped") for w in summary["warnings"])
    forms = summary["fitted_forms"]
    assert all(len(forms[k]["quasistationary_force_N"]) == 3 for k in forms)
    rows = (tmp_path / "out" / "yield_curve.csv").read_text().splitlines()
    assert len([r for r in rows if r and r[0].isdigit()]) == 3  # p = 0 and the two nodes
    assert (tmp_path / "out" / "fig3_yield_curve.png").exists()


def test_slope_search_ends_when_only_slopes_next_to_a_broken_one_are_left():
    """Every force below the target, and the runs from slope 2 on break the grid: the search
    does not creep towards 2 (each trial halving the distance) until max_evaluations; it ends
    once its next trial would come within 1 % of an evaluated slope, the best point kept. A
    search whose root lies below the broken slope still converges (below)."""
    from soilpen.identify.yield_curve import BROKEN_CLEARANCE

    target = 10.0
    # (max_broken raised: three broken trials end a search anyway, this rule is for fewer)
    search = SlopeSearch(target_N=target, alpha_start=1.0, delta=0.02, max_broken=10)
    while not search.finished:
        a = search.propose()
        if a >= 2.0:
            search.feed_broken(a)
        else:
            search.feed(a, 8.0 + 0.2 * a)  # 15-20 % below the target, flat
    assert search.status.startswith("no slope left between the trials and")
    assert len(search.points) + len(search.broken) < search.max_evaluations
    near = max(a for a, _ in search.points)
    assert 2.0 / near < BROKEN_CLEARANCE ** 2  # it went as close as the rule allows
    assert search.best == max(search.points, key=lambda pt: pt[1])
    # the root at 1.9, short of the broken slopes: converged as before
    search = SlopeSearch(target_N=target, alpha_start=1.0, delta=0.001)
    while not search.finished:
        a = search.propose()
        if a >= 2.0:
            search.feed_broken(a)
        else:
            search.feed(a, target * (a / 1.9) ** 2)
    assert search.converged


def test_a_fitted_form_whose_run_broke_has_no_objective(tmp_path):
    """A fitted form's run that gives no force (its grid broke early): that form has no
    objective and a warning says so; the identification's files are all written."""
    data = make_dataset(tmp_path)

    def worker(spec, run_dir):
        res = fake_worker(spec, run_dir)
        curve = spec["settings"]["material"]["yield_curve"]
        if curve["form"] == "saturating" and spec["settings"]["velocity_m_s"] == 335.0:
            res.update(window_force_N=None, quasistationary_force_N=None,
                       failure="time step collapsed (stand-in)")
        return res

    summary = identify_dataset(data, tmp_path / "out", cells_per_radius=4, delta=1e-2,
                               scheduler_address="synchronous", worker=worker)
    assert summary["fitted_forms"]["saturating"]["objective"] is None
    assert summary["fitted_forms"]["linear"]["objective"] is not None
    assert any("saturating" in w and "335" in w for w in summary["warnings"])
    assert (tmp_path / "out" / "fig2_quasistationary_force.png").exists()


def test_guided_start_is_exact_on_a_power_law():
    """The guide's trials on F = c alpha^3: log-log interpolation and extrapolation along the
    local sensitivity both land on the root itself; the extrapolation is capped."""
    f = lambda a: 7.0 * a**3  # noqa: E731
    trials = [(1.0, f(1.0)), (1.6, f(1.6)), (1.3, f(1.3))]
    for root in (1.45, 1.1, 2.0, 0.8):  # inside, inside, beyond the last, below the first
        alpha, s = guided_start(trials, f(root), guide_slope=1.3)
        assert alpha == pytest.approx(root, rel=1e-12)
        assert s == pytest.approx(3.0, rel=1e-12)
    alpha, _ = guided_start(trials, f(100.0), guide_slope=1.3, max_step=4.0)
    assert alpha == pytest.approx(1.6 * 4.0, rel=1e-12)
    # of two brackets (a force not monotone in the slope) the one nearest the guide's slope
    bumpy = [(1.0, 10.0), (1.2, 12.0), (1.4, 11.0), (1.6, 12.5)]
    assert 1.4 < guided_start(bumpy, 11.5, guide_slope=1.6)[0] < 1.6
    assert 1.0 < guided_start(bumpy, 11.5, guide_slope=1.0)[0] < 1.2
    # one trial: its slope, sensitivity unknown; zero slopes are left out of the logs
    assert guided_start([(0.0, 5.0), (1.2, 9.0)], 10.0, guide_slope=1.2) == (1.2, None)


def test_corridor_series_guided_by_the_mean(tmp_path):
    """The corridor's ends, guided by the mean: each node exact to the tolerance (on the
    stand-in, sigma_i = (F*_i / S - p_i) / K whatever the frozen segments), every trial read
    over the mean's window at that velocity, fewer runs than unguided, nothing started before
    the mean has the node, and the same nodes whatever order the runs are handed over in."""
    delta = 1e-3
    mat = get_preset("dry_sand")
    base = [reversed_settings(v, cells_per_radius=4) for v in VELOCITIES]
    mean_t = [true_force(v) for v in VELOCITIES]
    ends = {"lower": [0.97 * t for t in mean_t], "upper": [1.04 * t for t in mean_t]}

    def problems(guided):
        out = {"mean": SequentialIdentification(VELOCITIES, mean_t, base, mat,
                                                sigma0_Pa=0.01e6, initial_slope=1.0,
                                                delta=delta, label="mean")}
        for name, targets in ends.items():
            out[name] = SequentialIdentification(
                VELOCITIES, targets, base, mat, sigma0_Pa=0.01e6, initial_slope=1.0,
                delta=delta, label=name, guide=out["mean"] if guided else None)
        return out

    guided = problems(True)
    assert guided["lower"].waiting and guided["lower"].pending_specs() == []
    SPECS.clear()
    forms_of_mean = []
    after_results = {}
    out = identify_yield_curves(
        guided, sync_stream(tmp_path / "cache"),
        after={"mean": ("fitted forms", lambda ident: forms_of_mean.append(ident) or [
            reversed_spec(base[0], mat, ident.curve())])},
        after_results=after_results)
    assert len(after_results["mean"]) == 1 and forms_of_mean == [out["mean"]]
    for name, targets in ends.items():
        assert out[name].all_converged
        for node, target in zip(out[name].nodes, targets, strict=True):
            p = face_pressure(1720.0, node.velocity_m_s)
            sigma = (target / AREA - p) / K_YIELD
            assert abs(node.yield_stress_Pa - sigma) <= delta * target / (K_YIELD * AREA)
            assert node.window_depth_ratio == WINDOW
    # only the mean's first trial at each velocity (and the one follow-up) chose no window
    unwindowed = [s for s in SPECS if s["force_window_depth_ratio"] is None]
    assert len(unwindowed) == len(VELOCITIES) + 1
    assert all(tuple(s["force_window_depth_ratio"]) == WINDOW for s in SPECS
               if s["force_window_depth_ratio"] is not None)
    guided_runs = sum(n.runs for name in ends for n in out[name].nodes)
    plain = identify_yield_curves(problems(False), sync_stream(tmp_path / "cache2"))
    plain_runs = sum(n.runs for name in ends for n in plain[name].nodes)
    assert guided_runs < plain_runs, (guided_runs, plain_runs)

    def fifo_stream(cache_dir):
        def run(jobs, on_result, label, priority):
            return run_adaptive(jobs, on_result, fake_worker, cache_dir=cache_dir,
                                scheduler_address="synchronous", label=label,
                                priority=lambda tag: 0.0)
        return run

    again = identify_yield_curves(problems(True), fifo_stream(tmp_path / "cache3"))
    for name in guided:
        assert again[name].nodes == out[name].nodes


def test_sequential_rejects_unsorted_velocities():
    with pytest.raises(ConfigError, match="increase"):
        SequentialIdentification([100.0, 50.0], [1.0, 2.0], [{}, {}], get_preset("dry_sand"),
                                 sigma0_Pa=0.0, initial_slope=1.0, delta=0.02)


# --------------------------------------------------------------------------- fits

def test_fits_recover_exact_forms():
    p = np.array([0.0, 20e6, 70e6, 190e6, 330e6, 420e6])
    s_sat = evaluate_yield(TRUE_YIELD, p)
    sat = fit_saturating(p, s_sat, 0.01e6)
    assert sat.mu == pytest.approx(1.14, rel=1e-6)
    assert sat.sigma_max_Pa == pytest.approx(275e6, rel=1e-6)
    lin = fit_linear(p, 0.01e6 + 0.8 * p, 0.01e6)
    assert lin.mu == pytest.approx(0.8, rel=1e-12)
    two = PiecewiseLinearYield(pressure_Pa=(0.0, 190e6), yield_stress_Pa=(0.01e6, 0.01e6 + 1.1
                                                                          * 190e6),
                               final_slope=0.3)
    fit = fit_two_link(p, evaluate_yield(two, p), 0.01e6, n_breaks=2001)
    # the break is found on a grid of n_breaks points between the nodes
    step = (p.max() - p[1]) / 2000
    assert abs(fit.pressure_Pa[1] - 190e6) <= step
    assert fit.final_slope == pytest.approx(0.3, rel=1e-3)
    assert np.max(np.abs(evaluate_yield(fit, p) - evaluate_yield(two, p))) < 1e-3 * 190e6


def test_fits_weigh_each_node_by_its_own_yield_stress():
    """The nodes of an identification span 0.01 to a few hundred MPa; absolute residuals let
    the highest nodes decide the fit and leave the lowest off by tens of per cent (in the m = 20
    identification of the bundled data, the fitted forms' forces at 48 m/s were 23-32 % high).
    Relative residuals (the default) minimise sum ((sigma(p_i) - sigma_i) / sigma_i)^2."""
    p = np.array([10e6, 30e6, 100e6, 200e6, 300e6])
    s = evaluate_yield(TRUE_YIELD, p)  # curved: no line or two-link fits it exactly
    s0 = 0.01e6

    def rel_ss(form):
        return float(np.sum(((evaluate_yield(form, p) - s) / s) ** 2))

    for fit in (fit_linear, fit_two_link, fit_saturating):
        rel, ab = fit(p, s, s0), fit(p, s, s0, relative=False)
        assert rel_ss(rel) <= rel_ss(ab) * (1.0 + 1e-9), fit.__name__
    # the relative linear fit is the minimiser of its functional (a scan around it)
    lin = fit_linear(p, s, s0)
    lin_abs = fit_linear(p, s, s0, relative=False)
    scan = [rel_ss(LinearYield(sigma0_Pa=s0, mu=lin.mu * f)) for f in (0.99, 1.0, 1.01)]
    assert scan[1] < scan[0] and scan[1] < scan[2]
    # and it serves the lowest node, and the worst one, better than the absolute fit (on this
    # strongly curved curve no line is close: 37 % against 48 % at 10 MPa)
    def rel_err(form):
        return np.abs(evaluate_yield(form, p) - s) / s

    assert rel_err(lin)[0] < rel_err(lin_abs)[0]
    assert rel_err(lin).max() < rel_err(lin_abs).max()
    # exact data are fitted exactly either way (test_fits_recover_exact_forms)
    assert fit_linear(p, s0 + 0.8 * p, s0, relative=False).mu == pytest.approx(0.8, rel=1e-12)
    # a node of zero strength (sigma0 = 0 and a zero slope) and an all-zero curve stay finite
    zero_first = np.concatenate([[0.0], s[1:]])
    assert all(np.isfinite(evaluate_yield(f(p, zero_first, 0.0), p)).all()
               for f in (fit_linear, fit_two_link, fit_saturating))
    assert fit_linear(p, np.zeros_like(p), 0.0).mu == 0.0


def test_objective_is_the_papers_functional():
    assert objective([11.0, 18.0], [10.0, 20.0]) == pytest.approx(0.1 + 0.1)
    with pytest.raises(ConfigError):
        objective([1.0], [1.0, 2.0])


# --------------------------------------------------------------------------- adiabat

def test_adiabat_1d_estimate_is_exact_on_1d_data():
    v = np.array(VELOCITIES)
    f = peak_force_1d_estimate(1720.0, 455.0, 2.3, v, AREA)
    fit = estimate_adiabat_1d(v, f, density_kg_m3=1720.0, area_m2=AREA)
    assert fit.intercept_m_s == pytest.approx(455.0, rel=1e-9)
    assert fit.slope == pytest.approx(2.3, rel=1e-9)


def test_adiabat_uniaxial_estimate_is_exact_on_uniaxial_data():
    sand = get_preset("dry_sand")
    v = np.array(VELOCITIES)
    f = uniaxial_peak_force_N(sand, 455.0, 2.3, v, AREA)
    # the deviator: the plane shock's force is above the 1D formula's, most at low speed
    ratio = f / peak_force_1d_estimate(1720.0, 455.0, 2.3, v, AREA)
    assert np.all(ratio > 1.02) and ratio[0] > 1.2 and np.all(np.diff(ratio) < 0)
    fit = estimate_adiabat_uniaxial(v, f, material=sand, area_m2=AREA)
    assert fit.method == "uniaxial_estimate"
    assert fit.intercept_m_s == pytest.approx(455.0, rel=1e-6)
    assert fit.slope == pytest.approx(2.3, rel=1e-6)


def test_uniaxial_peak_force_is_the_1d_formula_without_strength_on_the_adiabat():
    """No yield curve and an end state on the adiabat (p >= p2): the plane shock is
    D = A + b u exactly, so both forces agree (an independent check of the uniaxial one)."""
    sand = get_preset("dry_sand_hydrodynamic")
    v = np.array([300.0, 335.0, 450.0])  # end pressures above p2 = 150 MPa
    np.testing.assert_allclose(uniaxial_peak_force_N(sand, 455.0, 2.3, v, AREA),
                               peak_force_1d_estimate(1720.0, 455.0, 2.3, v, AREA), rtol=1e-8)


@pytest.mark.parametrize("velocity", [48.0, 335.0])
def test_the_short_run_holds_the_first_contact_peak(velocity):
    """A real short run of the adiabat (m = 4, flat head): the peak comes in the first half of
    peak_run_depth_ratio(4), and a run twice as long finds no higher one."""
    from soilpen.scenarios.reversed import ReversedSettings, run_reversed

    depth = peak_run_depth_ratio(4)
    assert depth == 0.25 and peak_run_depth_ratio(20) == 0.1
    runs = {}
    for ratio in (depth, 2 * depth):
        base = reversed_settings(velocity, cells_per_radius=4, container_diameter_ratio=5.0,
                                 final_depth_ratio=ratio, grading=1.05)
        spec = reversed_spec(base, get_preset("dry_sand"))
        runs[ratio] = run_reversed(ReversedSettings.model_validate(spec["settings"]))
    short = runs[depth]
    assert short["time_of_peak_s"] * velocity / D <= 0.5 * depth
    # (the two runs' steps differ in the last digits: each ends on its own final time)
    assert runs[2 * depth]["peak_force_N"] == pytest.approx(short["peak_force_N"], rel=1e-9)


def test_adiabat_refinement_removes_a_constant_grid_factor(tmp_path):
    """The stand-in's peak is 1.3 x the plane shock's: the uniaxial estimate is off, one
    correction must give the true A, b, and its check batch a zero misfit."""
    v = np.array(VELOCITIES)
    sand = get_preset("dry_sand")
    f = PEAK_FACTOR * uniaxial_peak_force_N(sand, 455.0, 2.3, v, AREA)
    base = [reversed_settings(x, cells_per_radius=4, final_depth_ratio=0.3) for x in v]
    fit = refine_adiabat(v, f, material=sand, base_settings=base,
                         run=sync_run(tmp_path / "c"), iterations=1)
    start = estimate_adiabat_uniaxial(v, f, material=sand, area_m2=AREA)
    assert fit.iterations[0]["intercept_m_s"] == pytest.approx(start.intercept_m_s, rel=1e-6)
    assert abs(start.intercept_m_s / 455.0 - 1.0) > 0.1  # the start is off ...
    assert fit.iterations[0]["correction_factor"] == pytest.approx([PEAK_FACTOR] * v.size,
                                                                   rel=0.05)
    assert fit.intercept_m_s == pytest.approx(455.0, rel=1e-6)  # ... one correction is not
    assert fit.slope == pytest.approx(2.3, rel=1e-6)
    assert fit.iterations[-1]["objective"] < 1e-6


# --------------------------------------------------------------------------- pipeline, cache

def test_identify_dataset_writes_results_and_cache_skips_finished_runs(tmp_path):
    data = make_dataset(tmp_path)
    out = tmp_path / "out"
    summary = identify_dataset(data, out, cells_per_radius=4, delta=1e-2,
                               scheduler_address="synchronous", worker=fake_worker)
    first_calls = len(CALLS)
    assert first_calls == summary["runs_distinct"] > 0
    # the CSV keeps 6 significant digits of each force: A, b are exact to about 1e-5
    assert summary["adiabat"]["intercept_m_s"] == pytest.approx(455.0, rel=2e-5)
    assert summary["adiabat"]["slope"] == pytest.approx(2.3, rel=2e-5)
    # the refinement's start, reported: the uniaxial estimate of the peaks with the runs' yield
    adiabat = summary["adiabat"]
    start = estimate_adiabat_uniaxial(
        adiabat["velocity_m_s"], adiabat["peak_force_mean_N"], area_m2=AREA,
        material=get_preset("dry_sand").with_yield(LinearYield(sigma0_Pa=0.01e6, mu=1.0)))
    assert adiabat["uniaxial_estimate"]["intercept_m_s"] == pytest.approx(start.intercept_m_s,
                                                                          rel=1e-6)
    assert abs(start.intercept_m_s / 455.0 - 1.0) > 0.1  # PEAK_FACTOR: the refinement mattered
    nodes = summary["nodes"]["mean"]
    for node in nodes:
        p = node["pressure_Pa"]
        tol = 1e-2 * node["target_force_N"] / (K_YIELD * AREA)
        assert abs(node["yield_stress_Pa"] - float(evaluate_yield(TRUE_YIELD, p))) <= tol
    # the lower end of the intervals gives a lower curve, the upper one a higher curve
    for lo, mid, hi in zip(summary["nodes"]["lower"], nodes, summary["nodes"]["upper"],
                           strict=True):
        assert lo["yield_stress_Pa"] < mid["yield_stress_Pa"] < hi["yield_stress_Pa"]
    sat = summary["fitted_forms"]["saturating"]["parameters"]
    assert sat["mu"] == pytest.approx(1.14, rel=2e-2)
    assert sat["sigma_max_Pa"] == pytest.approx(275e6, rel=5e-2)
    assert (summary["fitted_forms"]["saturating"]["objective"]
            < summary["fitted_forms"]["linear"]["objective"])
    for name in ("yield_curve.csv", "fig2_quasistationary_force.png", "fig3_yield_curve.png",
                 "summary.json"):
        assert (out / name).is_file()
    lines = [ln for ln in (out / "yield_curve.csv").read_text().splitlines()
             if not ln.startswith("#")]
    assert lines[0] == "pressure_Pa,yield_stress_Pa,yield_stress_lower_Pa,yield_stress_upper_Pa"
    assert len(lines) == 1 + 1 + len(PIPELINE_VELOCITIES)
    stored = json.loads((out / "summary.json").read_text())["results"]
    assert stored["runs_distinct"] == summary["runs_distinct"]
    assert len(plot_identification(out)) == 2
    # the fitted forms' runs are read over the mean series' windows and end there
    for node in nodes:
        assert node["window_depth_ratio"] == list(WINDOW)
    fitted_runs = [r for r in stored["runs"] if r["stage"] == "fitted forms"]
    assert len(fitted_runs) == 3 * len(PIPELINE_VELOCITIES)
    last = SPECS[-len(fitted_runs):]
    assert all(tuple(s["force_window_depth_ratio"]) == WINDOW for s in last)
    assert all(s["final_depth_ratio"] == WINDOW[1] for s in last)

    # rerun: every run comes from the cache, the same answer
    CALLS.clear()
    again = identify_dataset(data, out, cells_per_radius=4, delta=1e-2,
                             scheduler_address="synchronous", worker=fake_worker)
    assert CALLS == []
    assert again["nodes"] == summary["nodes"]


def test_grading_override_reaches_every_run(tmp_path):
    """settings_overrides={"grading": g}: the quasistationary runs and the short runs of the
    adiabat all run on the graded grid (ReversedSettings.grading)."""
    data = make_dataset(tmp_path)
    SPECS.clear()
    identify_dataset(data, tmp_path / "out", cells_per_radius=4, delta=1e-2,
                     scheduler_address="synchronous", worker=fake_worker,
                     settings_overrides={"grading": 1.1})
    assert SPECS
    assert {s["grading"] for s in SPECS} == {1.1}
    # the adiabat's short runs too
    assert {s["final_depth_ratio"] for s in SPECS} >= {PEAK_DEPTH_RATIO}
    # the quasistationary runs at the identification's Courant number, the adiabat's at 0.4
    adiabat = [s for s in SPECS if s["final_depth_ratio"] == PEAK_DEPTH_RATIO]
    assert adiabat and {s["cfl"] for s in adiabat} == {0.4}
    quasistationary = [s for s in SPECS if s["final_depth_ratio"] != PEAK_DEPTH_RATIO]
    assert {s["cfl"] for s in quasistationary} == {IDENTIFICATION_CFL}


def test_the_cycles_reach_their_runs(tmp_path):
    """By default every quasistationary run on the one-step cycle
    (IDENTIFICATION_TIME_INTEGRATION), at the identification's Courant number, and the
    adiabat's short runs on the midpoint cycle at 0.4 (their peaks depend on the cycle), the
    key left out of their specs (the digests of earlier short runs hold);
    peak_time_integration="hancock" moves those too; time_integration="midpoint" puts every
    run on the midpoint cycle, the key left out of every spec."""
    assert IDENTIFICATION_TIME_INTEGRATION == "hancock"
    data = make_dataset(tmp_path)

    def specs(out, **kwargs):
        SPECS.clear()
        identify_dataset(data, tmp_path / out, cells_per_radius=4, delta=1e-2,
                         scheduler_address="synchronous", worker=fake_worker, **kwargs)
        short = [s for s in SPECS if s["final_depth_ratio"] == PEAK_DEPTH_RATIO]
        long = [s for s in SPECS if s["final_depth_ratio"] != PEAK_DEPTH_RATIO]
        assert short and long
        return short, long

    short, long = specs("default")
    assert {s.get("time_integration") for s in long} == {"hancock"}
    assert not any("time_integration" in s for s in short)
    assert {s["cfl"] for s in short} == {0.4}
    assert {s["cfl"] for s in long} == {IDENTIFICATION_CFL}
    short, long = specs("peaks", peak_time_integration="hancock")
    assert {s.get("time_integration") for s in short + long} == {"hancock"}
    short, long = specs("plain", time_integration="midpoint")
    assert not any("time_integration" in s for s in short + long)
    for name in ("time_integration", "peak_time_integration"):
        with pytest.raises(ConfigError, match=name):
            identify_dataset(data, tmp_path / "bad", cells_per_radius=4,
                             scheduler_address="synchronous", worker=fake_worker,
                             **{name: "euler"})
        assert not (tmp_path / "bad").exists()  # refused before the folder is made


def test_identify_dataset_resumes_after_interruption(tmp_path):
    data = make_dataset(tmp_path)
    kwargs = {"cells_per_radius": 4, "delta": 1e-2, "scheduler_address": "synchronous",
              "figures": False}
    full = identify_dataset(data, tmp_path / "ref", worker=fake_worker, **kwargs)
    total = len(CALLS)
    CALLS.clear()
    out = tmp_path / "out"
    limit = total // 2
    with pytest.raises(KeyboardInterrupt):
        identify_dataset(data, out, worker=interrupting_worker(limit), **kwargs)
    assert len(CALLS) == limit
    assert not (out / "summary.json").exists()  # nothing looks finished
    CALLS.clear()
    resumed = identify_dataset(data, out, worker=fake_worker, **kwargs)
    assert len(CALLS) == total - limit  # only the unfinished runs ran
    assert resumed["nodes"] == full["nodes"]


# --------------------------------------------------------------------------- synthetic, CLI

def test_synthetic_scatter_is_seeded_and_stated(tmp_path):
    truth = [{"velocity_m_s": 100.0, "settings": {"diameter_m": D},
              "results": {"peak_force_N": 2e5, "quasistationary_force_N": 3e4,
                          "plateau_found": True}}]
    a = make_synthetic_dataset(truth, shots=200, scatter=0.05, seed=3)
    b = make_synthetic_dataset(truth, shots=200, scatter=0.05, seed=3)
    assert a == b
    rel = np.array([r["quasistationary_force_N"] for r in a]) / 3e4 - 1.0
    # 200 draws: the sample std is within ~5 standard errors of 0.05
    assert abs(rel.std(ddof=1) - 0.05) < 5 * 0.05 / math.sqrt(2 * 199)
    path = tmp_path / "s.csv"
    write_dataset(path, a, truth=truth, material=get_preset("dry_sand"), cells_per_radius=4,
                  scatter=0.05, seed=3, command="test")
    from soilpen.experiments.data import load_dataset

    ds = load_dataset(path)
    assert ds.metadata.synthetic is True
    assert ds.metadata.generating_model["cells_per_radius"] == 4
    assert len(ds.shots) == 200


@pytest.mark.slow
def test_synthetic_generator_runs_on_a_graded_grid(tmp_path):
    """``--grading`` reaches the runs and is stated in the metadata (to be identified with
    the same grading)."""
    from soilpen.identify.synthetic import main

    out = tmp_path / "d.csv"
    assert main(["--out", str(out), "--cells-per-radius", "4", "--velocities", "300",
                 "--shots", "2", "--grading", "1.1", "--scheduler", "synchronous"]) == 0
    meta = tomllib.loads(out.with_suffix(".meta.toml").read_text(encoding="utf-8"))
    assert "--grading 1.1" in meta["generating_model"]["command"]
    runs = [v for k, v in meta["generating_model"].items() if k.startswith("run_")]
    assert len(runs) == 1 and runs[0]["grading"] == 1.1
    assert load_dataset(out).metadata.synthetic is True


@pytest.mark.slow
def test_synthetic_generator_reads_each_force_as_the_identification(tmp_path):
    """``--cfl``, ``--time-integration`` and ``--peaks short`` make the data as ``soilpen
    identify`` reads them: the quasistationary force from a run with those numerics, the peak
    from the short run of the adiabat (pipeline.peak_run_settings: 5 d container, H/d max(0.1,
    1/m), midpoint cycle), both stated in the metadata; without scatter the shots are those
    runs' numbers."""
    from soilpen.identify.pipeline import peak_run_depth_ratio, peak_run_settings
    from soilpen.identify.synthetic import main

    out = tmp_path / "d.csv"
    assert main(["--out", str(out), "--cells-per-radius", "4", "--velocities", "300",
                 "--shots", "1", "--scatter", "0", "--cfl", "0.6", "--time-integration",
                 "hancock", "--peaks", "short", "--scheduler", "synchronous"]) == 0
    meta = tomllib.loads(out.with_suffix(".meta.toml").read_text(encoding="utf-8"))
    model = meta["generating_model"]
    assert model["command"].endswith("--cfl 0.6 --time-integration hancock --peaks short "
                                     "--peak-time-integration midpoint")
    run = model["run_300_m_s"]
    assert run["cfl"] == 0.6 and run["time_integration"] == "hancock"
    peak_run = run["peak_run"]
    expected = peak_run_settings(300.0, cells_per_radius=4)
    assert {k: peak_run[k] for k in expected} == expected
    assert "time_integration" not in peak_run  # the midpoint cycle, the scenario's default
    assert peak_run["final_depth_ratio"] == peak_run_depth_ratio(4) == 0.25
    # the peak is the short run's, not the record's of the one-step run
    assert run["peak_force_N"] != peak_run["record_peak_force_N"]
    shot = load_dataset(out).shots[0]
    assert shot.peak_force_N == pytest.approx(run["peak_force_N"], rel=1e-5)
    assert shot.quasistationary_force_N == pytest.approx(run["quasistationary_force_N"],
                                                         rel=1e-5)


def test_bundled_demo_dataset_is_marked_synthetic():
    from importlib.resources import files

    from soilpen.experiments.data import load_dataset

    path = files("soilpen") / "data" / "demo_reversed_flat.csv"
    ds = load_dataset(str(path))
    assert ds.metadata.synthetic is True
    assert ds.metadata.generating_model["relative_scatter"] == 0.05
    groups = ds.groups()
    assert [g.velocity_m_s for g in groups] == list(VELOCITIES)
    assert all(g.quasistationary.n == 5 for g in groups)


runner = CliRunner()


def test_cli_identify_reports_csv_errors_as_one_line(tmp_path):
    data = make_dataset(tmp_path)
    text = data.read_text().splitlines()
    text[3] = text[3].replace("flat", "square")
    data.write_text("\n".join(text) + "\n")
    result = runner.invoke(cli.app, ["identify", str(data), "--out", str(tmp_path / "o"),
                                     "--scheduler", "synchronous"])
    assert result.exit_code == cli.EXIT_ERROR
    err = result.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")
    assert "line 4" in err[0] and "head" in err[0]
    assert not (tmp_path / "o" / "summary.json").exists()


def test_cli_identify_passes_options(tmp_path, monkeypatch):
    seen = {}

    def fake_identify(data, out, **kwargs):
        seen.update(kwargs, data=data, out=out)
        return {"adiabat": {"intercept_m_s": 455.0, "slope": 2.3}, "runs_distinct": 3,
                "fitted_forms": {"linear": {"objective": 0.1,
                                            "parameters": LinearYield(mu=1.0).model_dump()}},
                "warnings": ["something to know"]}

    real_api = cli._api
    fakes = {"identify_dataset": fake_identify, "load_dataset": lambda path: None}
    monkeypatch.setattr(cli, "_api", lambda module, name: fakes.get(name)
                        or real_api(module, name))
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--cells-per-radius", "6", "--delta", "0.01",
                                     "--scheduler", "tcp://host:8786"])
    assert result.exit_code == 0, result.output
    assert seen["cells_per_radius"] == 6 and seen["delta"] == 0.01
    assert seen["scheduler_address"] == "tcp://host:8786"
    assert seen["settings_overrides"] is None
    assert "455" in result.stdout and "linear.mu" in result.stdout
    assert "warning: something to know" in result.stderr
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--grading", "1.05"])
    assert result.exit_code == 0, result.output
    assert seen["settings_overrides"] == {"grading": 1.05}
    assert "cfl" not in seen  # the pipeline's default (IDENTIFICATION_CFL)
    assert seen["mean_trials_per_step"] == 1
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--mean-trials-per-step", "2"])
    assert result.exit_code == 0 and seen["mean_trials_per_step"] == 2
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--grading", "2"])
    assert result.exit_code == 2 and "grading" in result.output
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--cfl", "0.5"])
    assert result.exit_code == 0, result.output
    assert seen["cfl"] == 0.5
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--cfl", "1.5"])
    assert result.exit_code == 2 and "cfl" in result.output
    assert "time_integration" not in seen and "peak_time_integration" not in seen
    result = runner.invoke(cli.app, ["identify", "d.csv", "--out", str(tmp_path / "o"),
                                     "--time-integration", "hancock",
                                     "--peak-time-integration", "hancock"])
    assert result.exit_code == 0, result.output
    assert seen["time_integration"] == seen["peak_time_integration"] == "hancock"
