"""Friction of the rigid-head contact: exact Coulomb and the regularised law
(``friction_regularization_m_s``, soilpen.solver.contact).

One node against a flat head gives closed forms: with the head's normal n = (0, 1) moving at
V along z, the node's system M = diag(m_rr, m_zz), b = (b_r, 0), the node stuck moves at
(0, V), presses with N = m_zz V and needs the tangential force T = b_r. Coulomb: stuck while
|T| <= mu N, else sliding at |T| = mu N. Regularised with slip speed v_e: the slip is
-T / (m_rr + mu N / v_e) while below v_e, the force mu N |slip| / v_e, continuous with the
Coulomb slide beyond. And on a grid: the regularised law removes the flat face's odd-even
pressure mode that exact Coulomb friction makes (docs/solver.md, "Rigid head contact").
"""

from __future__ import annotations

import numpy as np
import pytest

from soilpen.analysis.forces import odd_even_ratio
from soilpen.errors import ConfigError
from soilpen.heads import make_head
from soilpen.identify.yield_curve import reversed_settings
from soilpen.scenarios.inertia import InertiaSettings
from soilpen.scenarios.reversed import ReversedRun, ReversedSettings
from soilpen.solver.contact import RigidHeadContact, contact_solve

V = 10.0  # head velocity, m/s
M_RR = 2.0
M_ZZ = 1.0
MU = 0.3


def _one_node(b_r: float, creep_m_s: float) -> tuple[float, float, float]:
    """(slip velocity u_r [m/s], normal force, tangential force) of the one-node problem."""
    one = lambda x: np.array([x], dtype=float)  # noqa: E731
    vel_r, vel_z, force_r, force_z = one(0.0), one(0.0), one(0.0), one(0.0)
    active = np.zeros(1, dtype=np.int8)
    normal, fric_r, fric_z = one(0.0), one(0.0), one(0.0)
    contact_solve(np.array([0]), np.array([False]), one(M_RR), one(0.0), one(M_ZZ), one(b_r),
                  one(0.0), one(0.0), one(0.0), one(1.0), 0.0, V, 1e-6, MU, creep_m_s,
                  vel_r, vel_z, force_r, force_z, active, normal, fric_r, fric_z)
    assert active[0] == 1 and vel_z[0] == pytest.approx(V, rel=1e-14)
    # t = (-n_z, n_r) = (-1, 0): the tangential velocity and force along t
    return -vel_r[0], normal[0], -fric_r[0]


def test_exact_coulomb_sticks_below_mu_n_and_slides_at_mu_n_above():
    n = M_ZZ * V
    for b_r in (0.2 * MU * n, 0.999 * MU * n):
        slip, normal, t = _one_node(b_r, 0.0)
        assert slip == 0.0 and normal == pytest.approx(n) and t == pytest.approx(b_r)
    slip, normal, t = _one_node(1.5 * MU * n, 0.0)
    assert slip == pytest.approx(-0.5 * MU * n / M_RR, rel=1e-12)
    assert abs(t) == pytest.approx(MU * normal, rel=1e-12)


def test_regularised_friction_creeps_in_proportion_to_the_force_needed():
    n = M_ZZ * V
    v_e = 0.05
    k = MU * n / v_e
    for b_r in (0.1 * MU * n, 0.6 * MU * n, 0.99 * MU * n):
        slip, normal, t = _one_node(b_r, v_e)
        assert slip == pytest.approx(-b_r / (M_RR + k), rel=1e-12)
        assert abs(slip) < v_e
        # the law: |T| = mu N0 |slip| / v_e, below mu N0
        assert t == pytest.approx(-k * slip, rel=1e-12)
        assert abs(t) < MU * n and normal == pytest.approx(n, rel=1e-12)


def test_regularised_friction_is_continuous_and_tends_to_coulomb():
    n = M_ZZ * V
    v_e = 0.05
    demands = np.linspace(0.0, 2.0 * MU * n, 401)
    forces = np.array([_one_node(b, v_e)[2] for b in demands])
    slips = np.array([_one_node(b, v_e)[0] for b in demands])
    # the friction force rises with the demand up to mu N and stays there: no jump
    assert np.all(np.diff(np.abs(forces)) >= -1e-12 * MU * n)
    assert np.max(np.abs(np.diff(forces))) < 2.0 * (demands[1] - demands[0])
    assert abs(forces[-1]) == pytest.approx(MU * n, rel=1e-12)
    # the slip grows strictly with the demand (no stuck plateau), continuously
    assert np.all(np.diff(-slips) > 0.0)
    # a vanishing slip speed gives Coulomb's answer back
    for b in (0.5 * MU * n, 1.5 * MU * n):
        coulomb = _one_node(b, 0.0)
        tiny = _one_node(b, 1e-9)
        assert tiny[0] == pytest.approx(coulomb[0], abs=1e-9)
        assert tiny[2] == pytest.approx(coulomb[2], rel=1e-6)


