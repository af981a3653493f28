"""One command reproduces the paper: ``soilpen reproduce --out DIR [--quick]`` (issue 6).

:func:`reproduce` runs, in this order (docs/reproduce.md):

1. **Forward runs, one concurrent batch**: reversed experiments with flat and hemispherical heads
   over 50-450 m/s (paper, Figs. 1, 2, 4, 5, 7), a grid-convergence series of one of them
   (paper, section 2: the quasistationary force linear in R/m) and penetration by inertia of a
   hemispherical body (Figs. 6, 8);
2. **identification** of the shock adiabat and of sigma_y(p) on the data
   (:func:`soilpen.identify.pipeline.identify_dataset`; default the bundled SYNTHETIC dataset;
   Figs. 2, 3);
3. **depth predictions** from the quasistationary law of the hemisphere runs: the table of
   plateau forces (:class:`soilpen.depth.TableSpec`) and a Poncelet / quadratic law fitted to
   it (:func:`soilpen.laws.fit_from_force`), compared with the penetration by inertia (Fig. 6);
4. one **figure** per paper figure (Figs. 1-8, from the result files only), ``DIR/summary.json``
   with every number, and last ``DIR/report.html`` (:mod:`soilpen.report`).

Every simulation goes through :func:`soilpen.identify.runner.run_many` with the single cache
``DIR/cache``; running the same command again after an interruption redoes only the runs that
had not finished. Without a scheduler address one local Dask cluster (two worker processes) is
started for the whole reproduction and every batch is submitted to it.

Modes (:func:`plan_for`): ``"full"`` (the paper's range, hours), ``"quick"`` (coarse grids,
three velocities per head, a reduced identification: minutes) and ``"tiny"`` (m = 3, two
velocities, very short records: for the test suite only; its numbers mean nothing).
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, DataError

__all__ = [
    "DEFAULT_DATA",
    "FIGURES",
    "MODES",
    "REPORT_FILE",
    "ReproducePlan",
    "inertia_spec",
    "inertia_worker",
    "plan_for",
    "reproduce",
]

logger = logging.getLogger(__name__)

#: The bundled SYNTHETIC dataset of flat-head reversed experiments (docs/identification.md).
DEFAULT_DATA = Path(__file__).resolve().parent / "data" / "demo_reversed_flat.csv"
#: Modes of :func:`plan_for`.
MODES = ("full", "quick", "tiny")
REPORT_FILE = "report.html"
FIGURES_DIR = "figures"

#: Figure key -> (file under DIR/figures, caption: what the paper's figure shows and what ours
#: shows).
FIGURES: dict[str, tuple[str, str]] = {
    "fig1": ("fig1_flat_force_histories.png",
             "Fig. 1: resistance to penetration of a flat-nosed projectile, F/(rho0 V Vk S) "
             "against H/d (Vk = 120 m/s), reversed experiment at one constant V with three soil "
             "models as in the paper: the saturating yield curve of the dry_sand preset, the "
             "linear yield curve sigma0 + mu p (same sigma0 and mu) and the hydrodynamic "
             "approximation (no strength); plateau window shaded, peak marked, return of the "
             "container's reflections dotted."),
    "fig1b": ("fig1b_flat_force_histories_all_velocities.png",
              "Fig. 1 (all velocities): the flat-head histories at every velocity of the "
              "plan (saturating yield curve)."),
    "fig2": ("fig2_quasistationary_flat.png",
             "Fig. 2: quasistationary resistance of the flat head against impact velocity: "
             "data (means, 95 % Student-t intervals), calculations with the fitted yield forms "
             "(saturating, two-link, linear, with their objectives), error corridor."),
    "fig3": ("fig3_yield_curve.png",
             "Fig. 3: identified yield stress sigma_y against pressure p: nodes of the "
             "sequential broken line, fitted saturating / two-link / linear forms, corridor."),
    "fig4a": ("fig4a_hemisphere_force_histories.png",
              "Fig. 4a: resistance of the hemispherical head against H/d, S = pi (d sin phi)^2/4, "
              "phi = pi/3."),
    "fig4b": ("fig4b_hemisphere_vs_velocity.png",
              "Fig. 4b: quasistationary resistance of the hemispherical head against impact "
              "velocity (open markers: no plateau found, the value is the rule's estimate)."),
    "fig5a": ("fig5a_grid_flat.png",
              "Fig. 5a: deformed Lagrangian grid near the flat head (cells coloured by "
              "pressure); the cylindrical part of the projectile dashed. The cells at the "
              "face's edge wrap round the corner (the grid cannot slip there) and overlap the "
              "head; their stress loads the outermost face nodes and makes the force rise "
              "with depth (docs/reversed.md, 'Why the flat head's force rises')."),
    "fig5b": ("fig5b_grid_hemisphere.png",
              "Fig. 5b: deformed Lagrangian grid near the hemispherical head."),
    "fig6": ("fig6_depth_velocity.png",
             "Fig. 6: penetration depth H/d of the hemispherical body against impact velocity: "
             "curves from the quasistationary laws of the reversed runs (table and fitted "
             "law), points from the simulated penetration by inertia (open triangle: the run "
             "ended before the body stopped, a lower bound)."),
    "fig7": ("fig7_resistance_flat_hemisphere.png",
             "Fig. 7: normalised quasistationary resistance against velocity for the flat and "
             "the hemispherical heads (each normalised by its own S), with the data."),
    "fig8": ("fig8_inertia_resistance.png",
             "Fig. 8: resistance of the hemispherical head against penetration velocity: "
             "constant velocity (1: maximum, 2: quasistationary) dashed, penetration by "
             "inertia solid."),
    "convergence": ("convergence.png",
                    "Grid convergence (paper, section 2): forces against the cell size R/m with "
                    "the linear fit, the extrapolated limit and the paper's 3 % band."),
}

SYNTHETIC_STATEMENT = (
    "Every force in this report is SIMULATED by soilpen. The 'experimental' points are "
    "{data_kind}. No measured data of the paper is reproduced here: the paper's figures are "
    "reproduced in kind (same quantities, axes and normalisations), not in value.")


# --------------------------------------------------------------------------- the plan

@dataclass(frozen=True)
class ReproducePlan:
    """What :func:`reproduce` runs. SI units; every field carries its unit.

    Attributes
    ----------
    mode : str
        ``"full"``, ``"quick"`` or ``"tiny"`` (a label; the fields decide).
    cells_per_radius : int
        m of the flat and hemisphere reversed runs.
    velocities_m_s : tuple of float
        Impact velocities of the reversed runs of both heads [m/s].
    final_depth_ratio, container_ratio : float or None
        Final H/d and container inner diameter = length in d of those runs; None: the
        per-velocity table of :func:`soilpen.identify.yield_curve.reversed_settings`.
    max_final_depth_ratio : float or None
        Cap of the final H/d of those runs. On coarse grids the cells at the rim of the
        hemisphere are crushed beyond H/d of about 1.7 at 400 m/s, and the time step collapses
        (a run to 2 d at m = 6 did not end in 4 minutes; to 1.5 d it takes about 30 s).
    diameter_m : float
        Head diameter d [m] of every run (the bundled data: 0.02 m).
    identify_cells_per_radius : int
        m of the identification runs.
    identify_velocities : int or None
        Use at most this many velocities of the data (evenly spread, ends kept); None: all.
    identify_min_velocity_m_s : float or None
        Leave out the data below this velocity [m/s]. Quick mode: 150 m/s. On the coarse grid
        of the quick identification (m = 4) the forces of the 48 m/s data (made on m = 10) are
        out of reach (the simulated force stays 7 % above them however small the slope), the
        first node then gets a zero slope, and the next slope search climbs to slopes (above
        5) whose runs did not end in minutes.
    identify_corridor, identify_adiabat : bool
        Error corridor (two more identifications); adiabat from the peak forces.
    adiabat_iterations : int
        Simulation corrections of A, b.
    identify_delta : float
        Force tolerance of each slope search.
    identify_max_evaluations : int
        Runs per slope search.
    identify_final_depth_ratio, identify_container_ratio : float or None
        Overrides of the identification runs' record (None: the table).
    peak_depth_ratio : float
        Final H/d of the short runs that refine the adiabat.
    convergence_head : str
    convergence_velocity_m_s : float
    convergence_cells_per_radius : tuple of int
        The grid series (one case, several m).
    inertia_cells_per_radius : int
    inertia_velocities_m_s : tuple of float
        Impact velocities of the penetrations by inertia (hemisphere) [m/s].
    inertia_mass_kg : float
        Mass of the body [kg].
    inertia_final_depth_ratio : float
        Deepest H/d of those runs (the domain is 3 d deeper).
    inertia_domain_radius_ratio : float
        Radius of the half-space domain in d.
    depth_velocities_m_s : tuple of float
        Impact velocities of the table of law-predicted depths [m/s].
    """

    mode: str
    cells_per_radius: int
    velocities_m_s: tuple[float, ...]
    final_depth_ratio: float | None
    container_ratio: float | None
    max_final_depth_ratio: float | None
    identify_cells_per_radius: int
    identify_velocities: int | None
    identify_min_velocity_m_s: float | None
    identify_corridor: bool
    identify_adiabat: bool
    adiabat_iterations: int
    identify_delta: float
    identify_max_evaluations: int
    identify_final_depth_ratio: float | None
    identify_container_ratio: float | None
    peak_depth_ratio: float
    convergence_head: str
    convergence_velocity_m_s: float
    convergence_cells_per_radius: tuple[int, ...]
    inertia_cells_per_radius: int
    inertia_velocities_m_s: tuple[float, ...]
    inertia_mass_kg: float
    inertia_final_depth_ratio: float
    inertia_domain_radius_ratio: float
    depth_velocities_m_s: tuple[float, ...]
    diameter_m: float = 0.02

    def __post_init__(self) -> None:
        if len(self.velocities_m_s) < 2 or any(v <= 0 for v in self.velocities_m_s):
            raise ConfigError(f"velocities_m_s: need at least two positive velocities, got "
                              f"{self.velocities_m_s}")
        if len(self.convergence_cells_per_radius) < 2:
            raise ConfigError("convergence_cells_per_radius: a series needs at least two grids")
        if not self.inertia_velocities_m_s:
            raise ConfigError("inertia_velocities_m_s: give at least one impact velocity")
        if self.identify_velocities is not None and self.identify_velocities < 2:
            raise ConfigError("identify_velocities: at least 2 (or None for all)")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def plan_for(mode: str) -> ReproducePlan:
    """The plan of a mode: ``"full"``, ``"quick"`` or ``"tiny"`` (module docstring).

    Full: m = 10 for the reversed runs and the identification (the grid the bundled data was
    made on), 9 velocities 50-450 m/s per head, corridor and adiabat, the series
    m = 5, 10, 20, 40 at 335 m/s (the velocity of the paper's Fig. 1), penetration by inertia at
    250, 350 and 500 m/s (Fig. 8) on m = 10. Quick: m = 6, 100 / 250 / 400 m/s, a reduced
    identification (m = 4, three velocities, no corridor, and the preset's adiabat kept: the 1D
    estimate from the bundled peaks, made on m = 10 and 28 % above the 1D value at 335 m/s,
    gives A and b so high that no yield slope brings the m = 4 forces down to the data, and one
    simulation correction on m = 4, where the peak is about twice the 1D value, gives an adiabat
    whose link to the power law is not monotone), the series m = 4, 6, 8 at 250 m/s, one
    penetration by inertia on m = 4 to H/d = 2. Tiny: m = 3 everywhere, two velocities, records
    of 0.3 d.
    """
    if mode == "full":
        return ReproducePlan(
            mode="full", cells_per_radius=10,
            velocities_m_s=(50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 335.0, 400.0, 450.0),
            final_depth_ratio=None, container_ratio=None, max_final_depth_ratio=1.5,
            identify_cells_per_radius=10, identify_velocities=None,
            identify_min_velocity_m_s=None, identify_corridor=True,
            identify_adiabat=True, adiabat_iterations=1, identify_delta=0.02,
            identify_max_evaluations=14, identify_final_depth_ratio=None,
            identify_container_ratio=None, peak_depth_ratio=0.1,
            convergence_head="flat", convergence_velocity_m_s=335.0,
            convergence_cells_per_radius=(5, 10, 20, 40),
            inertia_cells_per_radius=10, inertia_velocities_m_s=(250.0, 350.0, 500.0),
            inertia_mass_kg=0.1, inertia_final_depth_ratio=8.0,
            inertia_domain_radius_ratio=4.0,
            depth_velocities_m_s=(50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0,
                                  450.0))
    if mode == "quick":
        return ReproducePlan(
            mode="quick", cells_per_radius=6, velocities_m_s=(100.0, 250.0, 400.0),
            final_depth_ratio=None, container_ratio=None, max_final_depth_ratio=1.5,
            identify_cells_per_radius=4, identify_velocities=3,
            identify_min_velocity_m_s=150.0, identify_corridor=False,
            identify_adiabat=False, adiabat_iterations=0, identify_delta=0.03,
            identify_max_evaluations=8, identify_final_depth_ratio=None,
            identify_container_ratio=None, peak_depth_ratio=0.3,
            convergence_head="flat", convergence_velocity_m_s=250.0,
            convergence_cells_per_radius=(4, 6, 8),
            inertia_cells_per_radius=4, inertia_velocities_m_s=(250.0,),
            inertia_mass_kg=0.1, inertia_final_depth_ratio=2.0,
            inertia_domain_radius_ratio=4.0,
            depth_velocities_m_s=(100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0))
    if mode == "tiny":
        return ReproducePlan(
            mode="tiny", cells_per_radius=3, velocities_m_s=(150.0, 300.0),
            final_depth_ratio=0.3, container_ratio=3.0, max_final_depth_ratio=None,
            identify_cells_per_radius=3, identify_velocities=2,
            identify_min_velocity_m_s=None, identify_corridor=False,
            identify_adiabat=False, adiabat_iterations=0, identify_delta=0.2,
            identify_max_evaluations=3, identify_final_depth_ratio=0.3,
            identify_container_ratio=3.0, peak_depth_ratio=0.2,
            convergence_head="flat", convergence_velocity_m_s=300.0,
            convergence_cells_per_radius=(3, 4),
            inertia_cells_per_radius=3, inertia_velocities_m_s=(250.0,),
            inertia_mass_kg=0.1, inertia_final_depth_ratio=0.3,
            inertia_domain_radius_ratio=2.0,
            depth_velocities_m_s=(150.0, 200.0, 250.0, 300.0))
    raise ConfigError(f"mode: unknown reproduce mode {mode!r}; known: {', '.join(MODES)}")


# --------------------------------------------------------------------------- inertia worker

def inertia_spec(settings: Any) -> dict[str, Any]:
    """The runner spec of one penetration by inertia: ``{"scenario": "inertia", "settings":
    InertiaSettings.model_dump(mode="json")}`` (every default resolved: stable digests)."""
    return {"scenario": "inertia", "settings": settings.model_dump(mode="json")}


def inertia_worker(spec: Mapping[str, Any], run_dir: str | Path) -> dict[str, Any]:
    """Run the penetration by inertia of ``spec`` into ``run_dir`` (for ``run_many``).

    Module level, so that Dask pickles it by reference. Returns the results of the run's
    ``summary.json`` (:func:`soilpen.scenarios.inertia.run_inertia`; a mesh failure or a time
    step collapse is a result, not an error).
    """
    from soilpen.config import validate_model
    from soilpen.scenarios.inertia import InertiaSettings, run_inertia

    if not isinstance(spec, Mapping) or spec.get("scenario") != "inertia":
        raise ConfigError("spec.scenario: expected 'inertia'")
    unknown = sorted(set(spec) - {"scenario", "settings"})
    if unknown:
        raise ConfigError(f"spec: unknown key {unknown[0]!r}")
    settings = validate_model(InertiaSettings, spec.get("settings"), source="spec.settings")
    return run_inertia(settings, Path(run_dir), None)


# --------------------------------------------------------------------------- progress

ProgressCallback = Callable[[int, int, int, str], None]


class _Progress:
    """One count of runs across every batch and stage; stage messages through the same
    callback (``progress(done, running, total, message)``) and the log."""

    def __init__(self, callback: ProgressCallback | None) -> None:
        self.callback = callback
        self.done_before = 0
        self.total_before = 0
        self.stage = ""
        self.executed = 0

    def stage_message(self, text: str) -> None:
        self.stage = text
        logger.info("reproduce: %s", text)
        if self.callback is not None:
            self.callback(self.done_before, 0, max(self.total_before, self.done_before),
                          text)

    def batch(self) -> Callable[[int, int, int, str], None]:
        before_done, before_total = self.done_before, self.total_before

        def report(done: int, running: int, total: int, message: str) -> None:
            self.done_before = before_done + done
            self.total_before = before_total + total
            if self.callback is not None:
                self.callback(before_done + done, running, before_total + total,
                              f"{self.stage}: {message}")

        return report


# --------------------------------------------------------------------------- helpers

def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _reduced_dataset(ds: Any, count: int | None, folder: Path,
                     min_velocity_m_s: float | None = None) -> tuple[Path, list[float]]:
    """The dataset's CSV, or a copy with only ``count`` of its flat-head velocities at or above
    ``min_velocity_m_s`` (evenly spread, lowest and highest kept) written into ``folder`` with
    its metadata."""
    every = sorted({s.velocity_m_s for s in ds.shots if s.head == "flat"})
    velocities = [v for v in every if min_velocity_m_s is None or v >= min_velocity_m_s]
    if len(velocities) < 2:
        raise DataError(f"{ds.path}: the identification needs flat-head shots at two or more "
                        f"velocities (at or above {min_velocity_m_s} m/s), got {velocities}")
    if count is None or count >= len(velocities):
        if len(velocities) == len(every):
            return ds.path, velocities
        count = len(velocities)
    idx = sorted({round(float(x)) for x in np.linspace(0, len(velocities) - 1, count)})
    keep = {velocities[i] for i in idx}
    lines = {s.line for s in ds.shots if s.head == "flat" and s.velocity_m_s in keep}
    text = ds.path.read_text(encoding="utf-8-sig").splitlines()
    header_seen = False
    out_lines = []
    for lineno, line in enumerate(text, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            out_lines.append(line)
        elif not header_seen:
            header_seen = True
            out_lines.append(line)
        elif lineno in lines:
            out_lines.append(line)
    from soilpen.io.results import atomic_write_text

    folder.mkdir(parents=True, exist_ok=True)
    name = ds.path.stem + "_reduced"
    csv_path = folder / f"{name}.csv"
    meta_path = folder / f"{name}{''.join(ds.metadata_path.suffixes[-2:])}"
    atomic_write_text(meta_path, ds.metadata_path.read_text(encoding="utf-8"))
    atomic_write_text(csv_path, "\n".join(out_lines) + "\n")
    return csv_path, sorted(keep)


def _reversed_base(plan: ReproducePlan, head: str, velocity: float, m: int,
                   snapshot: bool) -> Any:
    from soilpen.identify.yield_curve import reversed_settings
    from soilpen.scenarios.reversed import ReversedSettings

    kw = reversed_settings(velocity, cells_per_radius=m, diameter_m=plan.diameter_m, head=head,
                           container_diameter_ratio=plan.container_ratio,
                           final_depth_ratio=plan.final_depth_ratio)
    if plan.max_final_depth_ratio is not None:
        kw["final_depth_ratio"] = min(kw["final_depth_ratio"], plan.max_final_depth_ratio)
    if snapshot:
        # the deformed grid at the end of the record (Fig. 5)
        kw["snapshot_depth_ratios"] = (kw["final_depth_ratio"],)
    return ReversedSettings(**kw)


_REVERSED_KEYS = (
    "head", "velocity_m_s", "cells_per_radius", "peak_force_N", "peak_force_normalized",
    "quasistationary_force_N", "quasistationary_force_normalized", "plateau_found",
    "plateau_depth_ratio", "mean_face_pressure_Pa", "reference_area_m2",
    "reflection_depth_ratio", "max_depth_ratio_reached", "energy_error_relative", "cells",
    "cycles", "wall_time_s")

_INERTIA_KEYS = (
    "head", "impact_velocity_m_s", "mass_kg", "cells_per_radius", "depth_m", "depth_ratio",
    "final_velocity_m_s", "stopped_reason", "peak_force_N", "peak_force_normalized",
    "depth_of_peak_m", "reflection_depth_ratio", "reflections_before_end",
    "energy_balance_relative", "cells", "cycles", "wall_time_s")


def _row(result: Mapping[str, Any], keys: Sequence[str], digest: str,
         elapsed: float | None) -> dict[str, Any]:
    row = {k: result.get(k) for k in keys if k in result}
    row["digest"] = digest
    row["run_dir"] = f"cache/{digest}"
    row["run_elapsed_s"] = elapsed
    return row


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


# --------------------------------------------------------------------------- depth laws

def _depth_laws(hemi_rows: Sequence[Mapping[str, Any]], plan: ReproducePlan
                ) -> tuple[list[Any], dict[str, Any], list[str]]:
    """Resistance laws of the hemispherical head from its reversed runs: the table of plateau
    forces and a least-squares law (Poncelet with fewer than four velocities, the general
    quadratic otherwise; paper eqs. (1), (2))."""
    from soilpen.depth import law_from_dict
    from soilpen.laws import fit_from_force

    notes: list[str] = []
    pts = sorted((float(r["velocity_m_s"]), float(r["quasistationary_force_N"]),
                  bool(r.get("plateau_found"))) for r in hemi_rows
                 if _finite(r.get("quasistationary_force_N")))
    info: dict[str, Any] = {"velocity_m_s": [p[0] for p in pts],
                            "quasistationary_force_N": [p[1] for p in pts],
                            "plateau_found": [p[2] for p in pts]}
    if not all(p[2] for p in pts):
        notes.append("some hemisphere runs found no plateau: their forces are the plateau "
                     "rule's estimates and enter the laws as such")
    laws: list[Any] = []
    if len(pts) < 2:
        notes.append(f"only {len(pts)} hemisphere run(s) with a quasistationary force: no "
                     "depth law")
        return laws, info, notes
    v = np.array([p[0] for p in pts])
    f = np.array([p[1] for p in pts])
    laws.append(law_from_dict({"kind": "table", "name": "reversed_table",
                               "description": "quasistationary forces of the reversed runs "
                                              "(hemisphere)",
                               "velocity_m_s": tuple(v.tolist()),
                               "quasistationary_force_N": tuple(f.tolist()),
                               "head": "hemisphere", "diameter_m": plan.diameter_m},
                              source="reproduce", name="reversed_table"))
    form = "quadratic" if v.size >= 4 else "poncelet"
    a1 = 0.0
    if v.size == 2:
        # two points fix Poncelet's two coefficients exactly (no least squares, no errors)
        a2, a0 = (float(x) for x in np.linalg.solve(np.column_stack([v * v, np.ones(2)]), f))
        residual = 0.0
        notes.append("Poncelet law through the two hemisphere points (exact, no fit)")
    else:
        fit = fit_from_force(v, f, 1.0, form)  # mass 1 kg: coefficients are a2, a1, a0 in N
        c = fit.coefficients
        a2 = float(c.get("alpha_1_m", 0.0))
        a1 = float(c.get("beta_1_s", 0.0))
        a0 = float(c.get("gamma_m_s2", 0.0))
        residual = float(fit.residual_norm)
    info["fitted_law"] = {"form": form, "a2_N_s2_m2": a2, "a1_N_s_m": a1, "a0_N": a0,
                          "residual_norm_N": residual}
    if min(a2, a1, a0) < 0.0 or a2 == a1 == a0 == 0.0:
        notes.append("the fitted law has a negative or no resistance term: left out")
    else:
        laws.append(law_from_dict({"kind": "quadratic_force", "name": f"fitted_{form}",
                                   "description": f"{form} law fitted to the reversed runs' "
                                                  "quasistationary forces (hemisphere)",
                                   "head": "hemisphere", "diameter_m": plan.diameter_m,
                                   "a2_N_s2_m2": a2, "a1_N_s_m": a1, "a0_N": a0},
                                  source="reproduce", name=f"fitted_{form}"))
    return laws, info, notes


def _depth_predictions(laws: Sequence[Any], plan: ReproducePlan,
                       inertia_rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    from soilpen.depth import predict_depth

    velocities = sorted(set(plan.depth_velocities_m_s)
                        | {float(r["impact_velocity_m_s"]) for r in inertia_rows})
    rows = []
    for law in laws:
        for v0 in velocities:
            row: dict[str, Any] = {"law": law.name, "velocity_m_s": v0,
                                   "mass_kg": plan.inertia_mass_kg}
            try:
                p = predict_depth("hemisphere", plan.diameter_m, plan.inertia_mass_kg, v0, law)
            except ConfigError as exc:  # e.g. above the table's last velocity
                row.update({"depth_m": None, "depth_over_diameter": None,
                            "time_to_stop_s": None, "note": str(exc)})
            else:
                row.update({"depth_m": p.depth_m, "depth_over_diameter": p.depth_over_diameter,
                            "time_to_stop_s": p.time_to_stop_s, "note": ""})
            rows.append(row)
    return rows


# --------------------------------------------------------------------------- figures

def _figures(out: Path, flat_dirs: list[Path], hemi_dirs: list[Path], inertia_dirs: list[Path],
             ident_dir: Path, convergence: Mapping[str, Any], laws: Sequence[Any],
             dataset: Any, plan: ReproducePlan,
             variants: Sequence[tuple[str, Path]]) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from soilpen.identify.pipeline import FIG2_FILE, FIG3_FILE
    from soilpen.io.results import atomic_path
    from soilpen.plots import (
        plot_convergence,
        plot_force_histories,
        plot_grid,
        plot_quasistationary_vs_velocity,
    )
    from soilpen.plots_penetration import figure_depth_velocity, figure_resistance_velocity

    folder = out / FIGURES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = {k: folder / name for k, (name, _) in FIGURES.items()}
    plot_force_histories([d for _, d in variants], path["fig1"],
                         labels=[f"flat, V = {plan.convergence_velocity_m_s:g} m/s, {name}"
                                 for name, _ in variants])
    plot_force_histories(flat_dirs, path["fig1b"])
    for key, src in (("fig2", FIG2_FILE), ("fig3", FIG3_FILE)):
        with atomic_path(path[key]) as tmp:
            shutil.copyfile(ident_dir / src, tmp)
    plot_force_histories(hemi_dirs, path["fig4a"])
    plot_quasistationary_vs_velocity(hemi_dirs, path["fig4b"])
    for key, dirs in (("fig5a", flat_dirs), ("fig5b", hemi_dirs)):
        last = dirs[-1]  # the fastest run: the most deformed grid
        snaps = sorted(last.glob("snapshot_H*.vtu")) or sorted(last.glob("*.vtu"))
        if not snaps:
            raise DataError(f"{last}: no grid snapshot for Fig. 5")
        plot_grid(snaps[-1], path[key])
    for key, make in (
            ("fig6", lambda p: figure_depth_velocity(
                inertia_dirs, laws=list(laws), head="hemisphere", diameter_m=plan.diameter_m,
                mass_kg=plan.inertia_mass_kg,
                velocity_range_m_s=(min(plan.depth_velocities_m_s),
                                    max(plan.depth_velocities_m_s)), out_path=p)),
            ("fig8", lambda p: figure_resistance_velocity(inertia_dirs, hemi_dirs,
                                                          out_path=p))):
        with atomic_path(path[key]) as tmp:
            plt.close(make(tmp))
    plot_quasistationary_vs_velocity([*flat_dirs, *hemi_dirs], path["fig7"],
                                     experiment=dataset)
    plot_convergence(convergence, path["convergence"])
    return {k: f"{FIGURES_DIR}/{p.name}" for k, p in path.items()}


# --------------------------------------------------------------------------- reproduce

def reproduce(out_dir: str | Path, *, quick: bool = False, data: str | Path | None = None,
              scheduler_address: str | None = None,
              progress: ProgressCallback | None = None,
              plan: ReproducePlan | None = None) -> dict[str, Any]:
    """Reproduce the paper's calculations and figures into ``out_dir`` (module docstring).

    Parameters
    ----------
    out_dir : path-like
        ``DIR``: ``DIR/cache`` (every run; keep it to resume), ``DIR/identification``,
        ``DIR/inputs`` (a reduced dataset in quick mode), ``DIR/figures/*.png``,
        ``DIR/summary.json``, and last ``DIR/report.html``. Both files are removed at the
        start, so their presence means a complete reproduction.
    quick : bool
        The quick plan (:func:`plan_for`) instead of the full one.
    data : path-like, optional
        Dataset CSV of flat-head reversed experiments with its metadata
        (docs/data_format.md); default the bundled synthetic dataset :data:`DEFAULT_DATA`.
    scheduler_address : str, optional
        None: one local Dask cluster of two processes for the whole run; ``"synchronous"``:
        in this process; an address: that cluster (its workers must see ``DIR``).
    progress : callable, optional
        ``progress(done, running, total, message)`` over all runs, with stage messages
        (e.g. :func:`soilpen.identify.runner.rich_run_progress`).
    plan : ReproducePlan, optional
        Overrides ``quick`` (e.g. ``plan_for("tiny")`` in tests).

    Returns
    -------
    dict
        The ``results`` of ``DIR/summary.json``.

    Raises
    ------
    ConfigError, DataError
        Bad plan or data (before any run).
    RunError
        A simulation failed; finished runs stay in the cache, and the same call resumes.
    """
    from soilpen.config import validate_model
    from soilpen.experiments.data import load_dataset
    from soilpen.identify.pipeline import identify_dataset
    from soilpen.identify.runner import RunCache, run_many, shared_scheduler
    from soilpen.io.results import prepare_out_dir, provenance, to_jsonable, write_summary
    from soilpen.report import write_report
    from soilpen.scenarios.convergence import fit_summary
    from soilpen.scenarios.inertia import InertiaSettings
    from soilpen.scenarios.reversed import ReversedSettings
    from soilpen.scenarios.reversed_worker import reversed_spec, reversed_worker

    plan = plan if plan is not None else plan_for("quick" if quick else "full")
    data_path = Path(data) if data is not None else DEFAULT_DATA
    dataset = load_dataset(data_path)  # a malformed dataset fails before any run
    out = prepare_out_dir(out_dir)
    (out / REPORT_FILE).unlink(missing_ok=True)
    cache = RunCache(out / "cache")
    prog = _Progress(progress)
    timing: dict[str, float] = {}
    t_all = time.perf_counter()

    # ---- stage 1: reversed runs of both heads, the grid series and penetration by inertia
    prog.stage_message("stage 1/4: reversed runs (flat, hemisphere), grid series, "
                       "penetration by inertia")
    t0 = time.perf_counter()
    heads = {h: [_reversed_base(plan, h, v, plan.cells_per_radius, True)
                 for v in plan.velocities_m_s] for h in ("flat", "hemisphere")}
    conv_base = _reversed_base(plan, plan.convergence_head, plan.convergence_velocity_m_s,
                               plan.cells_per_radius, True).model_dump()
    conv_settings = [validate_model(ReversedSettings, {**conv_base, "cells_per_radius": m},
                                    source=f"convergence m={m}")
                     for m in sorted(plan.convergence_cells_per_radius)]
    inertia_settings = [InertiaSettings(
        head="hemisphere", diameter_m=plan.diameter_m, mass_kg=plan.inertia_mass_kg,
        velocity_m_s=v, cells_per_radius=plan.inertia_cells_per_radius,
        final_depth_ratio=plan.inertia_final_depth_ratio,
        domain_radius_ratio=plan.inertia_domain_radius_ratio)
        for v in plan.inertia_velocities_m_s]
    # Fig. 1: the same flat run with the linear yield curve and without strength
    preset = conv_settings[0].resolved_material()
    yc = preset.yield_curve
    linear = {"form": "linear", "sigma0_Pa": float(getattr(yc, "sigma0_Pa", 0.0)),
              "mu": float(getattr(yc, "mu", 1.14))}
    variant_base = _reversed_base(plan, "flat", plan.convergence_velocity_m_s,
                                  plan.cells_per_radius, True)
    variant_settings = [
        validate_model(ReversedSettings, {**variant_base.model_dump(),
                                          "material": preset.with_yield(linear).model_dump(
                                              mode="json")}, source="linear yield run"),
        validate_model(ReversedSettings, {**variant_base.model_dump(), "yield_form": "none"},
                       source="hydrodynamic run")]
    reversed_specs = [reversed_spec(s) for s in (*heads["flat"], *heads["hemisphere"],
                                                 *conv_settings, *variant_settings)]
    i_specs = [inertia_spec(s) for s in inertia_settings]
    cached_before = sum(cache.is_finished(s) for s in (*reversed_specs, *i_specs))

    # one local cluster for the whole reproduction, or the address
    with shared_scheduler(scheduler_address) as address:
        # Two calls of one batch each: run_many takes one worker function. The longest runs
        # (low velocities) come first in each, so the two workers stay busy.
        run_many(reversed_specs, reversed_worker, cache_dir=cache.root,
                 scheduler_address=address, progress=prog.batch(), label="reversed")
        run_many(i_specs, inertia_worker, cache_dir=cache.root, scheduler_address=address,
                 progress=prog.batch(), label="inertia")
        timing["stage1_runs_s"] = time.perf_counter() - t0

        # ---- stage 2: identification
        prog.stage_message("stage 2/4: identification of the adiabat and sigma_y(p)")
        t0 = time.perf_counter()
        ident_csv, ident_velocities = _reduced_dataset(dataset, plan.identify_velocities,
                                                       out / "inputs",
                                                       plan.identify_min_velocity_m_s)
        overrides: dict[str, Any] = {}
        if plan.identify_final_depth_ratio is not None:
            overrides["final_depth_ratio"] = plan.identify_final_depth_ratio
        if plan.identify_container_ratio is not None:
            overrides["container_diameter_ratio"] = plan.identify_container_ratio
        ident_cb = prog.batch()
        ident = identify_dataset(
            ident_csv, out / "identification",
            cells_per_radius=plan.identify_cells_per_radius, delta=plan.identify_delta,
            scheduler_address=address, progress=ident_cb,
            identify_adiabat=plan.identify_adiabat,
            adiabat_iterations=plan.adiabat_iterations, corridor=plan.identify_corridor,
            cache_dir=cache.root, max_evaluations=plan.identify_max_evaluations,
            settings_overrides=overrides, peak_depth_ratio=plan.peak_depth_ratio)
        timing["stage2_identification_s"] = time.perf_counter() - t0

    # ---- collect the runs (from the cache: files, not live state)
    def rows(specs: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[dict[str, Any]]:
        out_rows = []
        for spec in specs:
            rec = cache.record(spec)
            if rec is None:
                raise DataError(f"{cache.run_dir(spec)}: run not finished")
            out_rows.append(_row(rec["result"], keys, rec["digest"], rec.get("elapsed_s")))
        return out_rows

    n_flat = len(heads["flat"])
    n_heads = 2 * n_flat
    flat_rows = rows(reversed_specs[:n_flat], _REVERSED_KEYS)
    hemi_rows = rows(reversed_specs[n_flat:n_heads], _REVERSED_KEYS)
    n_conv = len(conv_settings)
    conv_rows = rows(reversed_specs[n_heads:n_heads + n_conv], _REVERSED_KEYS)
    variant_specs = [reversed_spec(variant_base), *reversed_specs[n_heads + n_conv:]]
    variant_names = [f"{type(yc).__name__.removesuffix('Yield').lower()} yield (preset)",
                     f"linear yield, mu = {linear['mu']:g}", "hydrodynamic (no strength)"]
    variant_rows = [{"soil_model": name, **row} for name, row in
                    zip(variant_names, rows(variant_specs, _REVERSED_KEYS), strict=True)]
    inertia_rows = rows(i_specs, _INERTIA_KEYS)

    # ---- stage 3: depth predictions
    prog.stage_message("stage 3/4: depth predictions from the quasistationary laws")
    t0 = time.perf_counter()
    laws, law_info, depth_notes = _depth_laws(hemi_rows, plan)
    predictions = _depth_predictions(laws, plan, inertia_rows)
    comparison = []
    for r in inertia_rows:
        v0 = float(r["impact_velocity_m_s"])
        entry: dict[str, Any] = {"impact_velocity_m_s": v0,
                                 "simulated_depth_ratio": r.get("depth_ratio"),
                                 "simulation_stopped_reason": r.get("stopped_reason"),
                                 "simulated_depth_is_lower_bound":
                                     r.get("stopped_reason") != "stopped"}
        for p in predictions:
            if p["velocity_m_s"] == v0:
                entry[f"{p['law']}_depth_ratio"] = p["depth_over_diameter"]
        comparison.append(entry)
    timing["stage3_depth_s"] = time.perf_counter() - t0

    # ---- convergence fit (the series' runs are in the cache)
    grid_ms = [int(r["cells_per_radius"]) for r in conv_rows]
    qs_fit = fit_summary(grid_ms, [r.get("quasistationary_force_N") for r in conv_rows])
    peak_fit = fit_summary(grid_ms, [r.get("peak_force_N") for r in conv_rows])
    convergence = {
        "head": plan.convergence_head, "velocity_m_s": plan.convergence_velocity_m_s,
        "cells_per_radius": grid_ms, "quasistationary_force": qs_fit, "peak_force": peak_fit,
        "grids": conv_rows,
    }

    # ---- stage 4: figures, summary, report
    prog.stage_message("stage 4/4: figures, summary.json, report.html")
    t0 = time.perf_counter()
    run_dir = cache.run_dir
    figures = _figures(out, [run_dir(s) for s in reversed_specs[:n_flat]],
                       [run_dir(s) for s in reversed_specs[n_flat:n_heads]],
                       [run_dir(s) for s in i_specs], out / "identification", convergence,
                       laws, load_dataset(ident_csv), plan,
                       list(zip(variant_names, [run_dir(s) for s in variant_specs],
                                strict=True)))
    timing["stage4_figures_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_all

    meta = dataset.metadata
    data_kind = ("SYNTHETIC: simulated by soilpen with scatter added, not measured "
                 f"(source: {meta.source})" if meta.synthetic else
                 f"the user's dataset {data_path.name} (source: {meta.source}; metadata says "
                 "synthetic = false)")
    reduced = []
    if len(ident_velocities) < len(
            {s.velocity_m_s for s in dataset.shots if s.head == "flat"}):
        reduced.append(f"only {len(ident_velocities)} velocities of the data "
                       f"({', '.join(f'{v:g}' for v in ident_velocities)} m/s)")
    if not plan.identify_corridor:
        reduced.append("no error corridor")
    if not plan.identify_adiabat:
        reduced.append("no adiabat identification (the preset's A, b kept)")
    elif plan.adiabat_iterations == 0:
        reduced.append("adiabat: the uniaxial estimate only, checked by one batch, not refined")
    reduced.append(f"m = {plan.identify_cells_per_radius}")
    ident_results = {
        "reduced": plan.mode != "full",
        "description": ("full identification" if plan.mode == "full" else
                        "REDUCED identification (" + "; ".join(reduced) + ")"),
        "dataset": str(ident_csv),
        "velocity_m_s": ident_velocities,
        "cells_per_radius": plan.identify_cells_per_radius,
        "adiabat": (None if ident.get("adiabat") is None else
                    {k: ident["adiabat"].get(k) for k in ("intercept_m_s", "slope", "method")}
                    | {k: ident["adiabat"].get(k) for k in ("one_d_estimate",
                                                            "uniaxial_estimate")}),
        "experiment": ident["experiment"],
        "nodes_mean": [{k: n.get(k) for k in ("velocity_m_s", "pressure_Pa",
                                              "yield_stress_Pa", "slope", "target_force_N",
                                              "force_N", "relative_error",
                                              "converged", "plateau_found") if k in n}
                       for n in ident["nodes"]["mean"]],
        "fitted_forms": {name: {"parameters": fit["parameters"],
                                "objective": fit["objective"],
                                "quasistationary_force_N": fit["quasistationary_force_N"]}
                         for name, fit in ident["fitted_forms"].items()},
        "runs_distinct": ident.get("runs_distinct"),
        "warnings": ident.get("warnings", []),
        "summary_file": "identification/summary.json",
    }
    n_cached = sum(1 for p in cache.root.iterdir() if (p / "result.json").is_file())
    results = {
        "mode": plan.mode,
        "statement": SYNTHETIC_STATEMENT.format(data_kind=data_kind),
        "data": {"path": str(data_path.resolve()), "sha256": _file_digest(data_path),
                 "synthetic": bool(meta.synthetic), "source": meta.source,
                 "description": getattr(meta, "description", "")},
        "reversed": {"flat": flat_rows, "hemisphere": hemi_rows,
                     "flat_soil_models": variant_rows},
        "identification": ident_results,
        "convergence": convergence,
        "inertia": inertia_rows,
        "depth": {"laws": law_info, "predictions": predictions,
                  "comparison_with_inertia": comparison, "notes": depth_notes},
        "figures": figures,
        "figure_captions": {k: FIGURES[k][1] for k in figures},
        "runs": {"stage1_specs": len(reversed_specs) + len(i_specs),
                 "stage1_from_cache_at_start": cached_before,
                 "finished_in_cache": n_cached},
        "timing_s": timing,
    }
    inputs = {"command": "reproduce", "plan": plan.to_dict(),
              "data": str(data_path.resolve()), "data_sha256": _file_digest(data_path),
              "scheduler_address": scheduler_address or "local cluster"}
    results = to_jsonable(results, nonfinite="null", where="results")
    write_summary(out, results, inputs)
    write_report(out)
    prog.stage_message(f"done: {out / REPORT_FILE}")
    logger.info("reproduce: provenance %s", provenance().get("soilpen_version"))
    return results
