"""Compiled pointwise kernels of the soil model (Grigoryan) and of the elastic-plastic solid.

Every function here is ``@numba.njit(cache=True)`` (the state functions also inlined and with
numpy's error model: a division by zero gives inf or NaN, never an exception), pure and scalar:
float64 numbers and the packed parameter vector ``mat`` (layout: :mod:`soilpen.soil.layout`, made by
``Material.to_array()``) in, numbers out. The Lagrangian solver calls them per cell; the
vectorised Python versions in :mod:`soilpen.soil.arrays` loop over these same functions, so
there is a single code path.

Model (paper, section 1, "the finite relations", and section 2):

* pressure ``p = f1(rho, rho_star)``: loading curve while ``rho >= rho_star`` (the maximum
  density reached), linear unloading/reloading ``f1(rho_star) + c_inf^2 (rho - rho_star)``
  below it, no tension (``p >= 0``);
* Mises-Schleicher yield ``s:s <= (2/3) sigma_y^2`` with ``sigma_y = f2(p)``;
* Jaumann-rate hypoelastic deviator ``D_J s + lambda s = 2 G e``, ``G = k_G rho c_inf^2``.

Preconditions: ``rho > 0``. A non-positive or NaN density returns NaN (never raises), so that
the solver's NaN check reports the broken cell instead of a ZeroDivisionError deep in a loop.
"""

from __future__ import annotations

import math

import numba

from soilpen.soil.layout import (
    ADIABAT_INTERCEPT,
    ADIABAT_SLOPE,
    CINF2,
    CUBIC_C0,
    CUBIC_C1,
    CUBIC_C2,
    CUBIC_C3,
    EOS_ELASTIC_PLASTIC_SOLID,
    EOS_KIND,
    P_CAP,
    POWER_M,
    POWER_N,
    RHO0,
    RHO1,
    RHO2,
    RHO_CAP,
    SHEAR_KG,
    SHEAR_MODULUS,
    SLOPE_CAP,
    YIELD_CONSTANT,
    YIELD_FINAL_SLOPE,
    YIELD_FORM,
    YIELD_LINEAR,
    YIELD_MU,
    YIELD_N_NODES,
    YIELD_NODE_P,
    YIELD_NODE_S,
    YIELD_PIECEWISE_LINEAR,
    YIELD_SATURATING,
    YIELD_SIGMA0,
    YIELD_SIGMA_MAX,
)

# Branches on the current density are mispredicted about every other cell where it jitters
# about rho0 or rho_star, just ahead of or behind a wave: 15 ns per cell for the wave speed
# alone. So the state functions below choose between the loading and the unloading branch with
# a select, and evaluate the loading curve once, at rho_star (:func:`eos_state`).
# ``inline="always"`` puts the arithmetic into the solver's loop, compiled there with its error
# model.
_JIT = {"cache": True, "error_model": "numpy", "inline": "always"}


@numba.njit(**_JIT)
def hugoniot_curve(rho, mat):
    """(pressure [Pa], ``dp/drho`` [m^2/s^2]) on the linear-Hugoniot adiabat
    ``p = rho0 a^2 eps / (1 - b eps)^2`` (:func:`hugoniot_pressure`, :func:`hugoniot_slope`)."""
    rho_cap = mat[RHO_CAP]
    rho0 = mat[RHO0]
    a = mat[ADIABAT_INTERCEPT]
    b = mat[ADIABAT_SLOPE]
    eps = 1.0 - rho0 / rho
    k = rho0 * a * a
    deps_drho = rho0 / (rho * rho)
    den = 1.0 - b * eps
    compressed_p = k * eps / (den * den)
    compressed_s = k * (1.0 + b * eps) / (den * den * den) * deps_drho
    p = compressed_p if eps >= 0.0 else k * eps
    slope = compressed_s if eps >= 0.0 else k * deps_drho
    capped = rho > rho_cap
    p = mat[P_CAP] + mat[SLOPE_CAP] * (rho - rho_cap) if capped else p
    slope = mat[SLOPE_CAP] if capped else slope
    return p, slope


