"""Sequential identification of the yield curve sigma_y(p) (paper, section 1; DESIGN section 6).

The procedure of the paper's refs. [48, 49]: the yield curve is a broken line

    sigma_y(p) = sigma_{i-1} + alpha_i (p - p_{i-1}),   p_{i-1} <= p < p_i,   i = 1 .. N,

starting at ``(p_0, sigma_0) = (0, sigma0)``. The impact velocities are taken in increasing
order. For velocity V_i the segments 1 .. i-1 are frozen and the slope alpha_i of the current,
open-ended segment is adjusted until the simulated quasistationary force F_i matches the
measured one, ``|F_i - F*_i| / F*_i < delta``; the node pressure p_i is then the mean pressure
on the impacted face over the plateau of that run (``mean_face_pressure_Pa``), and
``sigma_i = sigma_{i-1} + alpha_i (p_i - p_{i-1})``.

The slope is found by a bracketing root finder with a tolerance (:class:`SlopeSearch`: a secant
search for a bracket, then the Illinois variant of regula falsi), not by a fixed number of
trials. Every evaluation is one reversed-experiment run. The search is written as a state
machine (``propose`` / ``feed``, or two slopes a step: ``propose_step`` / ``feed_step``) so
that several identifications -- the mean data and the two ends of the confidence intervals,
whose searches start from what the mean found at each velocity -- advance together, each
starting its next run as soon as it is known (:func:`identify_yield_curves`).

Then three forms are fitted to the nodes by least squares on sigma, each residual relative to
its node's sigma (the nodes span 0.01 to some 400 MPa, and the objective below weighs every
velocity alike; absolute residuals leave the low-pressure nodes out of the fit), with
sigma0 held at the identification's starting value: the linear ``sigma0 + mu p``
(:func:`fit_linear`), the saturating ``sigma0 + mu p / (1 + mu p / sigma_max)``
(:func:`fit_saturating`) and a two-link broken line (:func:`fit_two_link`). The objective of
each fitted form, ``sum_i |F_i - F*_i| / |F*_i|`` (:func:`objective`), is recomputed by
simulation in :mod:`soilpen.identify.pipeline`.

The forward model is :func:`soilpen.scenarios.reversed_worker.reversed_worker` (one
:func:`soilpen.scenarios.reversed.run_reversed` per spec
``{"scenario": "reversed", "settings": {...}}``), executed through
:func:`soilpen.identify.runner.run_many`, so finished runs are cached and a rerun is free.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from soilpen.errors import ConfigError, SimulationError

# the forward model, re-exported: the one reversed worker of the project (it also keeps a run
# whose grid broke late, once its plateau is known; see its docstring)
from soilpen.scenarios.reversed_worker import reversed_worker
from soilpen.soil.model import (
    GrigoryanSoil,
    LinearYield,
    PiecewiseLinearYield,
    SaturatingYield,
)

__all__ = [
    "IDENTIFICATION_CFL",
    "IDENTIFICATION_TIME_INTEGRATION",
    "FollowUpRun",
    "RunBatch",
    "RunStream",
    "SequentialIdentification",
    "SeriesRun",
    "SlopeSearch",
    "YieldIdentification",
    "YieldNode",
    "evaluate_yield",
    "fit_linear",
    "fit_saturating",
    "fit_two_link",
    "guided_start",
    "identify_yield_curves",
    "objective",
    "reversed_settings",
    "reversed_spec",
    "reversed_worker",
    "trial_worker",
    "usable_force_N",
    "windowed_settings",
]

#: Run a batch of specs, return their results in order: ``run(specs, label) -> list[dict]``.
RunBatch = Callable[[list[dict[str, Any]], str], list[dict[str, Any]]]
#: Run jobs and their follow-ups as they become known, those waiting for a worker smallest
#: ``priority(tag)`` first: ``run(jobs, on_result, label, priority)``
#: (:func:`soilpen.identify.runner.run_adaptive`).
RunStream = Callable[[list[tuple[Any, dict[str, Any]]],
                      Callable[[Any, dict[str, Any]], list[tuple[Any, dict[str, Any]]]], str,
                      Callable[[Any], float]],
                     Any]


# --------------------------------------------------------------------------- forward model

#: Time-step floor of the identification's runs (ReversedSettings.min_dt_ratio): a trial
#: yield curve that crushes a cell at the head's rim is read from its record up to the stop
#: (docs/identification.md, "Runs, cache, resume, concurrency"), so letting it crawl on below
#: 1/100 of the initial step would cost time and give nothing; it also keeps the digests, and
#: so the caches, of the runs made before the scenario's default became 0.001.
IDENTIFICATION_MIN_DT_RATIO = 0.01

#: Courant number of an identification's quasistationary runs (the slope searches and the
#: fitted forms; :func:`soilpen.identify.pipeline.identify_dataset`): 1.5 times fewer cycles
#: than the scenario's 0.4, and on the m = 20 graded runs of the bundled data the forces
#: over a fixed window moved by 0.1 % at most (the searches' tolerance is 2 %), the node
#: pressures by 0.7 % (benchmarks/cfl_identification.py, docs/identification.md). The short
#: runs of the adiabat keep 0.4: a first-contact peak moves more with the step on coarse
#: grids (8 % at m = 6, docs/solver.md).
IDENTIFICATION_CFL = 0.6

#: The solver's cycle of an identification's quasistationary runs: the one-step
#: (MUSCL-Hancock) cycle, 0.62 times the midpoint cycle's cost a cycle on the m = 20 graded
#: grid, with plateau forces within 0.5 % of the midpoint cycle's (flat head m = 6, 10, 20,
#: hemisphere m = 10; docs/solver.md "The one-step cycle"). The adiabat's short runs keep the
#: midpoint cycle: their first-contact peaks depend on the cycle (docs/identification.md,
#: "The first-contact peak on a grid series").
IDENTIFICATION_TIME_INTEGRATION = "hancock"


def reversed_settings(velocity_m_s: float, *, cells_per_radius: int, diameter_m: float = 0.02,
                      head: str = "flat", friction: float = 0.3,
                      container_diameter_ratio: float | None = None,
                      final_depth_ratio: float | None = None,
                      grading: float = 1.0, cfl: float | None = None,
                      time_integration: str = "midpoint",
                      friction_regularization_m_s: float = 0.0) -> dict[str, Any]:
    """Settings of one reversed run at ``velocity_m_s``, sized so that a plateau can exist.

    DESIGN section 3 caution: in a 5 d container the waves reflected by the side wall reach
    the head before the post-peak transient has decayed at low speeds. The defaults below were
    chosen from runs of the ``dry_sand`` preset at m = 4 (docs/identification.md):

    ===============  ====================  ============================
    V [m/s]          container (D = L)      final depth H/d
    ===============  ====================  ============================
    V < 75           10 d                  0.75 (reflections at ~0.57)
    75 <= V < 150    10 d                  1.2  (reflections at ~1.07)
    150 <= V < 250   8 d                   1.5  (reflections at ~1.33)
    V >= 250         8 d                   2.0
    ===============  ====================  ============================

    Parameters
    ----------
    velocity_m_s : float
        Penetration velocity [m/s], > 0.
    cells_per_radius : int
        m: square cells of side R/m.
    diameter_m : float
        Head diameter d [m].
    head : str
        Head kind.
    friction : float
        Coulomb coefficient on the head [-].
    container_diameter_ratio, final_depth_ratio : float, optional
        Override the table: container inner diameter and length in d, final depth in d.
    grading : float
        Growth ratio of the cells away from the head (ReversedSettings.grading; 1: the
        paper's uniform grid).
    cfl : float, optional
        Courant number (ReversedSettings.cfl); None: the scenario's default.
    time_integration : str
        The solver's cycle (ReversedSettings.time_integration); in the settings only when it
        is not the default "midpoint", so that the digests of earlier runs hold.
    friction_regularization_m_s : float
        Slip speed of the regularised friction law (ReversedSettings); in the settings only
        when it is not 0 (exact Coulomb), for the same reason.

    Returns
    -------
    dict
        Keyword arguments of :class:`soilpen.scenarios.reversed.ReversedSettings` (without the
        material), all floats as floats so that digests are stable.
    """
    v = float(velocity_m_s)
    if not (math.isfinite(v) and v > 0.0):
        raise ConfigError(f"velocity_m_s: must be a finite value > 0, got {velocity_m_s!r}")
    if v < 75.0:
        ratio, depth = 10.0, 0.75
    elif v < 150.0:
        ratio, depth = 10.0, 1.2
    elif v < 250.0:
        ratio, depth = 8.0, 1.5
    else:
        ratio, depth = 8.0, 2.0
    if container_diameter_ratio is not None:
        ratio = float(container_diameter_ratio)
    if final_depth_ratio is not None:
        depth = float(final_depth_ratio)
    d = float(diameter_m)
    out = {"head": head, "diameter_m": d, "velocity_m_s": v, "friction": float(friction),
           "container_diameter_m": ratio * d, "container_length_m": ratio * d,
           "cells_per_radius": int(cells_per_radius), "final_depth_ratio": depth,
           "grading": float(grading), "min_dt_ratio": IDENTIFICATION_MIN_DT_RATIO}
    if cfl is not None:
        out["cfl"] = float(cfl)
    if time_integration != "midpoint":
        out["time_integration"] = str(time_integration)
    if friction_regularization_m_s != 0.0:
        out["friction_regularization_m_s"] = float(friction_regularization_m_s)
    return out


def reversed_spec(base_settings: Mapping[str, Any], material: GrigoryanSoil,
                  yield_model: Any | None = None) -> dict[str, Any]:
    """The run_many spec of one reversed run: validated settings with the full material.

    Parameters
    ----------
    base_settings : mapping
        ReversedSettings keywords without ``material`` (e.g. from :func:`reversed_settings`).
    material : GrigoryanSoil
        The soil.
    yield_model : yield model or dict, optional
        Replaces the material's yield curve.

    Returns
    -------
    dict
        ``{"scenario": "reversed", "settings": ReversedSettings(...).model_dump(mode="json")}``:
        every default resolved, so that equal runs have equal digests.
    """
    from soilpen.config import validate_model
    from soilpen.scenarios.reversed import ReversedSettings

    mat = material.with_yield(yield_model) if yield_model is not None else material
    data = {**dict(base_settings), "material": mat.model_dump(mode="json")}
    settings = validate_model(ReversedSettings, data, source="reversed run")
    return {"scenario": "reversed", "settings": settings.model_dump(mode="json")}


def windowed_settings(settings: Mapping[str, Any],
                      window: tuple[float, float] | None) -> dict[str, Any]:
    """Run settings whose force is averaged over the H/d ``window`` and that end at its end
    (no record simulated that no number is read from); a copy as given for None."""
    out = dict(settings)
    if window is not None:
        out["force_window_depth_ratio"] = list(window)
        out["final_depth_ratio"] = window[1]
    return out


def trial_worker(spec: Mapping[str, Any], run_dir: str | Path) -> dict[str, Any]:
    """The identification's forward model: :func:`reversed_worker`, and a run whose grid
    broke too early to give a force returns its record's results with no force
    (``quasistationary_force_N``, ``window_force_N`` and the pressures None, ``failure`` its
    message) instead of raising: the slope search records it as a broken trial and keeps
    short of its slope (:meth:`SlopeSearch.feed_broken`). Its folder keeps the partial
    history and the last good state, as :func:`reversed_worker` writes them."""
    from soilpen.errors import MeshFailureError
    from soilpen.io.results import read_summary

    try:
        return reversed_worker(spec, run_dir)
    except MeshFailureError:
        results = dict(read_summary(run_dir)["results"])
    results.update(quasistationary_force_N=None, window_force_N=None,
                   mean_face_pressure_Pa=None, window_face_pressure_Pa=None)
    return results


def usable_force_N(result: Mapping[str, Any]) -> float | None:
    """The force a reversed run gives the identification [N]: ``window_force_N`` when the run
    was averaged over a given H/d window (``force_window_depth_ratio``), else its plateau
    rule's ``quasistationary_force_N``; None when the run has none (it broke too early:
    before half its window, or before half its final depth without a plateau)."""
    windowed = result.get("force_window_depth_ratio") is not None
    value = result.get("window_force_N" if windowed else "quasistationary_force_N")
    if value is None or not math.isfinite(float(value)) or float(value) <= 0.0:
        return None
    return float(value)


def _trial_window(result: Mapping[str, Any]) -> tuple[float, float] | None:
    """The H/d window of a run's quasistationary force (its plateau, or the plateau rule's
    estimate window), rounded to 1e-6 d so that specs and digests stay short and stable;
    None when the run has no usable window."""
    window = result.get("plateau_depth_ratio")
    if window is None or len(window) != 2:
        return None
    h0, h1 = (float(x) for x in window)
    if not (math.isfinite(h0) and math.isfinite(h1)):
        return None
    h0 = math.floor(h0 * 1e6) / 1e6
    h1 = math.floor(h1 * 1e6) / 1e6
    return (h0, h1) if h1 > h0 else None


def objective(forces_N: Sequence[float], targets_N: Sequence[float]) -> float:
    """The paper's functional ``sum_i |F_i - F*_i| / |F*_i|`` [-] (section 1)."""
    f = np.asarray(forces_N, dtype=float)
    t = np.asarray(targets_N, dtype=float)
    if f.shape != t.shape:
        raise ConfigError(f"forces_N has {f.size} values but targets_N has {t.size}")
    return float(np.sum(np.abs(f - t) / np.abs(t)))


