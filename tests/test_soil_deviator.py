"""Pointwise elastic-plastic deviator update (soilpen.soil.kernels.deviator_update)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soilpen.soil import kernels
from soilpen.soil.arrays import deviator_update_array

update = kernels.deviator_update
BIG = 1e30  # a yield stress nothing reaches: purely elastic

def py(kernel):
    """The pure-Python body of a compiled kernel (the kernel itself when JIT is disabled)."""
    return getattr(kernel, "py_func", kernel)



def ss(s_rr, s_zz, s_rz):
    """s:s with s_tt = -(s_rr + s_zz)."""
    s_tt = -(s_rr + s_zz)
    return s_rr**2 + s_zz**2 + s_tt**2 + 2 * s_rz**2


def test_pure_elastic_increment():
    s0 = (1.0e5, -3.0e5, 2.0e4)
    d = (0.3, -0.5, 0.05, 0.2)  # d_rr, d_zz, d_tt, d_rz
    dt, G = 1e-6, 2.0e9
    tr = sum(d[:3])
    expect = [s0[0] + 2 * G * dt * (d[0] - tr / 3), s0[1] + 2 * G * dt * (d[1] - tr / 3),
              s0[2] + 2 * G * dt * d[3]]
    out = update(*s0, *d, 0.0, dt, G, BIG)
    np.testing.assert_allclose(out[:3], expect, rtol=1e-14)
    assert out[3] == 0.0
    # s_tt follows from the trace-free increment: 2 G dt (d_tt - tr/3)
    assert -(out[0] + out[1]) == pytest.approx(-(s0[0] + s0[1]) + 2 * G * dt * (d[2] - tr / 3),
                                               rel=1e-12)
    # a purely volumetric rate changes nothing
    v = 0.7
    np.testing.assert_allclose(update(*s0, v, v, v, 0.0, 0.0, dt, G, BIG)[:3], s0, rtol=1e-15)


def test_rotation_preserves_the_invariant_and_is_a_rotation():
    s0 = (3.0e5, -1.0e5, 2.5e5)
    for theta in (1e-3, 0.3, 2.0):
        w, dt = theta / 1e-5, 1e-5
        out = update(*s0, 0, 0, 0, 0, w, dt, 1e9, BIG)
        assert ss(*out[:3]) == pytest.approx(ss(*s0), rel=1e-14)
        assert out[0] + out[1] == pytest.approx(s0[0] + s0[1], rel=1e-14)  # s_tt unchanged
        # composing two rotations by theta is one rotation by 2 theta
        twice = update(*update(*s0, 0, 0, 0, 0, w, dt, 1e9, BIG)[:3], 0, 0, 0, 0, w, dt, 1e9, BIG)
        once = update(*s0, 0, 0, 0, 0, 2 * w, dt, 1e9, BIG)
        np.testing.assert_allclose(twice[:3], once[:3], rtol=1e-12, atol=1e-9 * abs(s0[0]))
    # a quarter turn swaps the normal components and flips the shear
    q = update(*s0, 0, 0, 0, 0, math.pi / 2, 1.0, 1e9, BIG)
    np.testing.assert_allclose(q[:3], (s0[1], s0[0], -s0[2]), atol=1e-9 * abs(s0[0]))


def test_rotation_is_the_jaumann_rate_to_first_order():
    s_rr, s_zz, s_rz = 3.0e5, -1.0e5, 2.5e5
    w = 1.0e3

    def err(dt):
        out = update(s_rr, s_zz, s_rz, 0, 0, 0, 0, w, dt, 1e9, BIG)
        euler = (s_rr + dt * 2 * w * s_rz, s_zz - dt * 2 * w * s_rz,
                 s_rz + dt * w * (s_zz - s_rr))
        return max(abs(a - b) for a, b in zip(out[:3], euler, strict=True))

    e1, e2 = err(1e-5), err(0.5e-5)
    assert e1 > 0
    assert math.log2(e1 / e2) == pytest.approx(2.0, abs=0.05)  # the difference is O(dt^2)


def test_return_map_lands_on_the_yield_surface():
    s0 = (0.0, 0.0, 0.0)
    d = (0.0, -2.0, 0.0, 0.5)
    dt, G, sy = 1e-4, 1.0e9, 1.0e5
    trial = update(*s0, *d, 0.1, dt, G, BIG)[:3]
    assert ss(*trial) > 2 / 3 * sy**2
    out = update(*s0, *d, 0.1, dt, G, sy)
    assert ss(*out[:3]) == pytest.approx(2 / 3 * sy**2, rel=1e-14)
    # radial: parallel to the trial deviator
    k = out[0] / trial[0]
    np.testing.assert_allclose(out[:3], [k * t for t in trial], rtol=1e-14)
    # plastic work s_new : (s_trial - s_new) / (2 G), full tensor with s_tt and 2 s_rz
    t_tt, n_tt = -(trial[0] + trial[1]), -(out[0] + out[1])
    work = (out[0] * (trial[0] - out[0]) + out[1] * (trial[1] - out[1]) + n_tt * (t_tt - n_tt)
            + 2 * out[2] * (trial[2] - out[2])) / (2 * G)
    assert out[3] == pytest.approx(work, rel=1e-12)
    assert out[3] > 0


def test_random_states_stay_admissible_with_non_negative_work():
    rng = np.random.default_rng(7)
    n = 2000
    s = rng.normal(0, 1e6, (3, n))
    d = rng.normal(0, 10.0, (4, n))
    w = rng.normal(0, 10.0, n)
    sy = rng.uniform(0, 2e6, n)
    out = deviator_update_array(*s, *d, w, 1e-4, 1e9, sy)
    assert np.all(out[3] >= 0.0)
    assert np.all(ss(*out[:3]) <= 2 / 3 * sy**2 * (1 + 1e-13) + 1e-300)
    # elementwise the same as the scalar kernel and its pure-Python form
    for i in range(0, n, 97):
        args = (*s[:, i], *d[:, i], w[i], 1e-4, 1e9, sy[i])
        assert update(*args) == tuple(o[i] for o in out)
        np.testing.assert_allclose(py(update)(*args), update(*args), rtol=1e-13, atol=1e-9)


def test_hydrodynamic_yield_gives_zero_deviator():
    out = update(1e5, -2e5, 3e4, 1.0, -2.0, 0.5, 0.3, 0.2, 1e-5, 1e9, 0.0)
    assert out == (0.0, 0.0, 0.0, 0.0)


def test_uniaxial_compression_reaches_the_surface_and_stays():
    """Steps of uniaxial strain d_zz < 0: elastic -(4/3) G eps until (2/3) sigma_y, then flat."""
    G, sy, rate, dt = 1e9, 1e6, -1.0, 1e-5
    s = (0.0, 0.0, 0.0)
    work = 0.0
    for step in range(1, 200):
        *s, dw = update(*s, 0.0, rate, 0.0, 0.0, 0.0, dt, G, sy)
        work += dw
        elastic = (4 / 3) * G * abs(rate) * dt * step
        assert -s[1] == pytest.approx(min(elastic, 2 / 3 * sy), rel=1e-12)
        assert s[0] == pytest.approx(-s[1] / 2, rel=1e-12)
    # plastic work = s : (plastic strain) = (2/3) sigma_y x plastic axial strain
    total = abs(rate) * dt * 199
    eps_yield = sy / (2 * G)  # (4/3) G eps = (2/3) sigma_y
    assert work == pytest.approx(2 / 3 * sy * (total - eps_yield), rel=1e-6)


def test_rotation_cos_sin_is_libm_to_round_off():
    """The step's rotation: Taylor polynomials below |theta| = 0.01, libm above; one ulp
    (2.2e-16) from math.cos / math.sin over the whole range, the switch included."""
    import math

    rng = np.random.default_rng(7)
    angles = np.concatenate([rng.normal(0.0, 1.0, 2000) * s
                             for s in (1e-9, 1e-5, 1e-3, 4e-3, 9.9e-3)]
                            + [np.array([0.0, 0.00999999, -0.00999999, 0.01, 0.3, -2.0])])
    for t in angles:
        c, s = kernels.rotation_cos_sin(float(t))
        assert abs(c - math.cos(t)) <= 2.3e-16
        assert abs(s - math.sin(t)) <= 2.3e-16 * abs(math.sin(t))
