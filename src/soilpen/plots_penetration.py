"""Figures of penetration by inertia, made from result folders only (never from solver state).

- :func:`figure_resistance_velocity`: the paper's Fig. 8: the dimensionless resistance
  ``F / (rho0 V Vk S)`` against the instantaneous velocity V of bodies penetrating by inertia
  (solid, one per run, from ``history.nc``), with the constant-velocity (reversed-experiment)
  maximum (curve 1) and quasistationary (curve 2) resistances (dashed, from the reversed runs'
  ``summary.json``). The inertia curves start at the impact velocity on the right and run
  left as the body slows down; the paper finds them rising to a maximum and then falling onto
  curve 2.
- :func:`figure_depth_velocity`: the paper's Fig. 6: penetration depth against impact velocity,
  from resistance laws (:func:`soilpen.depth.predict_depth`, curves) and from simulations
  (points; a run that ended before the body stopped gives only a lower bound of the depth and
  is drawn as an open upward triangle).
- :func:`figures_penetration`: both figures written into a folder.

matplotlib is imported inside the functions, so importing this module stays cheap and never
selects a backend; set ``MPLBACKEND=Agg`` (or call ``matplotlib.use``) for files only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, DataError
from soilpen.plots import _figure


def _save_figure(fig: Any, out_path: str | os.PathLike) -> None:
    """Write ``fig`` to ``out_path`` in the format of its suffix, through a temporary name (no
    half-written figure is ever left under the final name)."""
    from soilpen.io.results import atomic_path

    path = Path(out_path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format=path.suffix.lstrip(".") or "png")

__all__ = [
    "InertiaCurve",
    "figure_depth_velocity",
    "figure_resistance_velocity",
    "figures_penetration",
    "load_inertia_curve",
]

PathLike = str | os.PathLike[str]


class InertiaCurve:
    """Resistance history of one penetration-by-inertia result folder.

    Attributes
    ----------
    folder : Path
    results : dict
        The ``results`` of its ``summary.json``.
    time_s, depth_m, velocity_m_s, force_N, force_normalized : ndarray
        The history (s, m, m/s, N, and F / (rho0 V Vk S)).
    """

    def __init__(self, folder: PathLike) -> None:
        from soilpen.io.results import HISTORY_FILE, read_history, read_summary

        self.folder = Path(folder)
        summary = read_summary(self.folder)
        scenario = summary["inputs"].get("scenario")
        if scenario != "inertia":
            raise DataError(f"{self.folder / 'summary.json'}: inputs.scenario is "
                            f"{scenario!r}, expected 'inertia'")
        self.results: dict[str, Any] = summary["results"]
        ds = read_history(self.folder / HISTORY_FILE)
        try:
            self.time_s = np.asarray(ds["time_s"].values, dtype=float)
            self.depth_m = np.asarray(ds["depth_m"].values, dtype=float)
            self.velocity_m_s = np.asarray(ds["velocity_m_s"].values, dtype=float)
            self.force_N = np.asarray(ds["force_N"].values, dtype=float)
            self.force_normalized = np.asarray(ds["force_normalized"].values, dtype=float)
        except KeyError as exc:
            raise DataError(f"{self.folder / HISTORY_FILE}: missing variable {exc}") from None

    @property
    def impact_velocity_m_s(self) -> float:
        return float(self.results["impact_velocity_m_s"])

    @property
    def label(self) -> str:
        r = self.results
        return f"V0 = {r['impact_velocity_m_s']:g} m/s, m = {r['mass_kg']:g} kg"


def load_inertia_curve(folder: PathLike) -> InertiaCurve:
    """Read one inertia result folder (``summary.json`` and ``history.nc``).

    Raises
    ------
    DataError
        Missing or malformed files, or the folder holds another scenario.
    """
    return InertiaCurve(folder)


def _reversed_points(folders: Sequence[PathLike]) -> dict[str, np.ndarray]:
    """Velocity [m/s], normalised peak and quasistationary forces and the plateau flag of
    reversed-experiment result folders, sorted by velocity."""
    from soilpen.io.results import read_summary

    rows = []
    for folder in folders:
        summary = read_summary(folder)
        if summary["inputs"].get("scenario") != "reversed":
            raise DataError(f"{Path(folder) / 'summary.json'}: inputs.scenario is "
                            f"{summary['inputs'].get('scenario')!r}, expected 'reversed'")
        r = summary["results"]
        try:
            rows.append((float(r["velocity_m_s"]),
                         math.nan if r["peak_force_normalized"] is None
                         else float(r["peak_force_normalized"]),
                         math.nan if r["quasistationary_force_normalized"] is None
                         else float(r["quasistationary_force_normalized"]),
                         bool(r["plateau_found"])))
        except KeyError as exc:
            raise DataError(f"{Path(folder) / 'summary.json'}: results lack {exc}") from None
    rows.sort()
    arr = np.array(rows, dtype=float).reshape(-1, 4)
    return {"velocity_m_s": arr[:, 0], "peak": arr[:, 1], "quasistationary": arr[:, 2],
            "plateau_found": arr[:, 3].astype(bool)}


def figure_resistance_velocity(inertia_runs: Sequence[PathLike],
                               reversed_runs: Sequence[PathLike] = (), *,
                               out_path: PathLike | None = None,
                               min_velocity_ratio: float = 0.1) -> Any:
    """Fig. 8: F / (rho0 V Vk S) against the penetration velocity V.

    Parameters
    ----------
    inertia_runs : sequence of path
        Result folders of :func:`soilpen.scenarios.inertia.run_inertia` (solid curves).
    reversed_runs : sequence of path
        Result folders of :func:`soilpen.scenarios.reversed.run_reversed` at several constant
        velocities (dashed curves: 1, maximum; 2, quasistationary; an open marker where no
        plateau was found and the value is only an estimate).
    out_path : path, optional
        Write the figure there (format from the suffix).
    min_velocity_ratio : float
        Inertia samples with V below this fraction of V0 are left out (the normalisation by V
        diverges as the body stops), in [0, 1).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not inertia_runs and not reversed_runs:
        raise ConfigError("figure_resistance_velocity: give inertia_runs or reversed_runs")
    if not 0.0 <= min_velocity_ratio < 1.0:
        raise ConfigError(f"min_velocity_ratio must be in [0, 1), got {min_velocity_ratio!r}")
    fig, (ax,) = _figure(width_in=6.0, height_in=4.2)
    if reversed_runs:
        pts = _reversed_points(reversed_runs)
        v = pts["velocity_m_s"]
        ax.plot(v, pts["peak"], "k--", marker="s", ms=4, label="1: constant V, maximum")
        ax.plot(v, pts["quasistationary"], "k-.", marker="o", ms=4,
                label="2: constant V, quasistationary")
        est = ~pts["plateau_found"]
        if np.any(est):
            ax.plot(v[est], pts["quasistationary"][est], "o", mfc="white", mec="k", ms=7,
                    label="no plateau (estimate)")
    for k, folder in enumerate(sorted(inertia_runs, key=lambda f: str(f))):
        c = load_inertia_curve(folder)
        keep = (c.velocity_m_s > min_velocity_ratio * c.impact_velocity_m_s) & \
            np.isfinite(c.force_normalized) & (c.time_s > 0.0)
        ax.plot(c.velocity_m_s[keep], c.force_normalized[keep], "-", lw=1.4,
                label=f"{k + 3}: by inertia, {c.label}")
    ax.set_xlabel("penetration velocity V, m/s")
    ax.set_ylabel(r"$F / (\rho_0 V V_k S)$, $V_k$ = 120 m/s")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    # below the axes: inside, the legend hid the low-velocity reversed points (bottom left)
    # or the inertia curves' entry transients (top)
    fig.legend(loc="outside lower center", ncols=2, fontsize=7)
    ax.set_title("Resistance vs penetration velocity (paper, Fig. 8)", fontsize=9)
    if out_path is not None:
        _save_figure(fig, out_path)
    return fig


