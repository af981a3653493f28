"""Plane impact through the full r-z solver (verification ladder, rung 2: analytic).

A piston at constant speed into material at rest, on a strip of cells along the axis with slip
walls (``soilpen.scenarios.plane_impact``). References, all independent of the solver:

* the model's own Rankine-Hugoniot solution (``soil.exact.uniaxial_shock``), and for the
  hydrodynamic sand on its adiabat (p >= p2) the paper's ``D = A + b u``;
* momentum: the plateau stress of a steady shock from rest is ``rho0 D u`` with D measured;
* energy: a single shock from rest leaves ``e = u^2 / 2`` behind it (energy jump condition),
  so internal and kinetic energy are equal, and the piston's work is ``sigma A u t``;
* the elastic-plastic piston of Maire et al. (2013) in copper
  (``soil.exact.elastic_plastic_piston``): elastic precursor and plastic shock fronts.

Coarse grids (150 cells): each run takes about a second.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from soilpen.errors import ConfigError
from soilpen.io.results import read_history, read_summary
from soilpen.scenarios import run_config_file
from soilpen.scenarios.plane_impact import PlaneImpactSettings, run_plane_impact
from soilpen.soil import get_preset
from soilpen.soil.exact import elastic_plastic_piston, uniaxial_shock
from soilpen.solver.stepper import CFL_MAX, Numerics

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "elastic_plastic_piston_copper.toml"
CELLS = 150
VELOCITIES_M_S = (50.0, 100.0, 200.0, 335.0, 450.0)


@functools.cache
def _run(u: float, yield_form: str, cells: int = CELLS, second_order: bool = True) -> dict:
    return run_plane_impact(PlaneImpactSettings(velocity_m_s=u, cells=cells,
                                                yield_form=yield_form,
                                                second_order=second_order))


def _sand(yield_form: str):
    m = get_preset("dry_sand")
    return m.with_yield({"form": "none"}) if yield_form == "none" else m


@pytest.mark.parametrize("u", VELOCITIES_M_S)
def test_hydrodynamic_shock_speed_and_pressure(u):
    sand = _sand("none")
    res = _run(u, "none")
    d = res["shock_speed_m_s"]
    exact = uniaxial_shock(sand, u)
    rho0, a, b = sand.density_kg_m3, sand.adiabat_intercept_m_s, sand.adiabat_slope
    # against the model's own exact single shock
    assert d == pytest.approx(exact.shock_speed_m_s, rel=0.02)
    # against the paper's adiabat: exact where the end state lies on it (p >= p2); below p2
    # the loading curve is the power law / cubic and the exact D sits off A + b u by a known
    # offset, which the bound carries
    adiabat = a + b * u
    offset = abs(exact.shock_speed_m_s / adiabat - 1.0)
    if exact.pressure_Pa >= sand.p2_Pa:
        assert offset < 1e-12
    assert d == pytest.approx(adiabat, rel=0.02 + offset)
    # momentum: the plateau pressure (= normal stress, no deviator) is rho0 D u, D measured
    assert res["shock_pressure_Pa"] == pytest.approx(rho0 * d * u, rel=0.03)
    assert res["shock_normal_stress_Pa"] == pytest.approx(res["shock_pressure_Pa"], rel=1e-12)


@pytest.mark.parametrize("u", VELOCITIES_M_S)
def test_shock_with_the_preset_yield_curve_matches_the_models_rankine_hugoniot(u):
    exact = uniaxial_shock(_sand("preset"), u)
    res = _run(u, "preset")
    assert res["shock_speed_m_s"] == pytest.approx(exact.shock_speed_m_s, rel=0.02)
    assert res["shock_normal_stress_Pa"] == pytest.approx(exact.normal_stress_Pa, rel=0.03)
    # the strength matters: this is not the hydrodynamic shock (at 450 m/s D is 2 % faster)
    hydro = uniaxial_shock(_sand("none"), u)
    assert exact.shock_speed_m_s > 1.01 * hydro.shock_speed_m_s
    # and the deviator is there: normal stress exceeds pressure by about (2/3) sigma_y
    assert res["shock_normal_stress_Pa"] > 1.05 * res["shock_pressure_Pa"]


@pytest.mark.parametrize("yield_form", ["none", "preset"])
@pytest.mark.parametrize("u", [50.0, 335.0])
def test_energy_balance_and_the_energy_jump_condition(u, yield_form):
    res = _run(u, yield_form)
    ke, ie, w = res["kinetic_energy_J"], res["internal_energy_J"], res["boundary_work_J"]
    assert w > 0.0
    # conservative by construction: anything above round-off is a bug
    assert abs(ke + ie - w) / w < 1e-6
    assert abs(res["energy_error_relative"]) < 1e-6
    assert abs(res["energy_error_relative"]) < 0.01  # the spec's bar
    # independent: e = u^2/2 behind a shock from rest, so IE = KE (up to the smeared front)
    assert ie == pytest.approx(ke, rel=0.02)
    # independent: after the start-up the piston pushes with the exact stress, W = sigma A u t
    exact = uniaxial_shock(_sand(yield_form), u)
    h = res["length_m"] / CELLS
    w_exact = exact.normal_stress_Pa * math.pi * h * h * u * res["end_time_s"]
    assert w == pytest.approx(w_exact, rel=0.03)
    # the plastic work is part of the internal energy, positive with strength, zero without
    if yield_form == "none":
        assert res["plastic_work_J"] == 0.0
    else:
        assert 0.0 < res["plastic_work_J"] < ie


def test_first_order_shock_speed_converges_to_rankine_hugoniot():
    """First-order Godunov fluxes are monotone: the plateau lies on the loading curve and the
    shock speed agrees with the exact one to 0.5 % on a coarse grid (measured: 0.1 %)."""
    u = 200.0
    exact = uniaxial_shock(_sand("none"), u)
    res = _run(u, "none", CELLS, False)
    assert res["shock_speed_m_s"] == pytest.approx(exact.shock_speed_m_s, rel=0.005)
    assert res["shock_density_kg_m3"] == pytest.approx(exact.density_kg_m3, rel=0.001)


@pytest.mark.xfail(strict=True, reason=(
    "solver: the second-order reconstruction is not fully monotone at a loading shock; small "
    "density oscillations behind the front raise rho_star, and D stays slow: 1.4-1.7 % with "
    "central slopes, 1.05 % with the van Leer slopes now used (first order: < 0.1 %). Shock "
    "flattening fixed it (-0.17 %) but changed the 2D plateau forces: tried and not kept, "
    "docs/solver.md"))
def test_second_order_shock_speed_converges_to_rankine_hugoniot():
    u = 200.0
    exact = uniaxial_shock(_sand("none"), u)
    res = _run(u, "none")  # the run of the hydrodynamic test
    assert res["shock_speed_m_s"] == pytest.approx(exact.shock_speed_m_s, rel=0.005)
    assert res["shock_density_kg_m3"] == pytest.approx(exact.density_kg_m3, rel=0.001)


def test_every_accepted_cfl_is_stable():
    """The largest accepted Courant number is stable (above about 0.7 the scheme is not: at 0.8
    the kinetic energy grows without bound while the total still balances), and a larger one
    is refused by name."""
    res = run_plane_impact(PlaneImpactSettings(velocity_m_s=100.0, cells=100, cfl=CFL_MAX,
                                               length_m=0.05, end_time_s=20e-6))
    assert res["internal_energy_J"] > 0.0
    assert res["kinetic_energy_J"] == pytest.approx(res["internal_energy_J"], rel=0.1)
    with pytest.raises(ValueError, match="cfl"):
        PlaneImpactSettings(velocity_m_s=100.0, cfl=0.8)
    with pytest.raises(ConfigError, match="cfl"):
        Numerics(cfl=0.8)


def test_copper_piston_two_waves_and_result_folder(tmp_path):
    out = tmp_path / "copper"
    res = run_config_file(EXAMPLE, out)
    # the exact two-wave solution for the example's material and time
    import tomllib

    cfg = tomllib.loads(EXAMPLE.read_text())
    from soilpen.soil.model import material_from_dict

    material = material_from_dict(cfg["material"])
    exact = elastic_plastic_piston(material, cfg["velocity_m_s"])
    assert exact.regime == "two_wave"
    e_exp, p_exp = exact.front_positions_m(cfg["end_time_s"])
    assert res["regime"] == "two_wave"
    assert res["elastic_front_m"] == pytest.approx(e_exp, rel=0.02)
    assert res["plastic_front_m"] == pytest.approx(p_exp, rel=0.02)
    assert res["elastic_front_expected_m"] == pytest.approx(e_exp, rel=1e-12)
    assert res["plastic_front_expected_m"] == pytest.approx(p_exp, rel=1e-12)
    assert abs(res["energy_error_relative"]) < 1e-6
    assert res["plastic_work_J"] > 0.0
    # the folder
    for name in ("summary.json", "history.nc", "profile.nc", "inputs.json"):
        assert (out / name).is_file(), name
    summary = read_summary(out)
    assert set(summary["results"]) == set(res)
    for key, value in res.items():
        stored = summary["results"][key]
        if isinstance(value, float) and math.isnan(value):
            assert stored is None or math.isnan(stored), key
        else:
            assert stored == value, key
    inputs = json.loads((out / "inputs.json").read_text())
    assert inputs["digest"] == summary["digest"]
    # the history ends at the run's end time with the final energies
    hist = read_history(out / "history.nc")
    assert float(hist["time_s"][-1]) == pytest.approx(cfg["end_time_s"], rel=1e-12)
    assert float(hist["kinetic_J"][-1]) == pytest.approx(res["kinetic_energy_J"], rel=1e-12)
    prof = read_history(out / "profile.nc")
    assert prof["z_m"].size == cfg["cells"]
    assert np.all(np.diff(prof["z_m"].values) > 0.0)
