"""Synthetic reversed-experiment datasets from a stated model (twin experiments, the demo data).

The "measurements" are simulated: one reversed run per velocity with a known soil (default the
``dry_sand`` preset: rho0 = 1720 kg/m^3, D = 455 + 2.3 u, the paper's saturating yield curve
sigma0 = 0.01 MPa, mu = 1.14, sigma_max = 275 MPa), then ``shots`` repeats per velocity with
independent Gaussian scatter of relative standard deviation ``scatter`` on the peak and on the
quasistationary force, from a seeded generator. The metadata says ``synthetic = true`` and
records the generating model, the grid (cells_per_radius), the settings of every run, the
scatter and the seed.

By default each force is read from one run of the scenario's default numerics (midpoint
cycle, its Courant number), the peak from the same record. ``--cfl``, ``--time-integration``
and ``--peaks short`` make the data the way ``soilpen identify`` reads them instead: the
quasistationary force from a run with the identification's Courant number and cycle
(``IDENTIFICATION_CFL``, ``IDENTIFICATION_TIME_INTEGRATION``), the peak from the short run of
the identification's adiabat (``pipeline.peak_run_settings``, midpoint cycle): a twin
experiment with scatter for an identification on that grid (docs/identification.md, "The
demonstration dataset"). Rerun the bundled demonstration dataset with::

    python -m soilpen.identify.synthetic --out src/soilpen/data/demo_reversed_flat.csv \\
        --cells-per-radius 10
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, SimulationError
from soilpen.identify.yield_curve import (
    IDENTIFICATION_CFL,
    IDENTIFICATION_TIME_INTEGRATION,
    reversed_settings,
    reversed_spec,
    reversed_worker,
)
from soilpen.io.results import atomic_write_text
from soilpen.soil.model import GrigoryanSoil
from soilpen.soil.presets import get_preset
from soilpen.solver.stepper import TIME_INTEGRATIONS

__all__ = ["DEMO_VELOCITIES_M_S", "make_synthetic_dataset", "simulate_truth", "write_dataset"]

#: Impact velocities of the paper's Fig. 2 [m/s].
DEMO_VELOCITIES_M_S = (48.0, 100.0, 180.0, 275.0, 335.0)


def simulate_truth(velocities_m_s: Sequence[float], *, cells_per_radius: int,
                   material: GrigoryanSoil | None = None, diameter_m: float = 0.02,
                   settings_overrides: Mapping[str, Any] | None = None,
                   peak_run_overrides: Mapping[str, Any] | None = None,
                   cache_dir: str | Path, scheduler_address: str | None = None,
                   progress: Callable | None = None,
                   worker: Callable = reversed_worker) -> list[dict[str, Any]]:
    """Noise-free simulated results at each velocity (one run each, through run_many).

    Parameters
    ----------
    settings_overrides : mapping, optional
        Keywords of :func:`soilpen.identify.yield_curve.reversed_settings` for every run
        (``grading``, ``cfl``, ``time_integration``, ...).
    peak_run_overrides : mapping, optional
        When given, the peak force of each velocity comes from a short run of its own,
        :func:`soilpen.identify.pipeline.peak_run_settings` with these keywords (``grading``,
        ``time_integration``, ``final_depth_ratio``): the run the identification's adiabat
        reads a peak from. None: the peak of the quasistationary run's record.

    Returns
    -------
    list of dict
        Per velocity: ``velocity_m_s``, ``settings`` (the run's ReversedSettings keywords
        without the material) and the run's results; with peak runs also ``peak_settings``
        and ``peak_results``.
    """
    from soilpen.identify.pipeline import peak_run_settings
    from soilpen.identify.runner import run_many

    mat = material if material is not None else get_preset("dry_sand")
    base = [reversed_settings(v, cells_per_radius=cells_per_radius, diameter_m=diameter_m,
                              **dict(settings_overrides or {})) for v in velocities_m_s]
    short = ([] if peak_run_overrides is None else
             [peak_run_settings(v, cells_per_radius=cells_per_radius, diameter_m=diameter_m,
                                **dict(peak_run_overrides)) for v in velocities_m_s])
    specs = [reversed_spec(b, mat) for b in [*base, *short]]
    results = run_many(specs, worker, cache_dir=cache_dir, scheduler_address=scheduler_address,
                       progress=progress, label="synthetic data")
    truth = [{"velocity_m_s": b["velocity_m_s"], "settings": b, "results": r}
             for b, r in zip(base, results[:len(base)], strict=True)]
    if short:
        for item, b, r in zip(truth, short, results[len(base):], strict=True):
            item["peak_settings"], item["peak_results"] = b, r
    return truth


def make_synthetic_dataset(truth: Sequence[Mapping[str, Any]], *, shots: int = 5,
                           scatter: float = 0.05, seed: int = 20240501,
                           head: str = "flat") -> list[dict[str, Any]]:
    """Shots with seeded Gaussian scatter around noise-free forces.

    Parameters
    ----------
    truth : sequence of mapping
        From :func:`simulate_truth`.
    shots : int
        Repeats per velocity, >= 1.
    scatter : float
        Relative standard deviation of each force, in [0, 0.5).
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of dict
        CSV rows (``shot_id``, ``head``, ``diameter_m``, ``velocity_m_s``, ``peak_force_N``,
        ``quasistationary_force_N``, ``notes``).
    """
    if shots < 1:
        raise ConfigError(f"shots: must be >= 1, got {shots!r}")
    if not 0.0 <= scatter < 0.5:
        raise ConfigError(f"scatter: must be in [0, 0.5), got {scatter!r}")
    rng = np.random.default_rng(seed)
    rows = []
    for item in truth:
        r = item["results"]
        v = float(item["velocity_m_s"])
        peak = item.get("peak_results", r).get("peak_force_N")
        qs = r.get("quasistationary_force_N")
        if peak is None or qs is None:
            raise SimulationError(f"the run at {v:g} m/s gave no peak or quasistationary force")
        for k in range(shots):
            # clip at 3 sigma so that a force never becomes negative
            e1, e2 = np.clip(rng.standard_normal(2), -3.0, 3.0)
            rows.append({
                "shot_id": f"S{v:g}-{k + 1}", "head": head,
                "diameter_m": float(item["settings"]["diameter_m"]), "velocity_m_s": v,
                "peak_force_N": float(peak) * (1.0 + scatter * float(e1)),
                "quasistationary_force_N": float(qs) * (1.0 + scatter * float(e2)),
                "notes": "synthetic" + ("" if r.get("plateau_found") else
                                        " (simulated record had no plateau: estimate)"),
            })
    return rows


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"cannot write {value!r} to TOML")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ConfigError(f"cannot write {type(value).__name__} to TOML")


def _toml_tables(prefix: str, data: Mapping[str, Any], out: list[str]) -> None:
    scalars = {k: v for k, v in data.items() if not isinstance(v, Mapping) and v is not None}
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    out.append(f"\n[{prefix}]")
    out.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
    for k, v in tables.items():
        _toml_tables(f"{prefix}.{k}", v, out)


def write_dataset(csv_path: str | Path, rows: Sequence[Mapping[str, Any]], *,
                  truth: Sequence[Mapping[str, Any]], material: GrigoryanSoil,
                  cells_per_radius: int, scatter: float, seed: int, command: str) -> Path:
    """Write ``NAME.csv`` and ``NAME.meta.toml`` (synthetic = true, the generating model)."""
    path = Path(csv_path)
    if path.suffix != ".csv":
        raise ConfigError(f"--out: the dataset file must end in .csv, got {path}")
    buf = io.StringIO()
    buf.write(f"# SYNTHETIC data (not measured): made by soilpen.identify.synthetic, {command}\n")
    columns = ["shot_id", "head", "diameter_m", "velocity_m_s", "peak_force_N",
               "quasistationary_force_N", "notes"]
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{row[k]:.6g}" if isinstance(row[k], float) else row[k])
                         for k in columns})
    lines = [
        'source = "soilpen.identify.synthetic (simulated, not measured)"',
        "synthetic = true",
        "description = " + _toml_value(
            "SYNTHETIC reversed experiments, flat head, made by simulation of the dry_sand "
            f"preset on a grid of m = {cells_per_radius} cells per radius with "
            f"{100 * scatter:g} % Gaussian scatter (seed {seed}); regenerate with: {command}"),
        f"soil_density_kg_m3 = {material.density_kg_m3!r}",
        "",
        "[units]",
        'diameter_m = "m"',
        'velocity_m_s = "m/s"',
        'peak_force_N = "N"',
        'quasistationary_force_N = "N"',
    ]
    model: dict[str, Any] = {
        "generator": "soilpen.identify.synthetic",
        "command": command,
        "cells_per_radius": int(cells_per_radius),
        "relative_scatter": float(scatter),
        "seed": int(seed),
        "shots_per_velocity": len(rows) // max(len(truth), 1),
        "material": material.model_dump(mode="json"),
    }
    for item in truth:
        key = f"run_{item['velocity_m_s']:g}_m_s"
        r = item["results"]
        peak_run = item.get("peak_results")
        model[key] = {
            **{k: v for k, v in item["settings"].items()},
            "peak_force_N": (r if peak_run is None else peak_run).get("peak_force_N"),
            "quasistationary_force_N": r.get("quasistationary_force_N"),
            "mean_face_pressure_Pa": r.get("mean_face_pressure_Pa"),
            "plateau_found": bool(r.get("plateau_found")),
        }
        if peak_run is not None:
            # the run the peak was read from: a short one, as the identification's adiabat
            model[key]["peak_run"] = {**item["peak_settings"],
                                      "record_peak_force_N": r.get("peak_force_N")}
    _toml_tables("generating_model", model, lines)
    meta = path.with_name(path.stem + ".meta.toml")
    atomic_write_text(path, buf.getvalue())
    atomic_write_text(meta, "\n".join(lines) + "\n")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m soilpen.identify.synthetic --out DATA.csv [--cells-per-radius M] ...``."""
    parser = argparse.ArgumentParser(prog="python -m soilpen.identify.synthetic",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=Path, help="dataset CSV to write")
    parser.add_argument("--cells-per-radius", type=int, default=10)
    parser.add_argument("--velocities", default=",".join(f"{v:g}" for v in DEMO_VELOCITIES_M_S),
                        help="comma-separated impact velocities, m/s")
    parser.add_argument("--shots", type=int, default=5)
    parser.add_argument("--scatter", type=float, default=0.05)
    parser.add_argument("--seed", type=int, default=20240501)
    parser.add_argument("--cache", type=Path, default=None,
                        help="run cache (default: OUT's folder/.synthetic_cache)")
    parser.add_argument("--scheduler", default=None, help="Dask scheduler address")
    parser.add_argument("--grading", type=float, default=1.0,
                        help="growth ratio of the cells away from the head, 1 to 1.2 (default "
                             "1: square cells everywhere); identify the data with the same")
    parser.add_argument("--cfl", type=float, default=None,
                        help="Courant number of the runs (default: the scenario's; the "
                             f"identification's quasistationary runs take {IDENTIFICATION_CFL:g})")
    parser.add_argument("--time-integration", default="midpoint", choices=TIME_INTEGRATIONS,
                        help="cycle of the runs (default midpoint; the identification's "
                             f"quasistationary runs take {IDENTIFICATION_TIME_INTEGRATION})")
    parser.add_argument("--peaks", default="record", choices=("record", "short"),
                        help="where each peak force is read: 'record', the quasistationary "
                             "run's own record (default), or 'short', a short run of the "
                             "identification's adiabat (pipeline.peak_run_settings)")
    parser.add_argument("--peak-time-integration", default="midpoint", choices=TIME_INTEGRATIONS,
                        help="cycle of the short peak runs (with --peaks short; default "
                             "midpoint, as the identification's adiabat)")
    args = parser.parse_args(argv)
    velocities = [float(x) for x in args.velocities.split(",") if x.strip()]
    cache = args.cache or args.out.parent / ".synthetic_cache"
    material = get_preset("dry_sand")
    from soilpen.identify.runner import rich_run_progress

    # only the options that differ from the defaults enter the settings (and the digests of
    # the runs) and the command recorded in the metadata, so that an older command still
    # makes the same data
    overrides: dict[str, Any] = {}
    flags = ""
    if args.grading != 1.0:
        overrides["grading"] = args.grading
        flags += f" --grading {args.grading:g}"
    if args.cfl is not None:
        overrides["cfl"] = args.cfl
        flags += f" --cfl {args.cfl:g}"
    if args.time_integration != "midpoint":
        overrides["time_integration"] = args.time_integration
        flags += f" --time-integration {args.time_integration}"
    peak_overrides = None
    if args.peaks == "short":
        peak_overrides = {"grading": args.grading,
                          "time_integration": args.peak_time_integration}
        flags += f" --peaks short --peak-time-integration {args.peak_time_integration}"
    with rich_run_progress("synthetic data") as progress:
        truth = simulate_truth(velocities, cells_per_radius=args.cells_per_radius,
                               material=material, cache_dir=cache,
                               settings_overrides=overrides or None,
                               peak_run_overrides=peak_overrides,
                               scheduler_address=args.scheduler, progress=progress)
    rows = make_synthetic_dataset(truth, shots=args.shots, scatter=args.scatter, seed=args.seed)
    command = (f"python -m soilpen.identify.synthetic --out {args.out.name} --cells-per-radius "
               f"{args.cells_per_radius} --velocities {args.velocities} --shots {args.shots} "
               f"--scatter {args.scatter:g} --seed {args.seed}" + flags)
    write_dataset(args.out, rows, truth=truth, material=material,
                  cells_per_radius=args.cells_per_radius, scatter=args.scatter, seed=args.seed,
                  command=command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
