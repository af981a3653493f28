"""Penetration by inertia (scenarios/inertia.py, the finite-mass RigidHeadContact): energy
balance, the quasistationary deceleration of a massive body, the S/m scaling of the
non-stationary stage (paper, section 2, Fig. 8), stop reasons and bad input.

Coarse grids (4 cells per radius, d = 20 mm, hemisphere, dry sand); every comparison is made
on the same grid, so that the grid error (large at m = 4) is common to both sides.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from soilpen.config import validate_model
from soilpen.errors import ConfigError, MeshFailureError, RunInterruptedError
from soilpen.io.results import read_history, read_summary
from soilpen.scenarios import get_scenario
from soilpen.scenarios.inertia import InertiaSettings, nonstationary_stage, run_inertia
from soilpen.scenarios.reversed import ReversedSettings, run_reversed

D = 0.02
V0 = 250.0
# the half-space of the inertia runs and the container of the reversed runs: the same grid
GRID = {"cells_per_radius": 4, "threads": 1}
HALF_SPACE = {"domain_radius_ratio": 3.0, "domain_depth_ratio": 4.2, "final_depth_ratio": 1.2}
CONTAINER = {"container_diameter_m": 6.0 * D, "container_length_m": 4.2 * D,
             "final_depth_ratio": 1.2}
# the late window where inertia and constant-velocity forces are compared, H/d
WINDOW = (1.0, 1.2)


def inertia(mass_kg: float, out=None, **extra):
    options = {"head": "hemisphere", "diameter_m": D, "velocity_m_s": V0, "mass_kg": mass_kg,
               **GRID, **HALF_SPACE, **extra}
    return run_inertia(InertiaSettings(**options), out)


def constant_velocity(velocity_m_s: float, out):
    return run_reversed(ReversedSettings(head="hemisphere", diameter_m=D,
                                         velocity_m_s=velocity_m_s, **GRID, **CONTAINER), out)


def window_mean(folder, key: str, window=WINDOW) -> float:
    ds = read_history(folder / "history.nc")
    h = ds["depth_m"].values / D
    sel = (h >= window[0]) & (h <= window[1])
    assert np.count_nonzero(sel) >= 20
    return float(np.mean(ds[key].values[sel]))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two massive bodies (0.15 and 0.3 kg) and constant-velocity runs on the same grid."""
    base = tmp_path_factory.mktemp("inertia")
    out = {}
    for m in (0.15, 0.3):
        out[m] = base / f"m{m}"
        inertia(m, out[m])
    # the constant velocity the 0.15 kg body has in the comparison window
    v_mid = float(np.interp(0.5 * sum(WINDOW) * D,
                            read_history(out[0.15] / "history.nc")["depth_m"].values,
                            read_history(out[0.15] / "history.nc")["velocity_m_s"].values))
    out["v_mid"] = v_mid
    for v in (200.0, V0, v_mid):
        out[v] = base / f"rev{v:.3f}"
        constant_velocity(v, out[v])
    return out


@pytest.mark.parametrize("time_integration", ["midpoint", "hancock"])
def test_energy_balance_frictionless(time_integration):
    """Body kinetic energy lost = work on the soil (= soil kinetic + internal energy), with
    the midpoint cycle and with the one-step cycle (the body at V^n - (dt/2) F^{n-1/2} / m
    during its one solve)."""
    r = inertia(0.1, friction=0.0, final_depth_ratio=0.5, time_integration=time_integration)
    assert r["stopped_reason"] == "max_depth"
    ke0 = r["initial_kinetic_energy_J"]
    lost = ke0 - r["body_kinetic_energy_J"]
    assert lost > 0.05 * ke0  # the body did slow down: the balance is not 0 = 0
    assert abs(lost - r["soil_work_J"]) / ke0 < 1e-3
    # the head's work along the body's path is the kinetic energy lost, to second order in dt
    assert abs(r["body_work_error_relative"]) < 1e-5
    assert r["energy_balance_relative"] == pytest.approx((lost - r["soil_work_J"]) / ke0)


