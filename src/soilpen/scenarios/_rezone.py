"""The rezoning (ALE) options shared by the scenarios with a rigid head (docs/solver.md,
"Rezoning (ALE)"), and their way into the solver's :class:`soilpen.solver.stepper.Numerics`."""

from __future__ import annotations

from typing import Any, ClassVar

from pydantic import Field

from soilpen.config import StrictModel


class RezoneOptions(StrictModel):
    """Rezoning (ALE) options of a scenario.

    Attributes
    ----------
    rezone_every : int
        After every this many accepted cycles the nodes of the cells whose size fell below
        ``rezone_size_ratio`` of their initial size (and of the ring of cells around them)
        move ``rezone_weight`` of the way towards a smoothed grid (``rezone_sweeps`` sweeps of
        the Winslow smoother), and the cells are remapped onto it. 0 (default): a pure
        Lagrangian grid, the paper's method.
    rezone_weight, rezone_size_ratio, rezone_sweeps : float, float, int
        See ``rezone_every``.
    """

    # absent from dumps while the option is off, so that the digests of the runs before it
    # hold; with it on, all four are in the dump
    omitted_at_default: ClassVar[tuple[str, ...]] = ("rezone_every",)
    omitted_while_off: ClassVar[dict[str, tuple[str, ...]]] = {
        "rezone_every": ("rezone_weight", "rezone_size_ratio", "rezone_sweeps")}
    rezone_every: int = Field(default=0, ge=0, le=1000)
    rezone_weight: float = Field(default=1.0, gt=0.0, le=1.0)
    rezone_size_ratio: float = Field(default=0.5, gt=0.0)
    rezone_sweeps: int = Field(default=30, ge=1, le=1000)

    def rezone_numerics(self) -> dict[str, Any]:
        """The options as keyword arguments of :class:`soilpen.solver.stepper.Numerics`."""
        return {"rezone_every": self.rezone_every, "rezone_weight": self.rezone_weight,
                "rezone_size_ratio": self.rezone_size_ratio,
                "rezone_sweeps": self.rezone_sweeps}
