"""The reversed experiment (paper, section 1, Figs. 1, 2, 4, 5; DESIGN sections 3 and 5).

A soil-filled container hits a head fixed on a measuring bar. In the container's frame the
rigid head moves at constant velocity V into soil at rest; the resistance force F(t) on the head
is what the bar measures (F = E eps S_bar). The soil fills a rigid container (inner diameter and
length about 5 d by default, walls with slip); its top surface is free, and the head enters it
at t = 0 with its tip (or face) touching the surface.

The grid is of square cells R/m (paper, section 2: "square cells with side sizes R/m"). Contact
of the head with the soil is done in the nodal solver (:mod:`soilpen.solver.contact`); the force
on the head is the integral of the contact tractions, split into its normal and friction parts.

Plateau rule (documented in docs/reversed.md): the quasistationary force is read off the force
history by :func:`soilpen.analysis.forces.quasistationary_force`, with the record cut at the
time the container's walls can first affect the head: the first time the normal force on a
wall exceeds ``wall_force_threshold`` times the running peak head force, plus the time a wave
needs to come back from that wall to the head at the fastest wave speed of the soil (the
unloading speed c_inf). When no plateau exists before that time (at low speed in a 5 d
container), the summary says so (``plateau_found = false``) with the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from soilpen.analysis.forces import (
    PAPER_SOUND_SPEED_M_S,
    mean_over_window,
    normalized_force,
    peak_force,
    quasistationary_force,
)
from soilpen.errors import MeshFailureError, RunInterruptedError, SimulationError
from soilpen.heads import Head, make_head
from soilpen.scenarios._interrupt import cycle_interrupt, interruption
from soilpen.scenarios._record import RECORDED, contact_record_values, face_means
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
from soilpen.solver.stepper import CFL_MAX, Boundary, Numerics, Solver, set_threads

Progress = Callable[[float, str], None]


class ReversedSettings(RezoneOptions):
    """Settings of a reversed-experiment run. SI units; every field carries its unit.

    Attributes
    ----------
    head : {"flat", "hemisphere", "cone", "ogive"}
        Head shape; ``half_angle_deg`` (cone) or ``crh`` (ogive) complete it.
    diameter_m : float
        Head (and body) diameter d [m].
    velocity_m_s : float
        Constant penetration velocity V [m/s].
    friction : float
        Coulomb coefficient of the soil on the head (0: frictionless; the paper gives none).
    friction_regularization_m_s : float
        Slip speed [m/s] below which the friction force grows in proportion to the slip
        (``soilpen.solver.contact``, a regularised Coulomb law); 0 (the default): exact
        Coulomb friction. At 100 m/s, 0.1 m/s removes most of the flat face's odd-even
        pressure mode on m = 20-40 (docs/solver.md, "Rigid head contact", which also says
        what it does to the forces).
    soil, material, yield_form :
        The soil: a preset name, or a full material table; "none" for the hydrodynamic
        approximation.
    container_diameter_m, container_length_m : float, optional
        Inner size of the rigid container; default 5 d each.
    cells_per_radius : int
        m: cells of size R/m.
    grading : float
        Growth ratio of the cells away from the head (1 to 1.2): square cells R/m for
        r <= d and down to one diameter below the final depth, then each cell this many times
        the one before it up to the walls. 1 (default): the paper's grid, square cells
        everywhere. 1.05 halves the cells of the default container at m = 20 and leaves the
        force history the same to 0.1 % (docs/reversed.md, "Graded grids").
    final_depth_ratio : float
        The run ends when the tip reaches H/d = final_depth_ratio.
    wall_force_threshold : float
        Fraction of the running peak head force at which a wall counts as reached by the waves.
    snapshot_depth_ratios : list of float
        H/d at which VTK snapshots of the grid are written (result folder only).
    cfl, second_order, threads : numerics.
    time_integration : "midpoint" or "hancock"
        The solver's cycle (:class:`soilpen.solver.stepper.Numerics`): the midpoint
        predictor-corrector (default) or the one-step MUSCL-Hancock cycle, one node solve a
        cycle instead of two (docs/solver.md, "The one-step cycle").
    max_cycles : int
        The run stops (MeshFailureError) after this many cycles.
    rezone_every, rezone_weight, rezone_size_ratio, rezone_sweeps : int, float, float, int
        Rezoning (ALE): :class:`soilpen.scenarios._rezone.RezoneOptions`.
    min_dt_ratio : float
        The run stops (MeshFailureError, "time step collapsed") when an accepted time step is
        shorter than this fraction of the initial CFL step: cells crushed at the head's rim
        would otherwise let a run crawl for hours (0 disables the check). The default, 0.001,
        lets every graded m = 40 run of the robustness sweep reach H/d 1.5; at 0.01 (the
        default before 2026-12-18, and still the identification's, whose trial runs are read
        from their record when they stop: docs/identification.md) two of them stopped short,
        at H/d 1.40 and 1.499 (docs/reversed.md, "When a run cannot go on").
    force_window_depth_ratio : (float, float), optional
        A fixed window (start, end) in H/d over which the summary also gives the mean force
        ``window_force_N`` and face pressure ``window_face_pressure_Pa``, besides the plateau
        rule's numbers. The identification fixes it for all trial runs at one velocity, so that
        its force is a continuous function of the trial yield curve (the plateau rule's window
        can jump between neighbouring trials: docs/identification.md). The end must not lie
        beyond ``final_depth_ratio``. A run that broke inside the window is averaged over the
        part it covers if that is at least half of it (``window_covered_depth_ratio``).
    """

    head: Literal["flat", "hemisphere", "cone", "ogive"] = "flat"
    diameter_m: float = Field(default=0.02, gt=0.0, le=10.0)
    half_angle_deg: float | None = Field(default=None, gt=0.0, lt=90.0)
    crh: float | None = Field(default=None, ge=0.5)
    velocity_m_s: float = Field(gt=0.0, le=3000.0)
    friction: float = Field(default=0.3, ge=0.0, le=10.0)
    friction_regularization_m_s: float = Field(default=0.0, ge=0.0, le=1000.0)
    soil: str = "dry_sand"
    material: dict[str, Any] | None = None
    yield_form: Literal["preset", "none"] = "preset"
    container_diameter_m: float | None = Field(default=None, gt=0.0)
    container_length_m: float | None = Field(default=None, gt=0.0)
    cells_per_radius: int = Field(default=20, ge=2, le=400)
    grading: float = Field(default=1.0, ge=1.0, le=1.2)
    # absent from dumps at 1: the digests of uniform-grid runs are those of before the option
    omitted_at_default: ClassVar[tuple[str, ...]] = ("grading", "time_integration",
                                                      "friction_regularization_m_s",
                                                      *RezoneOptions.omitted_at_default)
    final_depth_ratio: float = Field(default=1.5, gt=0.0, le=20.0)
    wall_force_threshold: float = Field(default=0.02, gt=0.0, lt=1.0)
    snapshot_depth_ratios: tuple[float, ...] = ()
    cfl: float = Field(default=0.4, gt=0.0, le=CFL_MAX)
    second_order: bool = True
    time_integration: Literal["midpoint", "hancock"] = "midpoint"
    threads: int | None = Field(default=None, ge=1)
    max_cycles: int = Field(default=2_000_000, ge=1)
    min_dt_ratio: float = Field(default=0.001, ge=0.0, lt=1.0)
    force_window_depth_ratio: tuple[float, float] | None = None

    @field_validator("soil")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        get_preset(value)
        return value

    @model_validator(mode="after")
    def _check_geometry(self) -> ReversedSettings:
        d = self.diameter_m
        if self.container_diameter_m is not None and self.container_diameter_m <= 1.2 * d:
            raise ValueError(f"container_diameter_m ({self.container_diameter_m}) must exceed "
                             f"1.2 times the head diameter ({d})")
        length = self.container_length_m if self.container_length_m is not None else 5.0 * d
        if length <= (self.final_depth_ratio + 0.5) * d:
            raise ValueError(f"container_length_m ({length}) must exceed the final depth plus "
                             f"half a diameter ({(self.final_depth_ratio + 0.5) * d})")
        window = self.force_window_depth_ratio
        if window is not None:
            h0, h1 = window
            if not (math.isfinite(h0) and math.isfinite(h1) and 0.0 <= h0 < h1):
                raise ValueError(f"force_window_depth_ratio ({h0}, {h1}): need "
                                 "0 <= start < end, finite")
            if h1 > self.final_depth_ratio * (1.0 + 1e-9):
                raise ValueError(f"force_window_depth_ratio ends at H/d = {h1}, beyond "
                                 f"final_depth_ratio ({self.final_depth_ratio})")
        self.make_head()  # shape parameters
        return self

    def make_head(self) -> Head:
        return make_head(self.head, self.diameter_m, half_angle_deg=self.half_angle_deg,
                         crh=self.crh)

    def resolved_material(self) -> GrigoryanSoil | ElasticPlasticSolid:
        mat = (material_from_config(self.material, prefix="material")
               if self.material is not None else get_preset(self.soil))
        if self.yield_form == "none":
            mat = mat.with_yield({"form": "none"})
        return mat


class ReversedRun:
    """The grid, boundaries, contact and solver of one reversed experiment."""

    def __init__(self, settings: ReversedSettings) -> None:
        self.settings = settings
        self.head = settings.make_head()
        self.material = settings.resolved_material()
        self.mat = self.material.to_array()
        d = settings.diameter_m
        radius = 0.5 * d
        h = radius / settings.cells_per_radius
        rc = 0.5 * (settings.container_diameter_m or 5.0 * d)
        lc = settings.container_length_m or 5.0 * d
        ni = max(round(rc / h), settings.cells_per_radius + 2)
        nj = max(round(lc / h), 2)
        self.grid = penetration_grid(ni, nj, h, d, settings.final_depth_ratio * d,
                                     settings.grading)
        g = self.grid
        ni = g.ni
        self.container_radius_m = float(g.node_r_m[ni])
        self.container_length_m = float(g.node_z_m[-1])
        self.cell_size_m = h
        bc = Boundary.free(g.n_nodes)
        self.side_nodes = np.ascontiguousarray(g.boundary_nodes("r_max"), dtype=np.int64)
        self.bottom_nodes = np.ascontiguousarray(g.boundary_nodes("z_max"), dtype=np.int64)
        bc.slip(g.boundary_nodes("r_min"), (1.0, 0.0), 0.0)  # symmetry axis
        bc.slip(self.side_nodes, (1.0, 0.0), 0.0)  # container side wall, slip
        bc.slip(self.bottom_nodes, (0.0, 1.0), 0.0)  # container bottom
        top = g.boundary_nodes("z_min")
        candidates = top[:-1]  # the surface the head enters, less the wall corner
        self.contact = RigidHeadContact(head=self.head, candidates=candidates,
                                        on_axis=g.node_r_m[candidates] == 0.0,
                                        friction=settings.friction,
                                        friction_regularization_m_s=(
                                            settings.friction_regularization_m_s),
                                        tip_z_m=0.0,
                                        velocity_m_s=settings.velocity_m_s)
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

    def face_pressure(self) -> tuple[float, float]:
        """(mean soil pressure [Pa], mean normal contact stress [Pa]) over the part of the
        surface in contact with the head: top-row cells with both surface nodes in contact,
        weighted by the projected area of their top edge
        (:func:`soilpen.scenarios._record.face_means`)."""
        c = self.contact
        return face_means(c.active, self.solver.nodes.r, c.candidates, self.solver.cells.p,
                          c.normal_force, c._n_z)

    def wall_forces_N(self) -> tuple[float, float]:
        """Normal forces of the soil on the side wall and on the bottom [N] (>= 0 pushing)."""
        fr, _ = self.solver.total_force(self.side_nodes)
        _, fz = self.solver.total_force(self.bottom_nodes)
        return -fr, -fz

    def recorded_values(self) -> tuple[float, ...]:
        """The state's entries of a history row, :data:`soilpen.scenarios._record.RECORDED`
        (:func:`soilpen.scenarios._record.contact_record_values`)."""
        return contact_record_values(self.contact, self.solver, self.side_nodes,
                                     self.bottom_nodes)

    def snapshot(self, path: Path) -> None:
        from soilpen.scenarios._snapshot import write_state_snapshot

        write_state_snapshot(path, self.solver, self.grid, self.depth_m)


_HISTORY = {
    "depth_m": ("m", "depth of the tip below the initial soil surface"),
    "force_N": ("N", "resistance force on the head (contact tractions)"),
    "normal_force_N": ("N", "normal part of the resistance force"),
    "friction_force_N": ("N", "friction part of the resistance force"),
    "face_pressure_Pa": ("Pa", "mean soil pressure on the face in contact"),
    "face_normal_stress_Pa": ("Pa", "mean normal contact stress on the face"),
    "contact_nodes": ("1", "number of soil nodes in contact with the head"),
    "edge_force_N": ("N", "axial force on the outermost soil node in contact (docs/reversed.md)"),
    "side_wall_force_N": ("N", "normal force of the soil on the container side wall"),
    "bottom_wall_force_N": ("N", "normal force of the soil on the container bottom"),
    "kinetic_J": ("J", "kinetic energy of the soil"),
    "internal_J": ("J", "internal energy of the soil (stored and dissipated)"),
    "boundary_work_J": ("J", "work done on the soil by the head and the walls"),
    **TIME_STEP_HISTORY,
}


def run_reversed(settings: ReversedSettings, out_dir: str | Path | None = None,
                 progress: Progress | None = None) -> dict[str, Any]:
    """Run one reversed experiment; write its result folder when ``out_dir`` is given.

    Returns the ``results`` of ``summary.json`` (see the module docstring and
    docs/reversed.md). A mesh failure ends the run early: the results then say where and
    when (``completed = false``, ``failure``), the history up to the last good state is
    written, and the :class:`soilpen.errors.MeshFailureError` is raised after writing.
    """
    from soilpen.io import results as res

    run = ReversedRun(settings)
    set_threads(settings.threads)
    s = run.solver
    d = settings.diameter_m
    v = settings.velocity_m_s
    final_depth = settings.final_depth_ratio * d
    end_time = final_depth / v
    inputs = {"scenario": "reversed", "settings": settings.model_dump(),
              "material": run.material.model_dump()}
    out = res.prepare_out_dir(out_dir) if out_dir is not None else None
    if out is not None:
        res.write_inputs(out, inputs)
    series: dict[str, list[float]] = {"time_s": []}
    for k in _HISTORY:
        series[k] = []
    peak = [0.0]
    wall_hit_time = [math.inf]
    snapshots = sorted(settings.snapshot_depth_ratios)
    snap_paths: list[str] = []

    columns = [series[k] for k in RECORDED]
    i_force, i_side, i_bottom = (RECORDED.index(k) for k in ("force_N", "side_wall_force_N",
                                                              "bottom_wall_force_N"))

    def record() -> None:
        values = run.recorded_values()
        series["time_s"].append(s.time_s)
        series["depth_m"].append(run.depth_m)
        for column, value in zip(columns, values, strict=True):
            column.append(value)
        record_time_step(series, s, run.grid)
        force, side, bottom = values[i_force], values[i_side], values[i_bottom]
        peak[0] = max(peak[0], force)
        if (math.isinf(wall_hit_time[0]) and peak[0] > 0.0
                and max(side, bottom) > settings.wall_force_threshold * peak[0]):
            wall_hit_time[0] = s.time_s

    record()
    wall0 = time.perf_counter()
    failure: SimulationError | None = None
    last_report = [0.0]
    dt_floor = settings.min_dt_ratio * s.stable_dt()
    with cycle_interrupt() as interrupt:
        try:
            while s.time_s < end_time * (1.0 - 1e-12):
                if interrupt.requested:
                    raise interruption(s.time_s, run.depth_m / d, s.cycle)
                if s.cycle >= settings.max_cycles:
                    raise MeshFailureError(f"more than {settings.max_cycles} cycles before H/d = "
                                           f"{settings.final_depth_ratio}", cycle=s.cycle,
                                           time_s=s.time_s)
                dt_max = end_time - s.time_s
                info = s.step(dt_max)
                run.contact.tip_z_m += v * info.dt_s
                record()
                if info.dt_s < dt_floor and info.dt_s < dt_max * (1.0 - 1e-9):
                    cell = s.time_step_limit()[1]
                    i, j = run.grid.cell_ij(cell)
                    r_c, z_c = float(s.geometry.centre_r[cell]), float(s.geometry.centre_z[cell])
                    raise MeshFailureError(
                        f"time step collapsed to {info.dt_s:.3e} s (below {settings.min_dt_ratio} "
                        f"of the initial {dt_floor / settings.min_dt_ratio:.3e} s) at "
                        f"t = {s.time_s:.6e} s, H/d = {run.depth_m / d:.3f}, cycle {s.cycle}: "
                        f"cell (i={i}, j={j}) near r = {r_c:.4e} m, z = {z_c:.4e} m is "
                        f"crushed (a lower min_dt_ratio lets the run go on, more slowly)",
                        cycle=s.cycle, time_s=s.time_s, cell=(i, j), position_m=(r_c, z_c))
                ratio = run.depth_m / d
                while snapshots and ratio >= snapshots[0] - 1e-9 and out is not None:
                    name = f"snapshot_H{snapshots.pop(0):.2f}d.vtu"
                    run.snapshot(out / name)
                    snap_paths.append(name)
                if progress is not None and ratio - last_report[0] >= 0.01:
                    last_report[0] = ratio
                    progress(min(ratio / settings.final_depth_ratio, 1.0), f"H/d = {ratio:.2f}")
        except (MeshFailureError, RunInterruptedError) as exc:
            failure = exc
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0, "done" if failure is None else "stopped: " + (
            "interrupted" if isinstance(failure, RunInterruptedError) else "mesh failure"))
    results = summarize(run, series, wall_hit_time[0], wall, failure)
    if snap_paths:
        results["snapshots"] = snap_paths
    if out is not None:
        t = np.asarray(series["time_s"])
        res.write_history(out, t, {k: (np.asarray(series[k]), *_HISTORY[k]) for k in _HISTORY},
                          inputs=inputs)
        if failure is not None:
            run.snapshot(out / "last_good_state.vtu")
        res.write_summary(out, results, inputs)
    if failure is not None:
        raise failure
    return results


def summarize(run: ReversedRun, series: dict[str, list[float]], wall_hit_time_s: float,
              wall_time_s: float, failure: SimulationError | None) -> dict[str, Any]:
    """The paper's numbers from the recorded history of a reversed run."""
    settings = run.settings
    s = run.solver
    d = settings.diameter_m
    v = settings.velocity_m_s
    rho0 = run.material.density_kg_m3
    area = run.head.reference_area_m2
    t = np.asarray(series["time_s"])
    force = np.asarray(series["force_N"])
    depth = np.asarray(series["depth_m"])
    c_back = math.sqrt(run.mat[layout.CINF2]) if run.mat[layout.CINF2] > 0 else math.inf
    reflection = math.inf
    if math.isfinite(wall_hit_time_s):
        h_hit = v * wall_hit_time_s
        back = min(run.container_radius_m - 0.5 * d, run.container_length_m - h_hit)
        reflection = wall_hit_time_s + max(back, 0.0) / c_back
    # the peak of the entry transient, before the container can act on the head (late in a
    # slow run the confined soil can push harder than the entry peak)
    before = t <= reflection
    f_peak, t_peak = peak_force(t[before], force[before])
    plateau = quasistationary_force(t, force, depth, diameter_m=d,
                                    reflection_time_s=(reflection if math.isfinite(reflection)
                                                       else None))
    t0, t1 = plateau.plateau_time_s
    has_window = bool(np.isfinite(t0) and np.isfinite(t1) and t1 > t0)

    def plateau_mean(name: str) -> float:
        return plateau.mean_over_window(t, np.asarray(series[name])) if has_window else math.nan

    face_p = plateau_mean("face_pressure_Pa")
    face_sn = plateau_mean("face_normal_stress_Pa")
    # the part of the plateau the outermost contact node carries (docs/reversed.md, "Why the
    # flat head's force rises")
    edge = plateau_mean("edge_force_N")
    window_force = window_face_p = math.nan
    window_span = None
    if settings.force_window_depth_ratio is not None:
        window_force, window_face_p, window_span = _window_means(
            t, depth / d, settings.force_window_depth_ratio, force,
            np.asarray(series["face_pressure_Pa"]))
    e = s.energies()
    work = e["boundary_work_J"]
    cycles = max(s.cycle, 1)
    return {
        "head": settings.head,
        "diameter_m": d,
        "velocity_m_s": v,
        "friction": settings.friction,
        "friction_regularization_m_s": settings.friction_regularization_m_s,
        "reference_area_m2": area,
        "soil_density_kg_m3": rho0,
        "peak_force_N": f_peak,
        "time_of_peak_s": t_peak,
        "quasistationary_force_N": plateau.force_N,
        "quasistationary_force_std_N": plateau.std_N,
        "peak_force_normalized": float(normalized_force(f_peak, rho0, v, area))
        if f_peak > 0 else math.nan,
        "quasistationary_force_normalized": float(normalized_force(plateau.force_N, rho0, v, area))
        if np.isfinite(plateau.force_N) else math.nan,
        "normalization_sound_speed_m_s": PAPER_SOUND_SPEED_M_S,
        "plateau_found": bool(plateau.found),
        "plateau_reason": plateau.reason,
        "plateau_depth_ratio": list(plateau.plateau_depth_ratio),
        "plateau_time_s": list(plateau.plateau_time_s),
        "reflection_time_s": reflection,
        "reflection_depth_ratio": v * reflection / d if math.isfinite(reflection) else math.inf,
        "mean_face_pressure_Pa": face_p,
        "mean_face_normal_stress_Pa": face_sn,
        "quasistationary_edge_force_N": edge,
        "edge_force_share": (edge / plateau.force_N if np.isfinite(edge)
                             and np.isfinite(plateau.force_N) and plateau.force_N > 0
                             else math.nan),
        "force_window_depth_ratio": (None if settings.force_window_depth_ratio is None
                                     else list(settings.force_window_depth_ratio)),
        "window_force_N": window_force,
        "window_face_pressure_Pa": window_face_p,
        # the part of the window the means cover: all of it, or less for a run that broke late
        "window_covered_depth_ratio": None if window_span is None else list(window_span),
        "max_depth_ratio_reached": float(depth[-1] / d) if depth.size else 0.0,
        "completed": failure is None,
        "failure": None if failure is None else str(failure),
        "cells": run.grid.n_cells,
        "cells_per_radius": settings.cells_per_radius,
        "cell_size_m": run.cell_size_m,
        "container_radius_m": run.container_radius_m,
        "container_length_m": run.container_length_m,
        "cycles": s.cycle,
        "rezones": s.rezones,
        **time_step_summary(series, s, run.grid),
        "wall_time_s": wall_time_s,
        "ns_per_cell_cycle": wall_time_s / cycles / run.grid.n_cells * 1e9,
        "energy_error_relative": ((e["kinetic_J"] + e["internal_J"] - work) / work
                                  if work > 0 else math.nan),
        "plastic_work_J": e["plastic_work_J"],
        "boundary_work_J": work,
    }