def test_one_step_body_slows_down_as_the_midpoint_body(tmp_path):
    """The one-step cycle's body of finite mass against the midpoint cycle's on the same grid:
    the velocity and force histories agree (the cycles differ by their time steps and
    round-off, not by their physics), and V^{n+1} = V^n - dt F^{n+1/2} / m holds for the
    recorded force of every cycle as with the midpoint cycle."""
    m = 0.15
    paths = {}
    for cycle in ("midpoint", "hancock"):
        paths[cycle] = tmp_path / cycle
        inertia(m, paths[cycle], time_integration=cycle)
    one, mid = (read_history(paths[k] / "history.nc") for k in ("hancock", "midpoint"))
    assert read_summary(paths["hancock"])["inputs"]["settings"]["time_integration"] == "hancock"
    v, f, t = one["velocity_m_s"].values, one["force_N"].values, one["time_s"].values
    assert v[-1] == pytest.approx(V0 - np.sum(np.diff(t) * f[1:]) / m, rel=1e-9)
    assert V0 - v[-1] > 0.1 * V0  # the body did slow down
    # the entry transients differ (the one-step cycle's entry peaks are not the midpoint
    # cycle's: docs/solver.md; here 4-8 % apart up to H/d 0.4 on m = 4); after it the forces
    # agree to 2 % (m = 4, 2026-12-21), the velocities, which integrate them, to 0.2 %
    depth = np.linspace(0.2, 1.2, 11) * D
    for key, start, rel in (("velocity_m_s", 0.2, 0.005), ("force_N", 0.5, 0.03)):
        sel = depth >= start * D
        a = np.interp(depth[sel], one["depth_m"].values, one[key].values)
        b = np.interp(depth[sel], mid["depth_m"].values, mid[key].values)
        np.testing.assert_allclose(a, b, rtol=rel, err_msg=key)
    assert window_mean(paths["hancock"], "force_N") == pytest.approx(
        window_mean(paths["midpoint"], "force_N"), rel=0.02)


def test_friction_dissipates_at_the_interface():
    r = inertia(0.1, friction=0.3, final_depth_ratio=0.5)
    ke0 = r["initial_kinetic_energy_J"]
    assert abs(r["body_work_error_relative"]) < 1e-5
    # sliding friction heats the interface: the soil receives less than the body lost
    assert r["interface_dissipation_J"] > 1e-3 * ke0
    assert r["soil_work_J"] + r["interface_dissipation_J"] == pytest.approx(r["head_work_J"])


def test_history_and_summary_files(runs):
    folder = runs[0.15]
    summary = read_summary(folder)
    res = summary["results"]
    assert summary["inputs"]["scenario"] == "inertia"
    assert res["stopped_reason"] == "max_depth"
    assert res["depth_m"] >= 1.2 * D
    ds = read_history(folder / "history.nc")
    for key in ("depth_m", "velocity_m_s", "force_N", "normal_force_N", "friction_force_N",
                "energy_balance_J", "body_kinetic_J", "soil_work_J", "stable_time_step_s",
                "limiting_cell_i", "limiting_cell_j"):
        assert key in ds
    steps = ds["stable_time_step_s"].values
    assert res["time_step_ratio_final"] == pytest.approx(steps[-1] / steps[0], rel=1e-12)
    assert (res["limiting_cell_final"]["i"], res["limiting_cell_final"]["j"]) == (
        ds["limiting_cell_i"].values[-1], ds["limiting_cell_j"].values[-1])
    v = ds["velocity_m_s"].values
    f = ds["force_N"].values
    t = ds["time_s"].values
    m = 0.15
    # V^{n+1} = V^n - dt F^{n+1/2} / m: the recorded force of a cycle is its midpoint
    # force F^{n+1/2} (stored at the end of the cycle), so the sum is exact
    assert v[-1] == pytest.approx(V0 - np.sum(np.diff(t) * f[1:]) / m, rel=1e-9)
    assert res["final_velocity_m_s"] == pytest.approx(v[-1])
    assert res["peak_force_N"] == pytest.approx(np.max(f))