@numba.njit(**_JIT)
def hugoniot_pressure(rho, mat):
    """Pressure on the linear-Hugoniot adiabat ``p = rho0 a^2 eps / (1 - b eps)^2`` [Pa].

    This is the shock adiabat ``D = a + b u`` written in the volumetric strain
    ``eps = 1 - rho0/rho`` (paper, section 2, "f1 = rho0 a^2 eps/(1 - b eps)^2 at p > 150 MPa").
    For ``eps < 0`` (tension, used by the elastic-plastic solid only) it is the linear
    ``rho0 a^2 eps``. Beyond ``RHO_CAP`` (where the adiabat reaches the pressure cap ``P_CAP``,
    short of its singularity at ``eps = 1/b``) it continues along its tangent in rho, so the
    pressure stays finite, monotone and C1 for every finite density.

    Parameters
    ----------
    rho : float
        Density [kg/m^3], > 0.
    mat : ndarray
        Packed material parameters.

    Returns
    -------
    float
        Pressure [Pa].
    """
    return hugoniot_curve(rho, mat)[0]


@numba.njit(**_JIT)
def hugoniot_slope(rho, mat):
    """``dp/drho`` of :func:`hugoniot_pressure` [m^2/s^2].

    ``dp/deps = rho0 a^2 (1 + b eps) / (1 - b eps)^3`` and ``deps/drho = rho0 / rho^2``.
    """
    return hugoniot_curve(rho, mat)[1]


@numba.njit(cache=True, inline="always")
def _power(x, n):
    """``x ** n`` for ``x >= 0``, with the half-integer exponents of the power-law branch
    (the default n = 1.5 and its slope's 0.5) as square roots: the general ``pow`` costs some
    20 ns, and the cells just ahead of a wave, barely compressed, all evaluate it every step.
    The square-root forms are correctly rounded or within one ulp of ``pow``."""
    if n == 1.5:
        return x * math.sqrt(x)
    if n == 0.5:
        return math.sqrt(x)
    return x**n


@numba.njit(**_JIT)
def loading_curve(rho, mat):
    """(``f1(rho)`` [Pa], ``df1/drho`` [m^2/s^2]): the Grigoryan loading curve and its slope
    (:func:`loading_pressure`, :func:`loading_slope`).

    Branches on the piece: the solver evaluates it at the maximum density rho_star, which is
    rho0 in undisturbed soil and moves steadily through the pieces behind a wave, so these
    branches are predictable (unlike tests on the current density, which jitters about rho0
    ahead of a wave)."""
    rho0 = mat[RHO0]
    if rho <= rho0:
        return 0.0, 0.0
    rho1 = mat[RHO1]
    if rho <= rho1:
        n = mat[POWER_N]
        m = mat[POWER_M]
        eps = 1.0 - rho0 / rho
        return m * _power(eps, n), n * m * _power(eps, n - 1.0) * rho0 / (rho * rho)
    if rho < mat[RHO2]:
        x = rho - rho1
        return (mat[CUBIC_C0] + x * (mat[CUBIC_C1] + x * (mat[CUBIC_C2] + x * mat[CUBIC_C3])),
                mat[CUBIC_C1] + x * (2.0 * mat[CUBIC_C2] + 3.0 * x * mat[CUBIC_C3]))
    return hugoniot_curve(rho, mat)


@numba.njit(**_JIT)
def loading_pressure(rho, mat):
    """Grigoryan loading curve ``f1(rho)`` [Pa] (paper, section 2).

    Three pieces in ``eps = 1 - rho0/rho``:

    * ``p = 0`` for ``rho <= rho0``;
    * ``p = M eps^n`` up to ``p1`` (``rho <= rho1``);
    * a cubic polynomial in rho (Hermite: value and slope of both neighbours matched, C1)
      on ``rho1 < rho < rho2``;
    * the adiabat :func:`hugoniot_pressure` from ``p2`` (``rho >= rho2``).

    Parameters
    ----------
    rho : float
        Density [kg/m^3], > 0.
    mat : ndarray
        Packed parameters of a Grigoryan material.

    Returns
    -------
    float
        Pressure on the loading curve [Pa], >= 0.
    """
    return loading_curve(rho, mat)[0]


@numba.njit(**_JIT)
def loading_slope(rho, mat):
    """``df1/drho`` of the loading curve :func:`loading_pressure` [m^2/s^2], >= 0."""
    return loading_curve(rho, mat)[1]