# --------------------------------------------------------------------------- slope search

#: A slope search ends when its next trial, kept short of a slope whose run broke the grid,
#: would come within this factor of a slope it has evaluated
#: (:meth:`SlopeSearch._check_exhausted`).
BROKEN_CLEARANCE = 1.01


@dataclass
class SlopeSearch:
    """Find alpha with ``|F(alpha) - F*| / F* < delta``, F increasing in alpha; a state machine.

    ``propose()`` returns the next slope to evaluate (None when finished) and
    ``feed(alpha, force_N)`` records its force. The search works on ``ln F`` against
    ``ln alpha``, where the force of a reversed run is close to a power of the slope (at the
    lowest velocities of the paper's sand about the fourth power, nearly linear higher up), so
    a secant there lands near the root where one in F against alpha overshoots. Strategy:
    evaluate ``alpha_start``; then, while there is no bracket, aim at the root along the
    log-log secant through the last two points (for the second point along
    ``log_sensitivity``, d ln F / d ln alpha, when it is known, e.g. from the previous node,
    else a geometric step of ``min_step``), each step at most a factor ``max_step``; once
    ``F - F*`` has changed sign, the Illinois variant of regula falsi on the same
    coordinates. Ends converged when the tolerance is met; not converged when the bracket
    shrinks below ``slope_tolerance`` relative (the force does not vary enough on the grid),
    when ``alpha`` reaches 0 with the force still too high or ``alpha_max`` with it still too
    low, when (no bracket yet) a lower slope gave a force higher by more than ``delta``, or
    after ``max_evaluations``. Where the secant is unusable (the force flat or not
    monotone between the last two trials) the step is geometric, ``min_step``, and
    ``max_step`` once two steps in a row have brought the force no closer to the target by
    ``delta``; downwards, two such steps send the next trial straight to alpha = 0, which
    brackets the root or shows it out of reach in one run where geometric steps would spend
    many (upwards there is no such end: a very steep yield curve breaks the grid). A bracket
    across which ``ln F`` changes faster than ``max_log_sensitivity`` times ``ln alpha`` ends
    the search too: the force jumps across the target there (on the flat head's grid at the
    edge, docs/identification.md "Honest limits"), and halving such a bracket only repeats the
    jump (14 runs at one node of the full reproduction). So does a next trial that, kept short
    of a slope whose run broke the grid, would come within 1 % of a slope already evaluated
    (``BROKEN_CLEARANCE``). The best point (smallest misfit) is then kept.

    Attributes
    ----------
    target_N : float
        F* [N], > 0.
    alpha_start : float
        First slope tried [-], > 0.
    delta : float
        Relative force tolerance, in (0, 1).
    alpha_max : float
        Largest slope allowed [-].
    max_evaluations : int
        Runs allowed, >= 2.
    log_sensitivity : float or None
        Expected d ln F / d ln alpha near the root, > 0, for the second trial; None: unknown.
    max_log_sensitivity : float
        The largest d ln F / d ln alpha taken for a continuous force (measured on the grids of
        this project: about 4 at 48 m/s, 1.5 at 100 m/s); a bracket steeper than this is a
        jump.
    """

    target_N: float
    alpha_start: float
    delta: float
    alpha_max: float = 50.0
    max_evaluations: int = 14
    min_step: float = 1.3
    max_step: float = 4.0
    slope_tolerance: float = 1e-9
    log_sensitivity: float | None = None
    max_log_sensitivity: float = 8.0
    max_broken: int = 3
    points: list[tuple[float, float]] = field(default_factory=list)
    broken: list[float] = field(default_factory=list)
    status: str = "running"
    _lo: tuple[float, float] | None = None  # (alpha, g < 0)
    _hi: tuple[float, float] | None = None  # (alpha, g > 0)
    _side: int = 0
    _stalled: int = 0  # consecutive steps that brought the force no closer by delta

    def __post_init__(self) -> None:
        if not (math.isfinite(self.target_N) and self.target_N > 0.0):
            raise ConfigError(f"target force must be finite and > 0, got {self.target_N!r}")
        if not (math.isfinite(self.alpha_start) and self.alpha_start > 0.0):
            raise ConfigError(f"initial_slope: must be finite and > 0, got {self.alpha_start!r}")
        if not 0.0 < self.delta < 1.0:
            raise ConfigError(f"delta: must be in (0, 1), got {self.delta!r}")
        if self.max_evaluations < 2:
            raise ConfigError(f"max_evaluations: must be >= 2, got {self.max_evaluations!r}")
        if self.log_sensitivity is not None and not (
                math.isfinite(self.log_sensitivity) and self.log_sensitivity > 0.0):
            self.log_sensitivity = None  # unusable: fall back to the geometric step

    def _g(self, force_N: float) -> float:
        return (force_N - self.target_N) / self.target_N

    def _log_g(self, force_N: float) -> float:
        """ln(F / F*): the search's ordinate (a force <= 0 counts as far below the target)."""
        return math.log(max(force_N, 1e-12 * self.target_N) / self.target_N)

    @property
    def finished(self) -> bool:
        return self.status != "running"

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def best(self) -> tuple[float, float]:
        """(alpha, force_N) of the evaluated point with the smallest misfit."""
        if not self.points:
            raise SimulationError("no slope evaluated yet")
        return min(self.points, key=lambda pt: abs(self._g(pt[1])))

    def local_log_sensitivity(self) -> float | None:
        """d ln F / d ln alpha from the two evaluated points nearest the target, when the force
        rises with the slope between them; else None."""
        pts = sorted((pt for pt in self.points if pt[0] > 0.0 and pt[1] > 0.0),
                     key=lambda pt: abs(self._log_g(pt[1])))[:2]
        if len(pts) < 2 or pts[0][0] == pts[1][0]:
            return None
        (a0, f0), (a1, f1) = pts
        s = math.log(f1 / f0) / math.log(a1 / a0)
        return s if math.isfinite(s) and s > 0.0 else None

    def propose(self) -> float | None:
        if self.finished:
            return None
        return self._clear_of_broken(self._aim())

    def _clear_of_broken(self, x: float) -> float:
        """``x`` kept short of the slopes whose runs broke the grid (:meth:`feed_broken`): a
        proposal at or beyond one (seen from the best evaluated slope) goes to the geometric
        middle between it and the nearest evaluated slope on this side. With no slope
        evaluated yet, a step of ``min_step`` down from the lowest broken one (a steep yield
        curve is what crushes the cells at the rim)."""
        if not self.broken:
            return x
        if not self.points:
            return min(self.broken) / self.min_step
        best = self.best[0]
        for _ in range(len(self.broken)):
            moved = False
            for b in self.broken:
                if b > best and x >= b:
                    below = max(a for a, _ in self.points if a < b)
                    x = math.sqrt(below * b) if below > 0.0 else 0.5 * b
                    moved = True
                elif b < best and x <= b:
                    above = min(a for a, _ in self.points if a > b)
                    x = math.sqrt(b * above) if b > 0.0 else 0.5 * above
                    moved = True
            if not moved:
                break
        return x

    def feed_broken(self, alpha: float) -> None:
        """Record a slope whose run gave no usable force (the grid broke before half its
        window). Later proposals keep short of it; ``max_broken`` of them end the search
        (the best evaluated slope kept)."""
        self.broken.append(float(alpha))
        if self.finished:
            return
        if len(self.broken) >= self.max_broken:
            slopes = ", ".join(f"{b:.4g}" for b in self.broken)
            self.status = f"{len(self.broken)} trials broke the grid (slopes {slopes})"
        elif len(self.points) + len(self.broken) >= self.max_evaluations:
            self.status = f"not converged after {self.max_evaluations} runs"
        self._check_exhausted()

    def _aim(self) -> float:
        if not self.points:
            return self.alpha_start
        if self._lo is not None and self._hi is not None:
            (a, ga), (b, gb) = self._lo, self._hi
            if a > 0.0 and b > 0.0:  # regula falsi in ln alpha
                la, lb = math.log(a), math.log(b)
                x = math.exp(la - ga * (lb - la) / (gb - ga))
            else:
                x = a - ga * (b - a) / (gb - ga)
            # stay strictly inside the bracket
            lo, hi = min(a, b), max(a, b)
            return min(max(x, lo + 1e-3 * (hi - lo)), hi - 1e-3 * (hi - lo))
        alpha, force = self.points[-1]
        g = self._log_g(force)
        up = g < 0.0
        if self._stalled >= 2 and not up:
            return 0.0
        factor = self.min_step
        s = self.log_sensitivity if len(self.points) == 1 else None
        if len(self.points) >= 2:
            (a0, f0), (a1, f1) = self.points[-2], self.points[-1]
            if a0 > 0.0 and a1 > 0.0 and a0 != a1:
                slope = (self._log_g(f1) - self._log_g(f0)) / math.log(a1 / a0)
                s = slope if slope > 0.0 else None
            if s is None:
                # flat or not monotone (on the grid the force scatters by about 1 %): a
                # geometric step first, boldly once two steps have brought it no closer
                factor = self.max_step if self._stalled >= 2 else self.min_step
        if s is not None and alpha > 0.0:
            # aim at the root along the secant (or the known sensitivity)
            # (in logs: a nearly flat secant must not overflow exp)
            factor = max(math.exp(min(abs(g) / s, math.log(self.max_step))), 1.0 + 1e-3)
        if up:
            return min(alpha * factor, self.alpha_max)
        x = alpha / factor
        return 0.0 if x < 1e-3 else x

    def propose_step(self, width: int = 1) -> list[float]:
        """Slopes to evaluate together in the next step (``width`` of them at most; [] when
        finished), fed back with :meth:`feed_step`.

        With ``width`` 2 the step is :meth:`propose`'s slope and a second one that makes the
        step worth two sequential ones, for two workers: in a bracket, the geometric middle
        of the wider of the two parts into which the first slope cuts it (so the bracket at
        least halves in ``ln alpha`` each step, whatever the regula falsi does: on the flat
        head's grid the force is flat, then steep, and regula falsi crept in from one side,
        nine runs at one node); before a bracket, the secant's step taken twice, the second
        time at most by a factor 1.5 (if the aim falls short, as where the force flattens,
        the second slope brackets the root). The
        very first trial and the ends of the range (alpha = 0, ``alpha_max``) are alone, and
        so is a slope whose second would lie towards one whose run broke the grid."""
        if self.finished:
            return []
        first = self.propose()
        if width < 2 or not self.points or first <= 0.0 or first >= self.alpha_max:
            return [first]
        second = self._second_of_step(first)
        if any((second - first) * (b - first) > 0.0 for b in self.broken):
            return [first]  # no hedge towards slopes whose runs broke the grid
        if abs(second - first) <= 1e-9 * max(first, 1e-12) or any(
                second == a for a, _ in self.points):
            return [first]
        return [first, second]

    def _second_of_step(self, first: float) -> float:
        if self._lo is not None and self._hi is not None:
            lo, hi = sorted((self._lo[0], self._hi[0]))
            if lo > 0.0:
                left, right = math.log(first / lo), math.log(hi / first)
                return math.sqrt(lo * first) if left > right else math.sqrt(first * hi)
            return 0.5 * (lo + first) if first - lo > hi - first else 0.5 * (first + hi)
        last = self.points[-1][0]
        if last <= 0.0:
            return first
        # the step once more, but at most 1.5 times beyond the aim
        log_step = math.log(first / last)
        second = first * math.exp(math.copysign(min(abs(log_step), math.log(1.5)), log_step))
        second = min(second, self.alpha_max)
        return 0.0 if second < 1e-3 else second

    def feed_step(self, points: Sequence[tuple[float, float]],
                  broken: Sequence[float] = ()) -> None:
        """Record the ``(alpha, force_N)`` of one step of :meth:`propose_step`, and the slopes
        of the step whose runs broke the grid (:meth:`feed_broken`, after the others). Within
        the tolerance: the nearest of them ends the search (the others are kept as
        evaluated). Else the one farther from the target is fed first, so that the bracket
        ends on the nearer (both below: the larger slope; both above: the smaller one); a
        point left over after the search has ended (a jump, the range's end) is kept as
        evaluated."""
        self._feed_evaluated(points)
        for alpha in broken:
            self.feed_broken(alpha)

    def _feed_evaluated(self, points: Sequence[tuple[float, float]]) -> None:
        pts = sorted(((float(a), float(f)) for a, f in points),
                     key=lambda pt: -abs(self._g(pt[1])))
        if any(abs(self._g(f)) < self.delta for _, f in pts):
            *others, nearest = pts
            self.points.extend(others)
            self.feed(*nearest)
            return
        for k, (a, f) in enumerate(pts):
            if self.finished:
                self.points.append((a, f))
                continue
            if k > 0:
                # Illinois halves a stale end when *successive steps* land on one side, not
                # between two slopes of one step
                self._side = 0
            self.feed(a, f)

    def _check_jump(self) -> None:
        """End the search when the bracket's ends differ more in ln F than a continuous force
        of at most ``max_log_sensitivity`` allows (their forces as measured, not the Illinois
        weights)."""
        (a, _), (b, _) = self._lo, self._hi
        if not (a > 0.0 and b > 0.0):
            return
        forces = dict(self.points)
        fa, fb = forces[a], forces[b]
        if not (fa > 0.0 and fb > 0.0):
            return
        steepness = abs(math.log(fb / fa) / math.log(b / a))
        if steepness > self.max_log_sensitivity:
            self.status = (f"force jumps across the target between slopes {min(a, b):.4g} and "
                           f"{max(a, b):.4g} (d ln F / d ln alpha = {steepness:.3g} > "
                           f"{self.max_log_sensitivity:g})")

    def _rises_as_slope_falls(self) -> bool:
        """Every trial above the target (no bracket), and the last step lowered the slope
        while the force rose by more than ``delta``: the force is not increasing in the slope
        here, and the smaller slopes left are no way to the target. In the identifications
        on record (``benchmarks/slope_search_record.py``: 120 node searches) this would have
        ended 39 searches early, and none of them reached the target afterwards: each spent 2
        runs more on average, most of them the probe at alpha = 0 (docs/identification.md,
        "The slope search")."""
        if self._lo is not None or len(self.points) < 2:
            return False
        (a0, f0), (a1, f1) = self.points[-2], self.points[-1]
        return a1 < a0 and f1 > f0 * (1.0 + self.delta)

    def feed(self, alpha: float, force_N: float) -> None:
        if self.finished:
            raise SimulationError("slope search fed after it finished")
        if self.points:
            closer = abs(self._g(self.points[-1][1])) - abs(self._g(force_N))
            self._stalled = self._stalled + 1 if closer < self.delta else 0
        self.points.append((float(alpha), float(force_N)))
        g = self._g(force_N)
        if abs(g) < self.delta:
            self.status = "converged"
            return
        if g < 0.0:
            if self._lo is not None and self._hi is not None and self._side == -1:
                self._hi = (self._hi[0], 0.5 * self._hi[1])  # Illinois: halve the stale end
            self._lo = (alpha, self._log_g(force_N))
            self._side = -1
        else:
            if self._lo is not None and self._hi is not None and self._side == 1:
                self._lo = (self._lo[0], 0.5 * self._lo[1])
            self._hi = (alpha, self._log_g(force_N))
            self._side = 1
        if self._lo is not None and self._hi is not None:
            width = abs(self._hi[0] - self._lo[0])
            if width <= self.slope_tolerance * max(abs(self._hi[0]), abs(self._lo[0]), 1e-12):
                self.status = "bracket collapsed"
            else:
                self._check_jump()
        elif g > 0.0 and alpha <= 0.0:
            self.status = "force too high even with zero slope"
        elif g > 0.0 and self._rises_as_slope_falls():
            self.status = ("force rises as the slope falls, above the target (by more than "
                           "delta)")
        elif g < 0.0 and alpha >= self.alpha_max:
            self.status = f"force too low even with slope alpha_max = {self.alpha_max:g}"
        if not self.finished and len(self.points) + len(self.broken) >= self.max_evaluations:
            self.status = f"not converged after {self.max_evaluations} runs"
        self._check_exhausted()

    def _check_exhausted(self) -> None:
        """End the search when its next slope, kept short of a slope whose run broke the grid
        (:meth:`_clear_of_broken`), would lie within a factor ``BROKEN_CLEARANCE`` of a slope
        already evaluated: the slopes between the trials and the broken one are used up, and
        creeping on towards it (each trial halving the distance in ln alpha) only repeats the
        force there. In the one-step-made m = 20 twin (2026-12-18, upper series, 335 m/s) six
        trials went from 17.78 to 18.07 below a broken 18.08, all 15 % under the target, while
        the other worker had nothing to do; in its 275 m/s node three went from 0.466 to 0.493
        below a broken 0.497. The best point is kept."""
        if self.finished or not self.broken or not self.points:
            return
        aimed = self._aim()
        kept = self._clear_of_broken(aimed)
        if kept == aimed or not kept > 0.0:
            return
        near = math.log(BROKEN_CLEARANCE)
        if any(a > 0.0 and abs(math.log(kept / a)) < near for a, _ in self.points):
            nearest = min(self.broken, key=lambda b: abs(b - kept))
            self.status = (f"no slope left between the trials and {nearest:.4g}, whose run broke "
                           "the grid")


