"""The command line: option passing, output, exit codes, error messages.

The API functions behind the commands are replaced through ``soilpen.cli._api``, so these
tests check the CLI's own contract whatever the state of the solver.
"""

from __future__ import annotations

import json
import sys

import pytest
from pydantic import Field
from typer.testing import CliRunner

import soilpen
from soilpen import cli
from soilpen.config import StrictModel, load_model
from soilpen.errors import ConfigError, RunInterruptedError, SimulationError, SoilpenError

runner = CliRunner()


class FakeSettings(StrictModel):
    """Stands in for PlaneImpactSettings: records what the CLI passed."""

    velocity_m_s: float = Field(gt=0)
    soil: str = "dry_sand"
    cells: int = 200
    length_m: float = 0.1
    end_time_s: float = 1e-4
    cfl: float = 0.5
    yield_form: str = "preset"
    threads: int = 1


class FakeScenario(StrictModel):
    velocity_m_s: float = Field(gt=0)


class Recorder:
    """Fake API functions; remembers their calls."""

    def __init__(self, error: BaseException | None = None):
        self.calls: list[tuple] = []
        self.error = error

    def run_plane_impact(self, settings, out_dir, progress):
        self.calls.append(("plane", settings, out_dir))
        progress(0.5, "half way")
        progress(float("nan"), "")
        progress(1.0, "done")
        if self.error is not None:
            raise self.error
        return {"shock_speed_m_s": 1145.0, "pressure_Pa": 5.9e8, "plateau_found": True,
                "nested": {"cells": 200}}

    def run_config_file(self, path, out_dir, progress):
        # The real run_config_file validates with soilpen.config, as this fake does.
        scenario = load_model(FakeScenario, path)
        self.calls.append(("config", scenario, out_dir))
        progress(1.0, "done")
        return {"velocity_m_s": scenario.velocity_m_s}

    def run_benchmark(self, **kwargs):
        self.calls.append(("bench", kwargs))
        return {"zone_updates_per_s": {"1": 1.5e6, "2": 2.7e6}, "cells": kwargs.get("cells", 7),
                "nan_value": float("nan")}

    def api(self, module, name):
        table = {
            ("soilpen.scenarios.plane_impact", "PlaneImpactSettings"): FakeSettings,
            ("soilpen.scenarios.plane_impact", "run_plane_impact"): self.run_plane_impact,
            ("soilpen.scenarios", "run_config_file"): self.run_config_file,
            ("soilpen.bench", "run_benchmark"): self.run_benchmark,
        }
        return table[(module, name)]


@pytest.fixture
def fake(monkeypatch):
    recorder = Recorder()
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    return recorder


# --------------------------------------------------------------------------- help, version