@numba.njit(**_JIT)
def eos_state(rho, rho_star, mat):
    """(pressure [Pa], squared bulk wave speed [m^2/s^2]) of a state: :func:`pressure` and
    :func:`bulk_wave_speed_sq` with one evaluation of the curves.

    The tests on the material kind and on a broken density are branches (the same outcome for
    nearly every cell, so predictable); the loading/unloading choice, which flips from cell to
    cell behind a wave, is a select."""
    if not rho > 0.0:
        return math.nan, math.nan
    if mat[EOS_KIND] == EOS_ELASTIC_PLASTIC_SOLID:
        return hugoniot_curve(rho, mat)
    loading = rho >= rho_star
    # the loading curve at rho (loading) or at rho_star (unloading line from there)
    rl = rho if loading else rho_star
    f1, f1s = loading_curve(rl, mat)
    c2 = mat[CINF2]
    p = f1 + c2 * (rho - rl)  # the second term is 0 on the loading branch
    # written as a test rather than max() so that a NaN state stays NaN
    p = 0.0 if p < 0.0 else p
    cb2 = f1s if (loading and f1s > c2) else c2
    return p, cb2


@numba.njit(**_JIT)
def pressure(rho, rho_star, mat):
    """Pressure of the current state [Pa] (paper, "p = f1(rho, rho_*)").

    Grigoryan soil: on the loading curve when ``rho >= rho_star``; otherwise on the unloading /
    reloading line ``f1(rho_star) + c_inf^2 (rho - rho_star)``; never below 0 (no tension: soil
    unloaded past zero pressure carries none and may loosen). Elastic-plastic solid: the
    reversible Hugoniot :func:`hugoniot_pressure` (tension allowed, ``rho_star`` unused).

    Parameters
    ----------
    rho : float
        Current density [kg/m^3], > 0 (otherwise NaN is returned).
    rho_star : float
        Maximum density reached, already updated with :func:`update_max_density` [kg/m^3].
    mat : ndarray
        Packed material parameters.

    Returns
    -------
    float
        Pressure [Pa]; >= 0 for soil.
    """
    return eos_state(rho, rho_star, mat)[0]


@numba.njit(**_JIT)
def update_max_density(rho, rho_star, mat):
    """Loading memory ``rho_star' = max(rho_star, rho)`` [kg/m^3] (paper, ``d rho_*/dt``).

    The paper's ``d rho_*/dt = (d rho/dt) h(rho - rho_*) h(d rho/dt)`` integrated over a step.
    ``mat`` is unused (same signature as the other kernels).
    """
    return rho if rho > rho_star else rho_star


@numba.njit(**_JIT)
def bulk_wave_speed_sq(rho, rho_star, mat):
    """Square of the bulk (longitudinal minus shear) wave speed for impedance and CFL [m^2/s^2].

    Soil: ``max(df1/drho, c_inf^2)`` on the loading branch (``rho >= rho_star``) and ``c_inf^2``
    on the unloading/reloading branch, so it is > 0 even at zero pressure, where the loading
    curve is flat. Solid: ``dp/drho`` of the Hugoniot. The solver adds ``4 G / (3 rho)``.

    Parameters
    ----------
    rho, rho_star : float
        Current and maximum density [kg/m^3], rho > 0 (otherwise NaN).
    mat : ndarray
        Packed material parameters.

    Returns
    -------
    float
        Wave speed squared [m^2/s^2], > 0.
    """
    return eos_state(rho, rho_star, mat)[1]


@numba.njit(**_JIT)
def shear_modulus(rho, rho_star, mat):
    """Shear modulus G [Pa].

    Soil: proportional to the unloading modulus (paper, section 2, refs [42, 51]):
    ``G = k_G rho c_inf^2`` with ``k_G = 3 (1 - 2 nu) / (2 (1 + nu))`` -- the ratio G/K of an
    isotropic elastic solid of Poisson ratio nu, applied to the unloading bulk modulus
    ``K = rho c_inf^2``. Solid: constant.
    """
    solid = mat[EOS_KIND] == EOS_ELASTIC_PLASTIC_SOLID
    return mat[SHEAR_MODULUS] if solid else mat[SHEAR_KG] * rho * mat[CINF2]