def guided_start(trials: Sequence[tuple[float, float]], target_N: float, guide_slope: float,
                 max_step: float = 4.0) -> tuple[float, float | None]:
    """First slope and expected ``d ln F / d ln alpha`` of a search guided by another series'
    trials at the same velocity (:class:`SequentialIdentification`, ``guide``).

    Parameters
    ----------
    trials : sequence of (alpha, force_N)
        The guide's evaluations there.
    target_N : float
        This series' F* [N], > 0.
    guide_slope : float
        The slope the guide kept (its node's), preferred where several brackets exist.
    max_step : float
        Largest factor between the guide's best point and an extrapolated first slope.

    Returns
    -------
    (alpha, log_sensitivity)
        ``alpha`` where the guide's force, interpolated linearly in ``ln F`` against
        ``ln alpha`` between two neighbouring trials, equals ``target_N`` (of the pairs that
        bracket it, the one nearest ``guide_slope``), with the pair's own sensitivity; where no
        pair brackets it, the guide's best point moved along the local sensitivity of its two
        trials nearest the target (at most ``max_step``), or the best point itself when that
        sensitivity is unknown (None).
    """
    pts = sorted((float(a), float(f)) for a, f in trials if a > 0.0 and f > 0.0)
    if not pts:
        return max(float(guide_slope), 1e-3), None
    lt = math.log(target_N)
    brackets = []
    for (a0, f0), (a1, f1) in itertools.pairwise(pts):
        g0, g1 = math.log(f0) - lt, math.log(f1) - lt
        if g0 * g1 <= 0.0 and g0 != g1 and a1 > a0:
            distance = max(a0 - guide_slope, guide_slope - a1, 0.0)
            brackets.append((distance, a0, f0, a1, f1))
    if brackets:
        _, a0, f0, a1, f1 = min(brackets)
        la0, la1 = math.log(a0), math.log(a1)
        s = (math.log(f1) - math.log(f0)) / (la1 - la0)
        alpha = math.exp(la0 + (lt - math.log(f0)) / s)
        return alpha, (s if s > 0.0 else None)
    near = sorted(pts, key=lambda pt: abs(math.log(pt[1]) - lt))
    a_best, f_best = near[0]
    s = None
    if len(near) >= 2 and near[1][0] != a_best:
        slope = math.log(near[1][1] / f_best) / math.log(near[1][0] / a_best)
        s = slope if math.isfinite(slope) and slope > 0.0 else None
    if s is None:
        return a_best, None
    step = max(min((lt - math.log(f_best)) / s, math.log(max_step)), -math.log(max_step))
    return a_best * math.exp(step), s


