"""From a resistance-force history to the paper's numbers.

The paper reads two numbers off every force history F(t) of a reversed experiment (or of its
simulation): the **peak force**, which carries the shock compressibility of the soil, and the
**quasistationary force**, the plateau the force settles to once the entry transient has decayed,
which carries its shear strength (paper, section 1, and Fig. 1). The mean pressure on the impacted
face over the same plateau is the reference pressure p_i of a yield-curve node (paper, section 1).
Forces are normalised by rho0 V Vk S with Vk = 120 m/s (Fig. 1, 2, 4, 7).

The plateau rule is automatic and documented in ``docs/force_analysis.md``:

1. the usable record ends at the last sample at or before ``reflection_time_s`` (waves reflected by
   the container walls are back at the head; the caller computes that time) or at the end of the
   record;
2. the peak is the largest force of the usable record;
3. for every sample j after the peak, a *running window* covers the penetration
   H_j <= H <= H_j + ``window_depth_ratio`` d. Over the window the force is fitted by a straight
   line in H (trapezoid weights in time, so that the result does not depend on the sampling).
   The window *passes* when both
   - the relative drift |slope| * (window length in H) / mean is at most ``drift_tolerance``, and
   - the relative scatter about the line, std / mean, is at most ``scatter_tolerance``;
4. the plateau starts at the first sample after the peak (and at or beyond
   ``min_start_depth_ratio``) from which *every* later complete window passes: the transient has
   decayed and stays decayed; it ends with the usable record;
5. when no such start exists, ``found`` is False, ``reason`` says why, and ``force_N`` is the
   best available estimate (the mean over the last complete window before the cut, or over
   everything after the peak when not even one window fits), never a silent number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from soilpen.errors import ConfigError

#: Sound speed in the paper's sand used for the normalisation rho0 V Vk S (Fig. 1), m/s.
PAPER_SOUND_SPEED_M_S = 120.0


def _positive(value: object, name: str) -> np.ndarray:
    """Return ``value`` as a float array after checking it is finite and > 0 (ConfigError)."""
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
    return arr


def normalized_force(force_N, density_kg_m3, velocity_m_s, reference_area_m2,
                     sound_speed_m_s=PAPER_SOUND_SPEED_M_S):
    """Dimensionless resistance F / (rho0 V Vk S) of the paper (Fig. 1, 2, 4, 7).

    Parameters
    ----------
    force_N : float or array_like
        Resistance force, N (any sign; arrays are normalised element-wise).
    density_kg_m3 : float or array_like
        Initial soil density rho0, kg/m^3, > 0 (the paper's sand: 1720).
    velocity_m_s : float or array_like
        Penetration (impact) velocity V, m/s, > 0.
    reference_area_m2 : float or array_like
        Reference area S, m^2, > 0: pi d^2 / 4 for a flat head, the separated-flow midsection
        pi (d sin(pi/3))^2 / 4 = 0.75 pi d^2 / 4 for a hemisphere (paper, section 2).
    sound_speed_m_s : float, optional
        Vk, m/s, > 0; the paper uses 120 m/s, the sound speed in its sand.

    Returns
    -------
    float or numpy.ndarray
        F / (rho0 V Vk S), dimensionless; broadcast over the inputs.

    Raises
    ------
    ConfigError
        If a density, velocity, area or sound speed is not finite and positive.
    """
    rho = _positive(density_kg_m3, "density_kg_m3")
    v = _positive(velocity_m_s, "velocity_m_s")
    s = _positive(reference_area_m2, "reference_area_m2")
    vk = _positive(sound_speed_m_s, "sound_speed_m_s")
    out = np.asarray(force_N, dtype=float) / (rho * v * vk * s)
    return float(out) if out.ndim == 0 else out


def _history(time_s, name: str, values, values_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate a time series: 1-D, same length, >= 2 samples, finite, time strictly increasing."""
    t = np.asarray(time_s, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or y.ndim != 1:
        raise ConfigError(f"{name} and {values_name} must be 1-D arrays")
    if t.size != y.size:
        raise ConfigError(f"{name} ({t.size} samples) and {values_name} ({y.size} samples) "
                          "must have the same length")
    if t.size < 2:
        raise ConfigError(f"{name} needs at least 2 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ConfigError(f"{name} contains non-finite values")
    if not np.all(np.isfinite(y)):
        raise ConfigError(f"{values_name} contains non-finite values")
    if np.any(np.diff(t) <= 0.0):
        raise ConfigError(f"{name} must be strictly increasing")
    return t, y


def peak_force(time_s, force_N) -> tuple[float, float]:
    """Largest force of a history and the time it is reached (the compressibility number).

    Parameters
    ----------
    time_s : array_like
        Sample times, s, strictly increasing.
    force_N : array_like
        Resistance force, N, same length.

    Returns
    -------
    (peak_force_N, time_of_peak_s) : tuple of float
        The maximum sample and its time; on ties the first one (the peak is reached then).
    """
    t, f = _history(time_s, "time_s", force_N, "force_N")
    i = int(np.argmax(f))
    return float(f[i]), float(t[i])


def _interp_at(t: np.ndarray, y: np.ndarray, tq: float) -> float:
    return float(np.interp(tq, t, y))


def mean_over_window(time_s, values, t0_s: float, t1_s: float) -> float:
    """Time-weighted mean of a sampled quantity over [t0_s, t1_s] (trapezoid rule).

    Used for the mean face pressure over the plateau window: the node pressure p_i of the
    sequential yield identification (paper, section 1). The samples are joined linearly, so
    window ends that fall between samples are interpolated; the result is exact for a quantity
    linear in time on each sampling interval.

    Parameters
    ----------
    time_s : array_like
        Sample times, s, strictly increasing.
    values : array_like
        The quantity (any unit; e.g. pressure, Pa), same length.
    t0_s, t1_s : float
        Window, s, with time_s[0] <= t0_s < t1_s <= time_s[-1].

    Returns
    -------
    float
        (1 / (t1 - t0)) * integral of values dt over the window, in the unit of ``values``.
    """
    t, y = _history(time_s, "time_s", values, "values")
    t0 = float(t0_s)
    t1 = float(t1_s)
    if not (np.isfinite(t0) and np.isfinite(t1)) or t1 <= t0:
        raise ConfigError(f"window must satisfy t0_s < t1_s, got t0_s={t0_s!r}, t1_s={t1_s!r}")
    # A relative slack of a few ulps lets callers pass window ends read back from the samples.
    slack = 4.0 * np.finfo(float).eps * max(abs(t[0]), abs(t[-1]), t[-1] - t[0])
    if t0 < t[0] - slack or t1 > t[-1] + slack:
        raise ConfigError(f"window [{t0!r}, {t1!r}] s lies outside the record "
                          f"[{t[0]!r}, {t[-1]!r}] s")
    t0 = max(t0, float(t[0]))
    t1 = min(t1, float(t[-1]))
    inside = (t > t0) & (t < t1)
    tw = np.concatenate(([t0], t[inside], [t1]))
    yw = np.concatenate(([_interp_at(t, y, t0)], y[inside], [_interp_at(t, y, t1)]))
    return float(np.trapezoid(yw, tw) / (t1 - t0))


def _window_std(t: np.ndarray, y: np.ndarray, i0: int, i1: int, mean: float) -> float:
    """Time-weighted (trapezoid) standard deviation of samples i0..i1 about ``mean``."""
    tw = t[i0:i1 + 1]
    dev2 = (y[i0:i1 + 1] - mean) ** 2
    return float(np.sqrt(max(np.trapezoid(dev2, tw) / (tw[-1] - tw[0]), 0.0)))


@dataclass(frozen=True)
class PlateauResult:
    """Quasistationary force of a history and the window it was read from.

    Attributes
    ----------
    force_N : float
        Time-weighted mean force over the window, N. When ``found`` is False this is only the best
        available estimate (see ``reason``), or NaN when there is none.
    std_N : float
        Time-weighted standard deviation of the force about ``force_N`` over the window, N.
    plateau_depth_ratio : tuple of float
        (start, end) of the window as penetration depth over diameter H/d.
    plateau_time_s : tuple of float
        (start, end) of the window, s.
    found : bool
        True when the plateau rule found a window; False flags ``force_N`` as an estimate.
    reason : str
        What ended the window (found) or why no plateau exists (not found).
    n_samples : int
        Number of samples in the window.
    """

    force_N: float
    std_N: float
    plateau_depth_ratio: tuple[float, float]
    plateau_time_s: tuple[float, float]
    found: bool
    reason: str
    n_samples: int

    def mean_over_window(self, time_s, values) -> float:
        """Time-weighted mean of another series (e.g. face pressure, Pa) over this window.

        Raises ConfigError when the window is empty (no estimate at all).
        """
        t0, t1 = self.plateau_time_s
        if not (np.isfinite(t0) and np.isfinite(t1)):
            raise ConfigError(f"no window to average over: {self.reason}")
        return mean_over_window(time_s, values, t0, t1)


def _running_window_tests(t: np.ndarray, f: np.ndarray, x: np.ndarray, i_peak: int, i_cut: int,
                          window: float, min_samples: int):
    """Relative drift and scatter of the running windows starting at samples i_peak..i_cut.

    Returns (ends, complete, drift, scatter, mean): for each start j, the index of the last sample
    of its window, whether the window is complete (reaches ``window`` in H before the cut and has
    at least ``min_samples`` samples), and its relative drift, relative scatter and mean force.
    Window sums come from cumulative trapezoid sums, so the cost is linear in the record length.
    """
    ts, fs, xs = t[:i_cut + 1], f[:i_cut + 1], x[:i_cut + 1]
    # Centre on the median after the peak (close to the plateau, where precision matters: an
    # exactly constant plateau then gives exactly zero drift and scatter) and scale by the peak,
    # before forming second moments by cumulative sums.
    f_ref = float(np.median(fs[i_peak:]))
    f_scale = max(abs(float(fs[i_peak])), np.finfo(float).tiny)
    y = (fs - f_ref) / f_scale
    xc = xs - xs[i_peak]
    dt = np.diff(ts)

    def cum(g: np.ndarray) -> np.ndarray:
        return np.concatenate(([0.0], np.cumsum(0.5 * dt * (g[:-1] + g[1:]))))

    c1, cx, cy = cum(np.ones_like(y)), cum(xc), cum(y)
    cxx, cxy, cyy = cum(xc * xc), cum(xc * y), cum(y * y)

    starts = np.arange(i_peak, i_cut + 1)
    ends = np.searchsorted(xs, xs[starts] + window, side="right") - 1
    complete = (xs[starts] + window <= xs[-1]) & (ends - starts + 1 >= min_samples)
    e = np.where(complete, ends, np.minimum(starts + 1, i_cut))
    e = np.maximum(e, starts)
    w = c1[e] - c1[starts]
    with np.errstate(divide="ignore", invalid="ignore"):
        mx = (cx[e] - cx[starts]) / w
        my = (cy[e] - cy[starts]) / w
        sxx = (cxx[e] - cxx[starts]) / w - mx * mx
        sxy = (cxy[e] - cxy[starts]) / w - mx * my
        syy = (cyy[e] - cyy[starts]) / w - my * my
        slope = sxy / sxx
        resid = np.maximum(syy - slope * sxy, 0.0)
        mean = f_ref + f_scale * my
        length = xs[e] - xs[starts]
        drift = np.abs(slope * f_scale) * length / mean
        scatter = np.sqrt(resid) * f_scale / mean
    bad = ~complete | ~np.isfinite(drift) | ~np.isfinite(scatter) | (mean <= 0.0)
    drift = np.where(bad, np.inf, drift)
    scatter = np.where(bad, np.inf, scatter)
    return ends, complete, drift, scatter, mean


def quasistationary_force(time_s, force_N, depth_m, *, diameter_m: float,
                          reflection_time_s: float | None = None,
                          window_depth_ratio: float = 0.25,
                          drift_tolerance: float = 0.05,
                          scatter_tolerance: float = 0.05,
                          min_start_depth_ratio: float = 0.0,
                          min_window_samples: int = 5) -> PlateauResult:
    """Quasistationary (plateau) resistance force of a history, by the documented rule.

    The rule is stated in the module docstring and justified in ``docs/force_analysis.md``.

    Parameters
    ----------
    time_s : array_like
        Sample times, s, strictly increasing.
    force_N : array_like
        Resistance force, N, same length.
    depth_m : array_like
        Penetration depth H, m, same length, non-decreasing (H = V t in the reversed experiment).
    diameter_m : float
        Head diameter d, m, > 0; depths are measured in H/d.
    reflection_time_s : float or None, optional
        Time, s, when waves reflected by the container walls are back at the head; samples after
        it are not used. None: the record is free of reflections to its end.
    window_depth_ratio : float, optional
        Length of the running window in H/d, > 0 (default 0.25: a quarter diameter).
    drift_tolerance : float, optional
        Largest admissible relative change of the fitted line across a window, > 0 (default 0.05).
    scatter_tolerance : float, optional
        Largest admissible relative standard deviation about the fitted line, > 0 (default 0.05).
    min_start_depth_ratio : float, optional
        The plateau may not start before this H/d, >= 0 (default 0: only the rule decides).
    min_window_samples : int, optional
        A window with fewer samples counts as not settled (too coarse to judge), >= 3.

    Returns
    -------
    PlateauResult
        ``found`` False when the transient has not decayed before the cut; ``force_N`` is then
        flagged as an estimate (``reason`` says which) or NaN.
    """
    t, f = _history(time_s, "time_s", force_N, "force_N")
    _, x = _history(t, "time_s", depth_m, "depth_m")
    d = float(_positive(diameter_m, "diameter_m"))
    if np.any(np.diff(x) < 0.0):
        raise ConfigError("depth_m must be non-decreasing")
    x = x / d
    for name, value in (("window_depth_ratio", window_depth_ratio),
                        ("drift_tolerance", drift_tolerance),
                        ("scatter_tolerance", scatter_tolerance)):
        _positive(value, name)
    if not np.isfinite(min_start_depth_ratio) or min_start_depth_ratio < 0.0:
        raise ConfigError(f"min_start_depth_ratio must be >= 0, got {min_start_depth_ratio!r}")
    if int(min_window_samples) != min_window_samples or min_window_samples < 3:
        raise ConfigError(f"min_window_samples must be an integer >= 3, got {min_window_samples!r}")

    nan2 = (float("nan"), float("nan"))
    if reflection_time_s is None:
        i_cut = t.size - 1
        cut_name = "the end of the record"
    else:
        tr = float(reflection_time_s)
        if not np.isfinite(tr):
            raise ConfigError(f"reflection_time_s must be finite, got {reflection_time_s!r}")
        i_cut = int(np.searchsorted(t, tr, side="right")) - 1
        if i_cut >= t.size - 1:
            i_cut = t.size - 1
            cut_name = "the end of the record (reflections come later)"
        else:
            cut_name = f"the reflections (t = {tr:.6g} s)"
        if i_cut < 1:
            return PlateauResult(float("nan"), float("nan"), nan2, nan2, False,
                                 f"no plateau: reflections arrive at t = {tr:.6g} s, before the "
                                 "record has two samples", 0)

    i_peak = int(np.argmax(f[:i_cut + 1]))
    if i_peak >= i_cut:
        return PlateauResult(float("nan"), float("nan"), nan2, nan2, False,
                             f"no plateau: the force is still rising at {cut_name}", 0)

    window = float(window_depth_ratio)
    ends, complete, drift, scatter, _ = _running_window_tests(
        t, f, x, i_peak, i_cut, window, int(min_window_samples))
    starts = np.arange(i_peak, i_cut + 1)
    passed = (drift <= drift_tolerance) & (scatter <= scatter_tolerance)
    candidate = complete & (x[starts] >= min_start_depth_ratio)

    def result(i0: int, i1: int, found: bool, reason: str) -> PlateauResult:
        mean = mean_over_window(t, f, t[i0], t[i1])
        return PlateauResult(mean, _window_std(t, f, i0, i1, mean),
                             (float(x[i0]), float(x[i1])), (float(t[i0]), float(t[i1])),
                             found, reason, i1 - i0 + 1)

    if not np.any(candidate):
        why = (f"no plateau: after the peak at H/d = {x[i_peak]:.4g} no complete window of "
               f"{window:g} d with >= {min_window_samples} samples")
        if min_start_depth_ratio > 0.0:
            why += f" starting at H/d >= {min_start_depth_ratio:g}"
        return result(i_peak, i_cut, False,
                      why + f" fits before {cut_name} (H/d = {x[i_cut]:.4g}); estimate = mean "
                      "from the peak to the cut, transient included")

    k_last = int(np.flatnonzero(candidate)[-1])  # last complete window, the most decayed
    # Every complete window from the start on must pass: a failing window anywhere after the
    # start means the force has not settled yet, so the start moves past it.
    failing = np.flatnonzero(~passed[: k_last + 1] | ~candidate[: k_last + 1])
    first_ok = 0 if failing.size == 0 else int(failing[-1]) + 1
    # Candidates start after min_start_depth_ratio; incomplete windows only occur near the cut.
    if first_ok <= k_last:
        j0 = int(starts[first_ok])
        return result(j0, i_cut, True,
                      f"plateau from H/d = {x[j0]:.4g}, ends at {cut_name} "
                      f"(H/d = {x[i_cut]:.4g})")
    jl = int(starts[k_last])
    el = int(ends[k_last])
    return result(jl, el, False,
                  f"no plateau: the transient has not decayed before {cut_name}: the last "
                  f"window (H/d {x[jl]:.4g} to {x[el]:.4g}) has relative drift "
                  f"{drift[k_last]:.3g} (tolerance {drift_tolerance:g}) and scatter "
                  f"{scatter[k_last]:.3g} (tolerance {scatter_tolerance:g}); estimate = mean "
                  "over that last window")


def odd_even_ratio(profile, *, left_out_end: int = 3) -> tuple[float, float]:
    """(median, largest) of ``|q_k - (q_{k-1} + q_{k+1}) / 2|`` over the mean of ``q`` along a
    profile (e.g. the contact pressure along a head's face), leaving out its first value and
    its last ``left_out_end`` (a flat head's rim, where the pressure is singular).

    A smooth profile's second differences are of order h^2 q'' and fall fourfold when the grid
    spacing h halves; a mode of period two cells keeps them of the order of q on every grid
    (docs/solver.md, "Rigid head contact"). NaN when fewer than four values are left."""
    q = np.asarray(profile, dtype=float)
    inner = q[: q.size - left_out_end] if left_out_end > 0 else q
    if inner.size < 4 or not np.all(np.isfinite(inner)):
        return float("nan"), float("nan")
    second = np.abs(inner[1:-1] - 0.5 * (inner[:-2] + inner[2:]))
    scale = float(np.mean(inner[1:-1]))
    return float(np.median(second) / scale), float(np.max(second) / scale)
