"""A run left alone takes every core mid-run (elastic threads, docs/runner.md).

Run: python benchmarks/elastic_threads_pair.py [--off]
Two trials of benchmarks/elastic_threads.py start together on the local cluster (one thread
each): a short one (to H/d 0.3) and the full one (to H/d 1.12). When the short one is handed
back, the runner tells the long one to take both cores (its ``.numba_threads`` file, read by
its solver every ``stepper.THREAD_POLL_CYCLES`` cycles). ``--off`` keeps the long run on the
thread it started with. Prints each run's wall time; nothing is written but a scratch cache.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--off", action="store_true", help="no thread changes mid-run")
    parser.add_argument("--m", type=int, default=20)
    args = parser.parse_args()
    from elastic_threads import trial_spec
    from soilpen.identify import runner
    from soilpen.identify.yield_curve import trial_worker

    if args.off:
        runner._ThreadShares.share = lambda *a, **k: None
    cache = Path(tempfile.mkdtemp(prefix="elastic_pair_"))
    try:
        specs = {"long": trial_spec(args.m), "short": trial_spec(args.m, 0.3)}
        start = time.perf_counter()
        handed = {}
        runner.run_adaptive(list(specs.items()),
                            lambda tag, r: handed.update({tag: time.perf_counter() - start}) or [],
                            trial_worker, cache_dir=cache, n_workers=2)
        store = runner.RunCache(cache)
        for tag, spec in specs.items():
            record = store.record(spec)
            print(f"{tag:5s}: handed back after {handed[tag]:6.2f} s, "
                  f"ran {record['elapsed_s']:6.2f} s, {record['result']['cycles']} cycles, "
                  "started on "
                  f"{record['provenance'].get('numba_threads')} thread(s)")
    finally:
        shutil.rmtree(cache, ignore_errors=True)


if __name__ == "__main__":
    main()