#: the least part of a fixed force window a record that stopped early must cover for its mean
#: over the covered part to stand (the plateau rule's half-depth rule for a run that broke late,
#: :func:`soilpen.scenarios.reversed_worker.usable_after_failure`, applied to the window)
WINDOW_MIN_COVERED = 0.5


def _window_means(time_s: np.ndarray, depth_ratio: np.ndarray, window: tuple[float, float],
                  force_N: np.ndarray, face_pressure_Pa: np.ndarray
                  ) -> tuple[float, float, tuple[float, float] | None]:
    """Time-weighted means of the force [N] and the face pressure [Pa] over the fixed H/d
    ``window`` (``force_window_depth_ratio``), and the H/d span they were taken over.

    A record that stopped inside the window (a run whose grid broke late) is averaged over the
    part it covers when that is at least :data:`WINDOW_MIN_COVERED` of the window; otherwise,
    or when the record does not reach the window, the means are NaN and the span None. The head
    moves at constant speed, so the window's ends in time are interpolated linearly from the
    depth record."""
    h0, h1 = window
    if depth_ratio.size < 2:
        return math.nan, math.nan, None
    reached = float(depth_ratio[-1])
    end = min(h1, reached)
    if reached < h1 * (1.0 - 1e-9) and end - h0 < WINDOW_MIN_COVERED * (h1 - h0):
        return math.nan, math.nan, None
    t0 = float(np.interp(h0, depth_ratio, time_s))
    t1 = float(np.interp(end, depth_ratio, time_s))
    if not t1 > t0:
        return math.nan, math.nan, None
    return (mean_over_window(time_s, force_N, t0, t1),
            mean_over_window(time_s, face_pressure_Pa, t0, t1), (h0, end))
