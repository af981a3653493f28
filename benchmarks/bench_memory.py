"""Memory bandwidth of this machine for one and two numba threads (a streaming triad).

Run: python benchmarks/bench_memory.py [--repeats 10]
Writes benchmarks/results/memory_bandwidth.json (and prints it).

Why: a solver cycle streams about 3.2 kB per cell (docs/solver.md, "Performance"), so on a
grid larger than the last-level cache the bandwidth bounds the time per cell-cycle from below
(3.2 kB at 17 GB/s: about 190 ns), and how much it grows from one thread to two bounds what two
threads can gain. The triad ``a = b + s c`` moves 32 bytes per element (two loads, one store
and the store's read for ownership), for arrays inside and outside the caches.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

import numba
import numpy as np


@numba.njit(parallel=True, cache=True)
def _triad(a, b, c, s):
    for k in numba.prange(a.shape[0]):
        a[k] = b[k] + s * c[k]


def main() -> None:
    from _report import write_report

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    rows = []
    for n in (200_000, 2_000_000, 20_000_000):
        rng = np.random.default_rng(0)
        a, b, c = np.zeros(n), rng.random(n), rng.random(n)
        for threads in (1, 2, 1, 2):  # twice each, interleaved: the machine's speed drifts
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            _triad(a, b, c, 2.0)
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                _triad(a, b, c, 2.0)
                times.append(time.perf_counter() - t0)
            rows.append({"array_mb_total": 24 * n / 1e6, "threads": numba.get_num_threads(),
                         "gb_per_s_best": 32 * n / min(times) / 1e9,
                         "gb_per_s_median": 32 * n / statistics.median(times) / 1e9})
    report = {"kernel": "a = b + s c, 32 bytes per element", "results": rows,
              "threading_layer": os.environ.get("NUMBA_THREADING_LAYER"),
}
    write_report("memory_bandwidth.json", report)


if __name__ == "__main__":
    main()