def test_frictionless_contact_is_unaffected_by_the_regularisation():
    one = lambda x: np.array([x], dtype=float)  # noqa: E731
    out = []
    for creep in (0.0, 0.1):
        vel_r, vel_z, force_r, force_z = one(0.0), one(0.0), one(0.0), one(0.0)
        fric_r, fric_z, normal = one(0.0), one(0.0), one(0.0)
        contact_solve(np.array([0]), np.array([False]), one(M_RR), one(0.0), one(M_ZZ),
                      one(3.0), one(0.0), one(0.0), one(0.0), one(1.0), 0.0, V, 1e-6, 0.0,
                      creep, vel_r, vel_z, force_r, force_z, np.zeros(1, dtype=np.int8),
                      normal, fric_r, fric_z)
        out.append((vel_r[0], vel_z[0], force_r[0], force_z[0], fric_r[0]))
    assert out[0] == out[1] and out[0][4] == 0.0


def test_the_setting_is_validated_and_absent_from_dumps_at_its_default():
    with pytest.raises(ConfigError, match="friction_regularization_m_s"):
        RigidHeadContact(head=make_head("flat", 0.02), candidates=np.arange(3),
                         on_axis=np.array([True, False, False]), friction=0.3,
                         friction_regularization_m_s=-1.0)
    for cls, extra in ((ReversedSettings, {}), (InertiaSettings, {"mass_kg": 0.1})):
        base = cls(velocity_m_s=100.0, **extra)
        assert "friction_regularization_m_s" not in base.model_dump()
        on = cls(velocity_m_s=100.0, friction_regularization_m_s=0.1, **extra)
        assert on.model_dump()["friction_regularization_m_s"] == 0.1
        with pytest.raises(ValueError, match="friction_regularization_m_s"):
            cls(velocity_m_s=100.0, friction_regularization_m_s=-0.1, **extra)


def _face_odd_even(creep_m_s: float, depth_ratio: float = 0.8) -> float:
    """Median odd-even ratio of the flat face's pressure (three rim nodes left out) at
    ``depth_ratio`` in the identification's 100 m/s reversed run on m = 10."""
    kw = reversed_settings(100.0, cells_per_radius=10, grading=1.05, cfl=0.6,
                           time_integration="hancock", final_depth_ratio=depth_ratio + 0.05)
    run = ReversedRun(ReversedSettings(**kw, friction_regularization_m_s=creep_m_s))
    d = run.settings.diameter_m
    while run.depth_m / d < depth_ratio:
        info = run.solver.step()
        run.contact.tip_z_m += run.settings.velocity_m_s * info.dt_s
    _, pressure = run.contact.contact_pressure_Pa(run.solver.nodes.r, run.solver.nodes.z)
    return odd_even_ratio(pressure, left_out_end=3)[0]


def test_regularised_friction_removes_the_flat_faces_odd_even_pressure_mode():
    """Exact Coulomb friction, node by node, alternates stuck and sliding nodes where the face
    is at the friction limit, and the pressure with them (measured 0.37 at m = 10, H/d 0.8);
    the regularised law with a slip speed of 1 % of V gives a smooth profile (0.065)."""
    coulomb = _face_odd_even(0.0)
    regularised = _face_odd_even(1.0)
    assert coulomb > 0.25
    assert regularised < 0.12


def test_cli_options_reach_the_settings_and_bad_values_are_named(tmp_path):
    from typer.testing import CliRunner

    from soilpen import cli

    runner = CliRunner()
    for command in (["reversed", "--velocity", "100"],
                    ["penetrate", "--velocity", "100", "--mass", "0.1"]):
        result = runner.invoke(cli.app, [*command, "--friction-regularization", "-1",
                                         "--out", str(tmp_path / command[0])])
        assert result.exit_code != 0
        assert "friction_regularization_m_s" in result.output
        assert not (tmp_path / command[0] / "summary.json").exists()
    # the identification's runs carry it only when it is on (their digests otherwise hold)
    assert "friction_regularization_m_s" not in reversed_settings(100.0, cells_per_radius=10)
    on = reversed_settings(100.0, cells_per_radius=10, friction_regularization_m_s=0.1)
    assert ReversedSettings(**on).friction_regularization_m_s == 0.1
