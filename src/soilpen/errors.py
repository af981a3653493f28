"""Exceptions of soilpen. Library code raises these; only the CLI turns them into messages."""

from __future__ import annotations


class SoilpenError(Exception):
    """Base class of every error soilpen raises on purpose."""


class ConfigError(SoilpenError, ValueError):
    """Invalid input: the message names the field (or row, or key) that is wrong."""


class DataError(SoilpenError, ValueError):
    """Invalid experimental data: the message names the file, the row and the column."""


class SimulationError(SoilpenError, RuntimeError):
    """A simulation could not go on. Carries where and when it broke."""

    def __init__(self, message: str, *, cycle: int | None = None, time_s: float | None = None,
                 cell: tuple[int, int] | None = None,
                 position_m: tuple[float, float] | None = None) -> None:
        super().__init__(message)
        self.cycle = cycle
        self.time_s = time_s
        self.cell = cell
        self.position_m = position_m


class MeshFailureError(SimulationError):
    """A cell inverted (non-positive volume) or a state became NaN; the last good state is kept."""


class RunInterruptedError(SimulationError):
    """The user interrupted a run (Ctrl-C). It stopped between two cycles, and its result
    folder holds the history up to then and a summary with ``completed = false``."""
