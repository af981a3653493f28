"""Test-wide settings. This file is imported before any test module, hence before numba."""

from __future__ import annotations

import os

# The default OpenMP threading layer of numba stalls badly when another process shares the
# cores (the test machines have two); workqueue degrades gracefully. Passive OpenMP waiting
# stops idle threads from spinning. Both must be set before numba is first imported.
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# Figures in tests are written to files only; never open a window.
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # after the environment, on purpose


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "slow: takes more than a few seconds (deselect with -m 'not slow')",
    )


@pytest.fixture
def out_dir(tmp_path):
    """A result folder path that does not exist yet (the code under test creates it)."""
    return tmp_path / "out"


@pytest.fixture
def ctrl_c_in_cycle(monkeypatch, request):
    """``ctrl_c_in_cycle(n)``: SIGINT arrives inside cycle ``n`` of every solver (after its
    step, before the scenario's loop goes on), as a user's Ctrl-C would."""
    import math
    import signal

    from soilpen.solver.stepper import Solver

    step = Solver.step

    def arm(cycle: int) -> None:
        # The scenarios take Ctrl-C only over Python's own handler (scenarios._interrupt).
        # A process started in the background by a non-interactive shell (``cmd &`` in a
        # script) inherits SIGINT ignored, and Python then installs no handler: the test
        # stands for a user at a terminal, so it gets Python's default handler for its
        # duration (both Ctrl-C tests "did not raise" in such a run: SIG_IGN, 2026-12-18).
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        request.addfinalizer(lambda: signal.signal(signal.SIGINT, previous))

        def interrupted(self, dt_max=math.inf):
            info = step(self, dt_max)
            if self.cycle == cycle:
                signal.raise_signal(signal.SIGINT)
            return info

        monkeypatch.setattr(Solver, "step", interrupted)

    return arm
