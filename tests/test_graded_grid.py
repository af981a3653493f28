"""Graded grids: square cells R/m where the head works, growing cells out to the walls.

The node lines are checked against their definition (uniform part the uniform grid's own
linspace, growth by the ratio, ends exactly at the wall), and a reversed run on a graded grid
against the same run on the paper's uniform grid: the force on the head must not change (the
graded cells only carry the waves to the walls).
"""

from __future__ import annotations

import numpy as np
import pytest

from soilpen.errors import ConfigError
from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
from soilpen.solver.mesh import graded_nodes, tensor_grid

H = 0.001  # cell size, m


def test_graded_nodes_are_uniform_then_grow_by_the_ratio_to_the_wall():
    x = graded_nodes(0.05, H, 0.02, 1.05)
    np.testing.assert_array_equal(x[:21], np.linspace(0.0, 0.02, 21))
    sizes = np.diff(x)
    np.testing.assert_allclose(sizes[20:-1] / sizes[19:-2], 1.05, rtol=1e-12)
    assert x[-1] == 0.05
    due = sizes[-2] * 1.05  # the last cell takes what is left: between half and 1.5 times due
    assert 0.5 * due <= sizes[-1] < 1.5 * due
    assert x.size - 1 < 50 * 0.8  # fewer cells than the uniform grid's 50


def test_ratio_one_or_a_short_length_gives_the_uniform_grid():
    np.testing.assert_array_equal(graded_nodes(0.05, H, 0.02, 1.0), np.linspace(0.0, 0.05, 51))
    np.testing.assert_array_equal(graded_nodes(0.01, H, 0.02, 1.1), np.linspace(0.0, 0.01, 11))


@pytest.mark.parametrize(("call", "match"), [
    (lambda: graded_nodes(0.05, H, 0.02, 0.9), "grading"),
    (lambda: graded_nodes(0.05, 0.0, 0.02, 1.05), "cell size"),
    (lambda: tensor_grid(np.array([0.0, 0.1, 0.05]), np.array([0.0, 1.0])), "increase"),
    (lambda: ReversedSettings(velocity_m_s=100.0, grading=1.5), "grading"),
    (lambda: ReversedSettings(velocity_m_s=100.0, grading=0.99), "grading"),
])
def test_bad_grading_is_rejected_by_name(call, match):
    with pytest.raises((ConfigError, ValueError), match=match):
        call()


def test_graded_reversed_run_gives_the_uniform_grids_force_with_half_the_cells():
    """Flat head, 335 m/s, m = 4, default 5 d container, to H/d = 0.6 (before reflections):
    graded 1.1 beyond r = d and below 1.6 d, the force history at the uniform run's times is
    within 0.2 % of its peak at every cycle (measured: 0.06 %), the cells about half."""
    runs = {}
    for grading in (1.0, 1.1):
        run = ReversedRun(ReversedSettings(head="flat", velocity_m_s=335.0, cells_per_radius=4,
                                           final_depth_ratio=0.6, grading=grading))
        assert run.container_radius_m == pytest.approx(0.05, rel=1e-12)
        assert run.container_length_m == pytest.approx(0.10, rel=1e-12)
        t, f = [], []
        while run.depth_m < 0.6 * 0.02:
            info = run.solver.step()
            run.contact.tip_z_m += 335.0 * info.dt_s
            t.append(run.solver.time_s)
            f.append(run.contact.forces_N()["force_N"])
        runs[grading] = (np.array(t), np.array(f), run.grid.n_cells)
    t0, f0, cells0 = runs[1.0]
    t1, f1, cells1 = runs[1.1]
    assert cells1 < 0.6 * cells0
    assert np.max(np.abs(np.interp(t0, t1, f1) - f0)) <= 2e-3 * np.max(f0)


def test_graded_penetration_by_inertia_loses_the_same_velocity():
    """A 0.15 kg hemispherical body at 250 m/s into a half-space 3 d wide (m = 4) to H/d = 1.2:
    on a grid graded 1.1 beyond r = d and below 2.2 d it loses the same velocity as on the
    uniform grid to 1 % of the loss (measured: 0.25 %), with 0.6 times the cells."""
    from soilpen.scenarios.inertia import InertiaSettings, run_inertia

    runs = {}
    for grading in (1.0, 1.1):
        runs[grading] = run_inertia(InertiaSettings(
            head="hemisphere", diameter_m=0.02, velocity_m_s=250.0, mass_kg=0.15,
            cells_per_radius=4, threads=1, domain_radius_ratio=3.0, domain_depth_ratio=4.2,
            final_depth_ratio=1.2, grading=grading))
    uniform, graded = runs[1.0], runs[1.1]
    assert graded["domain_radius_m"] == pytest.approx(uniform["domain_radius_m"], rel=1e-12)
    assert graded["cells"] < 0.6 * uniform["cells"]
    loss = 250.0 - uniform["final_velocity_m_s"]
    assert loss > 20.0
    assert abs(graded["final_velocity_m_s"] - uniform["final_velocity_m_s"]) <= 0.01 * loss


def test_uniform_grid_settings_dump_without_grading_so_old_digests_hold():
    """grading came after runs were cached: at its default (1, the paper's grid) the settings
    dump without it, so the digests of uniform-grid runs are those of before the option, and a
    dump without it loads back to the same settings; any other value is in the dump."""
    from soilpen.io.results import input_digest
    from soilpen.scenarios.inertia import InertiaSettings

    plain = ReversedSettings(velocity_m_s=335.0, cells_per_radius=10)
    rezone = {"rezone_every", "rezone_weight", "rezone_size_ratio", "rezone_sweeps"}
    assert set(plain.model_dump(mode="json")) == (set(ReversedSettings.model_fields)
                                                  - {"grading", "time_integration",
                                                     "friction_regularization_m_s"} - rezone)
    # so is the one-step cycle (time_integration, later still): in the dump only when chosen
    one_step = ReversedSettings(velocity_m_s=335.0, cells_per_radius=10,
                                time_integration="hancock")
    assert one_step.model_dump(mode="json")["time_integration"] == "hancock"
    assert ReversedSettings(**one_step.model_dump()) == one_step
    # the rezoning options came later still, and are out of the dump while it is off; with it
    # on, all of them are in
    ale = ReversedSettings(velocity_m_s=335.0, cells_per_radius=10, rezone_every=5)
    assert rezone <= set(ale.model_dump(mode="json"))
    assert ReversedSettings(**ale.model_dump()) == ale
    assert ReversedSettings(**plain.model_dump()) == plain
    assert input_digest({"settings": plain.model_dump(mode="json")}) != input_digest(
        {"settings": {**plain.model_dump(mode="json"), "grading": 1.0}})
    graded = ReversedSettings(velocity_m_s=335.0, cells_per_radius=10, grading=1.05)
    assert graded.model_dump()["grading"] == 1.05
    assert ReversedSettings(**graded.model_dump()) == graded
    body = InertiaSettings(velocity_m_s=250.0, mass_kg=0.1)
    assert "grading" not in body.model_dump()
    assert InertiaSettings(**body.model_dump(), grading=1.1).model_dump()["grading"] == 1.1
