"""Progress as plain lines, for a console that is not a terminal.

rich draws its live progress bars only on a terminal; written to a file (``nohup``, a batch
job's log, a pipe) a bar appears once, when it closes, so a 30-minute run shows nothing for
30 minutes. :class:`ProgressLines` prints one line instead whenever the progress has grown by
``step`` or ``interval_s`` seconds have passed since the last line, and the bars of the CLI
(:func:`soilpen.cli.progress_bar`) and of the run manager
(:func:`soilpen.identify.runner.rich_run_progress`) use it when their console is not a
terminal.
"""

from __future__ import annotations

import math
import time
from typing import Any


class ProgressLines:
    """Throttled progress lines ``label: 37 % after 1 min 05 s: message`` on a rich console.

    Parameters
    ----------
    console : rich.console.Console
        Where to print.
    label : str
        Start of every line.
    interval_s : float
        At most this long between two lines while the progress moves [s].
    step : float
        A line whenever the fraction done has grown by this much (0.1: every 10 %; 0: whenever
        it grows at all).
    """

    def __init__(self, console: Any, label: str, *, interval_s: float = 60.0,
                 step: float = 0.1) -> None:
        self._console = console
        self._label = label
        self._interval_s = interval_s
        self._step = step
        self._start = time.monotonic()
        self._last_time = self._start
        self._last_fraction = 0.0
        self._finished = False

    def __call__(self, fraction: float, message: str = "") -> None:
        """Report ``fraction`` in [0, 1] done (NaN ignored); print a line if it is due."""
        if math.isnan(fraction):
            return
        now = time.monotonic()
        done = fraction >= 1.0
        grown = fraction > self._last_fraction and fraction >= self._last_fraction + self._step
        due = (grown or now - self._last_time >= self._interval_s
               or (done and not self._finished))
        if not due or (self._finished and done):
            return
        self._last_time = now
        self._last_fraction = fraction
        self._finished = done
        elapsed = _format_elapsed(now - self._start)
        text = f"{self._label}: {100.0 * fraction:.0f} % after {elapsed}"
        if message:
            text += f": {' '.join(str(message).split())}"
        self._console.print(text, soft_wrap=True, highlight=False, markup=False)


def _format_elapsed(seconds: float) -> str:
    minutes, secs = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    if hours:
        return f"{hours} h {minutes:02d} min"
    if minutes:
        return f"{minutes} min {secs:02d} s"
    return f"{secs} s"