def test_massive_body_follows_the_constant_velocity_force(runs):
    """After the transient, the force on a body slowing down by inertia is that of a
    constant-velocity (reversed) run at its instantaneous velocity, on the same grid."""
    f_inertia = window_mean(runs[0.15], "force_N")
    v_inertia = window_mean(runs[0.15], "velocity_m_s")
    v_mid = runs["v_mid"]
    assert v_inertia == pytest.approx(v_mid, rel=0.02)
    assert V0 - v_mid > 0.1 * V0  # the body has slowed down a lot: the test can discriminate
    f_same_v = window_mean(runs[v_mid], "force_N")
    f_impact_v = window_mean(runs[V0], "force_N")
    assert f_inertia == pytest.approx(f_same_v, rel=0.05)
    # and not that of the impact velocity: the difference is several times the tolerance
    assert abs(f_inertia / f_impact_v - 1.0) > 0.15


def test_rezoned_body_of_huge_mass_has_the_rezoned_constant_velocity_force(tmp_path):
    """With rezoning (ALE) in both runs, a body too heavy to slow down feels the force of the
    reversed run at its velocity: the rezone and remap do not interact with the body's
    midpoint update (Lagrangian: 0.04 % apart at m = 8; rezoned: 0.35 %)."""
    ale = {"rezone_every": 5}
    body = tmp_path / "body"
    r = inertia(1e6, body, **ale)
    assert r["rezones"] > 0.1 * r["cycles"]
    assert r["final_velocity_m_s"] == pytest.approx(V0, rel=1e-3)
    rev = tmp_path / "rev"
    run_reversed(ReversedSettings(head="hemisphere", diameter_m=D, velocity_m_s=V0, **GRID,
                                  **CONTAINER, **ale), rev)
    assert window_mean(body, "force_N") == pytest.approx(window_mean(rev, "force_N"), rel=0.01)


@pytest.mark.xfail(strict=True, reason="with rezoning the force histories dip by 15-25 % near "
                   "H/d 1.0-1.1 at m = 4-8 (the Lagrangian ones do not), so the decelerating "
                   "body's window mean falls 5-11 % below the reversed force at its velocity "
                   "(Lagrangian: 3 %); docs/solver.md, 'Rezoning (ALE)'")
def test_rezoned_massive_body_follows_the_rezoned_constant_velocity_force(tmp_path):
    """The Lagrangian test above, with rezoning (ALE) in both runs."""
    ale = {"rezone_every": 5}
    out = tmp_path / "body"
    inertia(0.15, out, **ale)
    ds = read_history(out / "history.nc")
    v_mid = float(np.interp(0.5 * sum(WINDOW) * D, ds["depth_m"].values,
                            ds["velocity_m_s"].values))
    rev = tmp_path / "rev"
    run_reversed(ReversedSettings(head="hemisphere", diameter_m=D, velocity_m_s=v_mid, **GRID,
                                  **CONTAINER, **ale), rev)
    assert window_mean(out, "force_N") == pytest.approx(window_mean(rev, "force_N"), rel=0.05)


def test_nonstationary_stage_scales_as_S_over_m(runs):
    """The velocity lost in the non-stationary stage (its length on the abscissa of Fig. 8)
    is inversely proportional to the mass (S fixed): doubling m halves it."""
    # quasistationary curve F_qs(V): constant-velocity forces over the late window
    vr = np.array([200.0, V0])
    fr = np.array([window_mean(runs[200.0], "force_N"), window_mean(runs[V0], "force_N")])
    loss = {}
    for m in (0.15, 0.3):
        ds = read_history(runs[m] / "history.nc")
        ns = nonstationary_stage(ds["time_s"].values, ds["force_N"].values,
                                 ds["velocity_m_s"].values, ds["depth_m"].values, vr, fr,
                                 tolerance=0.05)
        assert ns.found, ns.reason
        assert 0.0 < ns.end_depth_m < 1.2 * D
        loss[m] = ns.velocity_loss_m_s
    assert loss[0.15] / loss[0.3] == pytest.approx(2.0, rel=0.2)