# --------------------------------------------------------------------------- sequential

@dataclass(frozen=True)
class YieldNode:
    """One node of the identified broken line (the end of segment i).

    Attributes
    ----------
    velocity_m_s : float
        V_i [m/s].
    target_force_N : float
        F*_i [N].
    force_N : float
        Simulated quasistationary force with the chosen slope [N].
    relative_error : float
        (F_i - F*_i) / F*_i [-].
    slope : float
        alpha_i [-].
    pressure_Pa : float
        p_i, the mean face pressure of the run [Pa].
    yield_stress_Pa : float
        sigma_i [Pa].
    converged : bool
        True when |relative_error| < delta.
    status : str
        How the slope search ended.
    runs : int
        Runs of the slope search.
    plateau_found : bool
        Whether the velocity's first run, whose window all its trials share, had a plateau
        (else the window is the plateau rule's estimate window).
    trials : list of (slope, force_N)
        Every evaluation of the search.
    window_depth_ratio : (float, float) or None
        The H/d window every trial at this velocity after the first was averaged over (the
        first trial's plateau or estimate window); None when each trial had its own.
    broken_slopes : tuple of float
        Slopes whose runs broke the grid before half their window (no force; not in
        ``trials``, counted in ``runs``).
    """

    velocity_m_s: float
    target_force_N: float
    force_N: float
    relative_error: float
    slope: float
    pressure_Pa: float
    yield_stress_Pa: float
    converged: bool
    status: str
    runs: int
    plateau_found: bool
    trials: tuple[tuple[float, float], ...]
    window_depth_ratio: tuple[float, float] | None = None
    broken_slopes: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"velocity_m_s": self.velocity_m_s, "target_force_N": self.target_force_N,
                "force_N": self.force_N, "relative_error": self.relative_error,
                "slope": self.slope, "pressure_Pa": self.pressure_Pa,
                "yield_stress_Pa": self.yield_stress_Pa, "converged": self.converged,
                "status": self.status, "runs": self.runs, "plateau_found": self.plateau_found,
                "trials_slope_force_N": [list(t) for t in self.trials],
                "window_depth_ratio": (None if self.window_depth_ratio is None
                                       else list(self.window_depth_ratio)),
                "broken_trial_slopes": list(self.broken_slopes)}


