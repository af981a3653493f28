"""Solver benchmark: ns per cell per cycle of the full cycle, 1 and 2 threads.

Run: python benchmarks/bench_solver.py [--cells 80000] [--repeats 5]
Writes benchmarks/results/solver_bench.json (and prints it). The same numbers come from
``soilpen bench --json``. Run it on a quiet machine: another process on the two cores changes
the numbers (the median of the blocks shows how much).
"""

from __future__ import annotations

import argparse
import os

# the threading layer every soilpen run gets (soilpen.bench): numba's choice, with passive
# OpenMP waiting; NUMBA_THREADING_LAYER=workqueue in the environment times the other one
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def main() -> None:
    from _report import write_report
    from soilpen.bench import run_benchmark

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=80_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", default="1,2")
    args = parser.parse_args()
    report = run_benchmark(cells=args.cells, repeats=args.repeats,
                           threads=[int(t) for t in args.threads.split(",")])
    write_report("solver_bench.json", report)


if __name__ == "__main__":
    main()