def test_nonstationary_stage_rule():
    """The rule on a synthetic history: peak, then decay onto a known F_qs(V) = 2 V."""
    t = np.linspace(0.0, 1.0, 101)
    v = 100.0 - 10.0 * t
    f_qs = 2.0 * v
    f = f_qs * (1.0 + 0.5 * np.exp(-10.0 * t))
    f[0] = 0.0
    ns = nonstationary_stage(t, f, v, 50.0 * t, [50.0, 150.0], [100.0, 300.0], tolerance=0.05)
    # 0.5 exp(-10 t) <= 0.05  <=>  t >= ln(10) / 10
    t_end = math.log(10.0) / 10.0
    assert ns.found
    assert t_end <= ns.end_time_s < t_end + 0.01 + 1e-12
    assert ns.velocity_loss_m_s == pytest.approx(10.0 * ns.end_time_s)
    with pytest.raises(ConfigError):
        nonstationary_stage(t, f, v, t, [50.0], [100.0])


@pytest.mark.parametrize(("field", "value"), [("mass_kg", 0.0), ("mass_kg", -1.0),
                                              ("velocity_m_s", 0.0), ("velocity_m_s", -5.0)])
def test_bad_input_names_the_field(field, value):
    data = {"mass_kg": 0.1, "velocity_m_s": 250.0, field: value}
    with pytest.raises(ConfigError, match=field):
        validate_model(InertiaSettings, data, source="test")


def test_bad_domain_and_reference_curve():
    with pytest.raises(ConfigError, match="domain_depth_ratio"):
        validate_model(InertiaSettings, {"mass_kg": 0.1, "velocity_m_s": 250.0,
                                         "final_depth_ratio": 3.0, "domain_depth_ratio": 3.2},
                       source="test")
    with pytest.raises(ConfigError, match="quasistationary"):
        validate_model(InertiaSettings, {"mass_kg": 0.1, "velocity_m_s": 250.0,
                                         "quasistationary_velocity_m_s": [100.0, 50.0],
                                         "quasistationary_force_N": [1.0, 2.0]}, source="test")