@dataclass(frozen=True)
class YieldIdentification:
    """The identified broken line: ``(0, sigma0)`` and one node per velocity.

    Attributes
    ----------
    sigma0_Pa : float
        sigma_y(0) [Pa].
    nodes : tuple of YieldNode
        In increasing velocity; fewer than the velocities when the series ``stopped``.
    stopped : str or None
        Why the series ended before its last velocity (no trial there gave a mean face
        pressure above the previous node's: :meth:`SequentialIdentification._close_node`);
        None when every velocity has its node.
    """

    sigma0_Pa: float
    nodes: tuple[YieldNode, ...]
    stopped: str | None = None

    @property
    def pressure_Pa(self) -> np.ndarray:
        """Node pressures including p_0 = 0 [Pa]."""
        return np.array([0.0, *(n.pressure_Pa for n in self.nodes)])

    @property
    def yield_stress_Pa(self) -> np.ndarray:
        """Node yield stresses including sigma_0 [Pa]."""
        return np.array([self.sigma0_Pa, *(n.yield_stress_Pa for n in self.nodes)])

    def curve(self) -> PiecewiseLinearYield:
        """The broken line, continued beyond the last node with the last slope."""
        return PiecewiseLinearYield(pressure_Pa=tuple(self.pressure_Pa),
                                    yield_stress_Pa=tuple(self.yield_stress_Pa),
                                    final_slope=self.nodes[-1].slope)

    @property
    def all_converged(self) -> bool:
        return all(n.converged for n in self.nodes)


