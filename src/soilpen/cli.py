"""The ``soilpen`` command line: a thin face over the Python API.

Each command parses its options, calls one API function (imported only when the command runs,
through :func:`_api`, so ``soilpen --help`` stays fast and tests can substitute it) and prints
a short table. Errors of soilpen (:class:`soilpen.errors.SoilpenError`) become one red line
``error: <message>`` on stderr and exit code 2; Ctrl-C prints ``interrupted`` and exits 130
(a reversed or penetration run stops between two cycles and first writes its record up to then,
:mod:`soilpen.scenarios._interrupt`);
any other exception is reported as an internal error with exit code 1. ``SOILPEN_DEBUG=1``
re-raises instead, to show the traceback.

Python mirror of each command:

- ``soilpen plane-impact`` -> ``soilpen.scenarios.plane_impact.run_plane_impact``
- ``soilpen simulate``     -> ``soilpen.scenarios.run_config_file``
- ``soilpen bench``        -> ``soilpen.bench.run_benchmark``
- ``soilpen depth``        -> ``soilpen.depth.predict_depth`` (and ``write_prediction``)
- ``soilpen identify``     -> ``soilpen.identify.pipeline.identify_dataset``
- ``soilpen reversed``     -> ``soilpen.scenarios.reversed.run_reversed``
- ``soilpen convergence``  -> ``soilpen.scenarios.convergence.run_convergence``
- ``soilpen reproduce``    -> ``soilpen.reproduce.reproduce``
- ``soilpen plot ...``     -> ``soilpen.plots.plot_force_histories``, ``plot_grid``, ...
"""

from __future__ import annotations

import contextlib
import enum
import importlib
import json
import math
import os
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

import soilpen
from soilpen.errors import ConfigError, RunInterruptedError, SimulationError, SoilpenError
from soilpen.progress_lines import ProgressLines

__all__ = ["app", "main"]

EXIT_ERROR = 2
EXIT_INTERNAL = 1
EXIT_INTERRUPTED = 130

ProgressFn = Callable[[float, str], None]

