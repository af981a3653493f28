"""Penetration by inertia: a rigid body of finite mass entering a soil half-space (paper,
section 2, Figs. 6 and 8; DESIGN section 3).

A rigid body of mass m with a head of diameter d hits the free surface of soil at rest with the
impact velocity V0 and slows down under the resistance of the soil, ``m dV/dt = -F`` (F the
axial force of the soil on the head, positive resisting). The body's motion is integrated in
step with the solver's cycle (:class:`soilpen.solver.contact.RigidHeadContact` with
``mass_kg``). With the midpoint cycle (the default) the predictor moves the head at ``V^n``,
the corrector at ``V^{n+1/2} = V^n - (dt/2) F^n / m``; with the one-step cycle
(``time_integration = "hancock"``) the one node solve moves it at
``V^{n+1/2} = V^n - (dt/2) F^{n-1/2} / m``, the force of the cycle before. After either,
``V^{n+1} = V^n - dt F^{n+1/2} / m`` and ``tip += dt V^{n+1/2}``; the kinetic energy the body
loses is then the work of the head on the soil up to a second-order term per cycle (checked
in the tests, for both cycles).

The soil half-space is the sibling of the reversed experiment's container
(:mod:`soilpen.scenarios.reversed`): the same square cells R/m, free top surface, symmetry
axis, but its far boundaries (side at ``domain_radius_ratio`` d, bottom at
``domain_depth_ratio`` d) are rigid slip walls placed far from the head. They are not
absorbing: the run records the first time the normal force on a wall exceeds
``wall_force_threshold`` times the running peak head force, and adds the time a wave needs to
come back from that wall to the head at the fastest wave speed of the soil (c_inf); the
summary reports that ``reflection_time_s`` (and the depth then), and whether the body stopped
before it. docs/inertia.md says why no impedance boundary is used.

The run stops, and the summary says why (``stopped_reason``):

* ``"stopped"``: ``V <= stop_velocity_ratio * V0``;
* ``"max_depth"``: the tip reached ``final_depth_ratio`` d (the deepest the domain allows);
* ``"end_time"``: ``end_time_s`` was reached;
* ``"max_cycles"``: more than ``max_cycles`` cycles;
* ``"time_step_collapse"``: the time step fell below ``min_dt_ratio`` times the CFL step of
  the undeformed grid: cells near the head are crushed or sheared so thin that going on
  costs ever more cycles for ever less depth (the usual end of a pure Lagrangian grid before a
  cell actually inverts); the summary names the cell that limits the step;
* ``"mesh_failure"``: a cell inverted (a pure Lagrangian grid tangles near the head): the
  history up to the last good state and a snapshot of it are written, the summary says where
  and when, and the run returns normally (the partial result is the result);
* ``"interrupted"``: the user pressed Ctrl-C; the run stops between two cycles, writes the
  same files as after a mesh failure, then raises :class:`soilpen.errors.RunInterruptedError`.

Quasistationary information. The summary gives the peak force and where it occurred. When a
quasistationary resistance curve ``F_qs(V)`` (e.g. the plateau forces of reversed runs) is given
in the settings, it also gives the end of the non-stationary stage (:func:`nonstationary_stage`:
the first sample after the peak at which F comes within ``nonstationary_tolerance`` of
``F_qs(V)``), the velocity lost by then (the length of that stage on the abscissa of the
paper's Fig. 8, which the paper finds proportional to S/m), and the mean ratio ``F / F_qs(V)``
after it.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from soilpen.analysis.forces import PAPER_SOUND_SPEED_M_S, peak_force
from soilpen.errors import ConfigError, MeshFailureError, RunInterruptedError, SimulationError
from soilpen.heads import Head, make_head
from soilpen.scenarios._interrupt import cycle_interrupt, interruption
from soilpen.scenarios._record import contact_record_values
from soilpen.scenarios._rezone import RezoneOptions
from soilpen.scenarios._time_step import (
    TIME_STEP_HISTORY,
    record_time_step,
    time_step_summary,
)
from soilpen.soil import layout
from soilpen.soil.model import ElasticPlasticSolid, GrigoryanSoil
from soilpen.soil.presets import get_preset, material_from_config
from soilpen.solver.contact import RigidHeadContact
from soilpen.solver.mesh import penetration_grid
from soilpen.solver.stepper import Boundary, Numerics, Solver, set_threads

__all__ = [
    "STOP_REASONS",
    "InertiaRun",
    "InertiaSettings",
    "NonstationaryStage",
    "nonstationary_stage",
    "run_inertia",
]

Progress = Callable[[float, str], None]

#: Values of ``stopped_reason`` in the summary (module docstring).
STOP_REASONS = ("stopped", "max_depth", "end_time", "max_cycles", "time_step_collapse",
                "mesh_failure", "interrupted")


class InertiaSettings(RezoneOptions):
    """Settings of a penetration-by-inertia run. SI units; every field carries its unit.

    Attributes
    ----------
    head : {"flat", "hemisphere", "cone", "ogive"}
        Head shape; ``half_angle_deg`` (cone) or ``crh`` (ogive) complete it.
    diameter_m : float
        Head (and body) diameter d [m], in (0, 10].
    mass_kg : float
        Mass of the rigid body m [kg], > 0.
    velocity_m_s : float
        Impact velocity V0 [m/s], in (0, 3000].
    friction : float
        Coulomb coefficient of the soil on the head (0: frictionless; the paper gives none).
    friction_regularization_m_s : float
        As ``ReversedSettings.friction_regularization_m_s`` [m/s]; 0 (the default): exact
        Coulomb friction.
    soil, material, yield_form :
        The soil: a preset name, or a full material table; "none" for the hydrodynamic
        approximation.
    cells_per_radius : int
        m: square cells of size R/m.
    grading : float
        Growth ratio of the cells away from the body's path (1 to 1.2): square cells R/m for
        r <= d and down to one diameter below the final depth, growing beyond. 1 (default):
        square cells everywhere, as in the paper (docs/reversed.md, "Graded grids").
    domain_radius_ratio : float
        Radius of the soil domain over d (the rigid slip side wall), > 0.6.
    domain_depth_ratio : float or None
        Depth of the soil domain over d (the rigid slip bottom); default
        ``final_depth_ratio + 3``.
    final_depth_ratio : float
        The run ends when the tip reaches H/d = final_depth_ratio (at most the domain depth
        less half a diameter).
    stop_velocity_ratio : float
        The body counts as stopped when V <= stop_velocity_ratio * V0, in (0, 1).
    end_time_s : float or None
        Optional end of the simulated time [s].
    wall_force_threshold : float
        Fraction of the running peak head force at which a wall counts as reached by waves.
    quasistationary_velocity_m_s, quasistationary_force_N : tuple of float
        Optional quasistationary resistance curve F_qs(V) (rows of increasing velocity [m/s],
        forces [N]), e.g. plateau forces of reversed runs of the same head and grid; used for
        the non-stationary stage in the summary.
    nonstationary_tolerance : float
        Relative distance to F_qs(V) that ends the non-stationary stage, in (0, 1).
    snapshot_depth_ratios : tuple of float
        H/d at which VTK snapshots of the grid are written (result folder only).
    rezone_every, rezone_weight, rezone_size_ratio, rezone_sweeps : int, float, float, int
        Rezoning (ALE): :class:`soilpen.scenarios._rezone.RezoneOptions`.
    min_dt_ratio : float
        The run ends (``"time_step_collapse"``) when an accepted time step is shorter than
        this fraction of the CFL step of the undeformed grid, in [0, 1); 0 never.
    cfl, second_order, threads, max_cycles : numerics.
    time_integration : "midpoint" or "hancock"
        The solver's cycle (:class:`soilpen.solver.stepper.Numerics`): the midpoint
        predictor-corrector (default), or the one-step cycle, one node solve a cycle, during
        which the body moves at ``V^n - (dt/2) F^{n-1/2} / m`` (the force of the cycle before;
        :mod:`soilpen.solver.contact`; docs/inertia.md, "The one-step cycle").
    """

    head: Literal["flat", "hemisphere", "cone", "ogive"] = "hemisphere"
    diameter_m: float = Field(default=0.02, gt=0.0, le=10.0)
    half_angle_deg: float | None = Field(default=None, gt=0.0, lt=90.0)
    crh: float | None = Field(default=None, ge=0.5)
    mass_kg: float = Field(gt=0.0, le=1.0e9)
    velocity_m_s: float = Field(gt=0.0, le=3000.0)
    friction: float = Field(default=0.3, ge=0.0, le=10.0)
    friction_regularization_m_s: float = Field(default=0.0, ge=0.0, le=1000.0)
    soil: str = "dry_sand"
    material: dict[str, Any] | None = None
    yield_form: Literal["preset", "none"] = "preset"
    cells_per_radius: int = Field(default=20, ge=2, le=400)
    grading: float = Field(default=1.0, ge=1.0, le=1.2)
    # absent from dumps at 1: the digests of uniform-grid runs are those of before the option
    omitted_at_default: ClassVar[tuple[str, ...]] = ("grading", "time_integration",
                                                      "friction_regularization_m_s",
                                                      *RezoneOptions.omitted_at_default)
    domain_radius_ratio: float = Field(default=4.0, gt=0.6, le=100.0)
    domain_depth_ratio: float | None = Field(default=None, gt=0.0, le=200.0)
    final_depth_ratio: float = Field(default=8.0, gt=0.0, le=200.0)
    stop_velocity_ratio: float = Field(default=0.05, gt=0.0, lt=1.0)
    end_time_s: float | None = Field(default=None, gt=0.0)
    wall_force_threshold: float = Field(default=0.02, gt=0.0, lt=1.0)
    quasistationary_velocity_m_s: tuple[float, ...] = ()
    quasistationary_force_N: tuple[float, ...] = ()
    nonstationary_tolerance: float = Field(default=0.05, gt=0.0, lt=1.0)
    snapshot_depth_ratios: tuple[float, ...] = ()
    cfl: float = Field(default=0.4, gt=0.0, le=1.0)
    second_order: bool = True
    time_integration: Literal["midpoint", "hancock"] = "midpoint"
    threads: int | None = Field(default=None, ge=1)
    max_cycles: int = Field(default=2_000_000, ge=1)
    min_dt_ratio: float = Field(default=0.01, ge=0.0, lt=1.0)

    @field_validator("soil")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        get_preset(value)
        return value

    @model_validator(mode="after")
    def _check(self) -> InertiaSettings:
        if self.domain_depth_ratio is not None and \
                self.domain_depth_ratio <= self.final_depth_ratio + 0.5:
            raise ValueError(f"domain_depth_ratio ({self.domain_depth_ratio}) must exceed "
                             f"final_depth_ratio + 0.5 ({self.final_depth_ratio + 0.5})")
        v, f = self.quasistationary_velocity_m_s, self.quasistationary_force_N
        if len(v) != len(f):
            raise ValueError(f"quasistationary_velocity_m_s ({len(v)} values) and "
                             f"quasistationary_force_N ({len(f)} values) must have the same "
                             "length")
        if len(v) == 1:
            raise ValueError("quasistationary_velocity_m_s: give at least two rows (or none)")
        if any(b <= a for a, b in itertools.pairwise(v)) or any(x <= 0.0 for x in v):
            raise ValueError("quasistationary_velocity_m_s: must be positive and strictly "
                             "increasing")
        if any(x <= 0.0 for x in f):
            raise ValueError("quasistationary_force_N: must be positive")
        self.make_head()  # shape parameters
        return self

    @property
    def depth_ratio_of_domain(self) -> float:
        """Depth of the soil domain over d (the default resolved)."""
        return (self.domain_depth_ratio if self.domain_depth_ratio is not None
                else self.final_depth_ratio + 3.0)

    def make_head(self) -> Head:
        return make_head(self.head, self.diameter_m, half_angle_deg=self.half_angle_deg,
                         crh=self.crh)

    def resolved_material(self) -> GrigoryanSoil | ElasticPlasticSolid:
        mat = (material_from_config(self.material, prefix="material")
               if self.material is not None else get_preset(self.soil))
        if self.yield_form == "none":
            mat = mat.with_yield({"form": "none"})
        return mat


class InertiaRun:
    """The grid, boundaries, body contact and solver of one penetration by inertia."""

    def __init__(self, settings: InertiaSettings) -> None:
        self.settings = settings
        self.head = settings.make_head()
        self.material = settings.resolved_material()
        self.mat = self.material.to_array()
        d = settings.diameter_m
        h = 0.5 * d / settings.cells_per_radius
        ni = max(round(settings.domain_radius_ratio * d / h), settings.cells_per_radius + 2)
        nj = max(round(settings.depth_ratio_of_domain * d / h), 2)
        self.grid = penetration_grid(ni, nj, h, d, settings.final_depth_ratio * d,
                                     settings.grading)
        g = self.grid
        self.domain_radius_m = float(g.node_r_m[g.ni])
        self.domain_depth_m = float(g.node_z_m[-1])
        self.cell_size_m = h
        bc = Boundary.free(g.n_nodes)
        self.side_nodes = np.ascontiguousarray(g.boundary_nodes("r_max"), dtype=np.int64)
        self.bottom_nodes = np.ascontiguousarray(g.boundary_nodes("z_max"), dtype=np.int64)
        bc.slip(g.boundary_nodes("r_min"), (1.0, 0.0), 0.0)  # symmetry axis
        # far boundaries: rigid slip walls, far enough that reflections come late (reported)
        bc.slip(self.side_nodes, (1.0, 0.0), 0.0)
        bc.slip(self.bottom_nodes, (0.0, 1.0), 0.0)
        top = g.boundary_nodes("z_min")
        candidates = top[:-1]  # the free surface the head enters, less the wall corner
        self.contact = RigidHeadContact(head=self.head, candidates=candidates,
                                        on_axis=g.node_r_m[candidates] == 0.0,
                                        friction=settings.friction,
                                        friction_regularization_m_s=(
                                            settings.friction_regularization_m_s),
                                        tip_z_m=0.0,
                                        velocity_m_s=settings.velocity_m_s,
                                        mass_kg=settings.mass_kg, axisymmetric=True)
        self.hydrodynamic = bool(self.mat[layout.YIELD_FORM] == layout.YIELD_NONE)
        self.solver = Solver(grid=g, material=self.mat, hydrodynamic=self.hydrodynamic,
                             boundary=bc, axisymmetric=True,
                             numerics=Numerics(cfl=settings.cfl,
                                               second_order=settings.second_order,
                                               time_integration=settings.time_integration,
                                               **settings.rezone_numerics()),
                             contacts=[self.contact])

    @property
    def depth_m(self) -> float:
        return self.contact.tip_z_m

    @property
    def velocity_m_s(self) -> float:
        return self.contact.velocity_m_s

    def snapshot(self, path: Path) -> None:
        from soilpen.scenarios._snapshot import write_state_snapshot

        write_state_snapshot(path, self.solver, self.grid, self.depth_m)


@dataclass(frozen=True)
class NonstationaryStage:
    """End of the non-stationary stage of a penetration by inertia.

    Attributes
    ----------
    found : bool
        True when the force came within the tolerance of F_qs(V) after its peak.
    end_time_s, end_depth_m, end_velocity_m_s : float
        Time [s], depth [m] and velocity [m/s] of that first sample (NaN when not found).
    velocity_loss_m_s : float
        V0 - V at the end [m/s]: the length of the stage on the velocity axis of Fig. 8.
    mean_force_ratio : float
        Time-weighted mean of F / F_qs(V) from the end to the last usable sample (NaN when
        that span is empty).
    reason : str
        What was found, or why nothing was.
    """

    found: bool
    end_time_s: float
    end_depth_m: float
    end_velocity_m_s: float
    velocity_loss_m_s: float
    mean_force_ratio: float
    reason: str


def nonstationary_stage(time_s, force_N, velocity_m_s, depth_m, reference_velocity_m_s,
                        reference_force_N, *, tolerance: float = 0.05,
                        end_time_s: float | None = None) -> NonstationaryStage:
    """End of the non-stationary stage: when F first comes within ``tolerance`` of F_qs(V).

    The paper (section 2, Fig. 8): "the resistance force increases from zero to the maximum
    value with its subsequent decrease to the value predicted by the results of reversed
    experiments". The stage ends at the first sample after the force peak at which
    ``|F - F_qs(V)| <= tolerance * F_qs(V)``, with F_qs linear between the rows of the
    reference curve (samples whose V lies outside the rows are not judged).

    Parameters
    ----------
    time_s, force_N, velocity_m_s, depth_m : array_like
        History of the run: s (increasing), N, m/s, m; same length.
    reference_velocity_m_s, reference_force_N : array_like
        Quasistationary curve: >= 2 rows of increasing velocity [m/s], forces [N] > 0.
    tolerance : float
        Relative tolerance, in (0, 1); 0.05 by default.
    end_time_s : float or None
        Samples after it are not used (e.g. the reflection time).

    Returns
    -------
    NonstationaryStage
    """
    t = np.asarray(time_s, dtype=float)
    f = np.asarray(force_N, dtype=float)
    v = np.asarray(velocity_m_s, dtype=float)
    h = np.asarray(depth_m, dtype=float)
    vr = np.asarray(reference_velocity_m_s, dtype=float)
    fr = np.asarray(reference_force_N, dtype=float)
    if not (t.ndim == 1 and t.shape == f.shape == v.shape == h.shape and t.size >= 2):
        raise ConfigError("time_s, force_N, velocity_m_s and depth_m must be 1-D arrays of the "
                          "same length (>= 2)")
    if vr.ndim != 1 or vr.shape != fr.shape or vr.size < 2 or np.any(np.diff(vr) <= 0.0) \
            or np.any(fr <= 0.0):
        raise ConfigError("reference_velocity_m_s must have >= 2 strictly increasing rows and "
                          "reference_force_N as many positive forces")
    if not 0.0 < tolerance < 1.0:
        raise ConfigError(f"tolerance must be in (0, 1), got {tolerance!r}")
    nan = math.nan
    last = t.size - 1
    if end_time_s is not None and math.isfinite(end_time_s):
        last = int(np.searchsorted(t, end_time_s, side="right")) - 1
    if last < 1:
        return NonstationaryStage(False, nan, nan, nan, nan, nan,
                                  "no samples before the end time")
    i_peak = int(np.argmax(f[: last + 1]))
    inside = (v >= vr[0]) & (v <= vr[-1])
    f_qs = np.where(inside, np.interp(v, vr, fr), np.nan)
    with np.errstate(invalid="ignore"):
        close = np.abs(f - f_qs) <= tolerance * f_qs
    idx = np.flatnonzero(close[i_peak: last + 1])
    if idx.size == 0:
        return NonstationaryStage(False, nan, nan, nan, nan, nan,
                                  f"the force never came within {tolerance:g} of F_qs(V) after "
                                  f"its peak at t = {t[i_peak]:.6g} s (before t = {t[last]:.6g} "
                                  "s)")
    k = i_peak + int(idx[0])
    ratio = f[k: last + 1] / f_qs[k: last + 1]
    tt = t[k: last + 1]
    ok = np.isfinite(ratio)
    mean_ratio = nan
    if np.count_nonzero(ok) >= 2 and tt[ok][-1] > tt[ok][0]:
        mean_ratio = float(np.trapezoid(ratio[ok], tt[ok]) / (tt[ok][-1] - tt[ok][0]))
    return NonstationaryStage(True, float(t[k]), float(h[k]), float(v[k]), float(v[0] - v[k]),
                              mean_ratio,
                              f"F within {tolerance:g} of F_qs(V) from t = {t[k]:.6g} s "
                              f"(H = {h[k]:.6g} m, V = {v[k]:.6g} m/s)")


_HISTORY = {
    "depth_m": ("m", "depth of the tip below the initial soil surface"),
    "velocity_m_s": ("m/s", "velocity of the body"),
    "deceleration_m_s2": ("m/s2", "deceleration of the body F/m over the last cycle"),
    "force_N": ("N", "resistance force on the head over the last cycle (contact tractions)"),
    "normal_force_N": ("N", "normal part of the resistance force"),
    "friction_force_N": ("N", "friction part of the resistance force"),
    "force_normalized": ("1", "F / (rho0 V Vk S), Vk = 120 m/s"),
    "contact_nodes": ("1", "number of soil nodes in contact with the head"),
    "edge_force_N": ("N", "axial force on the outermost soil node in contact (docs/reversed.md)"),
    "side_wall_force_N": ("N", "normal force of the soil on the far side wall"),
    "bottom_wall_force_N": ("N", "normal force of the soil on the bottom wall"),
    "body_kinetic_J": ("J", "kinetic energy of the body"),
    "head_work_J": ("J", "work of the soil's force on the head along the body's path"),
    "soil_work_J": ("J", "work done on the soil by the head and the walls"),
    "soil_kinetic_J": ("J", "kinetic energy of the soil"),
    "soil_internal_J": ("J", "internal energy of the soil (stored and dissipated)"),
    "energy_balance_J": ("J", "body kinetic energy lost minus work done on the soil"),
    **TIME_STEP_HISTORY,
}


def run_inertia(settings: InertiaSettings, out_dir: str | Path | None = None,
                progress: Progress | None = None) -> dict[str, Any]:
    """Run one penetration by inertia; write its result folder when ``out_dir`` is given.

    Returns the ``results`` of ``summary.json`` (module docstring; docs/inertia.md). A mesh
    failure ends the run early but normally: the results then say where and when
    (``stopped_reason = "mesh_failure"``, ``failure``, ``completed = false``), the history up
    to the last good state and a snapshot of that state (``last_good_state.vtu``) are
    written.
    """
    from soilpen.io import results as res

    run = InertiaRun(settings)
    set_threads(settings.threads)
    s = run.solver
    c = run.contact
    d = settings.diameter_m
    v0 = settings.velocity_m_s
    m = settings.mass_kg
    ke0 = 0.5 * m * v0 * v0
    final_depth = settings.final_depth_ratio * d
    end_time = settings.end_time_s if settings.end_time_s is not None else math.inf
    rho0 = run.material.density_kg_m3
    area = run.head.reference_area_m2
    inputs = {"scenario": "inertia", "settings": settings.model_dump(),
              "material": run.material.model_dump()}
    out = res.prepare_out_dir(out_dir) if out_dir is not None else None
    if out is not None:
        res.write_inputs(out, inputs)
    series: dict[str, list[float]] = {"time_s": []}
    for k in _HISTORY:
        series[k] = []
    peak = [0.0]
    wall_hit = [math.inf, 0.0]  # time, depth
    snapshots = sorted(settings.snapshot_depth_ratios)
    snap_paths: list[str] = []

    def record() -> None:
        (force, normal, friction, _, _, contact_nodes, edge, side, bottom, soil_ke, soil_ie,
         soil_work) = contact_record_values(c, s, run.side_nodes, run.bottom_nodes)
        v = run.velocity_m_s
        ke = 0.5 * m * v * v
        series["time_s"].append(s.time_s)
        series["depth_m"].append(run.depth_m)
        series["velocity_m_s"].append(v)
        series["deceleration_m_s2"].append(force / m)
        series["force_N"].append(force)
        series["normal_force_N"].append(normal)
        series["friction_force_N"].append(friction)
        series["force_normalized"].append(force / (rho0 * v * PAPER_SOUND_SPEED_M_S * area)
                                          if v > 0 else math.nan)
        series["contact_nodes"].append(contact_nodes)
        series["edge_force_N"].append(edge)
        series["side_wall_force_N"].append(side)
        series["bottom_wall_force_N"].append(bottom)
        series["body_kinetic_J"].append(ke)
        series["head_work_J"].append(c.head_work_J)
        series["soil_work_J"].append(soil_work)
        series["soil_kinetic_J"].append(soil_ke)
        series["soil_internal_J"].append(soil_ie)
        series["energy_balance_J"].append(ke0 - ke - soil_work)
        record_time_step(series, s, run.grid)
        peak[0] = max(peak[0], force)
        if (math.isinf(wall_hit[0]) and peak[0] > 0.0
                and max(side, bottom) > settings.wall_force_threshold * peak[0]):
            wall_hit[0] = s.time_s
            wall_hit[1] = run.depth_m

    record()  # the initial state: no contact force yet
    dt_floor = settings.min_dt_ratio * s.stable_dt()
    collapse: dict[str, Any] | None = None
    wall0 = time.perf_counter()
    failure: SimulationError | None = None
    reason = ""
    last_report = [0.0]
    with cycle_interrupt() as interrupt:
        try:
            while True:
                if interrupt.requested:
                    reason = "interrupted"
                    failure = interruption(s.time_s, run.depth_m / d, s.cycle,
                                           f"V = {run.velocity_m_s:.2f} m/s")
                    break
                if run.velocity_m_s <= settings.stop_velocity_ratio * v0:
                    reason = "stopped"
                    break
                if run.depth_m >= final_depth:
                    reason = "max_depth"
                    break
                if s.time_s >= end_time * (1.0 - 1e-12):
                    reason = "end_time"
                    break
                if s.cycle >= settings.max_cycles:
                    reason = "max_cycles"
                    break
                dt_max = end_time - s.time_s
                info = s.step(dt_max)
                c.advance_body(info.dt_s)
                record()
                if info.dt_s < dt_floor and info.dt_s < dt_max * (1.0 - 1e-9):
                    reason = "time_step_collapse"
                    cell = s.time_step_limit()[1]
                    i, j = run.grid.cell_ij(cell)
                    collapse = {"dt_s": info.dt_s, "dt_floor_s": dt_floor, "cell": [i, j],
                                "centre_m": [float(s.geometry.centre_r[cell]),
                                             float(s.geometry.centre_z[cell])],
                                "time_s": s.time_s, "cycle": s.cycle}
                    break
                ratio = run.depth_m / d
                while snapshots and ratio >= snapshots[0] - 1e-9 and out is not None:
                    name = f"snapshot_H{snapshots.pop(0):.2f}d.vtu"
                    run.snapshot(out / name)
                    snap_paths.append(name)
                if progress is not None:
                    frac = max(ratio / settings.final_depth_ratio,
                               (1.0 - run.velocity_m_s / v0) / (1.0 - settings.stop_velocity_ratio))
                    if frac - last_report[0] >= 0.01:
                        last_report[0] = frac
                        progress(min(frac, 1.0),
                                 f"H/d = {ratio:.2f}, V = {run.velocity_m_s:.1f} m/s")
        except MeshFailureError as exc:
            failure = exc
            reason = "mesh_failure"
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0, f"done: {reason}")
    results = summarize(run, series, wall_hit[0], wall_hit[1], wall, reason, failure)
    results["time_step_collapse"] = collapse
    if snap_paths:
        results["snapshots"] = snap_paths
    if out is not None:
        t = np.asarray(series["time_s"])
        res.write_history(out, t, {k: (np.asarray(series[k]), *_HISTORY[k]) for k in _HISTORY},
                          attrs={"stopped_reason": reason}, inputs=inputs)
        if failure is not None or collapse is not None:
            run.snapshot(out / "last_good_state.vtu")
        res.write_summary(out, results, inputs)
    if isinstance(failure, RunInterruptedError):
        raise failure
    return results


def summarize(run: InertiaRun, series: dict[str, list[float]], wall_hit_time_s: float,
              wall_hit_depth_m: float, wall_time_s: float, reason: str,
              failure: SimulationError | None) -> dict[str, Any]:
    """The key numbers of a penetration by inertia from its recorded history."""
    settings = run.settings
    s = run.solver
    d = settings.diameter_m
    v0 = settings.velocity_m_s
    m = settings.mass_kg
    ke0 = 0.5 * m * v0 * v0
    rho0 = run.material.density_kg_m3
    area = run.head.reference_area_m2
    t = np.asarray(series["time_s"])
    force = np.asarray(series["force_N"])
    depth = np.asarray(series["depth_m"])
    vel = np.asarray(series["velocity_m_s"])
    i_peak = int(np.argmax(force))
    f_peak, t_peak = peak_force(t, force) if t.size >= 2 else (0.0, 0.0)
    c_back = math.sqrt(run.mat[layout.CINF2]) if run.mat[layout.CINF2] > 0 else math.inf
    reflection = math.inf
    if math.isfinite(wall_hit_time_s):
        back = min(run.domain_radius_m - 0.5 * d, run.domain_depth_m - wall_hit_depth_m)
        reflection = wall_hit_time_s + max(back, 0.0) / c_back
    ke = 0.5 * m * vel[-1] ** 2
    work = series["soil_work_J"][-1]
    head_work = series["head_work_J"][-1]
    stage: dict[str, Any] = {"reference_given": False}
    if settings.quasistationary_velocity_m_s and t.size >= 2:
        ns = nonstationary_stage(t, force, vel, depth, settings.quasistationary_velocity_m_s,
                                 settings.quasistationary_force_N,
                                 tolerance=settings.nonstationary_tolerance,
                                 end_time_s=reflection)
        stage = {"reference_given": True, "found": ns.found, "reason": ns.reason,
                 "end_time_s": ns.end_time_s, "end_depth_m": ns.end_depth_m,
                 "end_depth_ratio": ns.end_depth_m / d, "end_velocity_m_s": ns.end_velocity_m_s,
                 "velocity_loss_m_s": ns.velocity_loss_m_s,
                 "velocity_loss_ratio": ns.velocity_loss_m_s / v0,
                 "mean_force_ratio": ns.mean_force_ratio,
                 "tolerance": settings.nonstationary_tolerance}
    cycles = max(s.cycle, 1)
    where = None
    if failure is not None:
        where = {"time_s": failure.time_s, "cycle": failure.cycle,
                 "cell": list(failure.cell) if failure.cell is not None else None,
                 "position_m": list(failure.position_m) if failure.position_m is not None
                 else None,
                 "depth_m": float(depth[-1]), "velocity_m_s": float(vel[-1])}
    return {
        "head": settings.head,
        "diameter_m": d,
        "mass_kg": m,
        "impact_velocity_m_s": v0,
        "friction": settings.friction,
        "friction_regularization_m_s": settings.friction_regularization_m_s,
        "reference_area_m2": area,
        "soil_density_kg_m3": rho0,
        "depth_m": float(depth[-1]),
        "depth_ratio": float(depth[-1] / d),
        "final_velocity_m_s": float(vel[-1]),
        "time_s": float(t[-1]),
        "stopped_reason": reason,
        "completed": failure is None,
        "failure": None if failure is None else str(failure),
        "failure_where": where,
        "peak_force_N": f_peak,
        "time_of_peak_s": t_peak,
        "depth_of_peak_m": float(depth[i_peak]),
        "velocity_at_peak_m_s": float(vel[i_peak]),
        "peak_force_normalized": (f_peak / (rho0 * vel[i_peak] * PAPER_SOUND_SPEED_M_S * area)
                                  if f_peak > 0 and vel[i_peak] > 0 else math.nan),
        "final_force_N": float(force[-1]),
        "normalization_sound_speed_m_s": PAPER_SOUND_SPEED_M_S,
        "nonstationary_stage": stage,
        "reflection_time_s": reflection,
        # after the end of the run: extrapolated at the final velocity
        "reflection_depth_ratio": ((float(np.interp(reflection, t, depth)) if reflection <= t[-1]
                                    else float(depth[-1] + vel[-1] * (reflection - t[-1]))) / d
                                   if math.isfinite(reflection) else math.inf),
        "reflections_before_end": bool(math.isfinite(reflection) and reflection < t[-1]),
        "initial_kinetic_energy_J": ke0,
        "body_kinetic_energy_J": ke,
        "soil_work_J": work,
        "head_work_J": head_work,
        "interface_dissipation_J": head_work - work,
        "energy_balance_relative": (ke0 - ke - work) / ke0,
        "body_work_error_relative": (ke0 - ke - head_work) / ke0,
        "cells": run.grid.n_cells,
        "cells_per_radius": settings.cells_per_radius,
        "cell_size_m": run.cell_size_m,
        "domain_radius_m": run.domain_radius_m,
        "domain_depth_m": run.domain_depth_m,
        "cycles": s.cycle,
        "rezones": s.rezones,
        **time_step_summary(series, s, run.grid),
        "wall_time_s": wall_time_s,
        "ns_per_cell_cycle": wall_time_s / cycles / run.grid.n_cells * 1e9,
    }