class SequentialIdentification:
    """The sequential procedure for one data series, as a state machine of forward runs.

    ``pending_specs()`` gives the specs of the next step's runs ([] when finished or
    waiting; the same list until every one of them has been fed); ``feed(result, index)``
    takes the results of the ``index``-th of them. :func:`identify_yield_curves` drives
    several series at once.

    Parameters
    ----------
    velocities_m_s : sequence of float
        V_1 < ... < V_N [m/s].
    targets_N : sequence of float
        F*_i [N], > 0.
    base_settings : sequence of mapping
        Per velocity, ReversedSettings keywords without the material (:func:`reversed_settings`).
    material : GrigoryanSoil
        The soil; its yield curve is replaced by the broken line.
    sigma0_Pa : float
        sigma_y(0) [Pa], >= 0 (the paper's 0.01 MPa).
    initial_slope : float
        Slope of the initial approximation, the linear form ``sigma0 + mu p`` [-], > 0: the
        first trial of segment 1; segment i starts from alpha_{i-1}.
    delta : float
        Relative force tolerance (paper's delta), in (0, 1).
    label : str
        Name of the series ("mean", "lower", "upper").
    fixed_window : bool
        True (default): the first run of each velocity sets, by the plateau rule, the H/d window
        over which every later trial at that velocity is averaged (``force_window_depth_ratio``,
        and the later runs end at the window's end). The force is then a continuous function of
        the slope, which a bracketing search needs: the plateau rule alone can choose windows
        that differ by a tenth of a diameter between two neighbouring slopes, and the force jumps
        by several per cent (docs/identification.md). False: every run by its own plateau rule.
    guide : SequentialIdentification, optional
        Another series over the same velocities (the error corridor's lower and upper ends
        take the mean series). Then node i starts only once the guide has its node i, and its
        search starts from what the guide learnt there: the first trial at the slope where the
        guide's trials, interpolated in ``ln F`` against ``ln alpha``, reach this series'
        target (the guide's best point moved along its local ``d ln F / d ln alpha`` where they
        do not bracket it), the second along that sensitivity; and every trial, the first
        included, is read over the guide's H/d window at that velocity (so the three series
        compare their forces over one window). Until the guide has node i,
        :meth:`pending_specs` returns [] without being finished (:attr:`waiting`).
    trials_per_step : int
        1 (default): one trial at a time. 2: after each velocity's first trial (which chooses
        the window) the search evaluates two slopes at once (:meth:`SlopeSearch.propose_step`),
        for a series that the others wait for, on two workers or more.
    """

    def __init__(self, velocities_m_s: Sequence[float], targets_N: Sequence[float],
                 base_settings: Sequence[Mapping[str, Any]], material: GrigoryanSoil, *,
                 sigma0_Pa: float, initial_slope: float, delta: float, label: str = "mean",
                 max_evaluations: int = 14, alpha_max: float = 50.0,
                 fixed_window: bool = True,
                 guide: SequentialIdentification | None = None,
                 trials_per_step: int = 1) -> None:
        v = [float(x) for x in velocities_m_s]
        t = [float(x) for x in targets_N]
        if not v:
            raise ConfigError("velocities_m_s: at least one velocity is needed")
        if len(t) != len(v) or len(base_settings) != len(v):
            raise ConfigError(f"targets_N ({len(t)}) and base_settings ({len(base_settings)}) "
                              f"must have one entry per velocity ({len(v)})")
        if any(b <= a for a, b in itertools.pairwise(v)):
            raise ConfigError(f"velocities_m_s: must increase strictly, got {v}")
        if not (math.isfinite(sigma0_Pa) and sigma0_Pa >= 0.0):
            raise ConfigError(f"sigma0_Pa: must be finite and >= 0, got {sigma0_Pa!r}")
        self.velocities_m_s = v
        self.targets_N = t
        self.base_settings = [dict(b) for b in base_settings]
        self.material = material
        self.sigma0_Pa = float(sigma0_Pa)
        self.delta = float(delta)
        self.label = label
        self.max_evaluations = int(max_evaluations)
        self.alpha_max = float(alpha_max)
        self.fixed_window = bool(fixed_window)
        if guide is not None and list(guide.velocities_m_s) != v:
            raise ConfigError(f"guide: its velocities {guide.velocities_m_s} are not this "
                              f"series' {v}")
        if trials_per_step not in (1, 2):
            raise ConfigError(f"trials_per_step: must be 1 or 2, got {trials_per_step!r}")
        self.guide = guide
        self.trials_per_step = int(trials_per_step)
        self.nodes: list[YieldNode] = []
        #: why the series ended before its last velocity (``_close_node``), or None
        self.stopped: str | None = None
        # results of the current velocity's trials, in the order they ran
        self._results: dict[float, dict[str, Any]] = {}
        # a guided series creates each node's search once the guide has that node
        self._search: SlopeSearch | None = (
            None if guide is not None else self._new_search(float(initial_slope)))
        # the current step's (alpha, spec) and the results fed so far, by index
        self._pending: list[tuple[float, dict[str, Any]]] = []
        self._step_results: dict[int, dict[str, Any]] = {}

    def _new_search(self, alpha_start: float,
                    log_sensitivity: float | None = None) -> SlopeSearch:
        i = len(self.nodes)
        return SlopeSearch(target_N=self.targets_N[i], alpha_start=alpha_start,
                           delta=self.delta, alpha_max=self.alpha_max,
                           max_evaluations=self.max_evaluations,
                           log_sensitivity=log_sensitivity)

    @property
    def finished(self) -> bool:
        return len(self.nodes) == len(self.velocities_m_s) or self.stopped is not None

    @property
    def waiting(self) -> bool:
        """True while a guided series waits for its guide's node at the current velocity (a
        guide that stopped before it has none to give: the series then goes on alone)."""
        return (not self.finished and self.guide is not None and self._guide_node is None
                and not self.guide.finished)

    @property
    def _guide_node(self) -> YieldNode | None:
        if self.guide is None or len(self.guide.nodes) <= len(self.nodes):
            return None
        return self.guide.nodes[len(self.nodes)]

    @property
    def _window(self) -> tuple[float, float] | None:
        """The H/d window the current velocity's trials share: the guide's at this velocity,
        else the first trial's (for the later trials)."""
        guide_node = self._guide_node
        if guide_node is not None:
            return guide_node.window_depth_ratio
        first = self._first_usable()
        if not (self.fixed_window and first is not None):
            return None
        return _trial_window(first)

    def _first_usable(self) -> dict[str, Any] | None:
        """The current velocity's first trial that gave a force (its window is the one the
        later trials share), or None."""
        return next((r for r in self._results.values() if usable_force_N(r) is not None), None)

    def _current_search(self) -> SlopeSearch:
        if self._search is None:  # guided: start from what the guide found at this velocity
            guide_node = self._guide_node
            if guide_node is None and self.guide is not None and self.guide.finished:
                # the guide stopped before this velocity (never at its first: _close_node), so
                # this series has a node there: on from its own last slope, as unguided
                self._search = self._new_search(max(self.nodes[-1].slope, 1e-3), None)
                return self._search
            if guide_node is None:  # pragma: no cover - callers check waiting first
                raise SimulationError(f"{self.label}: the guide has no node here yet")
            target = self.targets_N[len(self.nodes)]
            alpha, sensitivity = guided_start(guide_node.trials, target, guide_node.slope)
            self._search = self._new_search(min(alpha, self.alpha_max), sensitivity)
        return self._search

    def trial_curve(self, slope: float) -> PiecewiseLinearYield:
        """The frozen segments, continued from the last node with ``slope``."""
        p = [0.0, *(n.pressure_Pa for n in self.nodes)]
        s = [self.sigma0_Pa, *(n.yield_stress_Pa for n in self.nodes)]
        return PiecewiseLinearYield(pressure_Pa=tuple(p), yield_stress_Pa=tuple(s),
                                    final_slope=float(slope))

    def pending_specs(self) -> list[dict[str, Any]]:
        """The specs of the current step's runs; [] when finished or waiting for the guide."""
        if self.finished or self.waiting:
            return []
        if not self._pending:
            search = self._current_search()
            # a velocity's first trial alone: it chooses the window its later trials share
            width = self.trials_per_step if self._results or self._guide_node else 1
            alphas = search.propose_step(width)
            if not alphas:  # pragma: no cover - a finished search is closed in feed()
                raise SimulationError("slope search finished without a node")
            i = len(self.nodes)
            # later trials: the first trial's window, and no record beyond it
            settings = windowed_settings(self.base_settings[i], self._window)
            self._pending = [(a, reversed_spec(settings, self.material, self.trial_curve(a)))
                             for a in alphas]
            self._step_results = {}
        return [spec for _, spec in self._pending]

    def feed(self, result: Mapping[str, Any], index: int = 0) -> None:
        """Take the results of the ``index``-th run of :meth:`pending_specs`; the search
        moves on once every run of the step is in."""
        if not 0 <= index < len(self._pending) or index in self._step_results:
            raise SimulationError(f"{self.label}: feed() of run {index}, which is not pending")
        self._step_results[index] = dict(result)
        if len(self._step_results) < len(self._pending):
            return
        step = [(alpha, self._step_results[k]) for k, (alpha, _) in enumerate(self._pending)]
        self._pending, self._step_results = [], {}
        for alpha, res in step:
            self._results[alpha] = res
        forces = [(alpha, usable_force_N(res)) for alpha, res in step]
        search = self._current_search()
        # a trial whose run broke before half its window gives no force: the search keeps
        # short of its slope instead of the whole identification stopping
        search.feed_step([(a, f) for a, f in forces if f is not None],
                         [a for a, f in forces if f is None])
        if search.finished:
            self._close_node()

    def _close_node(self) -> None:
        search = self._current_search()
        i = len(self.nodes)
        if not search.points:
            raise SimulationError(
                f"{self.label}: every trial at {self.velocities_m_s[i]:g} m/s broke the grid "
                f"before half its window (slopes {', '.join(f'{b:.4g}' for b in search.broken)}"
                f"); the failures are in the run folders of the cache")
        alpha, force = search.best if not search.converged else search.points[-1]
        p_prev = self.nodes[-1].pressure_Pa if self.nodes else 0.0
        s_prev = self.nodes[-1].yield_stress_Pa if self.nodes else self.sigma0_Pa
        status, converged = search.status, search.converged
        p = _node_pressure(self._results[alpha])
        if not p > p_prev:
            # the broken line needs increasing node pressures; the face pressure of these
            # runs scatters with the slope (on m = 20 at 335 m/s: 193 to 232 MPa for slopes 1.7
            # to 18), so keep the best trial above the previous node, and where there is none,
            # end the series here instead of losing every node found (2026-12-18: a run of 22
            # minutes stopped so at its upper series' last node)
            above = [pt for pt in search.points if _node_pressure(self._results[pt[0]]) > p_prev]
            v = self.velocities_m_s[i]
            if not above and not self.nodes:
                raise SimulationError(
                    f"{self.label}: no trial at {v:g} m/s, the first velocity, gave a mean face "
                    f"pressure ({self._results[alpha].get('plateau_reason')!r})")
            if not above:
                self.stopped = (f"no trial at {v:g} m/s gave a mean face pressure above the "
                                f"previous node's {p_prev:.4g} Pa (the best: {p:.4g} Pa); the "
                                "series ends at the node before")
                self._results = {}
                self._search = None
                return
            alpha, force = min(above, key=lambda pt: abs(search._g(pt[1])))
            p = _node_pressure(self._results[alpha])
            converged = abs(search._g(force)) < search.delta
            status = (f"{status}; the best trial's mean face pressure was not above the previous "
                      f"node's, the best of those above kept (slope {alpha:.4g})")
        result = self._results[alpha]
        windowed = result.get("force_window_depth_ratio") is not None
        # a windowed run's plateau rule saw only the window: the verdict of the run that
        # chose the window stands (the first trial's, or the guide's)
        guide_node = self._guide_node
        first = self._first_usable()
        plateau_found = (guide_node.plateau_found if guide_node is not None
                         else bool((first if windowed else result).get("plateau_found")))
        self.nodes.append(YieldNode(
            velocity_m_s=self.velocities_m_s[i], target_force_N=self.targets_N[i],
            force_N=force, relative_error=(force - self.targets_N[i]) / self.targets_N[i],
            slope=alpha, pressure_Pa=p, yield_stress_Pa=s_prev + alpha * (p - p_prev),
            converged=converged, status=status,
            runs=len(search.points) + len(search.broken),
            plateau_found=plateau_found, trials=tuple(search.points),
            window_depth_ratio=self._window, broken_slopes=tuple(search.broken)))
        self._results = {}
        if self.guide is not None:
            self._search = None  # the next node's search starts from the guide's next node
        elif not self.finished:
            # the next segment starts from this slope (the curve's slope changes slowly), and
            # its second trial steps by this node's d ln F / d ln alpha
            self._search = self._new_search(max(alpha, 1e-3), search.local_log_sensitivity())

    def result(self) -> YieldIdentification:
        if not self.finished:
            raise SimulationError(f"{self.label}: the identification has not finished")
        return YieldIdentification(self.sigma0_Pa, tuple(self.nodes), self.stopped)