@pytest.mark.parametrize("command", [[], ["plane-impact"], ["simulate"], ["bench"], ["version"]])
def test_help_of_every_command(command):
    result = runner.invoke(cli.app, [*command, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output


def test_plane_impact_help_lists_units():
    result = runner.invoke(cli.app, ["plane-impact", "--help"], terminal_width=200)
    assert "m/s" in result.output
    for option in ("--velocity", "--out", "--soil", "--cells", "--length", "--end-time",
                   "--cfl", "--yield-form", "--threads"):
        assert option in result.output


def test_version():
    result = runner.invoke(cli.app, ["version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"soilpen {soilpen.__version__}"


def test_main_entry_point(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["soilpen", "version"])
    with pytest.raises(SystemExit) as info:
        cli.main()
    assert info.value.code == 0
    assert soilpen.__version__ in capsys.readouterr().out


# --------------------------------------------------------------------------- plane-impact

def test_plane_impact_passes_only_given_options(fake, tmp_path):
    out = tmp_path / "run"
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(out),
                                     "--cells", "50", "--yield-form", "none"])
    assert result.exit_code == 0, result.output
    (kind, settings, out_dir), = fake.calls
    assert kind == "plane" and out_dir == out
    assert settings.model_fields_set == {"velocity_m_s", "cells", "yield_form"}
    assert (settings.velocity_m_s, settings.cells, settings.yield_form) == (300.0, 50, "none")
    assert "shock_speed_m_s" in result.stdout
    assert "1145" in result.stdout
    assert "nested.cells" in result.stdout


def test_plane_impact_all_options(fake, tmp_path):
    args = ["plane-impact", "--velocity", "120", "--out", str(tmp_path), "--soil", "sand_b",
            "--cells", "10", "--length", "0.05", "--end-time", "2e-5", "--cfl", "0.4",
            "--yield-form", "preset", "--threads", "2"]
    result = runner.invoke(cli.app, args)
    assert result.exit_code == 0, result.output
    settings = fake.calls[0][1]
    assert settings == FakeSettings(velocity_m_s=120.0, soil="sand_b", cells=10, length_m=0.05,
                                    end_time_s=2e-5, cfl=0.4, yield_form="preset", threads=2)


def test_plane_impact_invalid_setting_is_one_red_line(fake, tmp_path):
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "-5", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith("error: command line: velocity_m_s: Input should be greater")
    assert "Traceback" not in result.output
    assert fake.calls == []


def test_missing_required_option_is_a_usage_error(fake):
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300"])
    assert result.exit_code == 2
    assert "--out" in result.output


@pytest.mark.parametrize("error", [ConfigError("soil: unknown preset 'clay'"),
                                   SimulationError("cell (3, 4) inverted at t = 1e-5 s"),
                                   SoilpenError("x [y] z")])
def test_soilpen_errors_exit_2_with_one_line(monkeypatch, tmp_path, error):
    recorder = Recorder(error=error)
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert f"error: {error}\n" in result.stderr
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_keyboard_interrupt_exits_130(monkeypatch, tmp_path):
    recorder = Recorder(error=KeyboardInterrupt())
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(tmp_path)])
    assert result.exit_code == 130
    assert "interrupted" in result.stderr


def test_interrupted_run_exits_130_with_where_it_stopped(monkeypatch, tmp_path):
    recorder = Recorder(error=RunInterruptedError("interrupted by the user at t = 1e-5 s, "
                                                  "H/d = 0.420, cycle 77"))
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(tmp_path)])
    assert result.exit_code == 130
    assert "interrupted: interrupted by the user at t = 1e-5 s, H/d = 0.420, cycle 77" in (
        result.stderr)
    assert "error:" not in result.stderr


def test_unexpected_exception_is_an_internal_error(monkeypatch, tmp_path):
    recorder = Recorder(error=ZeroDivisionError("boom"))
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.delenv("SOILPEN_DEBUG", raising=False)
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert "internal error: ZeroDivisionError: boom" in result.stderr
    assert "SOILPEN_DEBUG=1" in result.stderr


def test_debug_env_reraises(monkeypatch, tmp_path):
    recorder = Recorder(error=ConfigError("bad"))
    monkeypatch.setattr(cli, "_api", recorder.api)
    monkeypatch.setenv("SOILPEN_DEBUG", "1")
    result = runner.invoke(cli.app, ["plane-impact", "--velocity", "300", "--out", str(tmp_path)])
    assert isinstance(result.exception, ConfigError)


# --------------------------------------------------------------------------- simulate