def figure_depth_velocity(inertia_runs: Sequence[PathLike] = (), *, laws: Sequence[Any] = (),
                          head: str | None = None, diameter_m: float | None = None,
                          mass_kg: float | None = None,
                          velocity_range_m_s: tuple[float, float] | None = None,
                          out_path: PathLike | None = None, n_points: int = 60) -> Any:
    """Fig. 6: penetration depth H/d against impact velocity, from laws and simulations.

    Parameters
    ----------
    inertia_runs : sequence of path
        Result folders of penetration by inertia (points; the body of the first one sets
        ``head``, ``diameter_m``, ``mass_kg`` when they are not given).
    laws : sequence
        Resistance laws for :func:`soilpen.depth.predict_depth`: built-in names, law files or
        loaded laws (curves). Velocities where a law does not apply (above a table) are left
        out.
    head, diameter_m, mass_kg : optional
        The body of the law curves (m, kg).
    velocity_range_m_s : (float, float), optional
        Velocity range of the curves [m/s]; default 0.2 to 1.2 times the simulated impact
        velocities (or 50 to 500 m/s without simulations).
    out_path : path, optional
        Write the figure there.
    n_points : int
        Points per law curve, >= 2.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from soilpen.depth import load_law, predict_depth
    from soilpen.io.results import read_summary

    if not inertia_runs and not laws:
        raise ConfigError("figure_depth_velocity: give inertia_runs or laws")
    if n_points < 2:
        raise ConfigError(f"n_points must be >= 2, got {n_points!r}")
    sims = []
    for folder in inertia_runs:
        summary = read_summary(folder)
        if summary["inputs"].get("scenario") != "inertia":
            raise DataError(f"{Path(folder) / 'summary.json'}: not an inertia result")
        sims.append(summary["results"])
    if sims:
        head = head or sims[0]["head"]
        diameter_m = diameter_m or float(sims[0]["diameter_m"])
        mass_kg = mass_kg or float(sims[0]["mass_kg"])
    if laws and (head is None or diameter_m is None or mass_kg is None):
        raise ConfigError("figure_depth_velocity: the law curves need head, diameter_m and "
                          "mass_kg (or an inertia run to take them from)")
    if velocity_range_m_s is None:
        if sims:
            v = [float(r["impact_velocity_m_s"]) for r in sims]
            velocity_range_m_s = (0.2 * min(v), 1.2 * max(v))
        else:
            velocity_range_m_s = (50.0, 500.0)
    v_lo, v_hi = velocity_range_m_s
    if not 0.0 < v_lo < v_hi:
        raise ConfigError(f"velocity_range_m_s must be 0 < low < high, got {velocity_range_m_s}")
    fig, (ax,) = _figure(width_in=6.0, height_in=4.2)
    grid = np.linspace(v_lo, v_hi, n_points)
    for law in laws:
        resolved = load_law(law)
        depth = np.full(grid.size, np.nan)
        for i, v0 in enumerate(grid):
            try:
                depth[i] = predict_depth(head, diameter_m, mass_kg, float(v0), resolved).depth_m
            except ConfigError:
                continue  # outside the law's range (e.g. above a table's last row)
        ax.plot(grid, depth / diameter_m, "--", label=f"law: {resolved.name}")
    if sims:
        done = [r for r in sims if r["stopped_reason"] == "stopped"]
        partial = [r for r in sims if r["stopped_reason"] != "stopped"]
        if done:
            ax.plot([r["impact_velocity_m_s"] for r in done], [r["depth_ratio"] for r in done],
                    "ko", label="simulation (body stopped)")
        if partial:
            ax.plot([r["impact_velocity_m_s"] for r in partial],
                    [r["depth_ratio"] for r in partial], "k^", mfc="white",
                    label="simulation ended first: depth reached (lower bound)")
    ax.set_xlabel("impact velocity V0, m/s")
    ax.set_ylabel("penetration depth H/d")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    body = f"{head}, d = {diameter_m:g} m, m = {mass_kg:g} kg" if head else ""
    ax.set_title(f"Depth vs impact velocity (paper, Fig. 6) {body}", fontsize=9)
    if out_path is not None:
        _save_figure(fig, out_path)
    return fig


def figures_penetration(out_dir: PathLike, inertia_runs: Sequence[PathLike],
                        reversed_runs: Sequence[PathLike] = (), *,
                        laws: Sequence[Any] = (), fmt: str = "png") -> list[Path]:
    """Write Fig. 8 (``resistance_velocity.<fmt>``) and Fig. 6 (``depth_velocity.<fmt>``)
    into ``out_dir`` (created); returns the paths written."""
    folder = Path(out_dir)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"out_dir: {folder} exists and is not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    if inertia_runs or reversed_runs:
        p = folder / f"resistance_velocity.{fmt}"
        figure_resistance_velocity(inertia_runs, reversed_runs, out_path=p)
        paths.append(p)
    if inertia_runs or laws:
        p = folder / f"depth_velocity.{fmt}"
        figure_depth_velocity(inertia_runs, laws=laws, out_path=p)
        paths.append(p)
    return paths