def _node_pressure(result: Mapping[str, Any]) -> float:
    """The node pressure a trial's run gives: its mean face pressure over the window the
    velocity's trials share, or over its plateau (:meth:`SequentialIdentification._close_node`);
    NaN where the run has none (a NaN is never above the previous node)."""
    windowed = result.get("force_window_depth_ratio") is not None
    p = result.get("window_face_pressure_Pa" if windowed else "mean_face_pressure_Pa")
    return math.nan if p is None else float(p)


@dataclass(frozen=True)
class SeriesRun:
    """Tag of the ``index``-th run of a step of series ``series`` in
    :func:`identify_yield_curves`."""

    series: str
    index: int = 0

    def __str__(self) -> str:
        return self.series


@dataclass(frozen=True)
class FollowUpRun:
    """Tag of a run that :func:`identify_yield_curves` starts once series ``series`` has
    finished (``after``): the ``index``-th spec of its ``stage``."""

    series: str
    stage: str
    index: int

    def __str__(self) -> str:
        return self.stage


def identify_yield_curves(
        problems: Mapping[str, SequentialIdentification], run: RunStream, *,
        after: Mapping[str, tuple[str, Callable[[YieldIdentification],
                                                Sequence[dict[str, Any]]]]] | None = None,
        after_results: dict[str, list[dict[str, Any]]] | None = None,
) -> dict[str, YieldIdentification]:
    """Drive several sequential identifications together, each at its own pace.

    Each identification asks for its next run as soon as its last one has finished, so with
    three searches (mean, lower, upper) on two workers no worker waits for the slowest search
    of a step. A guided series (``SequentialIdentification(..., guide=...)``) asks once its
    guide has the node it needs. The order in which runs finish changes when a run starts,
    never which runs are made or what is found.

    Parameters
    ----------
    problems : mapping of str to SequentialIdentification
        E.g. ``{"mean": ..., "lower": ..., "upper": ...}``; a guide must be one of them.
        Their runs are handed to the workers in this order of priority (with the mean first
        and guided by the others, the series they all wait for never waits for a worker).
    run : callable ``run(jobs, on_result, label, priority)``
        Runs the ``(tag, spec)`` jobs and every follow-up that ``on_result(tag, result)``
        returns, each as soon as it is known (e.g. :func:`soilpen.identify.runner.run_adaptive`
        with a cache); ``priority(tag)`` orders the runs waiting for a worker, smallest
        first.
    after : mapping of str to (str, callable), optional
        ``after[name] = (stage, specs_of)``: ``specs_of(identification)`` returns specs to run
        as soon as the series ``name`` has finished, tagged :class:`FollowUpRun` with that
        ``stage`` (in the same stream, after every series' runs in priority): e.g. the fitted
        forms of the mean, while the corridor's last nodes are still being searched.
    after_results : dict, optional
        Receives, for each ``name`` of ``after``, the results of its specs in their order.

    Returns
    -------
    dict of str to YieldIdentification
    """
    names = list(problems)
    after = dict(after or {})
    for name, p in problems.items():
        if p.guide is not None and not any(p.guide is q for q in problems.values()):
            raise ConfigError(f"{name}: its guide is not one of the problems")
    if set(after) - set(names):
        raise ConfigError(f"after: {sorted(set(after) - set(names))} are not problems")
    in_flight = dict.fromkeys(names, 0)  # runs of the series' current step not yet fed
    collected: dict[str, dict[int, dict[str, Any]]] = {}

    def ready_jobs() -> list[tuple[Any, dict[str, Any]]]:
        jobs = []
        for name in names:
            if in_flight[name]:
                continue
            specs = problems[name].pending_specs()
            in_flight[name] = len(specs)
            jobs += [(SeriesRun(name, k), spec) for k, spec in enumerate(specs)]
        return jobs

    def on_result(tag: Any, result: dict[str, Any]) -> list[tuple[Any, dict[str, Any]]]:
        if isinstance(tag, FollowUpRun):
            collected[tag.series][tag.index] = result
            return []
        name = tag.series
        in_flight[name] -= 1
        problem = problems[name]
        problem.feed(result, tag.index)
        jobs = ready_jobs()
        if problem.finished and name in after:
            stage, specs_of = after[name]
            collected[name] = {}
            jobs += [(FollowUpRun(name, stage, k), spec)
                     for k, spec in enumerate(specs_of(problem.result()))]
        return jobs

    def priority(tag: Any) -> float:
        rank = names.index(tag.series)
        return float(len(names) + rank if isinstance(tag, FollowUpRun) else rank)

    run(ready_jobs(), on_result, f"yield curve ({', '.join(problems)})", priority)
    unfinished = [name for name, p in problems.items() if not p.finished]
    if unfinished:
        # every unfinished series waits: a guide that is not driven, or an error upstream
        raise SimulationError(f"identifications {unfinished} stopped before their last node")
    if after_results is not None:
        for name, by_index in collected.items():
            after_results[name] = [by_index[k] for k in range(len(by_index))]
    return {name: p.result() for name, p in problems.items()}


