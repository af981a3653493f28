"""Ctrl-C taken between two cycles of a run, so that the run can write what it has.

A KeyboardInterrupt raised wherever Python happens to be (between two kernels of a cycle, in
the middle of a buffer swap, between the solver's step and the head's advance) would leave the
solver's state and the recorded history out of step, and the run would end without writing
anything. Inside :func:`cycle_interrupt` the first Ctrl-C only sets a flag, which the run's
loop reads at the top of each cycle: it then stops on a consistent state, writes its history,
summary and last state, and raises :class:`soilpen.errors.RunInterruptedError`. A second Ctrl-C
interrupts at once, as usual.

Signal handlers can only be set from the main thread, and only the default handler is
replaced: a run in a worker thread or under a host that handles SIGINT itself (Dask workers,
a notebook with its own handler) keeps the ordinary behaviour.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass

from soilpen.errors import RunInterruptedError


@dataclass
class InterruptFlag:
    """Set when the user asked the run to stop."""

    requested: bool = False


@contextlib.contextmanager
def cycle_interrupt() -> Iterator[InterruptFlag]:
    """A flag that the first Ctrl-C sets instead of raising KeyboardInterrupt."""
    flag = InterruptFlag()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield flag
        return

    def _handler(signum: int, frame: object) -> None:
        if flag.requested:  # the second Ctrl-C: at once
            raise KeyboardInterrupt
        flag.requested = True

    previous = signal.signal(signal.SIGINT, _handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def interruption(time_s: float, depth_ratio: float, cycle: int,
                 detail: str = "") -> RunInterruptedError:
    """The error a run raises when it stops for the flag: where and when (``detail``, e.g. the
    body's velocity, is added after the depth)."""
    extra = f", {detail}" if detail else ""
    return RunInterruptedError(f"interrupted by the user at t = {time_s:.6e} s, H/d = "
                               f"{depth_ratio:.3f}{extra}, cycle {cycle}", cycle=cycle,
                               time_s=time_s)