@numba.njit(cache=True)
def yield_stress(p, mat):
    """Yield stress ``sigma_y = f2(p)`` [Pa], >= 0 (paper, section 2 and Fig. 3).

    Forms (``mat[YIELD_FORM]``): none -> 0 (hydrodynamic approximation); linear
    ``sigma0 + mu p``; saturating ``sigma0 + mu p / (1 + mu p / sigma_max)``; piecewise linear
    ``sigma_{i-1} + alpha_i (p - p_{i-1})`` through the nodes, continued beyond the last node
    with ``final_slope``; constant ``Y0``. A negative pressure (possible for the solid) is
    evaluated as 0: the soil forms are defined for ``p >= 0`` only.

    Parameters
    ----------
    p : float
        Pressure [Pa].
    mat : ndarray
        Packed material parameters.

    Returns
    -------
    float
        Yield stress [Pa].
    """
    form = mat[YIELD_FORM]
    if form == YIELD_CONSTANT:
        return mat[YIELD_SIGMA0]
    q = p
    if q < 0.0:
        q = 0.0
    if form == YIELD_LINEAR:
        y = mat[YIELD_SIGMA0] + mat[YIELD_MU] * q
    elif form == YIELD_SATURATING:
        mp = mat[YIELD_MU] * q
        y = mat[YIELD_SIGMA0] + mp / (1.0 + mp / mat[YIELD_SIGMA_MAX])
    elif form == YIELD_PIECEWISE_LINEAR:
        n = int(mat[YIELD_N_NODES])
        last = n - 1
        if q >= mat[YIELD_NODE_P + last]:
            y = mat[YIELD_NODE_S + last] + mat[YIELD_FINAL_SLOPE] * (q - mat[YIELD_NODE_P + last])
        else:
            # nodes start at p = 0 <= q, so some segment i-1 .. i holds q
            i = 1
            while mat[YIELD_NODE_P + i] <= q:
                i += 1
            p_lo = mat[YIELD_NODE_P + i - 1]
            s_lo = mat[YIELD_NODE_S + i - 1]
            slope = (mat[YIELD_NODE_S + i] - s_lo) / (mat[YIELD_NODE_P + i] - p_lo)
            y = s_lo + slope * (q - p_lo)
    else:
        # YIELD_NONE, the hydrodynamic approximation
        return 0.0
    if y < 0.0:
        y = 0.0
    return y


@numba.njit(**_JIT)
def rotation_cos_sin(theta):
    """(cos theta, sin theta) of the Jaumann rotation angle of a step.

    The angle of a step is small (the spin times a CFL-limited step): below |theta| = 0.01 the
    Taylor polynomials to theta^6 and theta^7 are exact to round-off (the first terms left out,
    theta^8 / 8! and theta^9 / 9!, are below 3e-21 of 1 and of theta), and cost 3 ns a cell
    where libm's cos and sin cost 11 (numba, EPYC Zen 2)."""
    t2 = theta * theta
    if abs(theta) < 0.01:
        c = 1.0 - t2 * (0.5 - t2 * (1.0 / 24.0 - t2 * (1.0 / 720.0)))
        s = theta * (1.0 - t2 * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 * (1.0 / 5040.0))))
        return c, s
    return math.cos(theta), math.sin(theta)


