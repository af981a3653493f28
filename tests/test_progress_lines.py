"""Progress as plain lines when the console is not a terminal (soilpen.progress_lines)."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from soilpen import cli, progress_lines
from soilpen.progress_lines import ProgressLines


@pytest.fixture
def clock(monkeypatch):
    now = [1000.0]
    monkeypatch.setattr(progress_lines.time, "monotonic", lambda: now[0])
    return now


def _console(terminal: bool) -> tuple[Console, io.StringIO]:
    sink = io.StringIO()
    return Console(file=sink, force_terminal=terminal, width=120), sink


def test_a_line_every_step_and_every_interval_and_one_at_the_end(clock):
    console, sink = _console(False)
    lines = ProgressLines(console, "reversed flat", interval_s=60.0, step=0.1)
    lines(0.05, "H/d 0.05")  # neither 10 % more nor a minute: nothing
    assert sink.getvalue() == ""
    clock[0] += 5.0
    lines(0.12, "H/d 0.12")
    assert sink.getvalue().splitlines() == ["reversed flat: 12 % after 5 s: H/d 0.12"]
    clock[0] += 30.0
    lines(0.15, "")  # 3 % more, 30 s later: nothing
    clock[0] += 40.0
    lines(float("nan"), "ignored")
    lines(0.16, "slow   part")  # 70 s after the last line: a line, the message on one line
    assert sink.getvalue().splitlines()[-1] == "reversed flat: 16 % after 1 min 15 s: slow part"
    clock[0] += 3600.0
    lines(1.0, "done")
    lines(1.0, "done")  # the end is printed once
    out = sink.getvalue().splitlines()
    assert out[-1] == "reversed flat: 100 % after 1 h 01 min: done"
    assert len(out) == 3


def test_progress_bar_prints_lines_to_a_log_file_only(clock):
    for terminal, expect_lines in ((False, True), (True, False)):
        console, sink = _console(terminal)
        with cli.progress_bar("reversed flat at 335 m/s", console=console) as progress:
            for k in range(1, 21):
                clock[0] += 1.0
                progress(k / 20, f"H/d {1.5 * k / 20:.3f}")
        plain = [line for line in sink.getvalue().splitlines()
                 if line.startswith("reversed flat at 335 m/s: ")]
        if expect_lines:
            # every 10 %: 10 lines, the last one at the end
            assert len(plain) == 10
            assert plain[-1] == "reversed flat at 335 m/s: 100 % after 20 s: H/d 1.500"
        else:
            assert plain == []


def test_run_progress_prints_a_line_per_finished_run_to_a_log_file():
    from soilpen.identify.runner import rich_run_progress

    console, sink = _console(False)
    with rich_run_progress("yield curve", console=console) as update:
        update(0, 2, 4, "")
        update(1, 2, 4, "v = 48 m/s")
        update(1, 2, 4, "")  # nothing finished since: no line
        update(4, 0, 4, "")
    lines = [line for line in sink.getvalue().splitlines() if line.startswith("yield curve: ")]
    assert lines[0].startswith("yield curve: 25 % after 0 s: 1/4 runs, 2 running, ETA")
    assert lines[0].endswith(", v = 48 m/s")
    assert lines[-1].startswith("yield curve: 100 % after 0 s: 4/4 runs, 0 running")
    assert len(lines) == 2