# --------------------------------------------------------------------------- fits

def evaluate_yield(yield_model: Any, pressure_Pa) -> np.ndarray:
    """sigma_y(p) [Pa] of a linear, saturating or piecewise-linear model, vectorised."""
    p = np.asarray(pressure_Pa, dtype=float)
    if isinstance(yield_model, LinearYield):
        return yield_model.sigma0_Pa + yield_model.mu * p
    if isinstance(yield_model, SaturatingYield):
        mp = yield_model.mu * p
        return yield_model.sigma0_Pa + mp / (1.0 + mp / yield_model.sigma_max_Pa)
    if isinstance(yield_model, PiecewiseLinearYield):
        nodes_p = np.asarray(yield_model.pressure_Pa)
        nodes_s = np.asarray(yield_model.yield_stress_Pa)
        inside = np.interp(p, nodes_p, nodes_s)
        beyond = nodes_s[-1] + yield_model.effective_final_slope * (p - nodes_p[-1])
        return np.where(p > nodes_p[-1], beyond, inside)
    raise ConfigError(f"yield model {type(yield_model).__name__} cannot be evaluated here")


def _nodes(pressure_Pa, yield_stress_Pa) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pressure_Pa, dtype=float)
    s = np.asarray(yield_stress_Pa, dtype=float)
    if p.shape != s.shape or p.ndim != 1 or p.size < 1:
        raise ConfigError("pressure_Pa and yield_stress_Pa must be 1-D of equal length >= 1")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(s))):
        raise ConfigError("pressure_Pa and yield_stress_Pa must be finite")
    return p, s


def _residual_weights(yield_stress_Pa: np.ndarray, relative: bool) -> np.ndarray:
    """Weights of the nodes' residuals: ``1 / sigma_i`` (relative residuals; a node at or near
    zero counts as one at a thousandth of the largest sigma), or 1 (absolute, and where every
    sigma is zero)."""
    top = float(np.max(np.abs(yield_stress_Pa))) if yield_stress_Pa.size else 0.0
    if not relative or not top > 0.0:
        return np.ones_like(yield_stress_Pa)
    return 1.0 / np.maximum(np.abs(yield_stress_Pa), 1e-3 * top)


def fit_linear(pressure_Pa, yield_stress_Pa, sigma0_Pa: float, *,
               relative: bool = True) -> LinearYield:
    """Least-squares ``mu`` of ``sigma0 + mu p`` through the nodes, sigma0 fixed (mu >= 0).

    ``relative``: each residual divided by its node's sigma (the default; module docstring),
    otherwise absolute residuals."""
    p, s = _nodes(pressure_Pa, yield_stress_Pa)
    w = _residual_weights(s, relative)
    den = float(np.dot(p * w, p * w))
    if den <= 0.0:
        raise ConfigError("fit_linear: needs a node at a pressure > 0")
    mu = max(float(np.dot(p * w, (s - sigma0_Pa) * w)) / den, 0.0)
    return LinearYield(sigma0_Pa=float(sigma0_Pa), mu=mu)


def fit_saturating(pressure_Pa, yield_stress_Pa, sigma0_Pa: float,
                   sigma_max_limit_Pa: float = 1.0e11, *,
                   relative: bool = True) -> SaturatingYield:
    """Least-squares ``(mu, sigma_max)`` of ``sigma0 + mu p / (1 + mu p / sigma_max)``.

    sigma0 fixed; mu and sigma_max are fitted in log space (both > 0), sigma_max at most
    ``sigma_max_limit_Pa`` (a straight line is the limit sigma_max -> inf). ``relative``: as
    in :func:`fit_linear`.
    """
    from scipy.optimize import least_squares

    p, s = _nodes(pressure_Pa, yield_stress_Pa)
    keep = p > 0.0
    if np.count_nonzero(keep) < 2:
        raise ConfigError("fit_saturating: needs at least two nodes at pressures > 0")
    p, s = p[keep], s[keep]
    scale = float(np.max(np.abs(s)))
    # absolute residuals are scaled by the largest sigma, so that both are of order one
    w = _residual_weights(s, True) if relative else np.full(s.shape, 1.0 / scale)

    def residual(x: np.ndarray) -> np.ndarray:
        mu, smax = np.exp(x)
        mp = mu * p
        return (sigma0_Pa + mp / (1.0 + mp / smax) - s) * w

    mu0 = max(float((s[0] - sigma0_Pa) / p[0]), 1e-3)
    best = None
    # a few starts: the fit is nonlinear and sigma_max may be far from the data range
    for smax0 in (0.5 * scale, 2.0 * scale, 10.0 * scale):
        x0 = np.log([mu0 * (1.0 + mu0 * p[0] / smax0), smax0])
        sol = least_squares(residual, x0, bounds=([math.log(1e-6), math.log(1.0)],
                                                  [math.log(1e3), math.log(sigma_max_limit_Pa)]),
                            x_scale=1.0, xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if best is None or sol.cost < best.cost:
            best = sol
    mu, smax = np.exp(best.x)
    return SaturatingYield(sigma0_Pa=float(sigma0_Pa), mu=float(mu), sigma_max_Pa=float(smax))


def fit_two_link(pressure_Pa, yield_stress_Pa, sigma0_Pa: float,
                 n_breaks: int = 400, *, relative: bool = True) -> PiecewiseLinearYield:
    """Least-squares two-link broken line from ``(0, sigma0)``: slopes a1, a2 >= 0, break p_b.

    For a fixed break the model ``sigma0 + a1 min(p, p_b) + a2 max(p - p_b, 0)`` is linear in
    (a1, a2), solved by non-negative least squares; the break is scanned over ``n_breaks``
    values between the lowest and highest node pressures and the best kept. ``relative``: as
    in :func:`fit_linear`.
    """
    from scipy.optimize import nnls

    p, s = _nodes(pressure_Pa, yield_stress_Pa)
    keep = p > 0.0
    if np.count_nonzero(keep) < 2:
        raise ConfigError("fit_two_link: needs at least two nodes at pressures > 0")
    p, s = p[keep], s[keep]
    w = _residual_weights(s, relative)
    y = (s - sigma0_Pa) * w
    best: tuple[float, float, float, float] | None = None
    for pb in np.linspace(float(p.min()), float(p.max()), n_breaks):
        if pb <= 0.0:
            continue
        a = np.column_stack([np.minimum(p, pb), np.maximum(p - pb, 0.0)]) * w[:, None]
        coef, rnorm = nnls(a, y)
        if best is None or rnorm < best[0] - 1e-12 * abs(best[0]):
            best = (float(rnorm), float(pb), float(coef[0]), float(coef[1]))
    assert best is not None
    _, pb, a1, a2 = best
    return PiecewiseLinearYield(pressure_Pa=(0.0, pb),
                                yield_stress_Pa=(float(sigma0_Pa), float(sigma0_Pa) + a1 * pb),
                                final_slope=a2)
