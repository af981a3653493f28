"""Identification of a dataset: adiabat, yield curve with its corridor, fitted forms, files.

:func:`identify_dataset` is the Python face of ``soilpen identify DATA.csv --out DIR``
(paper, section 1; DESIGN section 6; docs/identification.md):

1. load the dataset (:func:`soilpen.experiments.data.load_dataset`): group means and 95 %
   Student-t intervals of the quasistationary and peak forces of one (head, diameter) series;
2. shock adiabat A, b from the peak forces (:mod:`soilpen.identify.adiabat`): the 1D estimate,
   refined by short simulations on the same grid; the soil of all later runs uses it;
3. sequential yield identification (:mod:`soilpen.identify.yield_curve`) for the means
   and, concurrently, for the lower and upper ends of the intervals (the
   error corridor), each of their nodes guided by the mean's at that velocity;
4. the saturating, two-link and linear forms fitted to the nodes, and their objectives
   ``sum |F_i - F*_i| / |F*_i|`` recomputed by simulation (started as soon as the mean
   series has finished, beside the corridor's last searches);
5. ``DIR/yield_curve.csv``, ``DIR/fig2_quasistationary_force.png``,
   ``DIR/fig3_yield_curve.png`` and, last, ``DIR/summary.json``.

Every run goes through :func:`soilpen.identify.runner.run_many` with the cache
``DIR/cache`` (or ``cache_dir``), so a rerun or a resumed identification redoes nothing that
finished. Without a scheduler address one local Dask cluster is started for the whole
identification and every batch is submitted to it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, DataError
from soilpen.identify.adiabat import AdiabatFit, estimate_adiabat_1d, refine_adiabat, with_adiabat
from soilpen.identify.runner import shared_scheduler
from soilpen.identify.yield_curve import (
    IDENTIFICATION_CFL,
    IDENTIFICATION_TIME_INTEGRATION,
    FollowUpRun,
    SequentialIdentification,
    YieldIdentification,
    evaluate_yield,
    fit_linear,
    fit_saturating,
    fit_two_link,
    identify_yield_curves,
    objective,
    reversed_settings,
    reversed_spec,
    trial_worker,
    usable_force_N,
    windowed_settings,
)
from soilpen.soil.model import GrigoryanSoil, LinearYield
from soilpen.soil.presets import get_preset
from soilpen.solver.stepper import TIME_INTEGRATIONS

__all__ = ["PEAK_CONTAINER_DIAMETER_RATIO", "PEAK_DEPTH_RATIO", "YIELD_CURVE_FILE",
           "identify_dataset", "peak_run_depth_ratio", "peak_run_settings",
           "plot_identification"]

YIELD_CURVE_FILE = "yield_curve.csv"
#: Shortest final H/d of the adiabat's short runs (:func:`peak_run_depth_ratio`).
PEAK_DEPTH_RATIO = 0.1
FIG2_FILE = "fig2_quasistationary_force.png"
FIG3_FILE = "fig3_yield_curve.png"
FORMS = ("saturating", "two_link", "linear")

ProgressCallback = Callable[[int, int, int, str], None]


def peak_run_depth_ratio(cells_per_radius: int) -> float:
    """Final H/d of the adiabat's short runs on a grid of m cells per radius:
    ``max(PEAK_DEPTH_RATIO, 1 / m)``. A flat head's first-contact peak comes after a fixed
    number of cycles, by H/d 0.5 / m at most (m = 10 to 160, 48 to 335 m/s:
    benchmarks/peak_grid_series.py, docs/identification.md "The first-contact peak on a grid
    series"), so the peak falls in the first half of the run, and the runs cost in
    proportion to their depth (they had 0.3 before 2026-12-18)."""
    return max(PEAK_DEPTH_RATIO, 1.0 / float(cells_per_radius))


#: Container of the adiabat's short runs, in head diameters: the first-contact peak comes
#: long before any wave reflected by the wall returns (docs/identification.md).
PEAK_CONTAINER_DIAMETER_RATIO = 5.0


def peak_run_settings(velocity_m_s: float, *, cells_per_radius: int, diameter_m: float = 0.02,
                      head: str = "flat", grading: float = 1.0,
                      final_depth_ratio: float | None = None,
                      time_integration: str = "midpoint") -> dict[str, Any]:
    """Settings of one short run that reads the first-contact peak force: the adiabat's runs
    of :func:`identify_dataset`, and the peaks of the synthetic data
    (:func:`soilpen.identify.synthetic.simulate_truth`) made as the identification reads
    them. A container of :data:`PEAK_CONTAINER_DIAMETER_RATIO` d, the final H/d
    :func:`peak_run_depth_ratio` of the grid unless given, the scenario's Courant number."""
    depth = (peak_run_depth_ratio(cells_per_radius) if final_depth_ratio is None
             else float(final_depth_ratio))
    return reversed_settings(float(velocity_m_s), cells_per_radius=cells_per_radius,
                             diameter_m=diameter_m, head=head,
                             container_diameter_ratio=PEAK_CONTAINER_DIAMETER_RATIO,
                             final_depth_ratio=depth, grading=grading,
                             time_integration=time_integration)


class _Runs:
    """Runs through run_many (batches) and run_adaptive (the searches), one progress count
    across all of them, a log of every run."""

    def __init__(self, worker: Callable, cache_dir: Path, scheduler_address: str | None,
                 progress: ProgressCallback | None) -> None:
        self.worker = worker
        self.cache_dir = cache_dir
        self.address = scheduler_address
        self.progress = progress
        self.done_before = 0
        self.log: list[dict[str, Any]] = []

    def _report(self, label: str) -> ProgressCallback:
        before = self.done_before

        def report(done: int, running: int, total: int, message: str) -> None:
            if self.progress is not None:
                self.progress(before + done, running, before + total, f"{label}: {message}")
        return report

    def _log(self, label: str, spec: Mapping[str, Any], res: Mapping[str, Any]) -> None:
        from soilpen.io.results import input_digest

        s = spec["settings"]
        self.log.append({"stage": label, "digest": input_digest(spec),
                         "velocity_m_s": s["velocity_m_s"],
                         "yield_curve": s["material"]["yield_curve"],
                         "peak_force_N": res.get("peak_force_N"),
                         "quasistationary_force_N": res.get("quasistationary_force_N"),
                         "mean_face_pressure_Pa": res.get("mean_face_pressure_Pa"),
                         "plateau_found": res.get("plateau_found"),
                         # what the run cost (None for a worker that does not say)
                         "cfl": s.get("cfl"), "cycles": res.get("cycles"),
                         "wall_time_s": res.get("wall_time_s")})

    def __call__(self, specs: list[dict[str, Any]], label: str) -> list[dict[str, Any]]:
        from soilpen.identify.runner import run_many
        from soilpen.io.results import input_digest

        results = run_many(specs, self.worker, cache_dir=self.cache_dir,
                           scheduler_address=self.address, progress=self._report(label),
                           label=label)
        self.done_before += len({input_digest(s) for s in specs})
        for spec, res in zip(specs, results, strict=True):
            self._log(label, spec, res)
        return results

    def stream(self, jobs: list[tuple[Any, dict[str, Any]]],
               on_result: Callable[[Any, dict[str, Any]], list[tuple[Any, dict[str, Any]]]],
               label: str, priority: Callable[[Any], float] | None = None) -> None:
        """The adaptive runs of the slope searches (:func:`run_adaptive`), logged as they end."""
        from soilpen.identify.runner import run_adaptive

        specs: dict[Any, dict[str, Any]] = {}

        def remember(new_jobs: list[tuple[Any, dict[str, Any]]]) -> list[tuple[Any, dict]]:
            for tag, spec in new_jobs:
                specs[tag] = spec
            return new_jobs

        def logged(tag: Any, res: dict[str, Any]) -> list[tuple[Any, dict[str, Any]]]:
            stage = str(tag) if isinstance(tag, FollowUpRun) else f"{label}: {tag}"
            self._log(stage, specs.pop(tag), res)
            return remember(on_result(tag, res))

        self.done_before += run_adaptive(remember(jobs), logged, self.worker,
                                         cache_dir=self.cache_dir,
                                         scheduler_address=self.address,
                                         progress=self._report(label), label=label,
                                         priority=priority)


def _material(soil: str | GrigoryanSoil, density_kg_m3: float) -> GrigoryanSoil:
    mat = get_preset(soil) if isinstance(soil, str) else soil
    if not isinstance(mat, GrigoryanSoil):
        raise ConfigError(f"soil: identification needs a Grigoryan soil, got {type(mat).__name__}")
    if mat.density_kg_m3 != density_kg_m3:
        # the dataset states its soil's density; the preset supplies the rest
        data = mat.model_dump()
        data["density_kg_m3"] = float(density_kg_m3)
        mat = GrigoryanSoil.model_validate(data)
    return mat


def _fitted_forms(ident: YieldIdentification) -> dict[str, Any]:
    p, s = ident.pressure_Pa, ident.yield_stress_Pa
    s0 = ident.sigma0_Pa
    return {"saturating": fit_saturating(p, s, s0), "two_link": fit_two_link(p, s, s0),
            "linear": fit_linear(p, s, s0)}


def _corridor_rows(mean: YieldIdentification,
                   lower: YieldIdentification | None,
                   upper: YieldIdentification | None) -> list[dict[str, float]]:
    p = mean.pressure_Pa

    def end(ident: YieldIdentification | None) -> np.ndarray:
        # a series that stopped early (YieldIdentification.stopped) says nothing beyond its
        # last node: empty there, not its last slope extrapolated
        if ident is None:
            return np.full(p.shape, math.nan)
        sigma = np.asarray(evaluate_yield(ident.curve(), p), dtype=float)
        if ident.stopped is not None:
            sigma = np.where(p <= ident.pressure_Pa[-1], sigma, math.nan)
        return sigma

    lo, hi = end(lower), end(upper)
    return [{"pressure_Pa": float(pi), "yield_stress_Pa": float(si),
             "yield_stress_lower_Pa": float(li), "yield_stress_upper_Pa": float(ui)}
            for pi, si, li, ui in zip(p, mean.yield_stress_Pa, lo, hi, strict=True)]


def _write_yield_csv(path: Path, rows: Sequence[Mapping[str, float]]) -> None:
    from soilpen.io.results import atomic_write_text

    buf = io.StringIO()
    buf.write("# identified yield curve sigma_y(p): nodes of the broken line (mean data) and the "
              "corridor (ends of the 95 % intervals); empty = not identified\n")
    cols = ["pressure_Pa", "yield_stress_Pa", "yield_stress_lower_Pa", "yield_stress_upper_Pa"]
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if not math.isfinite(r[k]) else f"{r[k]:.9g}") for k in cols})
    atomic_write_text(path, buf.getvalue())