app = typer.Typer(
    name="soilpen",
    help="Rigid projectiles penetrating sand: Grigoryan soil model, axisymmetric Lagrangian "
         "Godunov solver. SI units throughout.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


class YieldForm(enum.StrEnum):
    """Yield curve choices of ``plane-impact``: none (hydrodynamic) or the preset's own."""

    none = "none"
    preset = "preset"


# --------------------------------------------------------------------------- helpers

def _api(module: str, name: str) -> Any:
    """Import ``module`` and return its attribute ``name``.

    The commands reach the library only through this function, so that ``--help`` does not
    import numba, and tests can replace it.

    Raises
    ------
    SoilpenError
        The module or the attribute does not exist in this installation.
    """
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        # Only a missing *target* is "not available"; a missing dependency of it is a real
        # installation problem and keeps its own message.
        if exc.name is not None and (module == exc.name or module.startswith(exc.name + ".")):
            raise SoilpenError(f"{module}.{name} is not available in this installation "
                               f"of soilpen {soilpen.__version__}") from exc
        raise
    try:
        return getattr(mod, name)
    except AttributeError:
        raise SoilpenError(f"{module}.{name} is not available in this installation "
                           f"of soilpen {soilpen.__version__}") from None


def _stdout() -> Console:
    # Created per call: the console must write to the sys.stdout of the moment (tests swap it).
    return Console(highlight=False)


def _stderr() -> Console:
    return Console(stderr=True, highlight=False)


def _debug() -> bool:
    return os.environ.get("SOILPEN_DEBUG", "").strip() not in {"", "0", "false", "no"}


@contextlib.contextmanager
def _errors_to_exit() -> Iterator[None]:
    """Turn exceptions into the CLI's exit codes and one-line messages (module docstring)."""
    try:
        yield
    except typer.Exit:
        raise
    except RunInterruptedError as exc:  # a run stopped between cycles and wrote its record
        if _debug():
            raise
        _stderr().print(Text(f"interrupted: {' '.join(str(exc).split())}", style="red"),
                        soft_wrap=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except SoilpenError as exc:
        if _debug():
            raise
        _error_line(str(exc))
        raise typer.Exit(EXIT_ERROR) from None
    except KeyboardInterrupt:
        if _debug():
            raise
        _stderr().print(Text("interrupted", style="red"), soft_wrap=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except Exception as exc:
        if _debug():
            raise
        _error_line(f"internal error: {type(exc).__name__}: {exc} "
                    f"(run with SOILPEN_DEBUG=1 for the traceback)")
        raise typer.Exit(EXIT_INTERNAL) from None


@contextlib.contextmanager
def _naming_partial_results(out: Path, kind: type[SimulationError]) -> Iterator[None]:
    """A run that stopped early with ``kind`` (it wrote its record up to then) says where
    that record is; an interruption stays one, so that it still exits 130."""
    try:
        yield
    except kind as exc:
        again = RunInterruptedError if isinstance(exc, RunInterruptedError) else SimulationError
        raise again(f"{exc}; partial results in {out}") from exc


def _error_line(message: str) -> None:
    # Text, not markup: messages contain brackets ("nodes[2]") that rich would eat.
    # soft_wrap: one line, however narrow the terminal.
    one_line = " ".join(message.split())
    _stderr().print(Text(f"error: {one_line}", style="red"), soft_wrap=True)


class _ProgressReporter:
    """The ``progress(fraction, message)`` callable handed to the API; drives a rich bar.

    ``fraction`` in [0, 1] (clamped; NaN is ignored), ``message`` replaces the bar's label.
    The last values are kept in :attr:`fraction` and :attr:`message`.
    """

    def __init__(self, bar: Progress, task: Any, lines: ProgressFn | None = None) -> None:
        self._bar = bar
        self._task = task
        self._lines = lines
        self.fraction = 0.0
        self.message = ""

    def __call__(self, fraction: float, message: str = "") -> None:
        value = float(fraction)
        if math.isnan(value):
            return
        self.fraction = min(max(value, 0.0), 1.0)
        if message:
            self.message = str(message)
        self._bar.update(self._task, completed=self.fraction, description=self.message)
        if self._lines is not None:
            self._lines(self.fraction, self.message)


@contextlib.contextmanager
def progress_bar(label: str, *, console: Console | None = None) -> Iterator[_ProgressReporter]:
    """A rich progress bar on stderr (label, bar, %, elapsed, ETA) that stays on screen; on a
    console that is not a terminal (a log file), also a plain line every 10 % or minute
    (:class:`soilpen.progress_lines.ProgressLines`), since rich draws no live bar there.

    Yields
    ------
    callable
        ``progress(fraction: float, message: str) -> None``.
    """
    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console or _stderr(),
        transient=False,
    )
    lines = None if bar.console.is_terminal else ProgressLines(bar.console, label)
    with bar:
        task = bar.add_task(label, total=1.0)
        reporter = _ProgressReporter(bar, task, lines)
        reporter.message = label
        yield reporter


def _format_value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value).lower() if value is not None else "-"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _flatten(data: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            rows.extend(_flatten(value, name))
        elif isinstance(value, list | tuple) and len(value) > 8:
            rows.append((name, f"[{len(value)} values]"))
        else:
            rows.append((name, value))
    return rows


def _print_table(title: str, data: Mapping[str, Any]) -> None:
    from soilpen.io.results import to_jsonable

    if not isinstance(data, Mapping):
        _stdout().print(Text(f"{title}: {data!r}"), soft_wrap=True)
        return
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("quantity (unit in the name)")
    table.add_column("value", justify="right")
    for name, value in _flatten(to_jsonable(data)):
        table.add_row(name, _format_value(value))
    _stdout().print(table)


def _given(**options: Any) -> dict[str, Any]:
    """Only the options the user gave; the settings model supplies the defaults."""
    return {k: (v.value if isinstance(v, enum.Enum) else v)
            for k, v in options.items() if v is not None}


def _make_settings(cls: Any, options: dict[str, Any]) -> Any:
    from pydantic import BaseModel

    if isinstance(cls, type) and issubclass(cls, BaseModel):
        from soilpen.config import validate_model

        return validate_model(cls, options, source="command line")
    try:
        return cls(**options)
    except TypeError as exc:
        raise ConfigError(f"command line: {exc}") from exc


def _parse_threads(text: str) -> list[int]:
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if not values or any(v < 1 for v in values):
        raise ConfigError(f"--threads: expected comma-separated positive integers such as "
                          f"'1,2', got {text!r}")
    return values


# --------------------------------------------------------------------------- commands

@app.command("plane-impact")
def plane_impact(
    velocity: Annotated[float, typer.Option("--velocity", help="Piston velocity into the soil, "
                                            "m/s (> 0).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Result folder (created; an old "
                                      "summary.json in it is removed first).",
                                      show_default=False)],
    soil: Annotated[str | None, typer.Option("--soil", help="Soil preset name "
                                             "(default: the model's).")] = None,
    cells: Annotated[int | None, typer.Option("--cells", min=1, help="Number of cells along "
                                              "the column (default: the model's).")] = None,
    length: Annotated[float | None, typer.Option("--length", help="Soil column length, m "
                                                 "(default: the model's).")] = None,
    end_time: Annotated[float | None, typer.Option("--end-time", help="Simulated time, s "
                                                   "(default: the model's).")] = None,
    cfl: Annotated[float | None, typer.Option("--cfl", help="Courant number, 0 < cfl <= 1 "
                                              "(default: the model's).")] = None,
    yield_form: Annotated[YieldForm | None, typer.Option("--yield-form", help="'none': "
                                                         "hydrodynamic; 'preset': the soil "
                                                         "preset's yield curve "
                                                         "(default: the model's).",
                                                         case_sensitive=False)] = None,
    threads: Annotated[int | None, typer.Option("--threads", min=1, help="numba threads "
                                                "(default: the model's).")] = None,
) -> None:
    """Plane impact: a piston at --velocity into soil at rest (1-D strain).

    The shock must travel at D = A + b u and carry p = rho0 D u. Writes summary.json and
    history.nc into --out.
    """
    with _errors_to_exit():
        settings_cls = _api("soilpen.scenarios.plane_impact", "PlaneImpactSettings")
        run = _api("soilpen.scenarios.plane_impact", "run_plane_impact")
        options = _given(velocity_m_s=velocity, soil=soil, cells=cells, length_m=length,
                         end_time_s=end_time, cfl=cfl, yield_form=yield_form, threads=threads)
        settings = _make_settings(settings_cls, options)
        with progress_bar("plane impact") as progress:
            results = run(settings, out, progress)
        _print_table(f"plane impact at {velocity:g} m/s", results)
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


@app.command("simulate")
def simulate(
    config: Annotated[Path, typer.Argument(help="Scenario file (TOML).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Result folder.", show_default=False)],
) -> None:
    """Run the scenario described by a TOML file.

    Writes summary.json and history.nc into --out.
    """
    with _errors_to_exit():
        run = _api("soilpen.scenarios", "run_config_file")
        with progress_bar(config.name) as progress:
            results = run(config, out, progress)
        _print_table(config.name, results)
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


@app.command("bench")
def bench(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON only.")] = False,
    cells: Annotated[int | None, typer.Option("--cells", min=1, help="Cells of the benchmark "
                                              "mesh (default: the benchmark's).")] = None,
    repeats: Annotated[int | None, typer.Option("--repeats", min=1, help="Timed repeats after "
                                                "one warm-up (default: the benchmark's).")
                       ] = None,
    threads: Annotated[str | None, typer.Option("--threads", help="Thread counts to time, "
                                                "comma-separated, e.g. 1,2 "
                                                "(default: the benchmark's).")] = None,
    time_integration: _TimeIntegrationOpt = None,
) -> None:
    """Time the solver kernels (zone-updates per second) for one or more thread counts."""
    with _errors_to_exit():
        options = _given(cells=cells, repeats=repeats,
                         threads=None if threads is None else _parse_threads(threads),
                         time_integration=time_integration)
        run = _api("soilpen.bench", "run_benchmark")
        report = run(**options)
        from soilpen.io.results import to_jsonable

        if as_json:
            typer.echo(json.dumps(to_jsonable(report), indent=2))
        else:
            _print_table("benchmark", report)


@app.command("depth")
def depth(
    head: Annotated[str, typer.Option("--head", help="Head kind of the body: flat, hemisphere, "
                                      "cone or ogive.", show_default=False)],
    diameter: Annotated[float, typer.Option("--diameter", help="Body diameter, m (> 0).",
                                            show_default=False)],
    mass: Annotated[float, typer.Option("--mass", help="Body mass, kg (> 0).",
                                        show_default=False)],
    velocity: Annotated[float, typer.Option("--velocity", help="Impact velocity, m/s (> 0).",
                                            show_default=False)],
    law: Annotated[str, typer.Option("--law", help="Resistance law: a built-in name (e.g. "
                                     "sand_poncelet_demo) or a .toml, .json or .csv law file.",
                                     show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", help="Write the prediction as JSON to "
                                             "this file (its folder must exist).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the prediction as JSON "
                                          "instead of the table.")] = False,
    half_angle: Annotated[float | None, typer.Option("--half-angle", help="Cone half-angle, "
                                                     "degrees (cone heads only).")] = None,
    crh: Annotated[float | None, typer.Option("--crh", help="Calibre radius head (ogive "
                                              "heads only).")] = None,
) -> None:
    """Penetration depth of a rigid body from a quasistationary resistance law F(V).

    H = m int_0^V0 V / F(V) dV (paper, section 2); a law stated for another head is scaled by
    the reference area S.
    """
    with _errors_to_exit():
        predict = _api("soilpen.depth", "predict_depth")
        prediction = predict(head, diameter, mass, velocity, law, half_angle_deg=half_angle,
                             crh=crh)
        if out is not None:
            _api("soilpen.depth", "write_prediction")(out, prediction)
        if as_json:
            from soilpen.io.results import to_jsonable

            typer.echo(json.dumps(to_jsonable(prediction.to_dict()), indent=2))
            return
        _print_table(f"depth: {mass:g} kg, {head} head of {diameter:g} m at {velocity:g} m/s",
                     prediction.summary())
        _stdout().print(Text(f"scaling: {prediction.scaling}"), soft_wrap=True)
        if out is not None:
            _stdout().print(Text(f"prediction in {out}", style="green"), soft_wrap=True)


# --------------------------------------------------------------------------- reversed experiment

# Options shared by ``reversed`` and ``convergence`` (None: the settings model's default).
_HeadOpt = Annotated[str, typer.Option("--head", help="Head kind: flat, hemisphere, cone "
                                       "(with --half-angle) or ogive (with --crh).")]
_VelocityOpt = Annotated[float, typer.Option("--velocity", help="Penetration velocity V, m/s "
                                             "(> 0).", show_default=False)]
_DiameterOpt = Annotated[float | None, typer.Option("--diameter", help="Head diameter d, m "
                                                    "(default 0.02).")]
_HalfAngleOpt = Annotated[float | None, typer.Option("--half-angle", help="Cone half-angle, "
                                                     "degrees (cone heads only).")]
_CrhOpt = Annotated[float | None, typer.Option("--crh", help="Calibre radius head (ogive "
                                               "heads only).")]
_FrictionOpt = Annotated[float | None, typer.Option("--friction", help="Coulomb coefficient "
                                                    "soil-head, >= 0 (default 0.3).")]
_FrictionRegOpt = Annotated[float | None, typer.Option(
    "--friction-regularization", help="Slip speed [m/s] below which the friction force grows "
    "in proportion to the slip (a regularised Coulomb law); default 0: exact Coulomb.")]
_SoilOpt = Annotated[str | None, typer.Option("--soil", help="Soil preset name (default "
                                              "dry_sand).")]
_YieldOpt = Annotated[YieldForm | None, typer.Option("--yield-form", help="'preset': the "
                                                     "preset's yield curve; 'none': "
                                                     "hydrodynamic (default preset).",
                                                     case_sensitive=False)]
_ContainerDOpt = Annotated[float | None, typer.Option("--container-diameter", help="Inner "
                                                      "diameter of the container, m "
                                                      "(default 5 d).")]
_ContainerLOpt = Annotated[float | None, typer.Option("--container-length", help="Inner "
                                                      "length of the container, m "
                                                      "(default 5 d).")]
_FinalDepthOpt = Annotated[float | None, typer.Option("--final-depth", help="End of the run "
                                                      "as H/d (default 1.5).")]
_SnapshotsOpt = Annotated[str | None, typer.Option("--snapshots", help="Comma-separated H/d "
                                                   "at which to write grid snapshots "
                                                   "(.vtu), e.g. 0.5,1.0.")]
_ThreadsOpt = Annotated[int | None, typer.Option("--threads", min=1, help="numba threads "
                                                 "(default: all).")]
_CflOpt = Annotated[float | None, typer.Option("--cfl", help="Courant number, 0 < cfl <= 1 "
                                               "(default 0.4).")]
_TimeIntegrationOpt = Annotated[str | None, typer.Option(
    "--time-integration", help="The solver's cycle: midpoint (default: the predictor-corrector, "
    "two node solves a cycle) or hancock (one-step MUSCL-Hancock, one node solve a cycle; "
    "docs/solver.md, 'The one-step cycle').")]
_GradingOpt = Annotated[float | None, typer.Option("--grading", help="Growth ratio of the "
                                                   "cells away from the head, 1 to 1.2 "
                                                   "(default 1: square cells everywhere, as "
                                                   "in the paper; 1.05 halves the cells).")]
_RezoneOpt = Annotated[int | None, typer.Option("--rezone-every", min=0, help="Rezone the "
                                                 "crushed cells and remap (ALE) after every "
                                                 "this many cycles (default 0: a pure "
                                                 "Lagrangian grid, as in the paper; 5: "
                                                 "docs/solver.md, 'Rezoning (ALE)').")]
_MinDtOpt = Annotated[float | None, typer.Option("--min-dt-ratio", help="Stop when a time "
                                                 "step falls below this fraction of the "
                                                 "initial one, 0 <= r < 1 (default 0.001 for "
                                                 "reversed and convergence, 0.01 for "
                                                 "penetrate; 0: never).")]

# Key results of one reversed run, in the order the table shows them.
_REVERSED_TABLE = (
    "peak_force_N", "peak_force_normalized", "quasistationary_force_N",
    "quasistationary_force_normalized", "plateau_found", "plateau_depth_ratio",
    "mean_face_pressure_Pa", "reflection_depth_ratio", "max_depth_ratio_reached", "completed",
    "cells", "cycles", "time_step_ratio_final", "wall_time_s", "ns_per_cell_cycle",
    "energy_error_relative",
)


def _parse_ratios(text: str | None, option: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise ConfigError(f"{option}: expected comma-separated positive numbers such as "
                          f"'0.5,1.0', got {text!r}")
    return values


def _parse_grids(text: str) -> list[int]:
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if len(values) < 2 or any(v < 2 for v in values):
        raise ConfigError(f"--cells-per-radius: expected at least two comma-separated integers "
                          f">= 2 such as '10,20,40', got {text!r}")
    return values


def _reversed_settings(**options: Any) -> Any:
    """Validated ReversedSettings from the options given: all checks run here, before any
    computation (pydantic: head, positive velocity and diameter, friction >= 0, container
    larger than the head, ...)."""
    settings_cls = _api("soilpen.scenarios.reversed", "ReversedSettings")
    snapshots = options.pop("snapshots", None)
    given = _given(**options)
    if snapshots is not None:
        given["snapshot_depth_ratios"] = _parse_ratios(snapshots, "--snapshots")
    return _make_settings(settings_cls, given)


@app.command("reversed")
def reversed_cmd(
    velocity: _VelocityOpt,
    out: Annotated[Path, typer.Option("--out", help="Result folder (created; an old "
                                      "summary.json in it is removed first).",
                                      show_default=False)],
    head: _HeadOpt = "flat",
    cells_per_radius: Annotated[int | None, typer.Option("--cells-per-radius", help="m: "
                                                         "cells of size R/m (default 20).")
                                ] = None,
    diameter: _DiameterOpt = None,
    half_angle: _HalfAngleOpt = None,
    crh: _CrhOpt = None,
    friction: _FrictionOpt = None,
    friction_regularization: _FrictionRegOpt = None,
    soil: _SoilOpt = None,
    yield_form: _YieldOpt = None,
    container_diameter: _ContainerDOpt = None,
    container_length: _ContainerLOpt = None,
    final_depth: _FinalDepthOpt = None,
    snapshots: _SnapshotsOpt = None,
    threads: _ThreadsOpt = None,
    cfl: _CflOpt = None,
    time_integration: _TimeIntegrationOpt = None,
    grading: _GradingOpt = None,
    rezone_every: _RezoneOpt = None,
    min_dt_ratio: _MinDtOpt = None,
) -> None:
    """Reversed experiment: the rigid head at constant --velocity into soil in a rigid container.

    Writes summary.json, history.nc and the requested .vtu snapshots into --out.

    A mesh failure writes the partial results, then exits with code 2.
    """
    with _errors_to_exit():
        settings = _reversed_settings(
            head=head, velocity_m_s=velocity, cells_per_radius=cells_per_radius,
            diameter_m=diameter, half_angle_deg=half_angle, crh=crh, friction=friction,
            friction_regularization_m_s=friction_regularization, soil=soil,
            yield_form=yield_form, container_diameter_m=container_diameter,
            container_length_m=container_length, final_depth_ratio=final_depth,
            snapshots=snapshots, threads=threads, cfl=cfl, time_integration=time_integration,
            grading=grading, rezone_every=rezone_every, min_dt_ratio=min_dt_ratio)
        run = _api("soilpen.scenarios.reversed", "run_reversed")
        with (progress_bar(f"reversed {settings.head} at {velocity:g} m/s") as progress,
              _naming_partial_results(out, SimulationError)):
            results = run(settings, out, progress)
        _print_table(f"reversed experiment: {settings.head} head at {velocity:g} m/s, "
                     f"m = {settings.cells_per_radius}",
                     {k: results[k] for k in _REVERSED_TABLE if k in results})
        if results.get("plateau_reason"):
            _stdout().print(Text(f"plateau: {results['plateau_reason']}"), soft_wrap=True)
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


@app.command("convergence")
def convergence_cmd(
    velocity: _VelocityOpt,
    out: Annotated[Path, typer.Option("--out", help="Series folder: m<m>/ per grid, cache/, "
                                      "summary.json, convergence.png.", show_default=False)],
    cells_per_radius: Annotated[str, typer.Option("--cells-per-radius", help="Grids m, "
                                                  "comma-separated, e.g. 10,20,40.",
                                                  show_default=False)],
    head: _HeadOpt = "flat",
    diameter: _DiameterOpt = None,
    half_angle: _HalfAngleOpt = None,
    crh: _CrhOpt = None,
    friction: _FrictionOpt = None,
    friction_regularization: _FrictionRegOpt = None,
    soil: _SoilOpt = None,
    yield_form: _YieldOpt = None,
    container_diameter: _ContainerDOpt = None,
    container_length: _ContainerLOpt = None,
    final_depth: _FinalDepthOpt = None,
    snapshots: _SnapshotsOpt = None,
    threads: _ThreadsOpt = None,
    cfl: _CflOpt = None,
    grading: _GradingOpt = None,
    rezone_every: _RezoneOpt = None,
    min_dt_ratio: _MinDtOpt = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address "
                                                  "(default: a local cluster; 'synchronous': "
                                                  "in this process).")] = None,
) -> None:
    """Grid series of a reversed experiment, extrapolated linearly in R/m (paper, section 2).

    Finished grids are cached under --out/cache: rerunning the command resumes.
    """
    with _errors_to_exit():
        grids = _parse_grids(cells_per_radius)
        settings = _reversed_settings(
            head=head, velocity_m_s=velocity, diameter_m=diameter, half_angle_deg=half_angle,
            crh=crh, friction=friction, friction_regularization_m_s=friction_regularization,
            soil=soil, yield_form=yield_form, container_diameter_m=container_diameter,
            container_length_m=container_length,
            final_depth_ratio=final_depth, snapshots=snapshots, threads=threads, cfl=cfl,
            grading=grading, rezone_every=rezone_every, min_dt_ratio=min_dt_ratio)
        run = _api("soilpen.scenarios.convergence", "run_convergence")
        with progress_bar(f"grid series {','.join(map(str, grids))}") as progress:
            results = run(settings, grids, out, progress, scheduler)
        qs = results["quasistationary_force"]
        peak = results["peak_force"]
        crit = results["criterion"]
        _print_table(f"grid convergence: {settings.head} head at {velocity:g} m/s", {
            "quasistationary_limit_N": qs.get("limit_N"),
            "quasistationary_limit_ci95_N": qs.get("limit_ci95_N"),
            "quasistationary_r_squared": qs.get("r_squared"),
            "quasistationary_relative_difference": qs.get("relative_difference"),
            "peak_limit_N": peak.get("limit_N"),
            "peak_r_squared": peak.get("r_squared"),
            "finest_cells_per_radius": crit.get("finest_cells_per_radius"),
            "finest_within_3_percent": crit.get("passed"),
            "all_plateaus_found": results.get("all_plateaus_found"),
        })
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


# --------------------------------------------------------------------------- penetration by inertia

# Key results of one penetration by inertia, in the order the table shows them.
_PENETRATE_TABLE = (
    "depth_m", "depth_ratio", "final_velocity_m_s", "time_s", "stopped_reason",
    "peak_force_N", "peak_force_normalized", "depth_of_peak_m", "final_force_N",
    "reflection_time_s", "reflection_depth_ratio", "reflections_before_end",
    "energy_balance_relative", "cells", "cycles", "time_step_ratio_final", "wall_time_s",
)


@app.command("penetrate")
def penetrate_cmd(
    velocity: Annotated[float, typer.Option("--velocity", help="Impact velocity V0, m/s (> 0).",
                                            show_default=False)],
    mass: Annotated[float, typer.Option("--mass", help="Mass of the rigid body, kg (> 0).",
                                        show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Result folder (created; an old "
                                      "summary.json in it is removed first).",
                                      show_default=False)],
    head: Annotated[str, typer.Option("--head", help="Head kind: flat, hemisphere, cone "
                                      "(with --half-angle) or ogive (with --crh).")
                    ] = "hemisphere",
    diameter: _DiameterOpt = None,
    cells_per_radius: Annotated[int | None, typer.Option("--cells-per-radius", help="m: "
                                                         "cells of size R/m (default 20).")
                                ] = None,
    half_angle: _HalfAngleOpt = None,
    crh: _CrhOpt = None,
    friction: _FrictionOpt = None,
    friction_regularization: _FrictionRegOpt = None,
    soil: _SoilOpt = None,
    yield_form: _YieldOpt = None,
    domain_radius: Annotated[float | None, typer.Option("--domain-radius", help="Radius of "
                                                        "the soil domain over d (default "
                                                        "4).")] = None,
    domain_depth: Annotated[float | None, typer.Option("--domain-depth", help="Depth of the "
                                                       "soil domain over d (default final "
                                                       "depth + 3).")] = None,
    final_depth: Annotated[float | None, typer.Option("--final-depth", help="Largest depth "
                                                      "H/d of the run (default 8).")] = None,
    stop_velocity: Annotated[float | None, typer.Option("--stop-velocity", help="The body "
                                                        "counts as stopped at V <= this "
                                                        "fraction of V0 (default 0.05).")
                             ] = None,
    snapshots: _SnapshotsOpt = None,
    threads: _ThreadsOpt = None,
    cfl: _CflOpt = None,
    time_integration: _TimeIntegrationOpt = None,
    grading: _GradingOpt = None,
    rezone_every: _RezoneOpt = None,
    min_dt_ratio: _MinDtOpt = None,
) -> None:
    """Penetration by inertia: a rigid body of --mass hits a soil half-space at --velocity.

    m dV/dt = -F. Writes summary.json and history.nc (t, H, V, F, energies) into --out. The
    run ends when the body stops, at the final depth, or when the Lagrangian grid fails (the
    partial results are then the result; the table says why it stopped).
    """
    with _errors_to_exit():
        settings_cls = _api("soilpen.scenarios.inertia", "InertiaSettings")
        given = _given(head=head, velocity_m_s=velocity, mass_kg=mass, diameter_m=diameter,
                       cells_per_radius=cells_per_radius, half_angle_deg=half_angle, crh=crh,
                       friction=friction, friction_regularization_m_s=friction_regularization,
                       soil=soil, yield_form=yield_form, domain_radius_ratio=domain_radius,
                       domain_depth_ratio=domain_depth,
                       final_depth_ratio=final_depth, stop_velocity_ratio=stop_velocity,
                       threads=threads, cfl=cfl, time_integration=time_integration,
                       grading=grading, rezone_every=rezone_every, min_dt_ratio=min_dt_ratio)
        if snapshots is not None:
            given["snapshot_depth_ratios"] = _parse_ratios(snapshots, "--snapshots")
        settings = _make_settings(settings_cls, given)
        run = _api("soilpen.scenarios.inertia", "run_inertia")
        # a mesh failure is a normal end here (the table says so); an interruption is not
        with (progress_bar(f"{mass:g} kg {settings.head} at {velocity:g} m/s") as progress,
              _naming_partial_results(out, RunInterruptedError)):
            results = run(settings, out, progress)
        _print_table(f"penetration by inertia: {mass:g} kg, {settings.head} head of "
                     f"{settings.diameter_m:g} m at {velocity:g} m/s, "
                     f"m = {settings.cells_per_radius}",
                     {k: results[k] for k in _PENETRATE_TABLE if k in results})
        if results.get("failure"):
            _stdout().print(Text(f"stopped by a mesh failure: {results['failure']}",
                                 style="yellow"), soft_wrap=True)
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


# --------------------------------------------------------------------------- plots

plot_app = typer.Typer(help="Figures from result files (PNG).", no_args_is_help=True,
                       add_completion=False, pretty_exceptions_enable=False)
app.add_typer(plot_app, name="plot")

_PngOpt = Annotated[Path, typer.Option("--out", help="Figure file (.png).", show_default=False)]


def _done_figure(path: Path) -> None:
    _stdout().print(Text(f"figure in {path}", style="green"), soft_wrap=True)


@plot_app.command("forces")
def plot_forces_cmd(
    run_dirs: Annotated[list[Path], typer.Argument(help="Result folders of reversed runs.",
                                                   show_default=False)],
    out: _PngOpt,
    labels: Annotated[str | None, typer.Option("--labels", help="Comma-separated legend "
                                               "entries, one per folder.")] = None,
) -> None:
    """F / (rho0 V Vk S) against H / d (paper, Fig. 1 and 4a)."""
    with _errors_to_exit():
        plot = _api("soilpen.plots", "plot_force_histories")
        names = None if labels is None else [s.strip() for s in labels.split(",")]
        _done_figure(plot(run_dirs, out, labels=names))


@plot_app.command("velocity")
def plot_velocity_cmd(
    run_dirs: Annotated[list[Path], typer.Argument(help="Result folders of reversed runs.",
                                                   show_default=False)],
    out: _PngOpt,
    experiment: Annotated[Path | None, typer.Option("--experiment", help="Experimental "
                                                    "dataset (CSV with its metadata).")
                          ] = None,
) -> None:
    """Normalised quasistationary force against V (paper, Fig. 2 and 4b)."""
    with _errors_to_exit():
        plot = _api("soilpen.plots", "plot_quasistationary_vs_velocity")
        data = None
        if experiment is not None:
            data = _api("soilpen.experiments.data", "load_dataset")(experiment)
        _done_figure(plot(run_dirs, out, experiment=data))


@plot_app.command("grid")
def plot_grid_cmd(
    vtu: Annotated[Path, typer.Argument(help="Grid snapshot (.vtu) of a reversed run.",
                                        show_default=False)],
    out: _PngOpt,
    zoom: Annotated[float, typer.Option("--zoom", help="Window size in head diameters.")
                    ] = 1.5,
    depth: Annotated[float | None, typer.Option("--depth", help="Tip depth, m (default: from "
                                                "the snapshot).")] = None,
    color_by: Annotated[str, typer.Option("--color-by", help="Cell field to colour by, or "
                                          "'none'.")] = "pressure_Pa",
) -> None:
    """The deformed Lagrangian grid near the head (paper, Fig. 5)."""
    with _errors_to_exit():
        plot = _api("soilpen.plots", "plot_grid")
        field = None if color_by.strip().lower() == "none" else color_by
        _done_figure(plot(vtu, out, depth_m=depth, zoom_diameters=zoom, color_by=field))


@plot_app.command("convergence")
def plot_convergence_cmd(
    series_dir: Annotated[Path, typer.Argument(help="Folder of a grid series.",
                                               show_default=False)],
    out: _PngOpt,
) -> None:
    """Forces of a grid series against R/m with the linear fit (paper, section 2)."""
    with _errors_to_exit():
        plot = _api("soilpen.plots", "plot_convergence")
        _done_figure(plot(series_dir, out))



@app.command("identify")
def identify(
    data: Annotated[Path, typer.Argument(help="Dataset CSV of reversed experiments (with its "
                                         ".meta.toml beside it).", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="Results folder (yield_curve.csv, "
                                      "figures, summary.json written last).",
                                      show_default=False)],
    cells_per_radius: Annotated[int, typer.Option("--cells-per-radius", min=2,
                                                  help="m: square cells R/m of every run.")
                                ] = 20,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address "
                                                  "(default: a local cluster; 'synchronous': "
                                                  "in this process).")] = None,
    delta: Annotated[float, typer.Option("--delta", help="Relative force tolerance of each "
                                         "slope search, in (0, 1).")] = 0.02,
    grading: _GradingOpt = None,
    cfl: Annotated[float | None, typer.Option(
        "--cfl", help="Courant number of the quasistationary runs, 0 < cfl <= 0.6 (default "
        "0.6; the adiabat's short runs keep 0.4).")
    ] = None,
    mean_trials_per_step: Annotated[int, typer.Option(
        "--mean-trials-per-step", min=1, max=2, help="Slopes the mean series' search "
        "evaluates at once after each velocity's first trial (1: one at a time).")] = 1,
    time_integration: Annotated[str | None, typer.Option(
        "--time-integration", help="The cycle of the quasistationary runs: hancock (default: "
        "one-step; docs/solver.md, 'The one-step cycle') or midpoint.")] = None,
    peak_time_integration: Annotated[str | None, typer.Option(
        "--peak-time-integration", help="The cycle of the adiabat's short runs: midpoint "
        "(default) or hancock (their peaks depend on it: docs/identification.md).")] = None,
    friction_regularization: _FrictionRegOpt = None,
) -> None:
    """Identify the shock adiabat and the yield curve sigma_y(p) from reversed experiments.

    Paper, section 1: sequential broken line, its error corridor, saturating / two-link /
    linear fits with their objectives; runs are cached in OUT/cache (a rerun resumes).
    """
    with _errors_to_exit():
        run = _api("soilpen.identify.pipeline", "identify_dataset")
        if (grading is not None or cfl is not None or time_integration is not None
                or friction_regularization is not None):
            # checked by the settings model first
            _reversed_settings(velocity_m_s=100.0,
                               **_given(grading=grading, cfl=cfl,
                                        time_integration=time_integration,
                                        friction_regularization_m_s=friction_regularization))
        # a malformed dataset fails here, as one line, before the progress bar is drawn
        _api("soilpen.experiments.data", "load_dataset")(data)
        progress_cm = _api("soilpen.identify.runner", "rich_run_progress")
        with progress_cm("identify", console=_stderr()) as progress:
            summary = run(data, out, cells_per_radius=cells_per_radius, delta=delta,
                          scheduler_address=scheduler, progress=progress,
                          settings_overrides=_given(
                              grading=grading,
                              friction_regularization_m_s=friction_regularization) or None,
                          mean_trials_per_step=mean_trials_per_step,
                          **_given(cfl=cfl, time_integration=time_integration,
                                   peak_time_integration=peak_time_integration))
        table = {"adiabat_A_m_s": (summary.get("adiabat") or {}).get("intercept_m_s"),
                 "adiabat_b": (summary.get("adiabat") or {}).get("slope"),
                 "runs_distinct": summary.get("runs_distinct")}
        for name, fit in (summary.get("fitted_forms") or {}).items():
            table[f"{name}.objective"] = fit.get("objective")
            for key, value in (fit.get("parameters") or {}).items():
                if key != "form":
                    table[f"{name}.{key}"] = value
        _print_table(f"identification of {data.name}", table)
        for warning in summary.get("warnings") or []:
            _stderr().print(Text(f"warning: {warning}", style="yellow"), soft_wrap=True)
        _stdout().print(Text(f"results in {out}", style="green"), soft_wrap=True)