@numba.njit(cache=True)
def deviator_update(s_rr, s_zz, s_rz, d_rr, d_zz, d_tt, d_rz, w_rz, dt, G, sigma_y):
    """One step of the elastic-plastic update of the stress deviator in r-z geometry.

    ``D_J s + lambda s = 2 G e`` (paper, section 1) integrated over ``dt`` in three parts:

    1. Jaumann rotation by the in-plane spin: the (r, z) block of s is rotated exactly by the
       angle ``theta = w_rz dt``, ``s <- R s R^T``. To first order in dt this is the Jaumann
       term ``s_rr += 2 w s_rz dt, s_zz -= 2 w s_rz dt, s_rz += w (s_zz - s_rr) dt``; unlike
       that forward-Euler form it keeps ``s:s`` unchanged to round-off (a pure rotation must
       not create or destroy deviatoric stress).
    2. Elastic trial increment ``2 G dt (d - tr(d)/3 I)``, ``tr(d) = d_rr + d_zz + d_tt``.
    3. Radial return onto the Mises-Schleicher surface ``s:s = (2/3) sigma_y^2`` when outside
       it (all components scaled by ``sqrt(2/3) sigma_y / |s|``), with
       ``s:s = s_rr^2 + s_zz^2 + s_tt^2 + 2 s_rz^2`` and ``s_tt = -(s_rr + s_zz)``.

    The return is purely deviatoric and the pressure is left alone: plastic flow is isochoric.
    This is the non-associated, zero-dilatancy flow rule of the Grigoryan model (an associated
    rule on the pressure-dependent surface would dilate; the model's volume change comes from
    the equation of state alone). ``sigma_y = 0`` gives ``s = 0`` (hydrodynamic approximation).

    Parameters
    ----------
    s_rr, s_zz, s_rz : float
        Deviator at the start of the step [Pa] (tension positive; s_tt = -(s_rr + s_zz)).
    d_rr, d_zz, d_tt, d_rz : float
        Strain-rate components [1/s]; d_tt = u_r / r; d_rz = (du_r/dz + du_z/dr) / 2 (tensor,
        not engineering, shear).
    w_rz : float
        Spin ``(du_r/dz - du_z/dr) / 2`` [1/s].
    dt : float
        Time step [s], >= 0.
    G : float
        Shear modulus [Pa], > 0.
    sigma_y : float
        Yield stress at the current pressure [Pa], >= 0.

    Returns
    -------
    s_rr, s_zz, s_rz : float
        Deviator at the end of the step [Pa].
    plastic_work_J_m3 : float
        Plastic work of the step per unit current volume, ``s_new : (s_trial - s_new) / (2 G)``
        [J/m^3], >= 0.
    """
    # 1. exact rotation of the (r, z) block by theta = w_rz dt
    cos_t, sin_t = rotation_cos_sin(w_rz * dt)
    return deviator_update_rotated(s_rr, s_zz, s_rz, cos_t, sin_t, d_rr, d_zz, d_tt, d_rz, dt,
                                   G, sigma_y)


@numba.njit(cache=True, error_model="numpy", inline="always")
def deviator_update_rotated(s_rr, s_zz, s_rz, cos_theta, sin_theta, d_rr, d_zz, d_tt, d_rz, dt,
                            G, sigma_y):
    """:func:`deviator_update` given the cosine and sine of the rotation angle ``w_rz dt``.

    The solver evaluates the two trigonometric functions in its scalar pass over the cells and
    this arithmetic in a pass that LLVM vectorises (no calls, and the branches below become
    selects); the results are the same as :func:`deviator_update`'s.
    """
    # 1. exact rotation of the (r, z) block; s_tt is unchanged by an in-plane rotation
    c = cos_theta
    sn = sin_theta
    cc = c * c
    ss = sn * sn
    cs = c * sn
    r_rr = cc * s_rr + 2.0 * cs * s_rz + ss * s_zz
    r_zz = ss * s_rr - 2.0 * cs * s_rz + cc * s_zz
    r_rz = cs * (s_zz - s_rr) + (cc - ss) * s_rz

    # 2. elastic trial
    third_tr = (d_rr + d_zz + d_tt) / 3.0
    g2dt = 2.0 * G * dt
    t_rr = r_rr + g2dt * (d_rr - third_tr)
    t_zz = r_zz + g2dt * (d_zz - third_tr)
    t_rz = r_rz + g2dt * d_rz

    # 3. radial return
    if not sigma_y > 0.0:
        return 0.0, 0.0, 0.0, 0.0
    t_tt = -(t_rr + t_zz)
    norm2 = t_rr * t_rr + t_zz * t_zz + t_tt * t_tt + 2.0 * t_rz * t_rz
    limit2 = (2.0 / 3.0) * sigma_y * sigma_y
    if norm2 <= limit2:
        return t_rr, t_zz, t_rz, 0.0
    k = math.sqrt(limit2 / norm2)
    n_rr = k * t_rr
    n_zz = k * t_zz
    n_rz = k * t_rz
    # s_new : (s_trial - s_new) = k (1 - k) |s_trial|^2, >= 0 since 0 < k < 1
    work = 0.0
    if G > 0.0:
        work = k * (1.0 - k) * norm2 / (2.0 * G)
    return n_rr, n_zz, n_rz, work


@numba.njit(cache=True)
def initial_state(mat):
    """Initial density and maximum density of undisturbed material, both ``rho0`` [kg/m^3]."""
    rho0 = mat[RHO0]
    return rho0, rho0
