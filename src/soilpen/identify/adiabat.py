"""Shock adiabat D = A + b u from the peak forces of reversed experiments (paper, section 1-2).

The peak force on a flat head comes from the first contact, when the soil under the face is
shocked as in a plane impact (paper, ref. [37]; :func:`soilpen.soil.exact.peak_force_1d_estimate`):

    F_peak = rho0 (A + b V) V S.                                               (1D estimate)

That is the momentum jump of a plane shock whose speed is that of the pressure adiabat. In the
soil model the normal stress behind the shock also carries the deviator, (2/3) sigma_y(p) once
the soil yields, and the shock speed follows the normal stress, not the pressure
(:func:`soilpen.soil.exact.uniaxial_shock`): for the dry_sand preset at 48 m/s the normal
stress is 1.67 times the pressure and the 1D formula's force is 0.82 times the plane shock's.

    F_peak = sigma_zz(A, b, sigma_y; V) S                               (uniaxial estimate)

**Step 1, the estimates**: :func:`estimate_adiabat_1d` (the paper's formula, reported):
``y_i = F_peak,i / (rho0 V_i S)`` is a straight line ``A + b V_i``, fitted by least squares;
:func:`estimate_adiabat_uniaxial`: the A, b whose plane elastic-plastic shock
(:func:`uniaxial_peak_force_N`, with the yield curve of the runs) gives the peaks, by least
squares of the relative misfits. The second is the start of the refinement.

**Step 2, refinement by simulation** (:func:`refine_adiabat`): a simulated peak differs from
the uniaxial value by a factor ``c_i = F_sim,i / F_ua,i(A, b)`` -- the 2-D relief at the face
edge, and above all the first-contact transient of the grid and the cycle (see below).
Assuming that factor depends on the grid and on V but only weakly on (A, b), the A, b whose
``c_i F_ua,i(A, b)`` give the measured peaks are the next estimate. This is a fixed-point
(secant-type) correction; one or two iterations, each a batch of N short concurrent runs, then
one batch that checks the result. The correction is exact when the simulated peak is
proportional to the uniaxial value; the misfit of the check batch says how far from that the
grid is. (Until 2026-12-18 the correction used the 1D formula; its factors c_i were 1.2-1.45
and moved with A, b through the deviator's share, the uniaxial ones are 1.05-1.2.)

**Grid dependence.** The first-contact peak lasts the time for a wave to cross a few cells.
The simulated maximum overshoots the plane shock's force by a start-up transient whose size
depends on the scheme and shrinks only slowly with m (flat head, dry_sand, 5 d container,
graded 1.05: midpoint cycle +26 % at m = 10 and +13 % at m = 80 at 48 m/s, +18 % and +5 % at
180 m/s; the one-step cycle's 5-9 % higher at every m at those speeds; docs/identification.md, "The
first-contact peak on a grid series"). A, b refined by simulation therefore belong to the grid
and the cycle they were refined on: the same must be used for the yield identification, and
the numbers are not grid-converged. The two estimates do not depend on any grid and are
reported beside them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, SimulationError
from soilpen.identify.yield_curve import RunBatch, reversed_spec
from soilpen.soil.exact import uniaxial_shock
from soilpen.soil.model import GrigoryanSoil

__all__ = ["AdiabatFit", "estimate_adiabat_1d", "estimate_adiabat_uniaxial", "refine_adiabat",
           "uniaxial_peak_force_N", "with_adiabat"]


@dataclass(frozen=True)
class AdiabatFit:
    """Adiabat parameters and how they were obtained.

    Attributes
    ----------
    intercept_m_s : float
        A [m/s].
    slope : float
        b [-].
    method : str
        "1d_estimate", "uniaxial_estimate" or "refined_by_simulation".
    iterations : list of dict
        For the refinement: per batch, the (A, b) simulated, the simulated peaks [N], the
        correction factors c_i and the relative misfits.
    """

    intercept_m_s: float
    slope: float
    method: str
    iterations: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"intercept_m_s": self.intercept_m_s, "slope": self.slope, "method": self.method,
                "iterations": self.iterations}


def _line_fit(v: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    if v.size < 2 or np.ptp(v) <= 0.0:
        raise ConfigError("the adiabat needs peak forces at two or more distinct velocities")
    b, a = np.polyfit(v, y, 1)
    return float(a), float(b)


def _check(velocities_m_s, peak_forces_N) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(velocities_m_s, dtype=float)
    f = np.asarray(peak_forces_N, dtype=float)
    if v.shape != f.shape or v.ndim != 1:
        raise ConfigError("velocities_m_s and peak_forces_N must be 1-D of equal length")
    if not (np.all(np.isfinite(v)) and np.all(v > 0) and np.all(np.isfinite(f))
            and np.all(f > 0)):
        raise ConfigError("velocities_m_s and peak_forces_N must be finite and > 0")
    return v, f


def estimate_adiabat_1d(velocities_m_s, peak_forces_N, *, density_kg_m3: float,
                        area_m2: float) -> AdiabatFit:
    """A, b by least squares of ``F_peak / (rho0 V S) = A + b V`` (the 1D estimate).

    Parameters
    ----------
    velocities_m_s : array_like
        Impact velocities V_i [m/s], > 0, at least two distinct.
    peak_forces_N : array_like
        Measured peak forces [N], > 0.
    density_kg_m3 : float
        rho0 [kg/m^3].
    area_m2 : float
        Face area S [m^2] (pi d^2 / 4 for a flat head).
    """
    v, f = _check(velocities_m_s, peak_forces_N)
    a, b = _line_fit(v, f / (density_kg_m3 * v * area_m2))
    return AdiabatFit(a, b, "1d_estimate")


def uniaxial_peak_force_N(material: GrigoryanSoil, intercept_m_s: float, slope: float,
                          velocities_m_s, area_m2) -> np.ndarray:
    """Force ``sigma_zz S`` of the plane shock a flat face drives at first contact [N].

    The normal stress behind a single plane shock from rest into ``material`` with the adiabat
    ``D = intercept + slope u`` (its pressure part), the deviator of its yield curve included
    (:func:`soilpen.soil.exact.uniaxial_shock`), times the face area.

    Parameters
    ----------
    material : GrigoryanSoil
        The soil, with the yield curve of the runs.
    intercept_m_s, slope : float
        A [m/s], b [-].
    velocities_m_s : array_like
        Impact velocities [m/s], > 0.
    area_m2 : float or array_like
        Face area S [m^2] (one, or one per velocity).
    """
    mat = with_adiabat(material, intercept_m_s, slope)
    v = np.atleast_1d(np.asarray(velocities_m_s, dtype=float))
    area = np.broadcast_to(np.asarray(area_m2, dtype=float), v.shape)
    return np.array([uniaxial_shock(mat, float(x)).normal_stress_Pa for x in v]) * area


def estimate_adiabat_uniaxial(velocities_m_s, peak_forces_N, *, material: GrigoryanSoil,
                              area_m2, factors=None,
                              start: AdiabatFit | None = None) -> AdiabatFit:
    """A, b whose plane elastic-plastic shock gives the peak forces (the uniaxial estimate).

    Least squares of the relative misfits ``c_i F_ua,i(A, b) / F_i - 1``
    (:func:`uniaxial_peak_force_N`), started from ``start`` (default the 1D estimate).

    Parameters
    ----------
    velocities_m_s, peak_forces_N : array_like
        V_i [m/s] and peaks F_i [N], > 0, at two or more distinct velocities.
    material : GrigoryanSoil
        The soil, with the yield curve of the runs (its A, b are replaced).
    area_m2 : float or array_like
        Face area S [m^2] (one, or one per velocity).
    factors : array_like, optional
        c_i, the simulated peak over the uniaxial one (:func:`refine_adiabat`); default 1.
    start : AdiabatFit, optional
        Starting A, b.

    Raises
    ------
    SimulationError
        If no admissible A, b fits (the loading curve cannot be built from the fit).
    """
    from scipy.optimize import least_squares

    v, f = _check(velocities_m_s, peak_forces_N)
    if np.ptp(v) <= 0.0:
        raise ConfigError("the adiabat needs peak forces at two or more distinct velocities")
    c = np.ones_like(v) if factors is None else np.asarray(factors, dtype=float)
    if c.shape != v.shape or not np.all(np.isfinite(c) & (c > 0)):
        raise ConfigError(f"factors: one finite value > 0 per velocity, got {factors!r}")
    first = start or estimate_adiabat_1d(v, f, density_kg_m3=material.density_kg_m3,
                                         area_m2=area_m2)
    # the 1D start can have b <= 0 on scattered data; the shock speed's slope of sand is 1-3
    x0 = np.log([max(first.intercept_m_s, 10.0), min(max(first.slope, 0.1), 10.0)])

    def residual(x: np.ndarray) -> np.ndarray:
        try:
            model = uniaxial_peak_force_N(material, math.exp(x[0]), math.exp(x[1]), v, area_m2)
        except (ConfigError, SimulationError):  # no admissible loading curve there
            return np.full(v.size, 10.0)
        return c * model / f - 1.0

    # in ln A, ln b: both stay > 0; the misfits are smooth in them
    sol = least_squares(residual, x0, method="trf", x_scale=1.0, xtol=1e-10, ftol=1e-12,
                        gtol=1e-12, max_nfev=200)
    a, b = float(math.exp(sol.x[0])), float(math.exp(sol.x[1]))
    if not np.all(np.abs(sol.fun) < 10.0):
        raise SimulationError(f"adiabat: no admissible A, b fits the peak forces {f.tolist()} N")
    return AdiabatFit(a, b, "uniaxial_estimate")


def with_adiabat(material: GrigoryanSoil, intercept_m_s: float, slope: float) -> GrigoryanSoil:
    """A copy of ``material`` with ``D = intercept + slope u`` (validated: ConfigError if the
    loading curve built from it is not admissible)."""
    if not (math.isfinite(intercept_m_s) and intercept_m_s > 0 and math.isfinite(slope)
            and slope > 0):
        raise SimulationError(f"the adiabat fit gave A = {intercept_m_s!r} m/s, b = {slope!r}; "
                              "both must be > 0 (check the peak forces)")
    data = material.model_dump()
    data["adiabat_intercept_m_s"] = float(intercept_m_s)
    data["adiabat_slope"] = float(slope)
    return GrigoryanSoil.model_validate(data)


def refine_adiabat(velocities_m_s, peak_forces_N, *, material: GrigoryanSoil,
                   base_settings: Sequence[Mapping[str, Any]], run: RunBatch,
                   start: AdiabatFit | None = None, iterations: int = 1,
                   yield_model: Any | None = None) -> AdiabatFit:
    """Correct (A, b) so that simulated peak forces match the measured ones (module doc).

    Parameters
    ----------
    velocities_m_s, peak_forces_N : array_like
        V_i [m/s] and measured peaks F*_i [N].
    material : GrigoryanSoil
        The soil (its A, b are replaced).
    base_settings : sequence of mapping
        Per velocity, ReversedSettings keywords of a short run (the peak comes at first
        contact: a final depth of a fraction of d is enough).
    run : callable ``run(specs, label) -> list of dict``
        Concurrent batch runner.
    start : AdiabatFit, optional
        Starting values; default the uniaxial estimate (:func:`estimate_adiabat_uniaxial`).
    iterations : int
        Correction steps, >= 0; each is a batch of N runs, plus one batch checking the result.
    yield_model : yield model, optional
        Yield curve of the runs (default the material's).
    """
    v, f = _check(velocities_m_s, peak_forces_N)
    if len(base_settings) != v.size:
        raise ConfigError(f"base_settings: one per velocity ({v.size}), got {len(base_settings)}")
    if iterations < 0:
        raise ConfigError(f"iterations: must be >= 0, got {iterations!r}")
    d = np.array([float(b["diameter_m"]) for b in base_settings])
    depth = np.array([float(b["final_depth_ratio"]) for b in base_settings])
    area = math.pi * d**2 / 4.0
    # the uniaxial estimate with the runs' own yield curve: its deviator is in their peaks
    runs_material = material.with_yield(yield_model) if yield_model is not None else material
    fit = start or estimate_adiabat_uniaxial(v, f, material=runs_material, area_m2=area)
    a, b = fit.intercept_m_s, fit.slope
    history: list[dict[str, Any]] = []
    for k in range(iterations + 1):
        mat = with_adiabat(material, a, b)
        specs = [reversed_spec(s, mat, yield_model) for s in base_settings]
        results = run(specs, f"adiabat {k + 1}/{iterations + 1}")
        sim = np.array([float(r.get("peak_force_N") or math.nan) for r in results])
        if not np.all(np.isfinite(sim) & (sim > 0)):
            raise SimulationError(f"adiabat: a run gave no peak force (peaks {sim.tolist()})")
        c = sim / uniaxial_peak_force_N(runs_material, a, b, v, area)
        # where in the short run the peak came (H/d): a peak near the end means the run was
        # too short to hold it (the pipeline warns)
        peak_depth = np.array([float(r.get("time_of_peak_s") or math.nan) for r in results])
        peak_depth = peak_depth * v / d
        entry = {"intercept_m_s": a, "slope": b, "simulated_peak_force_N": sim.tolist(),
                 "correction_factor": c.tolist(),
                 "peak_depth_ratio": peak_depth.tolist(),
                 "late_peak": bool(np.any(peak_depth > 0.5 * depth)),
                 "relative_misfit": ((sim - f) / f).tolist(),
                 "objective": float(np.sum(np.abs(sim - f) / f))}
        history.append(entry)
        if k == iterations:
            break
        nxt = estimate_adiabat_uniaxial(v, f, material=runs_material, area_m2=area, factors=c,
                                        start=AdiabatFit(a, b, "refined_by_simulation"))
        a, b = nxt.intercept_m_s, nxt.slope
    # keep the checked point with the smallest misfit (the last one, unless the correction
    # made it worse on this grid)
    best = min(history, key=lambda e: e["objective"])
    return AdiabatFit(best["intercept_m_s"], best["slope"], "refined_by_simulation", history)