@app.command("reproduce")
def reproduce_cmd(
    out: Annotated[Path, typer.Option("--out", help="Folder of the reproduction: cache/, "
                                      "identification/, figures/, summary.json, report.html "
                                      "(written last).", show_default=False)],
    quick: Annotated[bool, typer.Option("--quick", help="Coarse grids, three velocities per "
                                        "head, a reduced identification (minutes, not "
                                        "hours).")] = False,
    data: Annotated[Path | None, typer.Option("--data", help="Dataset CSV of flat-head "
                                              "reversed experiments (with its .meta.toml); "
                                              "default: the bundled SYNTHETIC dataset.",
                                              show_default=False)] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Dask scheduler address "
                                                  "(default: a local cluster; 'synchronous': "
                                                  "in this process).")] = None,
) -> None:
    """Reproduce the paper: reversed runs, identification, grid series, depths, Figs. 1-8.

    Every run is cached in OUT/cache: the same command again resumes an interrupted
    reproduction. The report OUT/report.html is self-contained (open it in a browser).
    """
    with _errors_to_exit():
        run = _api("soilpen.reproduce", "reproduce")
        if data is not None:
            # a malformed dataset fails here, as one line, before the progress bar is drawn
            _api("soilpen.experiments.data", "load_dataset")(data)
        progress_cm = _api("soilpen.identify.runner", "rich_run_progress")
        with progress_cm("reproduce", console=_stderr()) as progress:
            results = run(out, quick=quick, data=data, scheduler_address=scheduler,
                          progress=progress)
        ident = results.get("identification") or {}
        _print_table(f"reproduction ({results.get('mode')} mode)", {
            "figures": len(results.get("figures") or {}),
            "identification": ident.get("description"),
            "runs_in_cache": (results.get("runs") or {}).get("finished_in_cache"),
            "total_time_s": (results.get("timing_s") or {}).get("total_s"),
        })
        _stdout().print(Text(f"report: {Path(out) / 'report.html'}", style="green"),
                        soft_wrap=True)


@app.command("version")
def version() -> None:
    """Print the soilpen version."""
    typer.echo(f"soilpen {soilpen.__version__}")


def main() -> None:
    """Console-script entry point ``soilpen``."""
    app()


if __name__ == "__main__":
    main()
