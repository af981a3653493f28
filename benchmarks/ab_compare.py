"""A/B timing of two versions of soilpen in one process, alternating blocks of cycles.

Run: python benchmarks/ab_compare.py --base-src DIR [--m 20] [--grading 1.0] [--rounds 30]
[--threads 1] [--base-time-integration midpoint] [--new-time-integration midpoint]
where DIR is the ``src`` folder of another checkout (``git worktree add /tmp/base HEAD~1``,
then ``--base-src /tmp/base/src``). Both versions run the bench problem of ``soilpen bench``
(flat head, 335 m/s, rigid 5 d container) side by side; blocks of cycles alternate between
them (in alternating order), and the median of the per-pair time ratios is reported.

Why: the development machines are virtual and their speed drifts by up to 60 % from one minute
to the next, so two separate benchmark runs cannot tell a 10 % change from noise; pairs of
blocks a fraction of a second apart see the same machine. The base version is copied to a
temporary folder as the package ``soilpen_base`` (imports rewritten), so that both import in
one interpreter; numba compiles it there once.
Writes benchmarks/results/ab_compare.json (and prints it).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")


def _copy_as_base(src: Path, dest: Path) -> None:
    """Copy ``src/soilpen`` to ``dest/soilpen_base`` with its imports renamed."""
    target = dest / "soilpen_base"
    shutil.copytree(src / "soilpen", target, ignore=shutil.ignore_patterns("__pycache__"))
    # every dotted module path (imports and the registries' "soilpen.x" strings) and the bare
    # package in import lines; "soilpen_base." itself does not match
    dotted = re.compile(r"\bsoilpen(?=\.)")
    bare = re.compile(r"\bsoilpen\b(?![._])")
    for path in target.rglob("*.py"):
        lines = []
        for line in path.read_text().splitlines(keepends=True):
            line = dotted.sub("soilpen_base", line)
            if line.lstrip().startswith(("import ", "from ")):
                line = bare.sub("soilpen_base", line)
            lines.append(line)
        path.write_text("".join(lines))


def _make_run(package: str, m: int, min_parallel: int | None, grading: float = 1.0,
              time_integration: str = "midpoint"):
    reversed_mod = __import__(f"{package}.scenarios.reversed", fromlist=["ReversedRun"])
    stepper = __import__(f"{package}.solver.stepper", fromlist=["Solver"])
    if not stepper.kern.__name__.startswith(package + "."):
        sys.exit(f"{package} imports another version's kernels: {stepper.kern.__name__}")
    if min_parallel is not None:
        stepper.PARALLEL_MIN_CELLS = min_parallel
    cycle = {} if time_integration == "midpoint" else {"time_integration": time_integration}
    settings = reversed_mod.ReversedSettings(head="flat", velocity_m_s=335.0,
                                             cells_per_radius=m, grading=grading,
                                             final_depth_ratio=1.5, **cycle)
    return reversed_mod.ReversedRun(settings)


def _advance(run, cycles: int) -> None:
    for _ in range(cycles):
        info = run.solver.step()
        run.contact.tip_z_m += 335.0 * info.dt_s


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base-src", type=Path, required=True)
    parser.add_argument("--m", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--min-parallel-cells", type=int, default=None,
                        help="override stepper.PARALLEL_MIN_CELLS in both versions")
    parser.add_argument("--grading", type=float, default=1.0,
                        help="graded grid (the identification's is 1.05): cells growing by "
                             "this factor outside the head's region")
    for who in ("base", "new"):
        parser.add_argument(f"--{who}-time-integration", default="midpoint",
                            help=f"the {who} version's cycle (midpoint or hancock; the same "
                                 "Courant number for both, 0.4)")
    args = parser.parse_args()
    if not (args.base_src / "soilpen").is_dir():
        sys.exit(f"--base-src: no soilpen package in {args.base_src}")

    import numba

    numba.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        _copy_as_base(args.base_src, Path(tmp))
        sys.path.insert(0, tmp)
        runs = {"base": _make_run("soilpen_base", args.m, args.min_parallel_cells,
                                  args.grading, args.base_time_integration),
                "new": _make_run("soilpen", args.m, args.min_parallel_cells, args.grading,
                                 args.new_time_integration)}
        for run in runs.values():
            _advance(run, 20)  # compilation and the first contact cycles
        cells = runs["new"].grid.n_cells
        cycles = max(2, 40_000 // cells)
        times: dict[str, list[float]] = {"base": [], "new": []}
        for k in range(args.rounds):
            for name in ("base", "new") if k % 2 == 0 else ("new", "base"):
                t0 = time.perf_counter()
                _advance(runs[name], cycles)
                times[name].append((time.perf_counter() - t0) / cycles / cells * 1e9)
    ratios = [n / b for b, n in zip(times["base"], times["new"], strict=True)]
    report = {
        "cells": cells, "cells_per_radius": args.m, "grading": args.grading,
        "threads": args.threads,
        "cycles_per_block": cycles, "rounds": args.rounds,
        "base_src": str(args.base_src),
        "base_time_integration": args.base_time_integration,
        "new_time_integration": args.new_time_integration,
        "ns_per_cell_cycle_base_best": min(times["base"]),
        "ns_per_cell_cycle_base_median": statistics.median(times["base"]),
        "ns_per_cell_cycle_new_best": min(times["new"]),
        "ns_per_cell_cycle_new_median": statistics.median(times["new"]),
        "new_over_base_median_ratio": statistics.median(ratios),
    }
    write_report("ab_compare.json", report)


if __name__ == "__main__":
    main()
