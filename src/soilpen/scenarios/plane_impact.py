"""Plane impact: a piston driven at constant velocity into material at rest, in uniaxial strain.

The acceptance test of the constitutive model and of the scheme (DESIGN section 3): for a soil
the shock must travel at the speed of the model's Rankine-Hugoniot solution (D = A + b u on the
adiabat in the hydrodynamic approximation) and carry the normal stress rho0 D u; for an
elastic-plastic solid (the copper piston of Maire et al. 2013) an elastic precursor to the
Hugoniot elastic limit runs ahead of the plastic shock.

The problem runs in the 2D axisymmetric solver on a strip of cells along the axis: the strip's
side is a rigid wall with slip, so the flow is exactly one-dimensional and every term of the
r-z scheme (hoop stress, r-weighted corner vectors, axis condition) takes part.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator

from soilpen.config import StrictModel
from soilpen.errors import ConfigError
from soilpen.soil import layout
from soilpen.soil.exact import elastic_plastic_piston, shock_adiabat_speed, uniaxial_shock
from soilpen.soil.model import ElasticPlasticSolid, GrigoryanSoil
from soilpen.soil.presets import get_preset, material_from_config
from soilpen.solver.mesh import rectangular_grid
from soilpen.solver.stepper import CFL_MAX, Boundary, Numerics, Solver, set_threads

Progress = Callable[[float, str], None]


class PlaneImpactSettings(StrictModel):
    """Settings of a plane-impact run. SI units; every field carries its unit.

    Attributes
    ----------
    velocity_m_s : float
        Piston velocity into the material [m/s], in (0, 3000].
    soil : str
        Name of a material preset (used when ``material`` is not given).
    material : dict, optional
        A full material table, or ``{"preset": ..., overrides}`` (see
        :func:`soilpen.soil.presets.material_from_config`).
    yield_form : {"preset", "none"}
        "none" replaces the material's yield curve by the hydrodynamic approximation.
    length_m : float, optional
        Length of the column [m]; default: long enough that no wave reaches its far end.
    cells : int
        Cells along the column.
    width_cells : int
        Cells across the strip (square cells).
    end_time_s : float, optional
        Simulated time [s]; default: the time for the fastest expected front to cross 60 % of
        the column.
    cfl : float
        Courant number.
    second_order : bool
        Limited linear reconstruction (True) or first-order Godunov fluxes.
    time_integration : "midpoint" or "hancock"
        The solver's cycle (:class:`soilpen.solver.stepper.Numerics`).
    threads : int, optional
        numba threads.
    """

    velocity_m_s: float = Field(gt=0.0, le=3000.0)
    soil: str = "dry_sand"
    material: dict[str, Any] | None = None
    yield_form: Literal["preset", "none"] = "preset"
    length_m: float | None = Field(default=None, gt=0.0)
    cells: int = Field(default=200, ge=20, le=200_000)
    width_cells: int = Field(default=1, ge=1, le=16)
    end_time_s: float | None = Field(default=None, gt=0.0)
    cfl: float = Field(default=0.4, gt=0.0, le=CFL_MAX)
    second_order: bool = True
    time_integration: Literal["midpoint", "hancock"] = "midpoint"
    threads: int | None = Field(default=None, ge=1)
    # absent from dumps at its default: digests of midpoint runs are those of before the option
    omitted_at_default: ClassVar[tuple[str, ...]] = ("time_integration",)

    @field_validator("soil")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        get_preset(value)  # raises ConfigError naming the known presets
        return value

    def resolved_material(self) -> GrigoryanSoil | ElasticPlasticSolid:
        """The material of the run, with the yield-form override applied."""
        if self.material is not None:
            mat = material_from_config(self.material, prefix="material")
        else:
            mat = get_preset(self.soil)
        if self.yield_form == "none":
            mat = mat.with_yield({"form": "none"})
        return mat


def _fronts(z: np.ndarray, values: np.ndarray, level: float) -> float:
    """Position of the front: the crossing of ``level`` nearest to the far (undisturbed) end,
    linearly interpolated between cell centres; NaN if the profile never crosses it."""
    above = values >= level
    idx = np.nonzero(above)[0]
    if idx.size == 0:
        return math.nan
    k = int(idx[-1])
    if k + 1 >= values.size:
        return float(z[k])
    v0, v1 = values[k], values[k + 1]
    frac = (v0 - level) / (v0 - v1) if v0 != v1 else 0.0
    return float(z[k] + frac * (z[k + 1] - z[k]))


class _PlaneImpactRun:
    """Builds the strip problem and measures its fronts."""

    def __init__(self, settings: PlaneImpactSettings) -> None:
        self.settings = settings
        self.material = settings.resolved_material()
        self.mat = self.material.to_array()
        self.hydrodynamic = self.mat[layout.YIELD_FORM] == layout.YIELD_NONE
        self.is_soil = isinstance(self.material, GrigoryanSoil)
        u = settings.velocity_m_s
        rho0 = self.material.density_kg_m3
        if self.is_soil:
            self.exact = uniaxial_shock(self.material, u)
            fastest = self.exact.shock_speed_m_s
            self.two_wave = None
        else:
            self.two_wave = elastic_plastic_piston(self.material, u)
            self.exact = self.two_wave.plastic or self.two_wave.elastic
            fastest = max(s.shock_speed_m_s for s in (self.two_wave.elastic,
                                                       self.two_wave.plastic) if s is not None)
        self.rho0 = rho0
        if settings.end_time_s is not None and settings.length_m is not None:
            length, end_time = settings.length_m, settings.end_time_s
        elif settings.length_m is not None:
            length = settings.length_m
            end_time = 0.6 * length / fastest
        elif settings.end_time_s is not None:
            end_time = settings.end_time_s
            length = fastest * end_time / 0.6
        else:
            length = 0.2
            end_time = 0.6 * length / fastest
        if fastest * end_time >= length:
            raise ConfigError(
                f"end_time_s: the fastest front ({fastest:.1f} m/s) would reach the far end of "
                f"the {length} m column before t = {end_time} s; lengthen length_m")
        self.length_m = length
        self.end_time_s = end_time
        n = settings.cells
        h = length / n
        self.grid = rectangular_grid(0.0, settings.width_cells * h, 0.0, length,
                                     settings.width_cells, n)
        g = self.grid
        bc = Boundary.free(g.n_nodes)
        bc.slip(g.boundary_nodes("r_min"), (1.0, 0.0), 0.0)  # symmetry axis
        bc.slip(g.boundary_nodes("r_max"), (1.0, 0.0), 0.0)  # rigid wall with slip
        bc.slip(g.boundary_nodes("z_max"), (0.0, 1.0), 0.0)  # rigid far end
        self.piston_nodes = g.boundary_nodes("z_min")
        bc.slip(self.piston_nodes, (0.0, 1.0), u)  # the piston, slipping
        self.piston_area_m2 = math.pi * (settings.width_cells * h) ** 2
        self.solver = Solver(grid=g, material=self.mat, hydrodynamic=bool(self.hydrodynamic),
                             boundary=bc, axisymmetric=True,
                             numerics=Numerics(cfl=settings.cfl,
                                               second_order=settings.second_order,
                                               time_integration=settings.time_integration))
        self.axis_cells = np.arange(n) * settings.width_cells

    def profile(self) -> dict[str, np.ndarray]:
        """Cell fields along the axis column: position, density, pressure, stress, velocity."""
        s = self.solver
        c = self.axis_cells
        return {
            "z_m": s.geometry.centre_z[c].copy(),
            "density_kg_m3": s.cells.rho[c].copy(),
            "pressure_Pa": s.cells.p[c].copy(),
            "normal_stress_Pa": (s.cells.p[c] - s.cells.s_zz[c]).copy(),
            "velocity_m_s": s.cells.u_z[c].copy(),
        }

    def shock_front_m(self, prof: dict[str, np.ndarray]) -> float:
        """Soil: position of the half-jump in density."""
        level = 0.5 * (self.rho0 + self.exact.density_kg_m3)
        return _fronts(prof["z_m"], prof["density_kg_m3"], level)

    def two_wave_fronts_m(self, prof: dict[str, np.ndarray]) -> tuple[float, float]:
        """Solid: elastic front at half the elastic-limit stress, plastic front at the velocity
        halfway between the elastic state and the piston."""
        tw = self.two_wave
        el = tw.elastic
        pl = tw.plastic
        e_front = math.nan
        p_front = math.nan
        if el is not None:
            e_front = _fronts(prof["z_m"], prof["normal_stress_Pa"], 0.5 * el.normal_stress_Pa)
        if pl is not None:
            u_e = el.particle_velocity_m_s if el is not None else 0.0
            level = 0.5 * (u_e + pl.particle_velocity_m_s)
            p_front = _fronts(prof["z_m"], prof["velocity_m_s"], level)
        return e_front, p_front


def run_plane_impact(settings: PlaneImpactSettings, out_dir: str | Path | None = None,
                     progress: Progress | None = None) -> dict[str, Any]:
    """Run a plane impact and (if ``out_dir`` is given) write its result folder.

    Returns the ``results`` dict of ``summary.json``: measured and expected shock speed
    and pressure (soil) or elastic and plastic front positions (solid), energy balance,
    cycles and timing.
    """
    from soilpen.io import results as res

    run = _PlaneImpactRun(settings)
    set_threads(settings.threads)
    inputs = {"scenario": "plane_impact", "settings": settings.model_dump(),
              "material": run.material.model_dump(), "length_m": run.length_m,
              "end_time_s": run.end_time_s}
    out = None
    if out_dir is not None:
        out = res.prepare_out_dir(out_dir)
        res.write_inputs(out, inputs)
    solver = run.solver
    series: dict[str, list[float]] = {k: [] for k in (
        "time_s", "piston_force_N", "front_m", "kinetic_J", "internal_J", "plastic_work_J",
        "boundary_work_J")}
    t_first = 0.5 * run.end_time_s

    def record(s: Solver) -> None:
        e = s.energies()
        series["time_s"].append(s.time_s)
        # the force the soil exerts on the piston is minus the piston's force on the soil
        series["piston_force_N"].append(-s.total_force(run.piston_nodes)[1])
        prof = run.profile()
        front = (run.shock_front_m(prof) if run.is_soil else run.two_wave_fronts_m(prof)[0])
        series["front_m"].append(front)
        for k in ("kinetic_J", "internal_J", "plastic_work_J", "boundary_work_J"):
            series[k].append(e[k])

    record(solver)
    wall0 = time.perf_counter()
    last_report = [0.0]

    def on_cycle(s: Solver, info: Any) -> None:
        record(s)
        if progress is not None and s.time_s - last_report[0] > 0.01 * run.end_time_s:
            last_report[0] = s.time_s
            progress(s.time_s / run.end_time_s, f"t = {s.time_s:.3e} s")

    # run to the half time, take a first front measurement, then to the end
    solver.run_until(t_first, on_cycle)
    prof1 = run.profile()
    solver.run_until(run.end_time_s, on_cycle)
    wall = time.perf_counter() - wall0
    prof2 = run.profile()
    if progress is not None:
        progress(1.0, "done")
    u = settings.velocity_m_s
    e = solver.energies()
    work = e["boundary_work_J"]
    energy_error = (e["kinetic_J"] + e["internal_J"] - work) / work if work else math.nan
    results: dict[str, Any] = {
        "velocity_m_s": u,
        "material_kind": run.material.kind,
        "hydrodynamic": bool(run.hydrodynamic),
        "end_time_s": run.end_time_s,
        "length_m": run.length_m,
        "cells": run.grid.n_cells,
        "cycles": solver.cycle,
        "wall_time_s": wall,
        "ns_per_cell_cycle": wall / max(solver.cycle, 1) / run.grid.n_cells * 1e9,
        "energy_error_relative": energy_error,
        "kinetic_energy_J": e["kinetic_J"],
        "internal_energy_J": e["internal_J"],
        "plastic_work_J": e["plastic_work_J"],
        "boundary_work_J": work,
    }
    if run.is_soil:
        f1 = run.shock_front_m(prof1)
        f2 = run.shock_front_m(prof2)
        speed = (f2 - f1) / (run.end_time_s - t_first)
        z = prof2["z_m"]
        # the shocked plateau: between 20 % and 80 % of the way from the piston to the front
        piston = u * run.end_time_s
        sel = (z > piston + 0.2 * (f2 - piston)) & (z < piston + 0.8 * (f2 - piston))
        p_meas = float(np.mean(prof2["pressure_Pa"][sel])) if np.any(sel) else math.nan
        s_meas = float(np.mean(prof2["normal_stress_Pa"][sel])) if np.any(sel) else math.nan
        a = run.material.adiabat_intercept_m_s
        b = run.material.adiabat_slope
        results.update({
            "shock_speed_m_s": speed,
            "shock_speed_expected_m_s": run.exact.shock_speed_m_s,
            "adiabat_shock_speed_m_s": float(shock_adiabat_speed(a, b, u)),
            "shock_pressure_Pa": p_meas,
            "shock_pressure_expected_Pa": run.exact.pressure_Pa,
            "shock_normal_stress_Pa": s_meas,
            "shock_normal_stress_expected_Pa": run.exact.normal_stress_Pa,
            "momentum_normal_stress_Pa": run.rho0 * speed * u,
            "shock_density_kg_m3": float(np.mean(prof2["density_kg_m3"][sel]))
            if np.any(sel) else math.nan,
            "shock_density_expected_kg_m3": run.exact.density_kg_m3,
            "shock_front_m": f2,
        })
    else:
        e_front, p_front = run.two_wave_fronts_m(prof2)
        e_exp, p_exp = run.two_wave.front_positions_m(run.end_time_s)
        results.update({
            "regime": run.two_wave.regime,
            "elastic_front_m": e_front,
            "elastic_front_expected_m": e_exp if e_exp is not None else math.nan,
            "plastic_front_m": p_front,
            "plastic_front_expected_m": p_exp if p_exp is not None else math.nan,
            "hugoniot_elastic_limit_Pa": run.two_wave.hel_normal_stress_Pa,
        })
    if out is not None:
        units = {"time_s": "s", "piston_force_N": "N", "front_m": "m", "kinetic_J": "J",
                 "internal_J": "J", "plastic_work_J": "J", "boundary_work_J": "J"}
        names = {"piston_force_N": "force of the soil on the piston",
                 "front_m": "position of the leading front",
                 "kinetic_J": "kinetic energy", "internal_J": "internal energy",
                 "plastic_work_J": "plastic work", "boundary_work_J": "work of the boundaries"}
        t = np.asarray(series["time_s"])
        res.write_history(out, t, {k: (np.asarray(series[k]), units[k], names[k])
                                   for k in names}, inputs=inputs)
        prof_units = {"density_kg_m3": ("kg m-3", "density"),
                      "pressure_Pa": ("Pa", "pressure"),
                      "normal_stress_Pa": ("Pa", "normal stress along z, compressive positive"),
                      "velocity_m_s": ("m s-1", "axial velocity")}
        res.write_history(out, prof2["z_m"], {k: (prof2[k], *prof_units[k]) for k in prof_units},
                          {"time_s": run.end_time_s}, inputs=inputs, filename="profile.nc",
                          coordinate=("z_m", "m", "axial position of the cell centre"))
        res.write_summary(out, results, inputs)
    return results