def identify_dataset(csv_path: str | Path, out_dir: str | Path, *,
                     cells_per_radius: int = 20, delta: float = 0.02,
                     scheduler_address: str | None = None,
                     progress: ProgressCallback | None = None,
                     head: str = "flat", soil: str | GrigoryanSoil = "dry_sand",
                     sigma0_Pa: float = 0.01e6, initial_slope: float = 1.0,
                     identify_adiabat: bool = True, adiabat_iterations: int = 1,
                     corridor: bool = True, cfl: float | None = None,
                     time_integration: str = IDENTIFICATION_TIME_INTEGRATION,
                     peak_time_integration: str = "midpoint",
                     mean_trials_per_step: int = 1,
                     cache_dir: str | Path | None = None,
                     worker: Callable | None = None, n_workers: int = 2,
                     max_evaluations: int = 14,
                     settings_overrides: Mapping[str, Any] | None = None,
                     peak_depth_ratio: float | None = None,
                     figures: bool = True) -> dict[str, Any]:
    """Identify the adiabat and the yield curve of a dataset; write the results folder.

    Parameters
    ----------
    csv_path : path-like
        Dataset CSV with its metadata (docs/data_format.md).
    out_dir : path-like
        Results folder (created; an old summary.json is removed at the start).
    cells_per_radius : int
        m of every run (cells R/m), >= 2.
    delta : float
        Tolerance of the slope search, ``|F_i - F*_i| / F*_i < delta``, in (0, 1).
    scheduler_address : str, optional
        Dask scheduler; None: a local cluster of ``n_workers`` processes for the whole
        identification; "synchronous": in this process.
    progress : callable, optional
        ``progress(done, running, total, message)``, counted over all batches (e.g.
        :func:`soilpen.identify.runner.rich_run_progress`).
    head : str
        The series to identify (one head, one diameter).
    soil : str or GrigoryanSoil
        The soil model whose yield curve (and adiabat) are identified; preset name or material.
        Its density is replaced by the dataset's ``soil_density_kg_m3``.
    sigma0_Pa : float
        sigma_y(0) [Pa] (paper: 0.01 MPa), start of the broken line.
    initial_slope : float
        mu of the initial approximation ``sigma0 + mu p`` (paper: the linear form), > 0.
    identify_adiabat : bool
        Identify A, b from the peak forces (when the dataset has them) and use them in all runs.
    adiabat_iterations : int
        Simulation corrections of A, b (:func:`soilpen.identify.adiabat.refine_adiabat`);
        0 keeps the 1D estimate but still checks it by one batch.
    corridor : bool
        Also identify from the lower and upper ends of the 95 % intervals.
    cfl : float, optional
        Courant number of the quasistationary runs (the slope searches and the fitted
        forms); default :data:`soilpen.identify.yield_curve.IDENTIFICATION_CFL` (0.6,
        docs/identification.md). The short runs of the adiabat keep the scenario's 0.4.
    time_integration : str
        The solver's cycle in the quasistationary runs (the slope searches and the fitted
        forms): "hancock", the one-step cycle (default,
        :data:`soilpen.identify.yield_curve.IDENTIFICATION_TIME_INTEGRATION`; docs/solver.md,
        "The one-step cycle"), or "midpoint", the scenarios' default; their plateau forces
        agree to 0.5 %.
    peak_time_integration : str
        The cycle of the adiabat's short runs, "midpoint" (default) or "hancock". Their
        first-contact peaks do depend on it: the one-step cycle's overshoot the plane shock's
        force by about twice as much, at every m (docs/identification.md, "The first-contact
        peak on a grid series"), and the refined A, b with them.
    mean_trials_per_step : int
        Slopes the mean series' search evaluates at once after each velocity's first trial
        (``SequentialIdentification.trials_per_step``): 1 (default), one at a time, as the
        paper's procedure reads; 2 keeps a second worker busy while the corridor, which waits
        for the mean's nodes, has nothing to run (it takes another path through the searches:
        on the bundled data at m = 20 it measured slower, docs/identification.md).
    cache_dir : path-like, optional
        Run cache; default ``out_dir/cache``.
    worker : callable, optional
        Forward model ``worker(spec, run_dir) -> results``; default
        :func:`soilpen.identify.yield_curve.trial_worker` (a run whose grid broke too early
        gives no force: a broken trial, not the end of the identification).
    max_evaluations : int
        Runs allowed per slope search.
    settings_overrides : mapping, optional
        Passed to :func:`soilpen.identify.yield_curve.reversed_settings` for every
        quasistationary run (``container_diameter_ratio``, ``final_depth_ratio``, ``friction``,
        ``friction_regularization_m_s``, ``grading``; ``grading`` also reaches the short runs of
        the adiabat).
    peak_depth_ratio : float, optional
        Final H/d of the short runs that refine the adiabat; default
        :func:`peak_run_depth_ratio` (0.1 for m >= 10). A warning says when a peak came in
        the second half of its run.
    figures : bool
        Write the two figures.

    Returns
    -------
    dict
        The ``results`` of ``summary.json``.
    """
    from soilpen.experiments.data import load_dataset
    from soilpen.io.results import prepare_out_dir, to_jsonable, write_summary

    if not isinstance(cells_per_radius, int) or cells_per_radius < 2:
        raise ConfigError(f"cells_per_radius: must be an integer >= 2, got {cells_per_radius!r}")
    if not 0.0 < delta < 1.0:
        raise ConfigError(f"delta: must be in (0, 1), got {delta!r}")
    for name, value in (("time_integration", time_integration),
                        ("peak_time_integration", peak_time_integration)):
        if value not in TIME_INTEGRATIONS:
            raise ConfigError(f"{name}: must be one of {', '.join(TIME_INTEGRATIONS)}, "
                              f"got {value!r}")
    csv_path = Path(csv_path)
    ds = load_dataset(csv_path)
    qs = ds.confidence_bounds("quasistationary", head=head)
    d = float(qs.diameter_m)
    area = math.pi * d * d / 4.0
    if head != "flat":
        raise ConfigError(f"head: the identification uses flat-head data (paper, section 1); "
                          f"got {head!r}")
    material = _material(soil, ds.metadata.soil_density_kg_m3)
    out = prepare_out_dir(out_dir)
    cache = Path(cache_dir) if cache_dir is not None else out / "cache"
    overrides = dict(settings_overrides or {})
    if cfl is None:
        cfl = IDENTIFICATION_CFL
    if peak_depth_ratio is None:
        peak_depth_ratio = peak_run_depth_ratio(cells_per_radius)
    velocities = [float(v) for v in qs.velocity_m_s]
    base = [reversed_settings(v, cells_per_radius=cells_per_radius, diameter_m=d, head=head,
                              **{"cfl": float(cfl), "time_integration": time_integration,
                                 **overrides}) for v in velocities]
    initial_yield = LinearYield(sigma0_Pa=float(sigma0_Pa), mu=float(initial_slope))
    warnings: list[str] = list(ds.warnings)

    # one local cluster for the whole identification (not one per batch), or the address
    with shared_scheduler(scheduler_address, n_workers) as address:
        runs = _Runs(worker or trial_worker, cache, address, progress)

        # --- shock adiabat from the peak forces
        adiabat: dict[str, Any] | None = None
        peaks = None
        with contextlib.suppress(DataError):
            peaks = ds.confidence_bounds("peak", head=head, diameter_m=d)
        if identify_adiabat and peaks is not None and peaks.velocity_m_s.size >= 2:
            one_d = estimate_adiabat_1d(peaks.velocity_m_s, peaks.mean_N,
                                        density_kg_m3=material.density_kg_m3, area_m2=area)
            short = [peak_run_settings(float(v), cells_per_radius=cells_per_radius,
                                       diameter_m=d, head=head,
                                       final_depth_ratio=peak_depth_ratio,
                                       grading=overrides.get("grading", 1.0),
                                       time_integration=peak_time_integration)
                     for v in peaks.velocity_m_s]
            # started from the uniaxial estimate (refine_adiabat's default), whose A, b are
            # those of its first batch
            refined: AdiabatFit = refine_adiabat(
                peaks.velocity_m_s, peaks.mean_N, material=material, base_settings=short,
                run=runs, iterations=adiabat_iterations, yield_model=initial_yield)
            uniaxial = refined.iterations[0]
            if any(entry["late_peak"] for entry in refined.iterations):
                warnings.append(f"adiabat: a simulated peak came in the second half of its "
                                f"short run (final H/d {peak_depth_ratio:g}); a longer run "
                                "(peak_depth_ratio) may find a higher one")
            material = with_adiabat(material, refined.intercept_m_s, refined.slope)
            adiabat = {"intercept_m_s": refined.intercept_m_s, "slope": refined.slope,
                       "method": refined.method,
                       "one_d_estimate": {"intercept_m_s": one_d.intercept_m_s,
                                          "slope": one_d.slope},
                       "uniaxial_estimate": {"intercept_m_s": uniaxial["intercept_m_s"],
                                             "slope": uniaxial["slope"]},
                       "velocity_m_s": peaks.velocity_m_s.tolist(),
                       "peak_force_mean_N": peaks.mean_N.tolist(),
                       "peak_force_lower_N": peaks.lower_N.tolist(),
                       "peak_force_upper_N": peaks.upper_N.tolist(),
                       "cells_per_radius": cells_per_radius,
                       "final_depth_ratio": peak_depth_ratio,
                       "iterations": refined.iterations,
                       "note": "refined on this grid; the simulated first-contact peak depends "
                               "strongly on m (docs/identification.md)"}
        elif identify_adiabat:
            warnings.append("no peak forces at two or more velocities: the adiabat of the soil "
                            "model was kept")

        # --- sequential yield identification: the mean; the corridor's ends, each node
        # guided by the mean's node at that velocity; and, as soon as the mean has finished,
        # the fitted forms' runs (while the corridor's last nodes are still being searched)
        common = {"base_settings": base, "material": material, "sigma0_Pa": float(sigma0_Pa),
                  "initial_slope": float(initial_slope), "delta": float(delta),
                  "max_evaluations": max_evaluations}
        problems = {"mean": SequentialIdentification(
            velocities, qs.mean_N, label="mean", trials_per_step=mean_trials_per_step,
            **common)}
        if corridor and bool(np.all(qs.interval_defined)):
            for name, targets in (("lower", qs.lower_N), ("upper", qs.upper_N)):
                problems[name] = SequentialIdentification(velocities, targets, label=name,
                                                          guide=problems["mean"], **common)
        elif corridor:
            warnings.append("a velocity has a single shot: no confidence interval, no corridor")
        forms: dict[str, Any] = {}

        def form_specs(mean_ident: YieldIdentification) -> list[dict[str, Any]]:
            # each force read as the mean series' trials at that velocity were: over the same
            # H/d window, the run ending at its end (no record simulated that no number is
            # read from)
            forms.update(_fitted_forms(mean_ident))
            # beyond the last node of a mean series that stopped early: the whole record
            windows = [node.window_depth_ratio for node in mean_ident.nodes]
            windows += [None] * (len(base) - len(windows))
            windowed = [windowed_settings(b, w) for b, w in zip(base, windows, strict=True)]
            return [reversed_spec(b, material, forms[name]) for name in FORMS for b in windowed]

        after_results: dict[str, list[dict[str, Any]]] = {}
        idents = identify_yield_curves(problems, runs.stream,
                                       after={"mean": ("fitted forms", form_specs)},
                                       after_results=after_results)
        mean = idents["mean"]
        for name, ident in idents.items():
            if ident.stopped is not None:
                warnings.append(f"{name} series stopped: {ident.stopped}")
            for node in ident.nodes:
                if not node.converged:
                    warnings.append(f"{name} series, {node.velocity_m_s:g} m/s: {node.status}; "
                                    f"kept the best slope (misfit {node.relative_error:+.3g})")
                if not node.plateau_found:
                    warnings.append(f"{name} series, {node.velocity_m_s:g} m/s: the simulated "
                                    "record has no plateau; its force is the rule's estimate")

        results = after_results["mean"]
    n = len(velocities)
    fitted: dict[str, Any] = {}
    for k, name in enumerate(FORMS):
        forces = [usable_force_N(r) for r in results[k * n:(k + 1) * n]]
        broke = [v for v, f in zip(velocities, forces, strict=True) if f is None]
        if broke:  # no objective rather than no identification
            warnings.append(f"fitted form {name}: the run at {', '.join(f'{v:g}' for v in broke)}"
                            " m/s broke the grid before half its window; no objective")
        fitted[name] = {"parameters": forms[name].model_dump(),
                        "objective": (None if broke else objective(forces, qs.mean_N)),
                        "quasistationary_force_N": forces,
                        "node_objective": objective(
                            evaluate_yield(forms[name], mean.pressure_Pa[1:]),
                            mean.yield_stress_Pa[1:])}
    rows = _corridor_rows(mean, idents.get("lower"), idents.get("upper"))
    _write_yield_csv(out / YIELD_CURVE_FILE, rows)
    summary = {
        "dataset": str(csv_path.resolve()),
        "dataset_synthetic": ds.metadata.synthetic,
        "head": head, "diameter_m": d, "reference_area_m2": area,
        "soil_density_kg_m3": material.density_kg_m3,
        "cells_per_radius": cells_per_radius, "delta": delta,
        "cfl": base[0].get("cfl"),
        "sigma0_Pa": float(sigma0_Pa), "initial_slope": float(initial_slope),
        "experiment": {"velocity_m_s": velocities, "mean_N": qs.mean_N.tolist(),
                       "lower_N": qs.lower_N.tolist(), "upper_N": qs.upper_N.tolist(),
                       "shots": qs.n.tolist()},
        "adiabat": adiabat,
        "nodes": {name: [nd.to_dict() for nd in ident.nodes] for name, ident in idents.items()},
        # why a series has fewer nodes than velocities (None: it has them all)
        "series_stopped": {name: ident.stopped for name, ident in idents.items()},
        "fitted_forms": fitted,
        # how the forms were fitted to the nodes (soilpen.identify.yield_curve.fit_linear)
        "fitted_forms_method": "least squares on sigma at the nodes, each residual relative "
                               "to its node's sigma; sigma0 held",
        "material": material.model_dump(mode="json"),
        "run_settings": base,
        "runs": runs.log,
        "runs_total": len(runs.log),
        "runs_distinct": len({r["digest"] for r in runs.log}),
        "warnings": warnings,
        "files": {"yield_curve": YIELD_CURVE_FILE,
                  **({"fig2": FIG2_FILE, "fig3": FIG3_FILE} if figures else {})},
    }
    summary = to_jsonable(summary, nonfinite="null", where="results")
    if figures:
        _plot(summary, out)
    inputs = {"command": "identify", "dataset": str(csv_path.resolve()),
              "cells_per_radius": cells_per_radius, "delta": delta, "head": head,
              "sigma0_Pa": float(sigma0_Pa), "initial_slope": float(initial_slope),
              "identify_adiabat": identify_adiabat, "adiabat_iterations": adiabat_iterations,
              "corridor": corridor, "cfl": float(cfl), "time_integration": time_integration,
              "peak_time_integration": peak_time_integration,
              "mean_trials_per_step": mean_trials_per_step, "max_evaluations": max_evaluations,
              "settings_overrides": overrides, "peak_depth_ratio": peak_depth_ratio}
    write_summary(out, summary, inputs)
    return summary