def test_simulate_runs_a_config(fake, tmp_path):
    config = tmp_path / "scenario.toml"
    config.write_text("velocity_m_s = 250.0\n")
    result = runner.invoke(cli.app, ["simulate", str(config), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert fake.calls[0][1] == FakeScenario(velocity_m_s=250.0)
    assert "250" in result.stdout


def test_simulate_missing_config_file(fake, tmp_path):
    missing = tmp_path / "nope.toml"
    result = runner.invoke(cli.app, ["simulate", str(missing), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    # The last line: the progress bar, left on screen, may come before it.
    assert result.stderr.splitlines()[-1] == f"error: {missing}: no such file"


def test_simulate_unknown_key_is_named(fake, tmp_path):
    config = tmp_path / "scenario.toml"
    config.write_text("velocity_m_s = 250.0\n[soil]\nfoo = 1\n")
    result = runner.invoke(cli.app, ["simulate", str(config), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.stderr.splitlines()[-1] == f"error: {config}: unknown key 'soil'"


def test_simulate_without_the_api_says_it_is_not_available(monkeypatch, tmp_path):
    def missing(module, name):
        raise SoilpenError(f"{module}.{name} is not available")

    monkeypatch.setattr(cli, "_api", missing)
    result = runner.invoke(cli.app, ["simulate", str(tmp_path / "a.toml"), "--out", "o"])
    assert result.exit_code == 2
    assert "run_config_file is not available" in result.stderr


# --------------------------------------------------------------------------- bench

def test_bench_json_is_pure_json(fake):
    result = runner.invoke(cli.app, ["bench", "--json", "--cells", "64", "--repeats", "3",
                                     "--threads", "1,2"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report == {"zone_updates_per_s": {"1": 1.5e6, "2": 2.7e6}, "cells": 64,
                      "nan_value": None}
    assert fake.calls == [("bench", {"cells": 64, "repeats": 3, "threads": [1, 2]})]


def test_bench_defaults_come_from_the_benchmark(fake):
    result = runner.invoke(cli.app, ["bench"])
    assert result.exit_code == 0, result.output
    assert fake.calls == [("bench", {})]
    assert "zone_updates_per_s.2" in result.stdout


def test_bench_time_integration_is_passed_on(fake):
    result = runner.invoke(cli.app, ["bench", "--time-integration", "hancock"])
    assert result.exit_code == 0, result.output
    assert fake.calls == [("bench", {"time_integration": "hancock"})]


def test_bench_of_the_one_step_cycle_names_it():
    """The real benchmark on a tiny grid: the report says which cycle it timed, and an unknown
    one is refused by name."""
    from soilpen.bench import run_benchmark
    from soilpen.errors import ConfigError

    report = run_benchmark(cells=200, repeats=1, threads=[1], cycles=2, warmup_cycles=2,
                           time_integration="hancock")
    assert report["problem"]["time_integration"] == "hancock"
    assert report["results"][0]["ns_per_cell_cycle_best"] > 0.0
    with pytest.raises(ConfigError, match="time_integration"):
        run_benchmark(cells=200, repeats=1, threads=[1], time_integration="rk4")


@pytest.mark.parametrize("bad", ["a", "1,,x", "0", "-1,2", ","])
def test_bench_bad_threads(fake, bad):
    result = runner.invoke(cli.app, ["bench", "--threads", bad])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: --threads:")
    assert fake.calls == []


# --------------------------------------------------------------------------- helpers

def test_api_resolver():
    assert cli._api("soilpen.errors", "ConfigError") is ConfigError
    with pytest.raises(SoilpenError, match="not available"):
        cli._api("soilpen.no_such_module_here", "f")
    with pytest.raises(SoilpenError, match="not available"):
        cli._api("soilpen.errors", "no_such_name")


def test_progress_reporter_clamps_and_keeps_last_values():
    import io

    from rich.console import Console

    sink = io.StringIO()
    with cli.progress_bar("label", console=Console(file=sink, width=100)) as progress:
        assert progress.message == "label"
        progress(0.25, "a quarter")
        assert (progress.fraction, progress.message) == (0.25, "a quarter")
        progress(1.7, "")
        assert (progress.fraction, progress.message) == (1.0, "a quarter")
        progress(float("nan"), "ignored")
        assert (progress.fraction, progress.message) == (1.0, "a quarter")
        progress(-3.0, "back")
        assert progress.fraction == 0.0
        progress(0.5, "half")
    # The bar stays on screen (not transient): its last state is in the output.
    assert "half" in sink.getvalue()
    assert "50%" in sink.getvalue()