def test_registered_and_cli_rejects_bad_mass(tmp_path):
    settings_cls, run = get_scenario("inertia")
    assert settings_cls is InertiaSettings and run is run_inertia
    from soilpen.cli import app

    result = CliRunner().invoke(app, ["penetrate", "--velocity", "250", "--mass", "-1",
                                      "--out", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "mass_kg" in result.output
    assert not (tmp_path / "x").exists()


def test_cli_penetrate_writes_results(tmp_path):
    from soilpen.cli import app

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["penetrate", "--head", "hemisphere", "--velocity", "250",
                                      "--mass", "0.1", "--diameter", "0.02",
                                      "--cells-per-radius", "2", "--final-depth", "0.2",
                                      "--domain-radius", "1.5", "--out", str(out)])
    assert result.exit_code == 0, result.output
    res = json.loads((out / "summary.json").read_text())["results"]
    assert res["stopped_reason"] == "max_depth"
    assert res["depth_ratio"] >= 0.2
    # --grading and --time-integration reach the settings (inputs.json), the grading the grid
    # (fewer cells)
    graded = tmp_path / "graded"
    result = CliRunner().invoke(app, ["penetrate", "--head", "hemisphere", "--velocity", "250",
                                      "--mass", "0.1", "--diameter", "0.02",
                                      "--cells-per-radius", "2", "--final-depth", "0.2",
                                      "--domain-radius", "4", "--grading", "1.2",
                                      "--time-integration", "hancock", "--out", str(graded)])
    assert result.exit_code == 0, result.output
    settings = json.loads((graded / "inputs.json").read_text())["inputs"]["settings"]
    assert settings["grading"] == 1.2 and settings["time_integration"] == "hancock"
    uniform_cells = (4 * 0.02 / 0.005) * ((0.2 + 3.0) * 0.02 / 0.005)
    assert json.loads((graded / "summary.json").read_text())["results"]["cells"] < uniform_cells


def test_body_stops(tmp_path):
    """A light body stops: V <= 5 % of V0, short of the final depth."""
    r = inertia(0.01, final_depth_ratio=3.0, domain_depth_ratio=4.2, cells_per_radius=3)
    assert r["stopped_reason"] == "stopped"
    assert r["final_velocity_m_s"] <= 0.05 * V0
    assert r["depth_ratio"] < 3.0


def test_time_step_collapse_stops_with_partial_results(tmp_path):
    # a floor just below the initial CFL step: the first compression of the grid trips it
    r = inertia(0.1, tmp_path / "c", min_dt_ratio=0.9, cells_per_radius=2)
    assert r["stopped_reason"] == "time_step_collapse"
    assert r["time_step_collapse"]["dt_s"] < r["time_step_collapse"]["dt_floor_s"]
    assert (tmp_path / "c" / "summary.json").is_file()
    assert (tmp_path / "c" / "last_good_state.vtu").is_file()


def test_mesh_failure_keeps_partial_results(tmp_path, monkeypatch):
    from soilpen.solver.stepper import Solver

    step = Solver.step

    def failing(self, dt_max=math.inf):
        if self.cycle >= 20:
            raise MeshFailureError("cell (i=1, j=0) inverted", cycle=self.cycle,
                                   time_s=self.time_s, cell=(1, 0), position_m=(0.001, 0.0))
        return step(self, dt_max)

    monkeypatch.setattr(Solver, "step", failing)
    r = inertia(0.1, tmp_path / "f", cells_per_radius=2)
    assert r["stopped_reason"] == "mesh_failure"
    assert not r["completed"]
    assert r["failure_where"]["cycle"] == 20 and r["failure_where"]["cell"] == [1, 0]
    ds = read_history(tmp_path / "f" / "history.nc")
    assert ds.sizes["time_s"] == 21  # t = 0 and the 20 good cycles
    assert read_summary(tmp_path / "f")["results"]["stopped_reason"] == "mesh_failure"


def test_ctrl_c_stops_between_cycles_with_the_record_written(tmp_path, ctrl_c_in_cycle):
    """Ctrl-C in the middle of a cycle is taken at the next cycle boundary: the record has
    every finished cycle, the summary says "interrupted", then RunInterruptedError."""
    import signal

    ctrl_c_in_cycle(20)
    with pytest.raises(RunInterruptedError, match=r"interrupted by the user .* cycle 20"):
        inertia(0.1, tmp_path / "i", cells_per_radius=2)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    res = read_summary(tmp_path / "i")["results"]
    assert res["stopped_reason"] == "interrupted" and not res["completed"]
    ds = read_history(tmp_path / "i" / "history.nc")
    assert ds.sizes["time_s"] == 21  # t = 0 and the 20 finished cycles
    assert (tmp_path / "i" / "last_good_state.vtu").is_file()


def test_figures_from_result_files(runs, tmp_path):
    pytest.importorskip("matplotlib")
    from soilpen.plots_penetration import figures_penetration

    paths = figures_penetration(tmp_path / "fig", [runs[0.15], runs[0.3]],
                                [runs[200.0], runs[V0]], laws=["sand_poncelet_demo"])
    assert [p.name for p in paths] == ["resistance_velocity.png", "depth_velocity.png"]
    assert all(p.stat().st_size > 1000 for p in paths)