# --------------------------------------------------------------------------- figures

def plot_identification(out_dir: str | Path) -> list[Path]:
    """Redraw Fig. 2 and Fig. 3 of an identification from its ``summary.json`` (files only)."""
    from soilpen.io.results import read_summary

    out = Path(out_dir)
    return _plot(read_summary(out)["results"], out)


def _read_yield_csv(path: Path) -> dict[str, np.ndarray]:
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines()
             if ln.strip() and not ln.startswith("#")]
    reader = csv.DictReader(lines)
    cols: dict[str, list[float]] = {}
    for row in reader:
        for k, v in row.items():
            cols.setdefault(k, []).append(float(v) if v not in ("", None) else math.nan)
    return {k: np.asarray(v) for k, v in cols.items()}


def _plot(summary: Mapping[str, Any], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from soilpen.analysis.forces import PAPER_SOUND_SPEED_M_S
    from soilpen.io.results import atomic_path
    from soilpen.soil.model import yield_from_config

    exp = summary["experiment"]
    v = np.asarray(exp["velocity_m_s"], dtype=float)
    rho0 = float(summary["soil_density_kg_m3"])
    scale = rho0 * v * PAPER_SOUND_SPEED_M_S * float(summary["reference_area_m2"])

    def arr(x: Sequence[Any]) -> np.ndarray:
        return np.array([math.nan if e is None else float(e) for e in x])

    mean, lo, hi = arr(exp["mean_N"]), arr(exp["lower_N"]), arr(exp["upper_N"])
    styles = {"saturating": ("--", "saturating"), "two_link": ("-", "two-link"),
              "linear": ("-.", "linear")}
    paths = []
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    err = np.vstack([mean - lo, hi - mean]) / scale
    ax.errorbar(v, mean / scale, yerr=np.where(np.isfinite(err), err, 0.0), fmt="o", color="k",
                capsize=3, label="experiment (95 %)")
    for name, fit in summary["fitted_forms"].items():
        ls, label = styles.get(name, (":", name))
        f = arr(fit["quasistationary_force_N"])
        obj = fit.get("objective")
        ax.plot(v, f / scale, ls, label=f"{label} (objective "
                f"{'-' if obj is None else format(obj, '.3f')})")
    if np.all(np.isfinite(lo)):
        # the corridor of the data (ends of the 95 % intervals), not the identification's
        ax.plot(v, lo / scale, ":", color="grey", label="data corridor (95 % ends)")
        ax.plot(v, hi / scale, ":", color="grey")
    ax.set_xlabel("impact velocity V [m/s]")
    ax.set_ylabel(r"$F / (\rho_0 V V_k S)$, $V_k$ = 120 m/s")
    ax.set_title(f"quasistationary force, m = {summary['cells_per_radius']}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / FIG2_FILE
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150)
    plt.close(fig)
    paths.append(path)

    curve = _read_yield_csv(out / YIELD_CURVE_FILE)
    p = curve["pressure_Pa"]
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.plot(p / 1e6, curve["yield_stress_Pa"] / 1e6, "o", color="k", label="identified nodes")
    if np.any(np.isfinite(curve["yield_stress_lower_Pa"])):
        ax.plot(p / 1e6, curve["yield_stress_lower_Pa"] / 1e6, ":", color="grey",
                label="error corridor")
        ax.plot(p / 1e6, curve["yield_stress_upper_Pa"] / 1e6, ":", color="grey")
    pp = np.linspace(0.0, 1.1 * float(np.nanmax(p)), 200)
    for name, fit in summary["fitted_forms"].items():
        ls, label = styles.get(name, (":", name))
        model = yield_from_config(fit["parameters"])
        ax.plot(pp / 1e6, evaluate_yield(model, pp) / 1e6, ls, label=label)
    ax.set_xlabel("pressure p [MPa]")
    ax.set_ylabel(r"yield stress $\sigma_y$ [MPa]")
    ax.set_title("identified yield curve")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / FIG3_FILE
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150)
    plt.close(fig)
    paths.append(path)
    return paths
